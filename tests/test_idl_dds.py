"""Real Cyclone DDS on loopback (domains 23..29, one per test so parallel runs never cross): a
HandCmd_ crosses between two processes bit-exact, discovery reports the announced type names and
identifiers, and both layouts of the same type name live side by side in one participant. Every
wait is bounded."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cyclonedds._clayer import ddspy_write
from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from conformance.codec.f32 import f32_bits, f32_from_bits
from conformance.idl import legacy, variants
from conformance.idl.cdr import decode_hand_cmd, encode_hand_cmd
from conformance.idl.compare import first_difference
from conformance.idl.cyclone_config import loopback_config
from conformance.idl.discovery import announced_types
from conformance.idl.jsonmap import hand_cmd_from_json, hand_cmd_to_json
from conformance.idl.reference_ids import load_reference_ids
from conformance.idl.typeids import python_type_ids, type_identifier_hex
from conformance.idl.types import HandCmd_, HandState_, make_hand_cmd

pytestmark = pytest.mark.dds

PEER = Path(__file__).with_name("_idl_dds_peer.py")
CMD_TOPIC = "rt/dex3/left/cmd"
QOS = Qos(Policy.Reliability.Reliable(1_000_000_000), Policy.Durability.TransientLocal,
          Policy.History.KeepLast(1))
WAIT_S = 15.0
N = "unitree_hg::msg::dds_::"


def tricky_cmd() -> HandCmd_:
    """A command exercising every field with distinct values and awkward floats."""
    m = make_hand_cmd(q=[0.1, -0.724, 1.75, -1.57, 0.0, 1e-3, 1.05], kp=1.5, kd=0.2, tau=-0.25)
    m.motor_cmd[6].mode = 0x96  # timeout bit set
    m.motor_cmd[0].dq = -0.0
    m.motor_cmd[1].dq = f32_from_bits(0x7FC12345)  # quiet NaN with payload (a Python writer
    # cannot carry a signalling NaN: cyclonedds-python sets the quiet bit, see test_cdr.py)
    m.motor_cmd[2].dq = float("inf")
    m.motor_cmd[3].dq = float("-inf")
    m.motor_cmd[4].dq = f32_from_bits(0x00000001)
    m.motor_cmd[5].dq = f32_from_bits(0x7F7FFFFF)
    m.motor_cmd[3].reserve = 0xDEADBEEF
    m.reserve = [1, 0xFFFFFFFF, 0x12345678, 7]
    return m


@pytest.fixture
def domain_of(request):
    """Factory: create domain ``d`` in this process with the loopback config (no env needed)."""
    made = []

    def make(d: int) -> int:
        made.append(Domain(d, loopback_config(d)))
        return d

    yield make
    made.clear()


def spawn(domain: int, *args: str) -> subprocess.Popen:
    env = dict(os.environ, CYCLONEDDS_URI=loopback_config(domain))
    return subprocess.Popen([sys.executable, str(PEER), str(domain), *args], env=env, text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def finish(p: subprocess.Popen) -> tuple[str, str]:
    """Close the peer's stdin (EOF tells it to exit) and collect its output, bounded."""
    try:
        return p.communicate(timeout=WAIT_S)
    except subprocess.TimeoutExpired:
        p.kill()
        out, err = p.communicate(timeout=5)
        pytest.fail(f"peer did not finish in {WAIT_S} s: {err}")


def take_one(reader, timeout: float = WAIT_S):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = reader.take(1)
        if got:
            return got[0]
        time.sleep(0.02)
    return None


