"""The bridge role end to end: HandCmd_ over real Cyclone DDS in, RS485 frames out on a real pty.

The reference bridge (``dex3-conformance bridge``) runs as a real child process; the harness's
``dds:role=bridge`` adapter makes the pty pair, publishes the ``bridge`` plan and reads the frames
through the codec's FrameReader. Also: an externally started bridge reached through the ``tty``
option (with allow_hardware, so the plan's invalid commands are not sent), a bridge that dies or
stays silent, the configuration errors, the bridge program's safety refusals, and the pure
BRIDGE-004/005 judgements (diagnoses, strict profiles, unsent commands). The bridge mutants run
in tests/test_mutants.py. Private domains from free_domain(); every wait bounded.
"""

from __future__ import annotations

import dataclasses
import json
import os
import select
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from conformance.adapters.dds_config import NetworkEnvelopeError
from conformance.adapters.dds_domain import free_domain
from conformance.adapters.pty import PtyPair
from conformance.adapters.spec import IutSpecError, open_iut
from conformance.bridge import BridgeRejected, cmd_to_frames
from conformance.checks.base import CheckContext
from conformance.checks.catalogue import PARAMS
from conformance.checks.catalogue import select as select_checks
from conformance.checks.observation import Observation, WireFrame, plan_for
from conformance.checks.registry import observation_impl
from conformance.cli import main
from conformance.codec.crc import crc32_bytes
from conformance.codec.frame import decode_frame
from conformance.codec.scaling import load_profile
from conformance.idl import hand_cmd_from_json
from conformance.idl.cyclone_config import loopback_config
from conformance.iut import IutUnreachable
from conformance.suite.results import RunSettings
from conformance.suite.runner import run_suite

ROOT = Path(__file__).resolve().parents[1]
BRIDGE = f"{sys.executable} -m conformance bridge --domain {{domain}} --side {{side}} --tty {{tty}} --profile {{profile}}"
CTX = CheckContext(profile=load_profile("dex3"), params=PARAMS)
WAIT_S = 15.0


def _reference(side: str, profile=CTX.profile) -> list[list[bytes] | None]:
    out = []
    for c in plan_for("bridge", side).commands:
        try:
            out.append(cmd_to_frames(hand_cmd_from_json(c.msg), profile))
        except BridgeRejected:
            out.append(None)
    return out


# --------------------------------------------------------------------------- over DDS and a pty


@pytest.mark.dds
def test_sim_bridge_conforms_through_the_cli_under_the_runs_profile(tmp_path: Path) -> None:
    """Under dex3-nearest the plan's frames differ from dex3's, so this passes only if the run's
    --profile reaches the launched bridge (its {profile}).

    BRIDGE-004's max_latency_s is reported, not judged: the bound says only that it was measured
    and is plausible. Measured (this run, 8 times, 2 busy-loop processes on 2 cores, the machine
    shared by 8 engineers, so pessimistic): 0.0013..0.137 s, spread 0.136 s; the former 0.2 s
    left 0.063 s, under 3x the spread, so it is now 0.6 s (worst + 3x spread)."""
    out = tmp_path / "r.json"
    nearest = str(ROOT / "fixtures" / "mutants" / "profiles" / "dex3-nearest.toml")
    code = main(["run", "--iut", "sim:bridge", "--role", "bridge", "--profile", nearest, "--no-progress",
                 "--report-json", str(out)])
    results = {r["id"]: r for r in json.loads(out.read_text())["results"]}
    assert code == 0, results
    assert results["BRIDGE-004"]["verdict"] == "passed"
    assert results["BRIDGE-005"]["verdict"] == "acceptable" and "A3" in results["BRIDGE-005"]["message"]  # status 6
    # the shim-op bridge checks need a codec IUT: skipped (never passed) against a bridge program
    assert {results[c]["verdict"] for c in ("BRIDGE-001", "BRIDGE-002", "BRIDGE-003")} == {"skipped"}
    assert 0 < results["BRIDGE-004"]["measurements"]["max_latency_s"] < 0.6


@pytest.mark.dds
def test_bridge_observation_holds_the_reference_frames_in_order_with_timestamps(tmp_path: Path) -> None:
    cap = tmp_path / "bridge.jsonl"
    spec = f"dds:role=bridge,side=right,domain={free_domain()},launch={BRIDGE}"
    with open_iut(spec, capture=str(cap)) as iut:
        assert iut.roles == {"bridge"} and iut.tty.startswith("/dev/pts/")
        obs = iut.observe(plan_for("bridge", "right"))
        peer = iut.peer
    assert peer is not None and peer.exited() is not None  # stopped by close()
    want = _reference("right")
    sent = obs.sent()
    assert [s.topic for s in sent] == ["rt/dex3/right/cmd"] * len(want) and not obs.unsent and not obs.problems
    assert all(f.reason is None for f in obs.frames)
    expected = [(k, f.hex()) for k, fs in enumerate(want) if fs for f in fs]
    assert [(f.after_command, f.data) for f in obs.frames] == expected  # motor order, nothing for invalid ones
    for f in obs.frames:
        raw = bytes.fromhex(f.data)
        assert decode_frame(raw).mode.motor_id == raw[2] & 0x0F  # a valid CRC and header
        assert int.from_bytes(raw[16:], "little") == crc32_bytes(raw[:16])
        k = f.after_command
        assert sent[k].t < f.t < (sent[k + 1].t if k + 1 < len(sent) else obs.window[1] + 0.2)
    records = [json.loads(line) for line in cap.read_text().splitlines()]
    rx = b"".join(bytes.fromhex(r["hex"]) for r in records if r.get("ch") == "serial" and r.get("dir") == "rx")
    assert rx == b"".join(bytes.fromhex(d) for _, d in expected)
    assert sum(r.get("ch") == "dds:rt/dex3/right/cmd" and r.get("dir") == "tx" for r in records) == len(want)


