"""Launched IUTs live in a network sandbox (issue 12 part B; conformance/adapters/sandbox.py).

The probe (tests/shims/net_probe.py) lists the interfaces it can see and exits at once, having
sent nothing, if any is not loopback; only when loopback is all it sees does it try Cyclone's
discovery multicast group, which must then fail with "network unreachable". So if the sandbox
were broken, this test fails without anything leaving the machine.
"""

from __future__ import annotations

import json
import os
import shlex
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conformance.adapters import sandbox
from conformance.adapters.dds_domain import free_domain
from conformance.adapters.spec import IutSpecError, open_iut
from conformance.cli import main
from conformance.idl.cdr import encode_hand_cmd
from conformance.idl.types import make_hand_cmd

pytestmark = pytest.mark.dds

ROOT = Path(__file__).resolve().parents[1]
PROBE = ROOT / "tests" / "shims" / "net_probe.py"
PY = shlex.quote(sys.executable)
C_PEER = ROOT / "fixtures" / "c" / "build" / "dds_peer"
FAST = ["--no-progress", "--seed", "1", "--max-examples", "5"]


def _probe(tmp_path: Path, *cli: str) -> tuple[int, dict[str, object]]:
    out = tmp_path / "probe.json"
    code = main(["run", *cli, "--no-progress"])
    assert out.is_file(), "the probe never ran"
    return code, json.loads(out.read_text())


@pytest.mark.parametrize("scheme", ["dds", "process"])
def test_a_launched_program_sees_only_loopback_and_cannot_reach_multicast(tmp_path: Path, scheme: str) -> None:
    probe = f"{PY} {shlex.quote(str(PROBE))} {shlex.quote(str(tmp_path / 'probe.json'))}"
    spec = (f"dds:role=controller,side=left,domain={free_domain()},launch={probe} {{config}}" if scheme == "dds"
            else f"process:{probe}")
    code, seen = _probe(tmp_path, "--iut", spec, "--iut-opt", "discovery_timeout=3" if scheme == "dds" else "timeout=2")
    assert seen["interfaces"] == ["lo"], seen
    assert "refused" not in seen and seen["multicast"] == "Network is unreachable", seen
    assert code != 0  # the probe is no IUT


def test_without_the_sandbox_the_probe_sees_the_hosts_interfaces(tmp_path: Path) -> None:
    """The control: --no-sandbox launches on the host's network (so the test above can fail). The
    probe sees exactly what this process sees and, seeing more than loopback, sends nothing."""
    probe = f"{PY} {shlex.quote(str(PROBE))} {shlex.quote(str(tmp_path / 'probe.json'))}"
    code, seen = _probe(tmp_path, "--iut", f"process:{probe}", "--iut-opt", "timeout=2", "--no-sandbox")
    host = [name for _, name in socket.if_nameindex()]
    assert seen["interfaces"] == host
    if host != ["lo"]:
        assert "refused" in seen and "multicast" not in seen
    assert code != 0


