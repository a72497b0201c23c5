"""``capture validate`` at scale, the judging side: the lazy path's columns (``pcap_validate._Store``
and ``View``) and the checks' bulk hooks give the report of the simple path
(``validate_traffic(lazy=False)``: every message decoded and kept, every sample judged by the
checks' own loops), on traffic bench/capture.py generates (two hands at the issue's rates) with a
fault planted for each check, on drawn observations at the rules' bounds (every STATE- and CMD-
check on a View against the same samples as a list), and the jitter's fast path against
``statistics.pstdev``. (Every recorded capture: tests/test_capture_pcap.py.)
"""

from __future__ import annotations

import json
import math
import statistics
import struct
from pathlib import Path

import dpkt
import numpy as np
import pytest
from conftest import bench_script
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as hst

from conformance.capture.pcap import RtpsSample, read_pcap
from conformance.capture.pcap_validate import (
    CONTROLLER_CHECKS,
    HAND_CHECKS,
    View,
    _Decoded,
    _jitter_ms,
    _Store,
    render_text,
    validate_traffic,
)
from conformance.capture.screens import cmd_columns, screen, state_columns
from conformance.checks.base import CheckContext
from conformance.checks.catalogue import PARAMS
from conformance.checks.observation import Observation, Sample, hold_command, plan_for
from conformance.checks.registry import observation_impl
from conformance.codec.mode import RisMode
from conformance.codec.scaling import load_profile
from conformance.hand.model import HAND, SIDES, cmd_topic, limits, state_topics
from conformance.idl import cdr, fastdecode, jsonmap
from conformance.idl.types import make_hand_state

BENCH = bench_script("capture")  # its traffic generator


def _reports(tr):
    lazy, simple = validate_traffic(tr, lazy=True), validate_traffic(tr, lazy=False)
    assert json.dumps(lazy.to_json()) == json.dumps(simple.to_json())
    assert render_text(lazy) == render_text(simple)
    return lazy


def _frames(path: Path) -> list[tuple[float, bytes]]:
    with open(path, "rb") as fh:
        return [(float(ts), bytes(buf)) for ts, buf in dpkt.pcap.Reader(fh)]


def _write(path: Path, pkts: list[tuple[float, bytes]]) -> Path:
    with open(path, "wb") as fh:
        w = dpkt.pcap.Writer(fh, snaplen=65535, linktype=dpkt.pcap.DLT_EN10MB)
        for ts, buf in pkts:
            w.writepkt(buf, ts=ts)
    return path


_DATA = 14 + 20 + 8 + 20 + 12  # bench frames: Ethernet, IPv4, UDP, RTPS header, INFO_TS, then DATA


def _with_payload(buf: bytes, old: bytes, new: bytes) -> bytes:
    """A bench frame (one DATA submessage, no inline QoS) carrying ``new`` instead of ``old``, its
    IPv4, UDP and DATA lengths set to fit."""
    assert buf[_DATA] == 0x15 and buf.endswith(old) and len(buf) == _DATA + 24 + len(old)
    b = bytearray(buf[:-len(old)] + new)
    grow = len(new) - len(old)
    for off, fmt in ((14 + 2, ">H"), (14 + 20 + 4, ">H"), (_DATA + 2, "<H")):
        (v,) = struct.unpack_from(fmt, b, off)
        struct.pack_into(fmt, b, off, v + grow)
    return bytes(b)


def _slice(tmp_path: Path, seconds: float = 1.0, state_hz: float = 500.0, cmd_hz: float = 1000.0) -> Path:
    path = tmp_path / "bench.pcap"
    BENCH.generate(str(path), seconds, state_hz, cmd_hz)
    return path


def _plant(path: Path, topic: str, nth: int, change) -> tuple[Path, int]:
    """The bench capture with the ``nth`` sample on ``topic`` replaced by ``change(payload)``
    (bytes), and that sample's frame."""
    tr = read_pcap(path)
    writers = {ep.guid for _, ep in tr.endpoints if ep.topic == topic and ep.kind == "writer"}
    s = [x for x in tr.samples if x.writer in writers][nth]
    pkts = _frames(path)
    ts, buf = pkts[s.frame - 1]
    pkts[s.frame - 1] = (ts, _with_payload(buf, s.payload, change(s.payload)))
    return _write(path.with_name("planted.pcap"), pkts), s.frame


def _msg_fault(kind: str, fault, *, endianness: str = "little"):
    """A payload change through the message's JSON mapping: ``fault(msg)`` edits it in place."""
    def change(payload: bytes) -> bytes:
        msg = fastdecode.to_json(kind, payload)
        fault(msg)
        obj = jsonmap.hand_cmd_from_json(msg) if kind == "HandCmd_" else jsonmap.hand_state_from_json(msg)
        return cdr.encode(obj, endianness=endianness)
    return change


def _set(*path_value):
    *path, value = path_value

    def fault(msg):
        node = msg
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = value
    return fault