def _relay(src: int, dst: int, stop: threading.Event) -> None:
    while not stop.is_set():
        if select.select([src], [], [], 0.02)[0]:
            try:
                data = os.read(src, 4096)
            except (BlockingIOError, OSError):
                continue
            os.write(dst, data)


@pytest.mark.dds
def test_an_external_bridge_through_the_tty_option_gets_only_safe_commands(tmp_path: Path) -> None:
    """Two ptys joined by a relay (what `socat pty pty` does): the bridge, started by the test,
    writes one; the harness reads the other, which it did not create, so it needs allow_hardware,
    and with allow_hardware the plan's invalid commands stay unsent (BRIDGE-005 skipped)."""
    domain = free_domain()
    a, b = PtyPair(), PtyPair()
    stop = threading.Event()
    relay = threading.Thread(target=_relay, args=(a.master_fd, b.master_fd, stop), daemon=True)
    relay.start()
    env = dict(os.environ, CYCLONEDDS_URI=loopback_config(domain))
    proc = subprocess.Popen([sys.executable, "-m", "conformance", "bridge", "--domain", str(domain), "--side", "left",
                             "--tty", a.peer_path], env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert proc.stdout is not None
        ready = json.loads(proc.stdout.readline())
        assert ready["event"] == "ready" and ready["tty"] == a.peer_path
        with pytest.raises(IutSpecError, match="allow_hardware"):
            open_iut(f"dds:role=bridge,side=left,domain={domain}", tty=b.peer_path)
        with open_iut(f"dds:role=bridge,side=left,domain={domain}", tty=b.peer_path, allow_hardware=True) as iut:
            obs = iut.observe(plan_for("bridge", "left", hardware=True))
        assert _v("BRIDGE-004", obs).verdict == "passed" and _v("BRIDGE-005", obs).verdict == "skipped"
        assert obs.unsent == (1, 2, 3, 4, 5) and all("safety envelope" in p for p in obs.problems)
        assert len(obs.sent()) == 3 and len(obs.frames) == 21
        proc.terminate()
        out, err = proc.communicate(timeout=WAIT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=WAIT_S)
        stop.set()
        relay.join(2)
        a.close()
        b.close()
    stopped = json.loads(out.splitlines()[-1])
    assert proc.returncode == 0 and stopped["event"] == "stopped", err
    assert stopped["received"] == stopped["actuated"] == 3 and stopped["frames"] == 21


@pytest.mark.dds
def test_a_bridge_that_exits_at_once_or_stays_silent_was_never_reached() -> None:
    """Both before any endpoint appeared: unreachable (exit 3, docs/suite.md), with the output."""
    crash = f"{sys.executable} -c \"import sys; print('no such bus'); sys.exit(3)\""
    silent = f"{sys.executable} -c \"import time; time.sleep(30)\""
    with (open_iut(f"dds:role=bridge,side=left,domain={free_domain()},launch={crash}") as iut,
          pytest.raises(IutUnreachable, match="before any of its endpoints appeared.*no such bus")):
        run_suite(iut, select_checks(ids=["BRIDGE-004", "BRIDGE-005"]), RunSettings())
    with (open_iut(f"dds:role=bridge,side=left,domain={free_domain()},launch={silent}", discovery_timeout=1) as iut,
          pytest.raises(IutUnreachable, match="silence")):
        iut.observe(plan_for("bridge", "left"))


# --------------------------------------------------------------------------- configuration


def test_bridge_specs_that_cannot_work_are_configuration_errors(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(IutSpecError, match=r"needs launch=CMD .*\{tty\}.*tty=PATH"):
        open_iut("dds:role=bridge,side=left,domain=41")
    with pytest.raises(IutSpecError, match="not both"):
        open_iut("dds:role=bridge,side=left,domain=41,launch=x {tty}", tty="/dev/null")
    with pytest.raises(NetworkEnvelopeError, match="domain 0"):
        open_iut("dds:role=bridge,side=left,domain=0,launch=x {tty}")
    with pytest.raises(IutSpecError, match="allow_hardware"):  # not a pty the harness made
        open_iut("dds:role=bridge,side=left,domain=41", tty="/dev/null")
    with pytest.raises(IutSpecError, match="sim_rate"):
        open_iut("dds:role=bridge,side=left,domain=41,launch=x {tty}", sim_rate=5)
    with pytest.raises(IutSpecError, match="state_topic"):
        open_iut("dds:role=bridge,side=left,domain=41,state_topic=rt/dex3/left/state,launch=x {tty}")
    with pytest.raises(IutSpecError, match="rate"):
        open_iut("sim:bridge", rate=5)
    assert main(["run", "--iut", "dds:role=bridge,side=left,domain=41", "--no-progress"]) == 2
    assert "needs launch=CMD" in capsys.readouterr().err


def test_the_bridge_program_refuses_the_robots_domain_and_real_serial_lines(capsys: pytest.CaptureFixture[str]) -> None:
    pair = PtyPair()
    try:
        assert main(["bridge", "--domain", "0", "--tty", pair.peer_path]) == 2
        assert "safety envelope" in capsys.readouterr().err
        assert main(["bridge", "--domain", "41", "--tty", "/dev/null"]) == 2  # a character device, not a pty
        err = capsys.readouterr().err
        assert "not a pseudo-terminal" in err and "--allow-hardware" in err
    finally:
        pair.close()


# --------------------------------------------------------------------------- pure judgements


def _recorded(side: str = "left", profile=CTX.profile, mangle=None) -> Observation:
    """An observation of a bridge that answers like the reference (or as ``mangle`` says)."""
    p = plan_for("bridge", side)
    frames: list[WireFrame] = []
    for k, (c, fs) in enumerate(zip(p.commands, _reference(side, profile))):
        got = [f.hex() for f in fs] if fs else []
        frames += mangle(k, got) if mangle else [WireFrame(c.at_s + 0.002, h, k) for h in got]
    return Observation(p, (0.0, p.duration_s), frames=frames)


def _v(check: str, obs: Observation, ctx: CheckContext = CTX):
    return observation_impl(check)(obs, ctx)


def _label_at(label: str) -> int:
    return next(k for k, c in enumerate(plan_for("bridge", "left").commands) if c.label == label)


def test_the_wire_checks_diagnose_a_stale_crc_urdf_order_and_silence() -> None:
    assert _v("BRIDGE-004", _recorded()).verdict == "passed"
    assert _v("BRIDGE-005", _recorded()).verdict == "acceptable"  # status 6 refused: A3

    k4 = _label_at("hold-0.3")

    def stale(k: int, got: list[str]) -> list[WireFrame]:
        if k != k4:
            return [WireFrame(0.2 * k, h, k) for h in got]
        bad = "".join(h[:32] + "00000000" for h in got)  # fields right, CRC word wrong
        return [WireFrame(0.8, bad, k, "crc")]

    v = _v("BRIDGE-004", _recorded(mangle=stale))
    assert v.verdict == "failed" and "wrong CRC word" in v.diagnosis and v.evidence["command"] == k4
    assert _v("BRIDGE-005", _recorded(mangle=stale)).verdict == "acceptable"  # a dropped frame actuates nothing

    from conformance.checks.codec.bridge import _urdf_rank
    from conformance.hand.model import HAND

    urdf = HAND.sides["left"].urdf
    order = sorted(range(7), key=lambda i: _urdf_rank(urdf[i]))
    v = _v("BRIDGE-004", _recorded(mangle=lambda k, got: [WireFrame(0.2 * k, got[i], k) for i in order] if got else []))
    assert v.verdict == "failed" and "URDF" in v.diagnosis
    v = _v("BRIDGE-004", _recorded(mangle=lambda k, got: []))
    assert v.verdict == "failed" and "nothing" in v.diagnosis


def test_which_commands_must_actuate_is_the_references_call_under_the_profile() -> None:
    strict = CheckContext(profile=dataclasses.replace(CTX.profile, name="dex3-strict", saturation="strict"),
                          params=PARAMS)
    # a bridge that clamps (dex3) where the run's profile is strict actuates what it must refuse
    clamping = _recorded()
    v = _v("BRIDGE-005", clamping, strict)
    assert v.verdict == "failed" and v.evidence["label"] == "hold-mid"
    assert _v("BRIDGE-004", clamping, strict).verdict == "passed"  # the in-range command is the same under both
    refusing = _recorded(profile=strict.profile)
    assert _v("BRIDGE-004", refusing, strict).verdict == "passed"
    assert _v("BRIDGE-005", refusing, strict).verdict == "acceptable"  # status 6 refused: A3
    assert _v("BRIDGE-004", refusing).verdict == "failed"  # under dex3 the clamped frames were due
    # a command the adapter did not send (safety envelope) is not judged: skipped, never passed
    invalid = tuple(k for k, c in enumerate(plan_for("bridge", "left").commands) if not c.valid)
    unsent = dataclasses.replace(_recorded(), unsent=invalid, problems=["not sent"])
    assert _v("BRIDGE-005", unsent).verdict == "skipped" and _v("BRIDGE-004", unsent).verdict == "passed"
