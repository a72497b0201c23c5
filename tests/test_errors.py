"""Errors are typed by whose fault (issue 10, item 4; conformance/errors.py): the user's mistakes
exit 2 with the verb's prefix, a safety refusal exits 2 as a refusal of its own type, an
unreachable IUT exits 3, and a bug in the harness (here planted with monkeypatch) exits 4 with
its traceback: never relabelled as "your spec is wrong" nor as a verdict on the IUT."""

from __future__ import annotations

import pytest

from conformance.adapters.dds_config import DdsTarget
from conformance.adapters.spec import HardwareRefused, IutSpecError, open_iut, parse_options
from conformance.cli import EXIT_INTERNAL, EXIT_UNREACHABLE, EXIT_USAGE, FAULTS, main
from conformance.errors import HarnessBug, SafetyRefusal, UserError

REF = "python:conformance.shim.reference:ReferenceHandler"


def test_the_users_errors_have_one_root_and_stay_value_errors() -> None:
    from conformance.capture.format import CaptureFormatError
    from conformance.checks.catalogue import CatalogueError
    from conformance.codec.scaling import ProfileError
    from conformance.fuzz.inputs import FuzzUsageError
    from conformance.shim.reference import VariantError
    from conformance.sim.model import SimConfigError
    from conformance.suite.cases import CaseTokenError
    from conformance.suite.config import ConfigError
    from conformance.suite.results import SuiteUsageError
    from conformance.suite.select import SelectionError
    from conformance.vectors.location import VectorDirError
    from conformance.vectors.profile_info import NeedsProfile
    from conformance.vectors.verify import ProfileRefused

    users = (IutSpecError, ConfigError, VariantError, SuiteUsageError, SelectionError, CaseTokenError,
             CatalogueError, VectorDirError, ProfileRefused, NeedsProfile, CaptureFormatError, ProfileError,
             FuzzUsageError, SimConfigError)
    assert [u.__name__ for u in users if not issubclass(u, UserError)] == []
    assert all(issubclass(u, ValueError) for u in users)  # callers that catch ValueError still do
    assert not issubclass(HarnessBug, ValueError | UserError | SafetyRefusal)


def test_the_mapping_is_one_table_in_main() -> None:
    codes = {kind: code for kind, code, _ in FAULTS}
    assert codes[UserError] == codes[SafetyRefusal] == EXIT_USAGE == 2
    assert EXIT_UNREACHABLE == 3 and EXIT_INTERNAL not in codes.values() and EXIT_INTERNAL not in (0, 1, 2, 3)
    from conformance.iut import IutCrashed, IutUnreachable

    # an unreachable IUT is found before the broken one (today it is an IutFailure too)
    assert [code for kind, code, _ in FAULTS if isinstance(IutUnreachable("x"), kind)][0] == 3
    assert [code for kind, code, _ in FAULTS if isinstance(IutCrashed("x"), kind)][0] == 1