def _timeout_modes(msg, key):
    for m in msg[key]:
        r = RisMode.from_byte(m["mode"])
        m["mode"] = RisMode(r.motor_id, r.status, 1).byte


def _other_hand(msg):
    for i, m in enumerate(hold_command("right", 0.5)["motor_cmd"]):
        msg["motor_cmd"][i]["q"] = m["q"]


def _toward_middle(msg):
    """One joint 0.3 rad from where it was, toward the middle of its range (inside the limits)."""
    lo, hi = limits("left")
    i = max(range(HAND.motors), key=lambda j: hi[j] - lo[j])
    q = msg["motor_state"][i]["q"]
    msg["motor_state"][i]["q"] = q + 0.3 if q < (lo[i] + hi[i]) / 2 else q - 0.3


L_CMD, L_STATE = cmd_topic("left"), state_topics("left")[0]
# (name, topic, which sample, the change, the check that must fail (None: none), whether at that frame)
PLANTED = [
    ("cmd-6-motors", L_CMD, 300, _msg_fault("HandCmd_", lambda m: m.__setitem__("motor_cmd", m["motor_cmd"][:6])),
     "CMD-001", True),
    ("cmd-mode-id", L_CMD, 301, _msg_fault("HandCmd_", _set("motor_cmd", 2, "mode", 0x13)), "CMD-002", True),
    ("cmd-status6", L_CMD, 302, _msg_fault("HandCmd_", _set("motor_cmd", 5, "mode", RisMode(5, 6, 0).byte)), None,
     False),
    ("cmd-nan-q", L_CMD, 303, _msg_fault("HandCmd_", _set("motor_cmd", 3, "q", "nan")), "CMD-003", True),
    ("cmd-q-limits", L_CMD, 304, _msg_fault("HandCmd_", _set("motor_cmd", 1, "q", 9.0)), "CMD-004", True),
    ("cmd-kp", L_CMD, 305, _msg_fault("HandCmd_", _set("motor_cmd", 0, "kp", 50.0)), "CMD-005", True),
    ("cmd-reserve", L_CMD, 306, _msg_fault("HandCmd_", _set("reserve", 2, 1)), "CMD-006", True),
    ("cmd-other-hand", L_CMD, 307, _msg_fault("HandCmd_", _other_hand), "CMD-007", True),
    ("cmd-big-endian", L_CMD, 308, _msg_fault("HandCmd_", lambda m: None, endianness="big"), None, False),
    ("cmd-trailing-byte", L_CMD, 309, lambda p: p + b"\x00", "CMD-001", True),
    ("state-5-sensors", L_STATE, 100, _msg_fault("HandState_", lambda m: m.__setitem__(
        "press_sensor_state", m["press_sensor_state"][:5])), "STATE-001", True),
    ("state-nan-q", L_STATE, 101, _msg_fault("HandState_", _set("motor_state", 2, "q", "nan")), "STATE-002", True),
    ("state-q-limits", L_STATE, 102, _msg_fault("HandState_", _set("motor_state", 4, "q", 9.0)), "STATE-003", True),
    ("state-pressure", L_STATE, 103, _msg_fault("HandState_", _set("press_sensor_state", 2, "pressure", 5, 3.0)),
     "STATE-004", True),
    ("state-no-value", L_STATE, 107, _msg_fault("HandState_", _set("press_sensor_state", 1, "pressure", 7, 30000.0)),
     None, False),
    ("state-timed-out", L_STATE, 104, _msg_fault("HandState_", lambda m: _timeout_modes(m, "motor_state")), None,
     False),
    ("state-big-endian", L_STATE, 105, _msg_fault("HandState_", lambda m: None, endianness="big"), None, False),
    ("state-truncated", L_STATE, 106, lambda p: p[:-3], "STATE-001", True),
]


@pytest.mark.parametrize("planted", PLANTED, ids=[p[0] for p in PLANTED])
def test_a_planted_fault_in_bench_traffic_gives_the_simple_paths_report(tmp_path, planted):
    _name, topic, nth, change, check, at_frame = planted
    path, frame = _plant(_slice(tmp_path), topic, nth, change)
    report = _reports(read_pcap(path))
    if check is not None:
        got = next(c for c in report.checks if c.check == check and c.side == "left")
        assert got.failing, got.to_json()
        if at_frame:
            assert got.frame == frame, got.to_json()


def test_a_phase_a_state_leaves_fails_state_002_at_that_state(tmp_path):
    """Five states a phase (commands at 100 Hz a hand, states at 500): a state 0.3 rad off its
    phase's first is found by STATE-002's screen and judged by the check, at its frame."""
    path, frame = _plant(_slice(tmp_path, 1.0, state_hz=1000, cmd_hz=200), L_STATE, 202,
                         _msg_fault("HandState_", _toward_middle))
    report = _reports(read_pcap(path))
    got = next(c for c in report.checks if c.check == "STATE-002" and c.side == "left")
    assert got.verdict == "failed" and got.frame == frame, got.to_json()
    assert [c.check for c in report.failures] == ["STATE-002"]


