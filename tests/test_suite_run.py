"""`dex3-conformance run`: verdicts, exit codes, replay, settings from pyproject.toml, reports."""

from __future__ import annotations

import json
import shlex
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import jsonschema
import pytest

from conformance.adapters.inprocess import InProcessIut
from conformance.checks.catalogue import select
from conformance.cli import main
from conformance.suite.results import RunSettings
from conformance.suite.runner import run_suite

ROOT = Path(__file__).resolve().parents[1]
REF = "python:conformance.shim.reference:ReferenceHandler"
SCHEMA = json.loads((ROOT / "docs" / "report-schema.json").read_text())
FAST = ["--max-examples", "10", "--no-progress", "--color", "never"]


@pytest.fixture(autouse=True)
def _repo_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(ROOT))  # python:fixtures.... IUTs
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # ... and process shims serving them
    monkeypatch.delenv("NO_COLOR", raising=False)


def run(tmp_path: Path, *args: str) -> tuple[int, dict]:
    out = tmp_path / "report.json"
    code = main(["run", *args, "--report-json", str(out)])
    report = json.loads(out.read_text()) if out.exists() else {}
    if report:
        jsonschema.validate(report, SCHEMA)
    return code, report


def by_id(report: dict) -> dict[str, dict]:
    return {r["id"]: r for r in report["results"]}


def codec_specs() -> list:
    return [s for s in select(roles=["codec", "bridge"]) if s.kind != "observation"]