@pytest.mark.parametrize("argv, said", [
    (["run", "--iut", REF, "--accept", "status6=sometimes"], "dex3-conformance: "),
    (["run", "--iut", REF, "--check", "NOPE-001"], "dex3-conformance: no check 'NOPE-001'"),
    (["run", "--iut", REF, "--iut-opt", "no-equals-sign"], "dex3-conformance: IUT option 'no-equals-sign' is not KEY=VALUE"),
    (["fuzz", "--target", "codec", "--pace", "5", "--cases", "1"], "dex3-conformance fuzz: --pace applies to"),
    (["fuzz", "--target", "codec", "--db", "redis://:not-a-port", "--cases", "1"], "dex3-conformance fuzz: --db"),
])
def test_a_users_error_exits_2_with_the_verbs_prefix(argv: list[str], said: str,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(said) and "Traceback" not in err and "internal error" not in err, err


@pytest.mark.parametrize("argv, said", [
    (["run", "--iut", "dds:role=hand,side=left,domain=0"], "dex3-conformance: dds: outside the network safety envelope"),
    (["run", "--iut", "serial:/dev/ttyS0"], "dex3-conformance: serial:/dev/ttyS0 is not a pty this harness created"),
    (["run", "--iut", REF, "--iut-opt", "allow_hardware=true"], "dex3-conformance: allow_hardware is not an adapter option"),
    (["cyclone-config", "--domain", "0"], "dex3-conformance cyclone-config: dds: outside the network safety envelope"),
    (["sim", "--domain", "0", "--duration", "0"], "dex3-conformance sim: dds: outside the network safety envelope"),
])
def test_a_safety_refusal_exits_2_and_says_so(argv: list[str], said: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(said) and "Traceback" not in err, err


def test_the_refusals_are_their_own_type() -> None:
    with pytest.raises(SafetyRefusal):
        open_iut("dds:role=hand,side=left,domain=0")
    with pytest.raises(HardwareRefused):
        open_iut("serial:/dev/ttyS0")
    with pytest.raises(SafetyRefusal):
        parse_options(["allow_hardware=1"])
    from conformance.adapters.dds_peer import check_envelope

    with pytest.raises(SafetyRefusal, match="outside the safety envelope"):
        check_envelope({"motor_cmd": [{"mode": 1, "q": 0.0, "dq": 0.0, "tau": 99.0, "kp": 0.0, "kd": 0.0,
                                       "reserve": 0}] * 7, "reserve": [0, 0, 0, 0]}, "left")


def test_an_unreachable_iut_exits_3(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--iut", "process:/nonexistent/dex3_shim", "--no-progress"]) == 3
    assert capsys.readouterr().err.startswith("dex3-conformance: IUT unreachable: ")


def _planted(*_: object, **__: object) -> None:
    raise ValueError("planted harness bug")


def test_a_bug_in_the_run_is_the_harnesss_not_the_users(monkeypatch: pytest.MonkeyPatch,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    import conformance.suite.runner

    monkeypatch.setattr(conformance.suite.runner, "run_suite", _planted)
    code = main(["run", "--iut", REF, "--check", "MODE-001", "--no-progress"])
    err = capsys.readouterr().err
    assert code == EXIT_INTERNAL, err
    assert "Traceback" in err and "internal error (a bug in the harness" in err and "ValueError: planted harness bug" in err
    assert "dex3-conformance: planted" not in err  # not worded as the user's mistake


def test_a_bug_while_starting_the_simulator_is_not_a_bad_sim_spec(monkeypatch: pytest.MonkeyPatch,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """sim/adapter.py turned every ValueError of the simulator into IutSpecError("sim: ...")."""
    import conformance.sim.adapter

    monkeypatch.setattr(conformance.sim.adapter.SimIut, "__init__", _planted)
    with pytest.raises(ValueError, match="planted") as exc:
        open_iut("sim")
    assert not isinstance(exc.value, IutSpecError)
    assert main(["run", "--iut", "sim", "--no-progress"]) == EXIT_INTERNAL
    assert "ValueError: planted harness bug" in capsys.readouterr().err
    monkeypatch.undo()  # a setting out of range is still the user's
    with pytest.raises(IutSpecError, match="sim: time constant must be > 0"):
        open_iut("sim", time_constant=-1.0)


def test_the_dds_constructor_mapping_keeps_bugs_bugs() -> None:
    """adapters/dds_peer.construct turned every ValueError into IutSpecError and every other
    exception into IutUnreachable; only the user's errors and Cyclone's refusals are mapped now."""
    from cyclonedds.core import DDSException

    from conformance.adapters.dds_peer import construct
    from conformance.iut import IutUnreachable
    from conformance.sim.model import SimConfigError

    target = DdsTarget(role="controller", side="left", domain=42)

    def raising(exc: BaseException) -> type:
        class Adapter:
            def __init__(self, *_: object, **__: object) -> None:
                raise exc
        return Adapter

    with pytest.raises(IutSpecError, match="dds: state rate"):
        construct(raising(SimConfigError("state rate -1 Hz outside (0, 10000]")), target, False, {})
    with pytest.raises(IutUnreachable, match="cannot create the DDS participant"):
        construct(raising(DDSException(-1, "refused")), target, False, {})
    for bug in (ValueError("planted"), TypeError("planted"), KeyError("planted")):
        with pytest.raises(type(bug), match="planted"):
            construct(raising(bug), target, False, {})


def test_a_bug_in_the_sim_verb_exits_4(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import conformance.sim.node

    monkeypatch.setattr(conformance.sim.node, "SimNode", _planted)
    assert main(["sim", "--domain", "42", "--duration", "0"]) == EXIT_INTERNAL
    err = capsys.readouterr().err
    assert "dex3-conformance sim: internal error" in err and "ValueError: planted harness bug" in err


def test_a_closed_stdout_ends_quietly_like_a_sigpiped_command() -> None:
    """``capture validate ... | head``: the reader of the pipe goes away; that is neither a bug in
    the harness (no traceback, not exit 4) nor the user's mistake: exit 141 (128 + SIGPIPE)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    from conformance.cli import EXIT_PIPE_CLOSED

    capture = Path(__file__).resolve().parents[1] / "fixtures" / "captures" / "c_hand.pcap.gz"
    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first byte: every write fails
    try:
        proc = subprocess.run([sys.executable, "-m", "conformance", "capture", "validate", str(capture)],
                              stdout=write, stderr=subprocess.PIPE, timeout=120)
    finally:
        os.close(write)
    err = proc.stderr.decode()
    assert proc.returncode == EXIT_PIPE_CLOSED == 141, err
    assert "Traceback" not in err and "internal error" not in err and "Exception ignored" not in err, err


def test_a_broken_pipe_that_is_not_stdout_is_still_a_harness_bug(monkeypatch: pytest.MonkeyPatch,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    import conformance.suite.runner

    def _planted(*a: object, **k: object) -> None:
        raise BrokenPipeError(32, "Broken pipe (some other pipe)")

    monkeypatch.setattr(conformance.suite.runner, "run_suite", _planted)
    assert main(["run", "--iut", REF, "--check", "MODE-001", "--no-progress"]) == EXIT_INTERNAL
    assert "internal error" in capsys.readouterr().err