def test_the_last_command_with_the_timeout_bit_and_timed_out_states(tmp_path):
    """STATE-005 judged (the last command sets the timeout bit): skipped as cut short, then a
    timed-out state while commands still come (cut short too: none after), then the last state
    timed out too, after the last command (failed: the early one reported while commands came)."""
    path = _slice(tmp_path, 1.0045, state_hz=1000, cmd_hz=200)  # the last command 4.5 ms before the end
    tr = read_pcap(path)
    left = {ep.guid for _, ep in tr.endpoints if ep.topic in (L_CMD, L_STATE) and ep.kind == "writer"}
    cmds = [s for s in tr.samples if s.writer in left and len(s.payload) < 400]
    states = [s for s in tr.samples if s.writer in left and len(s.payload) > 400]
    last = len(states) - 1 if states[-1].t > cmds[-1].t else None
    path, _ = _plant(path, L_CMD, len(cmds) - 1, _msg_fault("HandCmd_", lambda m: _timeout_modes(m, "motor_cmd")))
    report = _reports(read_pcap(path))
    assert next(c for c in report.checks if c.check == "STATE-005" and c.side == "left").verdict == "skipped"
    path, early = _plant(path, L_STATE, 50, _msg_fault("HandState_", lambda m: _timeout_modes(m, "motor_state")))
    report = _reports(read_pcap(path))
    assert next(c for c in report.checks if c.check == "STATE-005" and c.side == "left").verdict == "skipped"
    assert last is not None  # the bench's last left state comes after its last command
    path, _ = _plant(path, L_STATE, last, _msg_fault("HandState_", lambda m: _timeout_modes(m, "motor_state")))
    report = _reports(read_pcap(path))
    got = next(c for c in report.checks if c.check == "STATE-005" and c.side == "left")
    assert got.verdict == "failed" and got.frame == early, got.to_json()  # reported while commands came


def test_states_on_the_other_hands_topic_give_the_simple_paths_report(tmp_path):
    """The left hand's state writer announced on rt/dex3/right/state, the right's gone, and a writer
    on rt/dex3/left/state that sends nothing: the left observation judges the states on the right
    topic as its own published on the wrong topic (STATE-007), the right one as states outside its
    limits."""
    import dataclasses

    tr = read_pcap(_slice(tmp_path, 1.0))
    right = {ep.guid for _, ep in tr.endpoints if ep.topic == state_topics("right")[0]}
    silent = [(f, dataclasses.replace(ep, guid=ep.guid[:-8] + "00000303")) for f, ep in tr.endpoints
              if ep.topic == L_STATE]
    tr.endpoints = [(f, dataclasses.replace(ep, topic=state_topics("right")[0]) if ep.topic == L_STATE else ep)
                    for f, ep in tr.endpoints if ep.guid not in right] + silent
    tr.samples = [s for s in tr.samples if s.writer not in right]
    # a driver reads the left state topic (without a reader DDS sends nothing there: pcap_validate._unsent)
    f, ep = silent[0]
    tr.endpoints.append((f, dataclasses.replace(ep, kind="reader", guid="0110eeee" + "0" * 16 + "00000407",
                                                participant="0110eeee" + "0" * 16 + "000001c1")))
    left = [s for s in tr.samples if len(s.payload) > 400]
    for k, s in enumerate(left):  # 3 in 5 in the other byte order: not the common layout, judged one by one
        if k % 5 < 3:
            s.payload = cdr.encode(cdr.decode_hand_state(s.payload), endianness="big")
    report = _reports(tr)
    got = next(c for c in report.checks if c.check == "STATE-007" and c.side == "left")
    assert got.verdict == "failed" and "published on rt/dex3/right/state" in got.diagnosis, got.to_json()
    assert next(c for c in report.checks if c.check == "STATE-001" and c.side == "left").verdict == "passed"


# --- what DDS puts on the wire: a writer sends only to matched readers (issue 24 item 5) ---------

@pytest.fixture(scope="module")
def small_bench(tmp_path_factory):
    """Half a second of bench traffic (no reader announced in it: the bench announces writers only)."""
    return read_pcap(_slice(tmp_path_factory.mktemp("bench"), 0.5, state_hz=200, cmd_hz=200))


def _participant_of(tr, topic: str) -> str:
    return next(ep.guid[:24] for _, ep in tr.endpoints if ep.kind == "writer" and ep.topic == topic)


