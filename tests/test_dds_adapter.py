"""The dds: adapter and the simulated hand over real Cyclone participants on loopback.

Domains 33..39 and a free one (one per peer, so tests never cross); every wait is bounded. Covers: the ``sim``
IUT passing the hand-role checks through the suite runner (in-process, P-TIMEOUT-1 timeout included),
the simulator as a child process (``dex3-conformance sim``) reached through ``dds:...,launch=``
with the other state topic name (A10) and a capture file, and the discovery diagnoses: a peer
declaring a wrong type is a TYPE MISMATCH naming the variant (legacy layout, ``uint8`` for
``octet``, swapped fields, wrong type name), distinct from a QoS mismatch and from silence.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conformance.adapters.dds_domain import free_domain
from conformance.adapters.dds_types import IutTypeMismatch
from conformance.adapters.spec import open_iut
from conformance.capture.format import read_capture
from conformance.capture.validate import validate_capture
from conformance.checks.catalogue import select
from conformance.checks.observation import plan_for
from conformance.hand.model import limits
from conformance.idl.cyclone_config import loopback_config
from conformance.iut import IutProtocolError, IutUnreachable
from conformance.suite.results import RunSettings
from conformance.suite.runner import run_suite

pytestmark = pytest.mark.dds

PEER = Path(__file__).with_name("_dds_variant_peer.py")
VARIANTS = {"legacy": 34, "uint8": 35, "swapped": 36, "wrongname": 37, "besteffort": 38}
WAIT_S = 15.0


def _spawn(domain: int, *args: str) -> subprocess.Popen[str]:
    env = dict(os.environ, CYCLONEDDS_URI=loopback_config(domain))
    return subprocess.Popen([sys.executable, *args], env=env, text=True, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _stop(p: subprocess.Popen[str]) -> None:
    try:
        p.communicate(timeout=5)  # closes stdin: the peer's cue to exit
    except subprocess.TimeoutExpired:
        p.kill()
        p.communicate(timeout=5)


@pytest.fixture(scope="module")
def variant_peers():
    """All wrong-type peers, started at once so their start-up overlaps."""
    procs = {v: _spawn(d, str(PEER), str(d), v) for v, d in VARIANTS.items()}
    try:
        for v, p in procs.items():
            assert p.stdout is not None
            line = p.stdout.readline()  # bounded by the peer's own 30 s lifetime
            assert line.strip() == "ready", f"{v} peer did not start: {p.stderr.read() if p.poll() is not None else ''}"
        yield procs
    finally:
        for p in procs.values():
            _stop(p)


# --------------------------------------------------------------------------- the sim IUT


def test_sim_passes_the_hand_role_checks_in_process():
    specs = select(roles=["hand"])
    assert {s.id for s in specs} >= {"TYPE-002", "STATE-001", "STATE-004", "STATE-005"}
    with open_iut("sim") as iut:
        assert iut.roles == {"hand"} and iut.domain != 0
        assert "hand_state.encode" in iut.hello().ops  # the codec ops are served too
        report = run_suite(iut, specs, RunSettings(side="right"))
    bad = [(r.check_id, r.verdict.value, r.message) for r in report.results if r.verdict.value != "passed"]
    assert not bad, bad
    timeout = next(r for r in report.results if r.check_id == "STATE-005")
    assert 1.0 <= timeout.measurements["latency_s"] <= 1.25  # A13: reported between 1.0 s and 1.25 s
    rate = next(r for r in report.results if r.check_id == "STATE-006")
    # 500 Hz by default. Ticks are on absolute deadlines and late ones are skipped, never bunched,
    # so a loaded machine publishes fewer states but never more: the upper bound is strict, the
    # lower one is STATE-006's own floor. Measured (bench/timing_windows.py sim-rate, 60 windows of
    # 0.5 s, 2 busy-loop processes on 2 cores, the machine shared by 8 engineers' test runs, so
    # pessimistic): min 37 Hz, median 317 Hz, p95 495 Hz, max 499.9 Hz. The former 450..550 Hz
    # window lay inside that spread (463 Hz).
    assert 1.0 <= rate.measurements["rate_hz"] <= 500 * 1.02


def test_sim_child_process_through_dds_launch_on_the_sdk_state_topic(tmp_path):
    cap = tmp_path / "dds.jsonl"
    launch = (f"{sys.executable} -m conformance sim --domain {{domain}} --side {{side}} --state-topic sdk "
              "--rate 200 --press-sensors 7")
    with open_iut(f"dds:role=hand,side=right,domain=33,launch={launch}", capture=str(cap)) as iut:
        disc = iut.discover(timeout=WAIT_S)
        assert disc.state_topics_used == ("rt/lf/dex3/right/state",)  # A10: which one the IUT used
        obs = iut.observe(plan_for("hand", "right"))
        peer = iut.peer
    assert peer is not None and peer.exited() is not None  # stopped by close()
    states = [s for s in obs.from_iut() if s.topic == "rt/lf/dex3/right/state"]
    assert 150 <= len(states) / obs.plan.duration_s <= 250
    assert {len(s.msg["press_sensor_state"]) for s in states} == {7}
    sent = obs.sent()
    assert len(sent) == len(obs.plan.commands) and all(s.topic == "rt/dex3/right/cmd" for s in sent)
    final_q = [m["q"] for m in states[-1].msg["motor_state"]]
    lo, hi = limits("right")
    target = [min(max(m["q"], lo[i]), hi[i]) for i, m in enumerate(sent[-1].msg["motor_cmd"])]
    assert target != [m["q"] for m in sent[-1].msg["motor_cmd"]]  # the plan ends beyond the limits ...
    assert final_q == pytest.approx(target, abs=0.02)  # ... and the hand followed, clamped
    records = [json.loads(line) for line in cap.read_text().splitlines()]
    assert records[0]["adapter"] == "dds" and records[0]["domain"] == 33
    channels = {(r["dir"], r["ch"]) for r in records[1:] if "hex" in r}
    assert channels == {("tx", "dds:rt/dex3/right/cmd"), ("rx", "dds:rt/lf/dex3/right/state")}
    first_tx = next(r for r in records if r.get("dir") == "tx")
    assert first_tx["hex"].startswith("00010000") and len(first_tx["hex"]) == 2 * 220  # CDR with header
    report = validate_capture(*read_capture(cap))  # offline: every sample decodes strictly
    assert report.ok and report.counts["dds_rx_samples"] == sum(r.get("dir") == "rx" for r in records)


def test_sim_verb_prints_ready_and_its_counters_on_sigterm():
    p = _spawn(39, "-m", "conformance", "sim", "--domain", "39", "--side", "left")
    try:
        assert p.stdout is not None
        ready = json.loads(p.stdout.readline())
        assert ready["event"] == "ready" and ready["hands"]["left"]["state"] == ["rt/dex3/left/state"]
        time.sleep(0.3)
        p.terminate()
        out, err = p.communicate(timeout=WAIT_S)
    finally:
        if p.poll() is None:
            p.kill()
    stopped = json.loads(out.splitlines()[-1])
    assert p.returncode == 0 and stopped["event"] == "stopped" and stopped["ticks"] > 50, err
    refused = subprocess.run([sys.executable, "-m", "conformance", "sim", "--domain", "0"], check=False, capture_output=True,
                             text=True, timeout=WAIT_S)
    assert refused.returncode == 2 and "safety envelope" in refused.stderr


# --------------------------------------------------------------------------- diagnoses


@pytest.mark.parametrize("variant, role, status, words", [
    ("legacy", "hand", "legacy", "legacy layout"),
    ("uint8", "hand", "mismatch", "`uint8` declared for IDL `octet`"),
    ("swapped", "controller", "mismatch", "q and dq swapped"),
])
def test_a_wrong_type_is_a_type_mismatch_not_silence(variant_peers, variant, role, status, words):
    t0 = time.monotonic()
    with (open_iut(f"dds:role={role},side=left,domain={VARIANTS[variant]}", discovery_timeout=WAIT_S) as iut,
          pytest.raises(IutTypeMismatch) as exc):
        iut.discover()
    assert time.monotonic() - t0 < WAIT_S  # reported as soon as seen, not after the whole wait
    assert exc.value.verdict == "type-mismatch" and words in str(exc.value)
    assert status in {f.status for f in exc.value.findings if f.mismatch}


def test_a_wrong_type_name_cyclone_matched_is_type_001s_mismatch_and_the_commands_are_judged(variant_peers):
    """Cyclone matches the writer on the minimal identifier despite the name: the CMD checks judge
    its commands, and TYPE-001 alone reports the name, on that writer."""
    specs = select(roles=["controller"])
    with open_iut(f"dds:role=controller,side=left,domain={VARIANTS['wrongname']}", discovery_timeout=WAIT_S) as iut:
        report = run_suite(iut, specs, RunSettings(side="left"))
    by = {r.check_id: r for r in report.results}
    assert by["TYPE-001"].verdict.value == "type-mismatch" and "wrong type name" in by["TYPE-001"].message
    assert "writer on rt/dex3/left/cmd" in by["TYPE-001"].message
    assert by["CMD-001"].verdict.value == "passed"


def test_the_right_type_with_incompatible_qos_is_neither_mismatch_nor_silence(variant_peers):
    with (open_iut(f"dds:role=hand,side=left,domain={VARIANTS['besteffort']}", discovery_timeout=2.0) as iut,
          pytest.raises(IutProtocolError, match="BEST_EFFORT") as exc):
        iut.discover()
    assert exc.value.verdict == "protocol-error"


def test_nobody_there_is_silence_within_the_bound():
    t0 = time.monotonic()
    with (open_iut(f"dds:role=controller,side=left,domain={free_domain()}", discovery_timeout=1.0) as iut,
          pytest.raises(IutUnreachable, match="silence.*rt/dex3/right/cmd")):  # both hands' topics, no writer
        iut.observe(plan_for("controller", "left"))
    assert time.monotonic() - t0 < 5.0


def test_with_allow_hardware_commands_outside_the_safety_envelope_are_refused():
    from conformance.checks.observation import hold_command

    with open_iut(f"dds:role=hand,side=left,domain={free_domain()}", allow_hardware=True) as iut:
        iut.link.start_recording()
        iut.publish(hold_command("left", 0.5, kp=1.5))  # inside: goes out
        with pytest.raises(ValueError, match="safety envelope"):
            iut.publish(hold_command("left", 0.5, kp=50.0))
        with pytest.raises(ValueError, match="safety envelope"):
            iut.publish(hold_command("right", 1.0))  # the right hand's limits on the left hand
        sent = iut.link.stop_recording()
    assert len(sent) == 1


def test_a_protocol_error_carries_what_was_discovered_with_its_qos(variant_peers):
    with (open_iut(f"dds:role=hand,side=left,domain={VARIANTS['besteffort']}", discovery_timeout=2.0) as iut,
          pytest.raises(IutProtocolError) as exc):
        iut.discover()
    d = exc.value.details
    assert d is not None and d["cause"] == "protocol-error" and d["harness_qos"]["reliability"] == "reliable"
    writer = next(e for e in d["discovered"] if e["endpoint"] == "writer")
    assert writer["topic"] == "rt/dex3/left/state" and writer["qos"]["reliability"] == "best-effort"
    assert writer["minimal"] and writer["type_name"].endswith("HandState_")


def _until(cond, bound_s: float = 5.0) -> bool:
    end = time.monotonic() + bound_s
    while not cond() and time.monotonic() < end:
        time.sleep(0.01)
    return bool(cond())


def test_a_link_writes_the_legacy_layout_only_to_legacy_readers_and_its_writer_refuses_unreadable_bytes():
    """The bridge fuzzer's two routes for raw CDR (docs/fuzzing.md): a legacy-layout writer on the
    same topic reaches legacy-layout readers only (Cyclone matches type identifiers), and the
    current-layout writer refuses bytes its type cannot read (cyclonedds-python normalizes the
    serialized data before it writes: DDS_RETCODE_BAD_PARAMETER, -3) while it writes lying-short
    lengths as they are."""
    from conformance.adapters.dds_link import DdsLink
    from conformance.idl import cdr, legacy
    from conformance.idl.types import make_hand_cmd

    topic, domain = "dex3test/raw/cmd", free_domain()
    link = DdsLink(domain, loopback_config(domain))
    try:
        got: list = []
        link.add_reader(topic, "HandCmd_")
        link.add_reader(topic, "HandCmd_", "legacy")
        link.add_writer(topic, "HandCmd_")
        link.add_writer(topic, "HandCmd_", layout="legacy")
        link.on_rx(got.append)
        link.start()
        assert _until(lambda: link.writer_matches(topic) and link.writer_matches(topic, "legacy"))
        assert (link.writer_matches(topic), link.writer_matches(topic, "legacy")) == (1, 1)  # each its own layout
        cur = cdr.encode(make_hand_cmd(q=0.5))
        old = legacy.encode_legacy_hand_cmd(legacy.make_legacy_hand_cmd(q=0.25))
        short = cur[:4] + (6).to_bytes(4, "little") + cur[8:]  # a length that lies short: readable, so written
        assert link.write(topic, old, "legacy").layout == "legacy"
        link.write(topic, cur)
        link.write(topic, short)
        assert _until(lambda: len(got) >= 3)
        time.sleep(0.2)  # nothing more may come: no sample crosses to the other layout's reader
        assert sorted((s.layout, s.cdr) for s in got) == sorted([("legacy", old), ("current", cur), ("current", short)])
        unreadable = {
            "length-long": cur[:4] + (8).to_bytes(4, "little") + cur[8:],
            "length-huge": cur[:4] + b"\xff\xff\xff\xff" + cur[8:],
            "truncated": cur[:-1],
            "legacy layout": old,
            "CDR_BE header": b"\x00\x00\x00\x00" + cur[4:],
            "CDR2_LE header": b"\x00\x07\x00\x00" + cur[4:],
        }
        for what, raw in unreadable.items():
            with pytest.raises(RuntimeError, match=r"failed: -3$"):
                link.write(topic, raw)
                pytest.fail(f"Cyclone's writer took {what}")
    finally:
        link.close()


def _wait_for_exit(peer) -> None:
    """The starved harness: it looks only once the launched peer has run and exited cleanly."""
    deadline = time.monotonic() + WAIT_S
    while peer.exited() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert peer.exited() == 0, peer.output_tail()


def test_a_launched_driver_that_finished_before_the_harness_looked_is_judged_on_its_whole_run(c_build):
    """A starved harness (a loaded CI runner) may get round to discovery only after a short driver
    has matched, sent all its commands and exited cleanly: here the harness waits for that exit
    before it observes. Its run was recorded from the launch and its endpoints are remembered, so
    it is judged as if the harness had been on time: not 'unreachable', not 'crashed', not silence."""
    from conformance.checks.registry import observation_impl
    from conformance.suite.results import RunSettings

    launch = f"{c_build / 'dds_peer'} controller --domain {{domain}} --side {{side}} --count 20 --rate 100 --quiet"
    with open_iut(f"dds:role=controller,side=left,domain={free_domain()},launch={launch}") as iut:
        _wait_for_exit(iut.peer)
        obs = iut.observe(plan_for("controller", "left"))
    assert len([s for s in obs.from_iut() if s.topic == "rt/dex3/left/cmd"]) == 20
    ctx = RunSettings(side="left").context()
    verdicts = {c.id: observation_impl(c.id)(obs, ctx).verdict for c in select(roles=["controller"])}
    assert verdicts["TYPE-001"] == "passed" and verdicts["CMD-001"] == "passed", verdicts


def test_a_launched_hand_that_left_before_the_harness_looked_crashed_it_was_not_unreachable(c_build):
    """The same starved harness in role hand: the hand matched and exited before discovery's
    first poll. DDS saw it (the link's builtin readers remember it), so it is a crash (a verdict),
    not an IUT that never came (exit 3)."""
    from conformance.iut import IutCrashed

    launch = f"{c_build / 'dds_peer'} hand --domain {{domain}} --side {{side}} --quiet --lifetime 0.5"
    with open_iut(f"dds:role=hand,side=left,domain={free_domain()},launch={launch}") as iut:
        _wait_for_exit(iut.peer)
        with pytest.raises(IutCrashed, match="after its endpoints were discovered"):
            iut.discover(timeout=WAIT_S)