def test_reference_is_conformant(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # bench/suite.py runs the default Hypothesis settings; 30 examples keep this test quick
    code, report = run(tmp_path, "--iut", REF, "--no-progress", "--max-examples", "30",
                       "--report-junit", str(tmp_path / "j.xml"))
    # BRIDGE-002's status-6 case: the reference refuses it, acceptable by A3 (tests/test_status6.py)
    assert code == 0 and report["conformant"] and report["counts"]["passed"] == len(codec_specs()) - 1
    assert [r["id"] for r in report["results"] if r["verdict"] == "acceptable"] == ["BRIDGE-002"]
    assert "CONFORMANT" in capsys.readouterr().out
    suite = ET.parse(tmp_path / "j.xml").getroot()
    assert suite.get("tests") == str(len(codec_specs())) and suite.get("failures") == "0"


def test_missing_ops_are_skipped_never_passed(tmp_path: Path) -> None:
    code, report = run(tmp_path, "--iut", "python:fixtures.iuts.misbehaving:OnlyModeOps", *FAST)
    r = by_id(report)
    assert r["MODE-002"]["verdict"] == "passed"
    assert r["CRC-001"]["verdict"] == "skipped" and "crc32" in r["CRC-001"]["message"]
    assert r["VEC-001"]["verdict"] == "passed" and r["VEC-002"]["verdict"] == "skipped"
    assert report["counts"]["passed"] == 5 and code == 0


def test_an_iut_that_only_skips_is_not_conformant() -> None:
    iut = InProcessIut(lambda: type("H", (), {"handle": lambda self, op, a: {"name": "x", "version": "0", "ops": []}})())
    rep = run_suite(iut, codec_specs(), RunSettings(iut="python:x", max_examples=5))
    assert rep.counts()["skipped"] == len(codec_specs()) and rep.exit_code() == 1


@pytest.mark.parametrize(("handler", "verdict"), [("CrashOnCrc", "crashed"), ("GarbageOnCrc", "protocol-error")])
def test_transport_failures_are_their_own_verdicts_and_the_run_goes_on(tmp_path: Path, handler: str, verdict: str) -> None:
    code, report = run(tmp_path, "--iut", f"python:fixtures.iuts.misbehaving:{handler}", *FAST)
    r = by_id(report)
    assert code == 1
    assert {r[c]["verdict"] for c in ("CRC-001", "CRC-002", "CRC-003")} == {verdict}
    assert r["CRC-001"]["failure"]["last_request"]["op"] == "crc32"
    assert r["FRAME-001"]["verdict"] == "passed"  # the run went on after the failure


def test_a_hanging_shim_is_a_timeout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DEX3_HANG_S", "5")
    spec = f"process:{sys.executable} -m conformance.shim_server --handler fixtures.iuts.misbehaving:HangOnCrc"
    # 1.0 s per request (was 0.3): MODE-001's healthy replies come from a restarted shim, which took
    # up to 0.200 s under load (bench/timing_windows.py shim-restart-batch); the hang is 5 s
    code, report = run(tmp_path, "--iut", spec, "--iut-opt", "timeout=1.0", "--check", "CRC-001",
                       "--check", "MODE-001", *FAST)
    r = by_id(report)
    assert code == 1 and r["CRC-001"]["verdict"] == "timeout" and r["MODE-001"]["verdict"] == "passed"


def test_declared_variant_is_acceptable_not_failed(tmp_path: Path) -> None:
    mutant = "python:fixtures.mutants.codec_rounds_nearest:Handler"
    code, report = run(tmp_path, "--iut", mutant, "-k", "SCALE or VEC-004", *FAST)
    r = by_id(report)
    assert code == 1 and r["SCALE-002"]["verdict"] == "failed" and r["VEC-004"]["verdict"] == "failed"
    # every check the rounding touches: the golden vectors honour the declaration too (rawByRounding,
    # and the reference under the variant for the strict-saturation vectors, which carry one rounding)
    code, report = run(tmp_path, "--iut", mutant, "-k", "SCALE or VEC or BRIDGE", "--accept", "rounding=nearest-away",
                       *FAST)
    r = by_id(report)
    assert code == 0 and r["SCALE-002"]["verdict"] == "acceptable"
    assert r["SCALE-002"]["variant"] == "rounding=nearest-away"
    assert r["VEC-004"]["verdict"] == "acceptable" and r["VEC-004"]["variant"] == "rounding=nearest-away"
    assert "acceptable as declared (rounding=nearest-away)" in r["VEC-004"]["message"]
    assert not [x for x in report["results"] if x["verdict"] not in ("passed", "acceptable")]
    # a declaration the IUT does not keep (it rounds half away, not half to even) is no excuse
    code, report = run(tmp_path, "--iut", mutant, "--check", "VEC-004", "--accept", "rounding=nearest-even", *FAST)
    assert code == 1 and by_id(report)["VEC-004"]["verdict"] == "failed"
    # and the reference, declaring a variant it does not use, still passes every vector outright
    code, report = run(tmp_path, "--iut", REF, "--check", "VEC-004", "--accept", "rounding=nearest-away", *FAST)
    assert code == 0 and by_id(report)["VEC-004"]["verdict"] == "passed"


def _replay(cmd: str) -> list[str]:
    argv = shlex.split(cmd)
    assert argv[:2] == ["dex3-conformance", "run"]
    return argv[1:]


def test_failure_shows_everything_and_its_replay_reproduces_exactly_that_case(tmp_path: Path) -> None:
    mutant = "python:fixtures.mutants.codec_kp_kd_swapped:Handler"
    code, report = run(tmp_path, "--iut", mutant, "--check", "SCALE-001", "--seed", "3", *FAST)
    f = by_id(report)["SCALE-001"]["failure"]
    assert code == 1 and f["shrunk"] and f["case"].startswith("j:")
    assert f["op"] == "scale.to_raw" and f["input"] and f["expected"] and f["got"] and f["diagnosis"]
    out = tmp_path / "replay.json"
    assert main([*_replay(f["replay"]), "--report-json", str(out), "--no-progress"]) == 1
    again = json.loads(out.read_text())["results"][0]
    assert again["cases"] == 1 and again["failure"]["input"] == f["input"] and again["failure"]["got"] == f["got"]
    # the same case against the reference passes
    argv = _replay(f["replay"])
    argv[argv.index("--iut") + 1] = REF
    assert main([*argv, "--no-progress"]) == 0


def test_enumerated_cases_replay_by_id(tmp_path: Path) -> None:
    mutant = "python:fixtures.mutants.codec_timeout_dropped:Handler"
    code, report = run(tmp_path, "--iut", mutant, "--check", "MODE-002", *FAST)
    assert code == 1
    f = by_id(report)["MODE-002"]["failure"]
    assert f["case"] == "id0-status0-timeout1" and f["diagnosis"] == "timeout bit dropped"
    assert main([*_replay(f["replay"]), "--no-progress"]) == 1


@pytest.mark.parametrize("argv", [
    ["--case", "x"],
    ["--check", "NOPE-001"],
    ["--accept", "rounding=sometimes"],
    ["--profile", "no-such-profile"],
    ["-k", "MODE and"],
    ["--iut", "nosuchscheme:x"],
    ["--check", "MODE-002", "--case", "no-such-case"],
    ["--check", "MODE-002", "--case", "j:!!!"],
])
def test_usage_errors_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    full = ["run", *argv] if "--iut" in argv else ["run", "--iut", REF, *argv]
    assert main(full) == 2
    assert "dex3-conformance:" in capsys.readouterr().err


def test_unreachable_iut_exits_3(tmp_path: Path) -> None:
    assert main(["run", "--iut", f"process:{tmp_path}/no-such-shim", "--no-progress"]) == 3
    assert main(["run", "--iut", "python:no_such_module_xyz:Handler", "--no-progress"]) == 3


def test_settings_come_from_the_nearest_pyproject(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "pyproject.toml").write_text(
        '[tool.dex3-conformance]\niut = "python:fixtures.mutants.codec_zlib_crc:Handler"\n'
        'check = ["CRC-001", "MODE-001"]\nreport-json = "out/report.json"\n')
    (tmp_path / "out").mkdir()
    sub = tmp_path / "deeper" / "down"
    sub.mkdir(parents=True)
    monkeypatch.chdir(sub)
    assert main(["run", "--no-progress"]) == 1
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert [r["id"] for r in report["results"]] == ["MODE-001", "CRC-001"]
    assert main(["run", "--no-progress", "--iut", REF]) == 0  # the command line wins
    (tmp_path / "pyproject.toml").write_text('[tool.dex3-conformance]\nbogus = 1\n')
    assert main(["run", "--no-progress"]) == 2


def test_terminal_report_colour_rules(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    mutant = "python:fixtures.mutants.codec_zlib_crc:Handler"
    main(["run", "--iut", mutant, "-k", "CRC or MODE", "--no-progress", "--color", "always"])
    out = capsys.readouterr().out
    assert "\033[" in out and out.index("FAILURES") < out.index("SUMMARY")
    assert "diagnosis:" in out and "replay:" in out
    monkeypatch.setenv("NO_COLOR", "1")
    main(["run", "--iut", mutant, "-k", "CRC", "--no-progress"])
    assert "\033[" not in capsys.readouterr().out


def test_checks_verb_lists_and_filters(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["checks", "--role", "hand"]) == 0
    out = capsys.readouterr().out
    assert "STATE-005" in out and "MODE-001" not in out
    assert main(["checks", "-k", "CRC", "--format", "json"]) == 0
    assert [c["id"] for c in json.loads(capsys.readouterr().out)] == ["CRC-001", "CRC-002", "CRC-003", "VEC-002"]


def test_progress_bar_draws_only_on_a_tty() -> None:
    import io

    from conformance.checks.catalogue import get
    from conformance.checks.verdict import CheckResult, Verdict
    from conformance.report.terminal import ProgressBar

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty, pipe = Tty(), io.StringIO()
    for stream in (tty, pipe):
        bar = ProgressBar(2, stream)
        for cid in ("MODE-001", "MODE-002"):
            bar(get(cid), None)
            bar(get(cid), CheckResult(cid, Verdict.FAILED if cid == "MODE-002" else Verdict.PASSED))
    assert "\r[" in tty.getvalue() and "2/2 failing 1" in tty.getvalue()
    assert pipe.getvalue() == ""


def test_golden_vectors_run_and_replay_by_tcid(tmp_path: Path) -> None:
    code, report = run(tmp_path, "--iut", "python:fixtures.mutants.codec_zlib_crc:Handler", "-k", "VEC", *FAST)
    r = by_id(report)
    assert code == 1 and r["VEC-002"]["verdict"] == "failed" and r["VEC-001"]["verdict"] == "passed"
    f = r["VEC-002"]["failure"]
    assert f["case"].startswith("tc") and "crc.json tcId" in f["detail"] and f["expected"]["result"]
    assert main([*_replay(f["replay"]), "--no-progress"]) == 1
    assert main(["run", "--iut", REF, "--check", "VEC-002", "--case", f["case"], "--no-progress"]) == 0
    # a --vectors directory that does not exist is the user's mistake, said at once
    assert main(["run", "--iut", REF, "-k", "VEC", "--vectors", str(tmp_path / "none"), "--no-progress"]) == 2
    # one without the vector files: the VEC checks cannot run, an incomplete installation (exit 2), not a pass
    (tmp_path / "empty").mkdir()
    code, report = run(tmp_path, "--iut", REF, "-k", "VEC", "--vectors", str(tmp_path / "empty"), *FAST)
    assert code == 2 and {x["verdict"] for x in report["results"]} == {"skipped"}
    assert all("no golden vector file" in x["missing"] for x in report["results"]) and not report["conformant"]


def test_default_run_is_the_simulator_and_it_conforms(tmp_path: Path) -> None:
    """`run` with no IUT (bootstrap.sh suite): the codec checks and every hand-role check over
    real Cyclone DDS against the simulated hands."""
    code, report = run(tmp_path, *FAST)
    r = by_id(report)
    assert report["iut"]["spec"] == "sim"
    assert code == 0, {k: v["message"] for k, v in r.items() if v["verdict"] != "passed"}
    assert all(v["verdict"] == "passed" for k, v in r.items() if k != "BRIDGE-002")
    assert r["BRIDGE-002"]["verdict"] == "acceptable" and "A3" in r["BRIDGE-002"]["message"]  # status 6 refused
    assert 0.75 <= r["STATE-005"]["measurements"]["latency_s"] <= 1.25
    assert r["STATE-006"]["measurements"]["rate_hz"] > 100


def test_no_shrink_reports_the_first_failing_case_as_found(tmp_path: Path) -> None:
    mutant = "python:fixtures.mutants.codec_kp_kd_swapped:Handler"
    code, report = run(tmp_path, "--iut", mutant, "--check", "SCALE-001", "--no-shrink", *FAST)
    f = by_id(report)["SCALE-001"]["failure"]
    assert code == 1 and not f["shrunk"] and "unshrunk" in by_id(report)["SCALE-001"]["message"]


def test_hardware_needs_allow_hardware_and_without_it_nothing_starts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                      capsys: pytest.CaptureFixture[str]) -> None:
    from conformance.adapters import dds
    from conformance.iut import IutUnreachable

    made: list[tuple[int, bool]] = []

    class Recorder:  # stands in for the participant: nothing may reach domain 0 in a test
        def __init__(self, target: object, *, allow_hardware: bool = False, **_: object) -> None:
            made.append((target.domain, allow_hardware))  # type: ignore[attr-defined]
            raise IutUnreachable("recorded, not started")

    monkeypatch.setattr(dds, "DdsIut", Recorder)
    marker = tmp_path / "started"
    spec = f"dds:role=hand,side=left,domain=0,launch=touch {marker}"
    assert main(["run", "--iut", spec, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "network safety envelope" in err and "domain 0" in err and "--allow-hardware" in err
    assert made == [] and not marker.exists()
    # with the flag the opt-in reaches the adapter, and the command envelope is printed first
    assert main(["run", "--iut", spec, "--allow-hardware", "--no-progress"]) == 3
    assert made == [(0, True)] and "SAFETY ENVELOPE" in capsys.readouterr().err
    # an IUT that reaches no hardware takes the flag as a no-op
    assert main(["run", "--iut", REF, "--check", "MODE-001", "--allow-hardware", "--no-progress"]) == 0