def _as_heard(tr, drop: str, readers=(), unannounce: str | None = None):
    """``tr`` without the samples of the writers on ``drop`` (their announcements kept), with a
    reader endpoint announced per (participant prefix, topic) of ``readers``, and without the
    announcement of the writer on ``unannounce`` (a capture started after its discovery)."""
    import copy
    import dataclasses

    out = copy.copy(tr)
    out.counts = copy.copy(tr.counts)
    gone = {ep.guid for _, ep in tr.endpoints if ep.kind == "writer" and ep.topic == drop}
    out.samples = [s for s in tr.samples if s.writer not in gone]
    out.endpoints = [(f, ep) for f, ep in tr.endpoints if not (ep.kind == "writer" and ep.topic == unannounce)]
    f0 = tr.endpoints[0][0]
    for k, (prefix, topic) in enumerate(readers):
        typed = next((ep for _, ep in tr.endpoints if ep.topic == topic), None) or \
            next(ep for _, ep in tr.endpoints if ep.topic == L_STATE)  # rt/lf/...: the state type
        out.endpoints.append((f0, dataclasses.replace(typed, kind="reader", topic=topic,
                                                      guid=f"{prefix}{k + 1:06x}07", participant=prefix + "000001c1")))
    return out


NO_STATES = "no reader of HandState_ on rt/dex3/left/state appears in the capture's discovery: DDS sent no states"
NO_CMDS = "no reader of HandCmd_ on rt/dex3/left/cmd appears in the capture's discovery: DDS sent no commands"
# name -> (topic whose samples are gone, readers as (whose participant, topic), the skip's reason (None: judged))
AS_HEARD = {
    "no-reader": (L_STATE, [], NO_STATES),
    "reader-of-the-other-hand": (L_STATE, [("driver", state_topics("right")[0])], NO_STATES),
    "reader-of-the-other-name": (L_STATE, [("driver", state_topics("left")[1])], NO_STATES),
    "reader-in-the-writers-participant": (L_STATE, [("hand", L_STATE)], NO_STATES),
    "reader-silent": (L_STATE, [("driver", L_STATE)], None),
    "reader-of-a-third-participant-silent": (L_STATE, [("third", L_STATE)], None),
    "no-command-reader": (L_CMD, [], NO_CMDS),
    "command-reader-silent": (L_CMD, [("third", L_CMD)], None),
}


@pytest.mark.parametrize("case", AS_HEARD)
def test_checks_of_samples_no_reader_was_sent_are_skipped_with_the_reason(small_bench, case):
    """Where the capture's discovery holds no reader of a writer's topic (outside the writer's own
    participant, whose readers DDS serves in the process), DDS sent nothing: the checks of those
    samples are skipped with that reason (both paths), never failed as "the IUT published nothing".
    Where a reader is announced and nothing came, that stays the IUT's failure, judged as before (the
    left observation holds the right hand's samples too: "no command on the left hand's topic ...; 50
    on rt/dex3/right/cmd" is CMD-007's, the states' own STATE-001 says none came)."""
    drop, readers, reason = AS_HEARD[case]
    who = {"driver": _participant_of(small_bench, L_CMD), "hand": _participant_of(small_bench, L_STATE),
           "third": "0110eeee" + "0" * 16}
    report = _reports(_as_heard(small_bench, drop, [(who[w], t) for w, t in readers]))
    role = "CMD-" if drop == L_CMD else "STATE-"
    judged = [c for c in report.checks if c.side == "left" and c.check.startswith(role)]
    checks = CONTROLLER_CHECKS if role == "CMD-" else HAND_CHECKS
    assert len(judged) == len([c for c in checks if c.startswith(role)])
    other = [c for c in report.checks if not (c.side == "left" and c.check.startswith(role))]
    if reason is not None:
        for c in judged:
            assert c.verdict == "skipped" and c.detail == f"{reason}, so {c.check} cannot be judged", c.to_json()
        assert not [c for c in other if c.failing and not c.check.startswith("STATE-00")], \
            [c.to_json() for c in report.failures]  # (the left hand without commands: its STATE-002 and so on)
    else:
        assert not [c for c in judged if c.detail.startswith("no reader")], [c.to_json() for c in judged]
        failed = next(c for c in judged if c.failing)
        assert failed.check == ("CMD-007" if role == "CMD-" else "STATE-001"), failed.to_json()
        assert failed.diagnosis == ("the driver publishes on the right hand's topic only: if that is the hand it drives, "
                                    "run with --side right" if role == "CMD-" else "the IUT published nothing"), \
            failed.to_json()
    assert next(c for c in report.checks if c.side == "left" and c.check == ("TYPE-001" if role == "CMD-" else
                                                                            "TYPE-002")).verdict == "passed"
    assert all(c.verdict == "passed" for c in report.checks if c.side == "right" and c.check not in ("STATE-005", "STATE-008")), \
        [c.to_json() for c in report.checks if c.side == "right"]  # samples there: judged, reader or not (the bench
    # sends neither a timeout nor an invalid command: STATE-005 and STATE-008 are skipped)