def test_the_simulator_as_a_process_conforms_inside_the_sandbox(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    assert main(["run", "--iut", "sim:process", "--role", "hand", *FAST, "--report-json", str(out)]) == 0
    assert json.loads(out.read_text())["conformant"]


def test_the_launched_iut_and_the_harness_participant_share_one_private_namespace() -> None:
    sandbox.set_policy("on")
    try:
        launch = f"{PY} -m conformance sim --domain {{domain}} --side both --duration 20"
        with open_iut(f"dds:role=hand,side=left,domain={free_domain()},launch={launch}", discovery_timeout=10) as iut:
            assert iut.sandbox is not None
            disc = iut.discover()  # our participant (made in the sandbox) discovers the launched hand
            assert {f.status for f in disc.findings} == {"match"}
            # read once the hand is up (nsenter has entered the namespace and exec'd it by then)
            child_ns = os.readlink(f"/proc/{iut.peer.proc.pid}/ns/net")
            assert child_ns != os.readlink("/proc/self/ns/net")  # not the host's
            assert child_ns == iut.sandbox.run(lambda: os.readlink("/proc/thread-self/ns/net"))
    finally:
        sandbox.set_policy("off")


def test_the_c_peer_exchanges_samples_inside_the_sandbox() -> None:
    assert C_PEER.is_file(), "fixtures/c/build/dds_peer is built by the README's commands"
    sandbox.set_policy("on")
    try:
        launch = f"{shlex.quote(str(C_PEER))} hand --domain {{domain}} --side {{side}} --lifetime 20 --quiet"
        with open_iut(f"dds:role=hand,side=left,domain={free_domain()},state_topic=rt/dex3/left/state,launch={launch}",
                      discovery_timeout=10) as iut:
            disc = iut.discover()
            assert {f.status for f in disc.findings} == {"match"}
            iut.link.start_recording()
            iut.publish(encode_hand_cmd(make_hand_cmd(q=[0.1] * 7, kp=0.5, kd=0.1, tau=0.0)))
            deadline = time.monotonic() + 5
            got: list[object] = []
            while time.monotonic() < deadline and not got:
                got = [s for s in iut.record(0.2) if s.direction == "rx"]
            iut.link.stop_recording()
            assert got, "no HandState_ came back from the C hand in the sandbox"
    finally:
        sandbox.set_policy("off")


def test_no_namespace_no_run_unless_the_user_says_no_sandbox(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    """Where namespaces are unavailable the run stops (exit 2) and says why; --no-sandbox goes on
    and says so once. (The unavailability is simulated: this machine has namespaces.)"""
    monkeypatch.setattr(sandbox, "_sandbox", None)
    monkeypatch.setattr(sandbox, "_unavailable", "unshare(CLONE_NEWNET): Operation not permitted")
    shim = f"process:{PY} -m conformance.shim_server"
    assert main(["run", "--iut", shim, "-k", "MODE-001", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "private network namespace" in err and "Operation not permitted" in err and "--no-sandbox" in err
    assert main(["run", "--iut", shim, "-k", "MODE-001", "--no-progress", "--no-sandbox"]) == 0
    assert capsys.readouterr().err.count("--no-sandbox: launched IUT programs share this machine's network") == 1


def test_hardware_is_aimed_at_by_the_command_line_flag_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A pyproject in a repository cannot turn allow_hardware on, nor can --iut-opt: only --allow-hardware."""
    (tmp_path / "pyproject.toml").write_text('[tool.dex3-conformance]\niut = "sim"\n'
                                             '[tool.dex3-conformance.iut-options]\nallow_hardware = true\n')
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--no-progress"]) == 2
    (tmp_path / "pyproject.toml").unlink()
    assert main(["run", "--iut", "sim", "--iut-opt", "allow_hardware=true", "--no-progress"]) == 2
    with pytest.raises(IutSpecError, match="--allow-hardware"):
        from conformance.adapters.spec import parse_options
        parse_options(["allow-hardware=yes"])


def test_a_findings_file_alone_never_replays_on_hardware(tmp_path: Path) -> None:
    from conformance.fuzz.campaign import replay_options
    from conformance.fuzz.findings import Finding

    f = Finding(cls="wrong-output", signature="s", detail="", target="bridge", iut="dds:role=bridge,side=left,domain=0",
                case={}, expected={}, got={}, iut_options={"allow_hardware": True, "timeout": 1.0})
    assert replay_options(f) == {"timeout": 1.0}
    assert replay_options(f, allow_hardware=True) == {"timeout": 1.0, "allow_hardware": True}


def test_the_sandbox_costs_little() -> None:
    """Recorded, not asserted as a timing: the figures are in docs/performance.md (bench/sandbox.py)."""
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "sandbox.py"), "--runs", "5"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "create" in proc.stdout and "launch overhead" in proc.stdout
