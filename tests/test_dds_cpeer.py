"""The Python harness and a real Cyclone DDS 0.10.2 peer in C (fixtures/c/dds_peer.c, built from
conformance/idl/unitree_hg.idl by idlc 0.10.2): HandCmd_ and HandState_ cross in BOTH directions
with every field exact (floats compared bit for bit, signalling NaN payloads included), and the
same program built from a wrong IDL (MotorCmd_ q/dq swapped) is reported as a type mismatch, not
as silence (P-DDS-1, P-DDS-2). Domains 30..32; every wait is bounded.

The C peer prints every message as JSON lines with each float as "f32:HHHHHHHH" (its bits), so the
comparison never goes through a decimal conversion. If the peer cannot be built the tests FAIL
with the build output (cyclonedds-dev, cyclonedds-tools and libcjson-dev are bootstrap deps).
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from conformance.adapters.dds_types import IutTypeMismatch
from conformance.adapters.spec import open_iut
from conformance.codec.f32 import f32_bits, f32_from_bits
from conformance.idl.cdr import (
    decode_hand_cmd,
    decode_hand_state,
    encode_hand_cmd,
    encode_hand_state,
)
from conformance.idl.compare import first_difference
from conformance.idl.cyclone_config import loopback_config
from conformance.idl.jsonmap import (
    hand_cmd_from_json,
    hand_cmd_to_json,
    hand_state_from_json,
)
from conformance.idl.types import make_hand_cmd
from conformance.sim.model import SimParams, hand_state, initial_state

pytestmark = [pytest.mark.dds, pytest.mark.cpeer]

ROOT = Path(__file__).resolve().parents[1]
CDIR = ROOT / "fixtures" / "c"
PEER, WRONG = CDIR / "build" / "dds_peer", CDIR / "build" / "dds_peer_wrong"
WAIT_S = 15.0
SNAN = 0x7F800001


@pytest.fixture(scope="module")
def built() -> Path:
    proc = subprocess.run(["make", "-C", str(CDIR), "dds_peer", "dds_peer_wrong"], check=False, capture_output=True, text=True,
                          timeout=300)
    if proc.returncode != 0 or not PEER.exists() or not WRONG.exists():
        pytest.fail(f"building the C DDS peer failed (make -C fixtures/c dds_peer dds_peer_wrong, exit "
                    f"{proc.returncode}); are cyclonedds-dev, cyclonedds-tools (idlc) and libcjson-dev installed?\n"
                    f"--- stdout\n{proc.stdout[-3000:]}\n--- stderr\n{proc.stderr[-3000:]}")
    return PEER


def tricky_cmd():
    """Every field distinct; awkward floats: signalling and quiet NaN payloads, -0.0, infinities,
    the smallest subnormal, the largest float32; non-zero reserve words; a timeout bit."""
    m = make_hand_cmd(q=[0.1, -0.724, 1.75, -1.57, 0.0, 1e-3, 1.05], kp=1.5, kd=0.2, tau=-0.25)
    m.motor_cmd[6].mode = 0x96
    m.motor_cmd[0].dq = -0.0
    m.motor_cmd[1].dq = f32_from_bits(SNAN)
    m.motor_cmd[2].dq = float("inf")
    m.motor_cmd[3].dq = float("-inf")
    m.motor_cmd[4].dq = f32_from_bits(0x00000001)
    m.motor_cmd[5].dq = f32_from_bits(0x7F7FFFFF)
    m.motor_cmd[5].kp = f32_from_bits(0xFFC12345)  # negative quiet NaN with payload
    m.motor_cmd[3].reserve = 0xDEADBEEF
    m.reserve = [1, 0xFFFFFFFF, 0x12345678, 7]
    return m


def tricky_state():
    p = SimParams("right", press_sensors=9)
    s = hand_state(initial_state(p, 0), p)
    s.motor_state[2].q = f32_from_bits(SNAN)
    s.motor_state[3].dq = -0.0
    s.motor_state[4].temperature = [-32768, 32767]
    s.motor_state[5].reserve = [0xFFFFFFFF, 0, 1, 0x80000000]
    s.press_sensor_state[8].pressure[11] = f32_from_bits(0x7FBFFFFF)
    s.imu_state.temperature = -7
    s.power_a = f32_from_bits(0x00000001)
    s.error = [0xABCDEF01, 2]
    s.reserve = [3, 0xFFFFFFFE]
    return s


def run_peer(exe: Path, domain: int, *args: str) -> subprocess.Popen[str]:
    env = dict(os.environ, CYCLONEDDS_URI=loopback_config(domain))
    return subprocess.Popen([str(exe), *args, "--domain", str(domain), "--lifetime", str(WAIT_S)], env=env, text=True,
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def finish(p: subprocess.Popen[str]) -> list[dict]:
    try:
        out, err = p.communicate(timeout=WAIT_S + 5)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate(timeout=5)
    assert p.returncode == 0, f"C peer exited {p.returncode}: {err}"
    return [json.loads(line) for line in out.splitlines()]


def test_hand_cmd_to_the_c_hand_and_its_hand_state_back_are_bit_exact(built):
    d = 30
    sent = tricky_cmd()
    raw = encode_hand_cmd(sent)  # our codec: the signalling NaN survives (cyclonedds-python's would not)
    assert f32_bits(decode_hand_cmd(raw).motor_cmd[1].dq) == SNAN
    peer = run_peer(built, d, "hand", "--side", "left", "--count", "1")
    with open_iut(f"dds:role=hand,side=left,domain={d},state_topic=rt/dex3/left/state",
                  discovery_timeout=WAIT_S) as iut:
        disc = iut.discover()
        assert {f.status for f in disc.findings} == {"match"}  # both endpoints: the reference identifiers
        iut.link.start_recording()
        iut.publish(raw)
        got = iut.record(1.0)
        iut.link.stop_recording()
    events = finish(peer)
    (c_cmd,) = [e["msg"] for e in events if e["event"] == "cmd"]
    (c_echo,) = [e["msg"] for e in events if e["event"] == "echo"]
    # Python -> C: every HandCmd_ field as the C program holds it
    assert first_difference(hand_cmd_from_json(c_cmd), sent) is None
    # C -> Python: the HandState_ bytes decode to exactly what the C program wrote
    (rx,) = [s for s in got if s.direction == "rx"]
    state = decode_hand_state(rx.cdr)
    assert first_difference(state, hand_state_from_json(c_echo)) is None
    # and it is the documented echo (dds_peer.c): a few fields checked against the command
    assert [m.mode for m in state.motor_state] == [m.mode for m in sent.motor_cmd]
    assert f32_bits(state.motor_state[1].dq) == SNAN and state.motor_state[3].sensor == [0xDEADBEEF, 3]
    assert state.reserve == sent.reserve[:2] and state.motor_state[0].reserve == sent.reserve
    assert len(state.press_sensor_state) == 9 and state.imu_state.temperature == -3


def test_hand_cmd_from_the_c_controller_and_hand_state_to_it_are_bit_exact(built):
    d = 31
    cmd = hand_cmd_to_json(tricky_cmd())
    state = tricky_state()
    state_raw = encode_hand_state(state)
    with open_iut(f"dds:role=controller,side=right,domain={d}", discovery_timeout=WAIT_S, sim_rate=100) as iut:
        iut.link.start_recording()
        peer = run_peer(built, d, "controller", "--side", "right", "--count", "3", "--rate", "20",
                        "--cmd", json.dumps(cmd), "--linger", "1.0", "--wait-match", str(WAIT_S))
        disc = iut.discover()
        assert disc.state_topics_used == ("rt/dex3/right/state",)  # the C peer subscribes to the seed's name
        iut.publish(state_raw, topic="rt/dex3/right/state")
        events = finish(peer)
        recorded = iut.link.stop_recording()
    # C -> Python: three commands, each exactly the --cmd JSON (signalling NaN included)
    rx = [decode_hand_cmd(s.cdr) for s in recorded if s.direction == "rx"]
    assert len(rx) == 3
    want = hand_cmd_from_json(cmd)
    assert f32_bits(want.motor_cmd[1].dq) == SNAN
    assert all(first_difference(c, want) is None for c in rx)
    assert all(first_difference(hand_cmd_from_json(e["msg"]), want) is None for e in events if e["event"] == "sent")
    # Python -> C: the C peer read our tricky state bit for bit (and the simulated hand's states)
    c_states = [hand_state_from_json(e["msg"]) for e in events if e["event"] == "state"]
    assert any(first_difference(s, state) is None for s in c_states), f"{len(c_states)} states, none ours"
    ours = {s.cdr for s in recorded if s.direction == "tx" and s.topic == "rt/dex3/right/state"}
    assert c_states and all(encode_hand_state(s) in ours for s in c_states)


def test_the_c_peer_built_from_a_wrong_idl_is_a_type_mismatch_not_silence(built):
    d = 32
    launch = f"{WRONG} hand --domain {{domain}} --side {{side}} --lifetime {WAIT_S}"
    with open_iut(f"dds:role=hand,side=left,domain={d},launch={launch}", discovery_timeout=WAIT_S) as iut:
        with pytest.raises(IutTypeMismatch) as exc:
            iut.discover()
        peer = iut.peer
        assert peer is not None and peer.exited() is None  # alive: it announced, it did not crash
    findings = {(f.kind, f.topic): f for f in exc.value.findings}
    wrong = findings[("reader", "rt/dex3/left/cmd")]
    assert wrong.status == "mismatch" and "q and dq swapped" in wrong.diagnosis
    assert findings[("writer", "rt/dex3/left/state")].status == "match"  # HandState_ has no MotorCmd_
    assert exc.value.verdict == "type-mismatch"


def test_a_legacy_layout_writer_reaches_no_current_type_reader_of_cyclone_0_10_2(built):
    """What the bridge fuzzer's legacy-layout samples meet on a C program (docs/fuzzing.md): the C
    hand's HandCmd_ reader (idlc 0.10.2 types) matches the current writer and not a legacy-layout
    writer on the same topic, and the legacy sample written first never reaches it: the one
    command it reads is the current one."""
    import time

    from conformance.adapters.dds_domain import free_domain
    from conformance.idl import legacy

    d, topic = free_domain(), "rt/dex3/left/cmd"
    peer = run_peer(built, d, "hand", "--side", "left", "--count", "1")
    with open_iut(f"dds:role=hand,side=left,domain={d},state_topic=rt/dex3/left/state",
                  discovery_timeout=WAIT_S) as iut:
        iut.discover()
        iut.link.add_writer(topic, "HandCmd_", layout="legacy")
        end = time.monotonic() + 1.0  # the fuzzer's LEGACY_MATCH_S
        while not iut.link.writer_matches(topic, "legacy") and time.monotonic() < end:
            time.sleep(0.01)
        assert (iut.link.writer_matches(topic, "legacy"), iut.link.writer_matches(topic)) == (0, 1)
        iut.link.write(topic, legacy.encode_legacy_hand_cmd(legacy.make_legacy_hand_cmd(q=0.25)), "legacy")
        iut.publish(encode_hand_cmd(make_hand_cmd(q=0.5)))
        events = finish(peer)
    (c_cmd,) = [e["msg"] for e in events if e["event"] == "cmd"]
    assert first_difference(hand_cmd_from_json(c_cmd), make_hand_cmd(q=0.5)) is None