def test_a_capture_started_after_discovery_cannot_tell_and_judges_as_before(small_bench):
    """The left driver's writer unannounced (the capture began after discovery): a reader may have
    been announced before it too, so the left hand's silence is judged as before, and a note says
    why no skip; with the writer named, its commands are judged and the states still fail."""
    tr = _as_heard(small_bench, L_STATE, unannounce=L_CMD)
    for report in (_reports(tr), validate_traffic(tr, writers={_participant_of(small_bench, L_CMD) + "00000103":
                                                                   L_CMD})):
        first = next(c for c in report.checks if c.side == "left" and c.check == "STATE-001")
        assert first.verdict == "failed" and first.diagnosis == "the IUT published nothing", first.to_json()
        assert any(n.startswith(NO_STATES + ", or the reader was announced before the capture started")
                   for n in report.notes), report.notes
    assert next(c for c in report.checks if c.side == "left" and c.check == "CMD-001").verdict == "passed"


@pytest.mark.parametrize("rates", [(500, 1000), (1000, 200), (500, 2), (0.6, 0.6)], ids=str)
def test_bench_traffic_at_other_rates_gives_the_simple_paths_report(tmp_path, rates):
    """Phases of one state or none, of five, of a whole second (STATE-002 settling), and streams
    too slow for CMD-008 and STATE-006."""
    state_hz, cmd_hz = rates
    report = _reports(read_pcap(_slice(tmp_path, 8.0 if cmd_hz < 1 else 1.5, state_hz, cmd_hz)))
    if cmd_hz < 1:
        assert {"CMD-008", "STATE-006"} <= {c.check for c in report.failures}


# --- drawn observations: every check on a View equals the same check on the samples as a list ------

def _store_view(items):
    """(View, list of Sample) of the same samples: ``items`` are (t, topic, kind, writer, payload)."""
    store = _Store(_Decoded())
    for k, (t, topic, kind, writer, payload) in enumerate(items):
        side = next((x for x in SIDES if cmd_topic(x) == topic), None)
        cols = cmd_columns([payload], side, PARAMS) if kind == "HandCmd_" else state_columns([payload], PARAMS)
        store.add([RtpsSample(k + 1, t, "w", k, payload)], np.array([t]), topic, kind, writer == "harness", *cols)
    store.finish()
    view = View(store, np.arange(len(items)), store.harness.copy())
    plain = [Sample(t, topic, fastdecode.to_json(kind, payload), writer) for t, topic, kind, writer, payload in items]
    return view, plain


def test_a_view_is_the_checks_bulk_samples_and_a_list_is_not():
    """The checks take their column answers only from a ``BulkSamples``: a View that lost one of
    the protocol's questions would be judged by the checks' loops, right but about ten times
    slower, and no report comparison would notice."""
    from conformance.checks.observation import BulkSamples

    view = View(_Store(_Decoded()), np.arange(0), np.zeros(0, bool))
    assert isinstance(view, BulkSamples) and isinstance(view[0:0], BulkSamples)
    assert not isinstance([], BulkSamples) and not isinstance((), BulkSamples)


def _near(side: str, i: int) -> list[float]:
    """q values at and beside what STATE-002/003 and CMD-004 compare: limits, tolerances, NaN."""
    lo, hi = limits(side)
    tol = float(PARAMS["envelope"]["q_tolerance"])
    m = PARAMS.get("motion", {})
    steps = [0.0, tol, float(m.get("settle_tolerance", 0.05)), float(m.get("approach_tolerance", 0.2)),
             float(m.get("settle_tolerance", 0.05)) + float(m.get("approach_tolerance", 0.2))]
    out = [x + sign * d + e for x in (lo[i], hi[i], (lo[i] + hi[i]) / 2) for d in steps for sign in (1, -1)
           for e in (0.0, 1e-7, -1e-7)]
    return out + [math.nan, math.inf]


# STATE-002's bounds from a target (settle_tolerance, and approach_tolerance above it), and a
# little on either side (more than float32's rounding near 1 rad)
_MOTION = PARAMS.get("motion", {})
_DELTAS = [sign * (b + e) for b in (float(_MOTION.get("settle_tolerance", 0.05)),
                                    float(_MOTION.get("settle_tolerance", 0.05)) + float(_MOTION.get("approach_tolerance", 0.2)))
           for e in (0.0, 1e-6, -1e-6, 1e-5, -1e-5) for sign in (1, -1)]