def test_loopback_config_is_the_documented_one():
    assert loopback_config() == (
        '<CycloneDDS><Domain Id="any"><General><Interfaces><NetworkInterface name="lo"/>'
        "</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><Peers>"
        '<Peer address="127.0.0.1"/></Peers><ParticipantIndex>auto</ParticipantIndex>'
        "<MaxAutoParticipantIndex>20</MaxAutoParticipantIndex></Discovery></Domain></CycloneDDS>")
    xml = loopback_config(23, interface="eth0", peers=("10.0.0.2", "10.0.0.3"))
    assert '<Domain Id="23">' in xml and '<NetworkInterface name="eth0"/>' in xml
    assert '<Peer address="10.0.0.2"/><Peer address="10.0.0.3"/>' in xml
    for bad in ({"domain": 300}, {"domain": True}, {"peers": ()}):
        with pytest.raises(ValueError):
            loopback_config(**bad)


def test_hand_cmd_from_another_process_arrives_bit_exact(domain_of):
    d = domain_of(24)
    sent = tricky_cmd()
    peer = spawn(d, "write-cmd", CMD_TOPIC)
    try:
        peer.stdin.write(json.dumps(hand_cmd_to_json(sent), allow_nan=False) + "\n")
        peer.stdin.flush()
        dp = DomainParticipant(d)
        reader = DataReader(dp, Topic(dp, CMD_TOPIC, HandCmd_, qos=QOS), qos=QOS)
        got = take_one(reader)
    finally:
        _, err = finish(peer)  # closes the peer's stdin: its cue to exit
    assert got is not None, f"no HandCmd_ within {WAIT_S} s; peer stderr: {err}"
    assert first_difference(got, sent) is None


def test_hand_cmd_to_another_process_arrives_bit_exact(domain_of):
    d = domain_of(25)
    sent = tricky_cmd()
    dp = DomainParticipant(d)
    writer = DataWriter(dp, Topic(dp, CMD_TOPIC, HandCmd_, qos=QOS), qos=QOS)
    writer.write(sent)
    peer = spawn(d, "read-cmd", CMD_TOPIC)
    out, err = finish(peer)
    assert peer.returncode == 0, f"peer got nothing: {err}"
    assert first_difference(hand_cmd_from_json(json.loads(out.splitlines()[0])), sent) is None


def test_raw_cdr_with_signalling_nan_crosses_the_wire_unchanged(domain_of):
    # The way round cyclonedds-python's NaN quietening (and the way to send malformed samples):
    # write the codec's bytes with ddspy_write, take undecoded bytes with ddspy_take.
    d = domain_of(23)
    m = tricky_cmd()
    m.motor_cmd[1].dq = f32_from_bits(0x7F800001)
    raw = encode_hand_cmd(m)
    dp = DomainParticipant(d)
    writer = DataWriter(dp, Topic(dp, CMD_TOPIC, HandCmd_, qos=QOS), qos=QOS)
    assert ddspy_write(writer._ref, raw) == 0
    peer = spawn(d, "read-raw", CMD_TOPIC)
    out, err = finish(peer)
    assert peer.returncode == 0, f"peer got nothing: {err}"
    assert bytes.fromhex(out.split()[0]) == raw
    assert f32_bits(decode_hand_cmd(raw).motor_cmd[1].dq) == 0x7F800001