@hst.composite
def _hand_observation(draw):
    side = draw(hst.sampled_from(SIDES))
    settle = float(PARAMS.get("motion", {}).get("settle_s", 0.5))
    t, items = 0.0, []
    for _phase in range(draw(hst.integers(1, 4))):
        frac = draw(hst.sampled_from([-0.5, 0.0, 0.5, 1.0, 1.5]))
        cmd = hold_command(side, frac)
        raw = [m["q"] for m in cmd["motor_cmd"]]
        if draw(hst.booleans()):
            i = draw(hst.integers(0, 6))
            raw[i] = draw(hst.sampled_from(_near(side, i)))
            cmd["motor_cmd"][i]["q"] = jsonmap.float_to_json(raw[i])
        cmd_payload = cdr.encode(jsonmap.hand_cmd_from_json(cmd), endianness=draw(
            hst.sampled_from(["little", "little", "big"])))
        for _ in range(draw(hst.integers(1, 2))):  # a run of identical targets
            items.append((t, cmd_topic(side), "HandCmd_", "harness", cmd_payload))
            t += draw(hst.sampled_from([0.0, 0.01, 0.2]))
        lo, hi = limits(side)
        target = [min(max(q, lo[i]), hi[i]) for i, q in enumerate(raw)]
        for _ in range(draw(hst.integers(0, 4))):
            q = list(target)
            for _ in range(draw(hst.integers(0, 2))):
                i = draw(hst.integers(0, 6))
                q[i] = draw(hst.one_of(hst.sampled_from(_near(side, i)), hst.floats(-0.3, 0.3).map(
                    lambda d, base=target[i]: base + d), hst.sampled_from(_DELTAS).map(
                    lambda d, base=target[i]: base + d)))
            msg = jsonmap.hand_state_to_json(make_hand_state(q=[0.0] * HAND.motors,
                                                             press_sensors=draw(hst.sampled_from([7, 7, 5]))))
            for i in range(HAND.motors):
                msg["motor_state"][i]["q"] = jsonmap.float_to_json(q[i])
            readings = draw(hst.sampled_from([100000.0, 100000.0, 30000.0, 3.0, 30000.5]))
            for p in msg["press_sensor_state"]:
                p["pressure"] = [100000.0] * len(p["pressure"])
                p["pressure"][draw(hst.integers(0, 11))] = readings
            timeouts = draw(hst.sampled_from(["none", "none", "all", "some"]))  # STATE-005's states
            for i, m in enumerate(msg["motor_state"]):
                r = RisMode.from_byte(m["mode"])
                m["mode"] = RisMode(r.motor_id, r.status, int(timeouts == "all" or timeouts == "some" and i % 2)).byte
            topic = draw(hst.sampled_from([state_topics(side)[0], state_topics(side)[0],
                                           state_topics("right" if side == "left" else "left")[0]]))
            dt = draw(hst.sampled_from([0.0, 0.001, settle - 1e-9, settle, settle + 1e-9, 0.1]))
            payload = cdr.encode(jsonmap.hand_state_from_json(msg), endianness=draw(
                hst.sampled_from(["little", "little", "little", "big"])))
            items.append((t + dt, topic, "HandState_", "iut", payload))
        t += settle + draw(hst.sampled_from([0.0, 0.3, -0.3]))
    items.sort(key=lambda x: x[0])
    return side, items, t


def _same_verdicts(plan: str, side: str, items, window, checks) -> None:
    view, plain = _store_view(items)
    ctx = CheckContext(profile=load_profile("dex3"), side=side, params=PARAMS)
    a = Observation(plan_for(plan, side), window, view, [], [], screen=screen)
    b = Observation(plan_for(plan, side), window, plain)
    for cid in checks:
        if cid.startswith("TYPE-"):
            continue
        va, vb = observation_impl(cid)(a, ctx), observation_impl(cid)(b, ctx)
        assert va == vb, (cid, va, vb)


def _nan_target_after_a_hold(side: str = "left"):
    """The observation Hypothesis once drew (issue 25): a target at 0 s, then a run of two commands
    with a NaN target from 0.5 s, then a state holding the first target. The hand must refuse the
    NaN commands (P-BRIDGE-2): they set no target, and the first phase goes on to the end."""
    hold = hold_command(side, 0.5)
    nan = hold_command(side, 0.5)
    nan["motor_cmd"][0]["q"] = jsonmap.float_to_json(math.nan)
    good, bad = (cdr.encode(jsonmap.hand_cmd_from_json(c)) for c in (hold, nan))
    state = cdr.encode(make_hand_state(q=[m["q"] for m in hold["motor_cmd"]], press_sensors=7))
    items = [(0.0, cmd_topic(side), "HandCmd_", "harness", good), (0.5, cmd_topic(side), "HandCmd_", "harness", bad),
             (0.7, cmd_topic(side), "HandCmd_", "harness", bad), (0.8, state_topics(side)[0], "HandState_", "iut", state)]
    return side, items, 1.0


def test_a_command_with_a_nan_target_sets_no_target_on_a_view_and_on_a_list():
    """STATE-002 judges the state against the target before the refused commands, settled (1 s after
    it was set), on the View and on the list alike (the list path once merged the NaN commands into
    one phase, by the identity of Python's NaN, and the View split them: settled 0 against 1)."""
    side, items, end = _nan_target_after_a_hold()
    view, plain = _store_view(items)
    ctx = CheckContext(profile=load_profile("dex3"), side=side, params=PARAMS)
    for samples, scr in ((view, screen), (plain, None)):
        obs = Observation(plan_for("hand", side), (0.0, end), samples, [], [], screen=scr)
        got = observation_impl("STATE-002")(obs, ctx)
        assert (got.verdict, got.measurements) == ("passed", {"phases": 1, "settled_phases": 1, "states": 1}), got


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(drawn=_hand_observation())
@example(drawn=_nan_target_after_a_hold())
def test_every_hand_check_on_a_view_equals_the_check_on_a_list(drawn):
    side, items, end = drawn
    _same_verdicts("hand", side, items, (0.0, end), HAND_CHECKS)


@hst.composite
def _controller_observation(draw):
    side = draw(hst.sampled_from(SIDES))
    items, t = [], 0.0
    for _ in range(draw(hst.integers(0, 6))):
        hand = draw(hst.sampled_from(SIDES))
        cmd = hold_command(hand, draw(hst.sampled_from([0.0, 0.5, 1.0])))
        for _ in range(draw(hst.integers(0, 2))):
            i = draw(hst.integers(0, 6))
            field = draw(hst.sampled_from(["q", "kp", "kd", "tau", "mode", "reserve"]))
            if field == "q":
                cmd["motor_cmd"][i]["q"] = jsonmap.float_to_json(draw(hst.sampled_from(_near(hand, i))))
            elif field == "mode":
                cmd["motor_cmd"][i]["mode"] = draw(hst.integers(0, 255))
            elif field == "reserve":
                cmd["motor_cmd"][i]["reserve"] = 1
            else:
                cmd["motor_cmd"][i][field] = jsonmap.float_to_json(draw(hst.sampled_from([0.0, 5.0, 50.0, -1.0, math.nan])))
        topic = draw(hst.sampled_from([cmd_topic(side), cmd_topic(side), cmd_topic("right" if side == "left" else "left")]))
        payload = cdr.encode(jsonmap.hand_cmd_from_json(cmd), endianness=draw(hst.sampled_from(["little", "big"])))
        items.append((t, topic, "HandCmd_", "iut", payload))
        t += draw(hst.sampled_from([0.001, 0.01, 2.5]))
    return side, items, t


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(drawn=_controller_observation())
def test_every_controller_check_on_a_view_equals_the_check_on_a_list(drawn):
    side, items, end = drawn
    _same_verdicts("controller", side, items, (0.0, end + 0.1), CONTROLLER_CHECKS)


# --- the writers' figures ---------------------------------------------------------------------------

@settings(max_examples=300, deadline=None)
@given(ts=hst.lists(hst.floats(0, 1e4, allow_nan=False), min_size=2, max_size=60),
       regular=hst.booleans(), step=hst.sampled_from([0.002, 0.004, 1e-6, 0.5]))
def test_the_jitter_equals_statistics_pstdev(ts, regular, step):
    if regular:  # capture times a fixed period apart, with rounding noise: a variance near zero
        ts = [1_765_000_000.0 + k * step for k in range(len(ts))]
    d = np.diff(np.array(ts))
    assert _jitter_ms(d) == round(statistics.pstdev(d.tolist()) * 1e3, 3)


# --- the columns read all at once equal the columns read payload by payload -------------------------

def _payload_pool():
    from conformance.idl.types import make_hand_cmd

    cmd = cdr.encode_hand_cmd(make_hand_cmd(q=0.25))
    st7 = cdr.encode_hand_state(make_hand_state(q=[0.1] * HAND.motors, press_sensors=7))
    st5 = cdr.encode_hand_state(make_hand_state(q=[0.1] * HAND.motors, press_sensors=5))
    be_cmd = cdr.encode(make_hand_cmd(q=0.25), endianness="big")
    be_st = cdr.encode(make_hand_state(q=[0.1] * HAND.motors, press_sensors=7), endianness="big")
    odd = bytearray(st7)
    struct.pack_into("<I", odd, 8 + 56 * HAND.motors, 6)  # a sensor count the length does not fit
    six = cdr.encode_hand_cmd(make_hand_cmd(q=0.25, motors=6)) + b"\x00" * 28  # the length of 7, 6 motors
    return [cmd, st7, st5, be_cmd, be_st, bytes(odd), six, cmd[:-1], st7 + b"\x00", None, b""]


POOL = _payload_pool()


@settings(max_examples=300, deadline=None)
@given(picks=hst.lists(hst.integers(0, len(POOL) - 1), max_size=12), same=hst.sampled_from([None, 0, 1, 4, 5, 6]),
       noise=hst.lists(hst.tuples(hst.integers(0, 11), hst.integers(0, 1300), hst.integers(0, 255)), max_size=3))