def test_announced_types_of_a_remote_peer_equal_the_references(domain_of):
    d = domain_of(26)
    current, old = load_reference_ids("current"), load_reference_ids("legacy")
    peer = spawn(d, "announce")
    try:
        dp = DomainParticipant(d)
        seen = announced_types(dp, exclude_participant=dp.guid, timeout=WAIT_S, min_count=5)
        python_view = [s for s in BuiltinDataReader(dp, BuiltinTopicDcpsPublication).read(N=64)
                       if s.topic_name == CMD_TOPIC]
    finally:
        finish(peer)
    by_topic = {(a.kind, a.topic_name): a for a in seen}
    assert len(by_topic) == 5, seen

    cmd = by_topic[("publication", CMD_TOPIC)]
    assert cmd.type_name == N + "HandCmd_"
    assert (cmd.minimal, cmd.complete) == (current[N + "HandCmd_"].minimal, current[N + "HandCmd_"].complete)

    state = by_topic[("subscription", "rt/dex3/left/state")]
    assert (state.type_name, state.minimal, state.complete) == (
        N + "HandState_", current[N + "HandState_"].minimal, current[N + "HandState_"].complete)

    leg = by_topic[("publication", "dex3test/legacy/cmd")]
    assert leg.type_name == N + "HandCmd_"  # same name ...
    assert (leg.minimal, leg.complete) == (old[N + "HandCmd_"].minimal, old[N + "HandCmd_"].complete)
    assert leg.minimal != cmd.minimal  # ... different type: what "type mismatch" diagnosis sees

    for topic, cls in (("dex3test/uint8/cmd", variants.Uint8HandCmd_),
                       ("dex3test/swapped/cmd", variants.SwappedHandCmd_)):
        a, ids = by_topic[("publication", topic)], python_type_ids(cls)
        assert (a.type_name, a.minimal, a.complete) == (ids.type_name, ids.minimal, ids.complete)
        assert a.minimal != cmd.minimal and a.complete != cmd.complete

    # cyclonedds-python's own DcpsEndpoint carries the complete identifier only; it agrees.
    remote = [s for s in python_view if s.participant_key == cmd.participant_key]
    assert remote and type_identifier_hex(remote[0].type_id) == cmd.complete


def test_announced_types_waits_no_longer_than_its_timeout(domain_of):
    """A 0.5 s wait returns within 3 s. Measured (bench/timing_windows.py announced-types, 60 runs,
    2 busy-loop processes on 2 cores, the machine shared by 8 engineers, so pessimistic):
    0.501..0.575 s (p95 0.544), spread 0.074 s: margin 2.4 s, over 30x."""
    d = domain_of(27)
    dp = DomainParticipant(d)
    t0 = time.monotonic()
    seen = announced_types(dp, "no/such/topic", timeout=0.5)
    assert seen == [] and time.monotonic() - t0 < 3.0


def test_both_layouts_of_one_type_name_in_one_participant(domain_of):
    # Same name, different layouts: on different topics and even on the same topic name, each
    # reader gets only the writer of its own layout (Cyclone matches on type identifiers).
    d = domain_of(28)
    dp = DomainParticipant(d)
    cur_t = Topic(dp, "dex3test/both", HandCmd_, qos=QOS)
    old_t = Topic(dp, "dex3test/both", legacy.LegacyHandCmd_, qos=QOS)
    assert cur_t.typename == old_t.typename == N + "HandCmd_"
    cur_r, old_r = DataReader(dp, cur_t, qos=QOS), DataReader(dp, old_t, qos=QOS)
    cur_w, old_w = DataWriter(dp, cur_t, qos=QOS), DataWriter(dp, old_t, qos=QOS)
    cur_w.write(make_hand_cmd(q=0.5))
    old_w.write(legacy.make_legacy_hand_cmd(q=0.25))
    got_cur, got_old = take_one(cur_r, 5.0), take_one(old_r, 5.0)
    assert type(got_cur) is HandCmd_ and got_cur.motor_cmd[0].q == 0.5
    assert type(got_old) is legacy.LegacyHandCmd_ and got_old.motor_cmd[0].q == 0.25
    time.sleep(0.2)
    assert cur_r.take(10) == [] and old_r.take(10) == []  # nothing crossed over
    assert len(cur_r.get_matched_publications()) == 1 and len(old_r.get_matched_publications()) == 1


def test_python_reader_of_hand_state_type_is_what_the_reference_says(domain_of):
    # Local endpoints are in discovery too (not excluded): the participant's own reader.
    d = domain_of(29)
    dp = DomainParticipant(d)
    _reader = DataReader(dp, Topic(dp, "rt/dex3/right/state", HandState_, qos=QOS), qos=QOS)
    mine = announced_types(dp, "rt/dex3/right/state", kinds=("subscription",), timeout=WAIT_S)
    assert [(a.type_name, a.minimal) for a in mine] == [
        (N + "HandState_", load_reference_ids("current")[N + "HandState_"].minimal)]
    assert mine[0].participant_key == dp.guid