def test_the_columns_read_all_at_once_equal_the_columns_read_one_by_one(picks, same, noise):
    got = [POOL[same if same is not None else k] for k in picks]  # often one length: the block path
    got = [bytearray(p) if p is not None else None for p in got]
    for i, off, byte in noise:  # a flipped byte here and there (headers, lengths, counts included)
        if got and got[i % len(got)] is not None and got[i % len(got)]:
            got[i % len(got)][off % len(got[i % len(got)])] = byte
    payloads = [bytes(p) if p is not None else None for p in got]
    import numpy as np

    motor = np.dtype([("mode", "u1"), ("pad", "V3"), ("q", "<f4"), ("dq", "<f4"), ("tau", "<f4"), ("kp", "<f4"),
                      ("kd", "<f4"), ("reserve", "<u4")])
    row = np.dtype([("hdr", "V4"), ("n", "<u4"), ("motor", motor, (HAND.motors,)), ("reserve", "<u4", (4,))])
    head = b"\x00\x01\x00\x00" + struct.pack("<I", HAND.motors)
    ok, rows = fastdecode.hand_cmd_columns(payloads, HAND.motors)
    ok1, rows1 = fastdecode._hand_cmd_columns_each(payloads, row, head)
    assert ok.tolist() == ok1.tolist() and rows.tobytes() == rows1.tobytes() and rows.dtype == rows1.dtype
    smotor = np.dtype([("mode", "u1"), ("pad", "V3"), ("q", "<f4"), ("rest", "V48")])
    srow = np.dtype([("hdr", "V4"), ("n", "<u4"), ("motor", smotor, (HAND.motors,)), ("sensors", "<u4")])
    ok, rows, sensors = fastdecode.hand_state_columns(payloads, HAND.motors)
    ok1, rows1, sensors1 = fastdecode._hand_state_columns_each(payloads, srow, head)
    assert ok.tolist() == ok1.tolist() and rows.tobytes() == rows1.tobytes() and sensors.tolist() == sensors1.tolist()
    good = [p for p, k in zip(payloads, ok.tolist()) if k]
    for count in set(sensors.tolist()):
        mine = [p for p, c in zip(good, sensors.tolist()) if c == count]
        a = fastdecode.hand_state_pressures(mine, HAND.motors, count)
        start = 8 + 56 * HAND.motors + 4
        ref = np.frombuffer(b"".join(p[start:start + 104 * count] for p in mine),
                            dtype=np.dtype([("pressure", "<f4", (12,)), ("rest", "V56")])).reshape(len(mine), count)
        assert a.tobytes() == ref["pressure"].tobytes()


def _missing_one_by_one(traffic) -> str | None:
    """missing_discovery's message as it was built sample by sample, per writer (the reference)."""
    from collections import Counter

    announced = {ep.guid for _, ep in traffic.endpoints}
    orphans = Counter(s.writer for s in traffic.samples if s.writer not in announced)
    if not orphans:
        return None
    lines = [f"{len(orphans)} writer(s) sent samples but no SEDP announcement in the capture names their topic "
             "(the capture started after discovery?):"]
    for w, n in orphans.most_common(10):
        sizes = Counter(len(s.payload or b"") for s in traffic.samples if s.writer == w)
        lines.append(f"  writer {w}: {n} samples, payload sizes {dict(sizes.most_common(3))}")
    lines.append("name them: --writer GUID=TOPIC (e.g. --writer "
                 f"{orphans.most_common(1)[0][0]}=rt/dex3/left/cmd), or --topic TOPIC to match every unannounced "
                 "writer to the named topic whose type its samples decode as")
    return "\n".join(lines)


@pytest.mark.parametrize("keep", [0, 1, 2, 4])
def test_what_is_missing_without_sedp_is_said_as_sample_by_sample(tmp_path, keep):
    from conformance.capture.pcap_validate import missing_discovery

    tr = read_pcap(_slice(tmp_path, 0.5))
    tr.endpoints = tr.endpoints[:keep]
    for k, s in enumerate(tr.samples):  # payload sizes of several kinds, ties in their counts
        if k % 7 == 0:
            s.payload = s.payload[:-4]
        elif k % 11 == 0:
            s.payload = None
    assert missing_discovery(tr) == _missing_one_by_one(tr)


@pytest.mark.parametrize("seed", range(6))
def test_bit_flipped_bench_traffic_gives_the_simple_paths_report(tmp_path, seed):
    """Bits flipped in the samples (NaNs, limits, modes, lengths, headers: whatever they hit) and
    now and then in the packet headers: the lazy path's report is the simple path's, or both refuse
    the file alike."""
    import random

    from conformance.capture.pcap_validate import MissingDiscovery, NothingToJudge

    rng = random.Random(seed)
    pkts = _frames(_slice(tmp_path, 0.4))
    out = []
    for ts, buf in pkts:
        b = bytearray(buf)
        if rng.random() < 0.3:
            for _ in range(rng.choice((1, 1, 2, 5))):
                lo = _DATA + 24 if rng.random() < 0.9 and len(b) > _DATA + 24 else 14
                b[rng.randrange(lo, len(b))] ^= 1 << rng.randrange(8)
        out.append((ts, bytes(b)))
    tr = read_pcap(_write(tmp_path / "flipped.pcap", out))
    try:
        _reports(tr)
    except (MissingDiscovery, NothingToJudge) as exc:
        with pytest.raises(type(exc)):
            validate_traffic(tr, lazy=False)
