"""``capture validate FILE.pcap[ng]`` without tcpdump: the recorded captures of fixtures/captures/
(real traffic of the harness's own runs, see tests/test_capture_pcap_live.py) and variants of them
written here with dpkt as other tools write them (pcapng, Linux cooked, BSD loopback, raw IP,
IPv4 fragments, repeats, lost packets, no SEDP). The fast HandCmd_/HandState_ decoder is proved
equal to the strict reference on every vector and on Hypothesis-drawn messages.
"""

from __future__ import annotations

import gzip
import io
import json
import struct
import subprocess
import sys
import tomllib
from pathlib import Path

import dpkt
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hst

from conformance.capture import rtps
from conformance.capture.pcap import read_pcap
from conformance.capture.pcap_validate import MissingDiscovery, NothingToJudge, validate_traffic
from conformance.checks.base import CheckContext
from conformance.checks.catalogue import PARAMS
from conformance.checks.observation import Observation, Sample, plan_for
from conformance.checks.registry import observation_impl
from conformance.codec.scaling import load_profile
from conformance.idl import cdr, fastdecode, jsonmap
from conformance.idl.types import HandCmd_, HandState_
from conformance.strategies.messages import messages

ROOT = Path(__file__).resolve().parents[1]
CAPTURES = ROOT / "fixtures" / "captures"
EXPECTED = tomllib.loads((CAPTURES / "captures.toml").read_text())
# checks whose verdict on a sample depends on that sample alone (and its topic)
PER_SAMPLE = {"CMD-001", "CMD-002", "CMD-003", "CMD-004", "CMD-005", "CMD-006", "STATE-001", "STATE-003",
              "STATE-004"}


def fixture(name: str) -> Path:
    return CAPTURES / f"{name}.pcap.gz"


def frames(name: str) -> list[tuple[float, bytes]]:
    with gzip.open(fixture(name)) as fh:
        return [(float(ts), bytes(buf)) for ts, buf in dpkt.pcap.Reader(fh)]


def write(path: Path, pkts: list[tuple[float, bytes]], linktype: int = dpkt.pcap.DLT_EN10MB, *, ng: bool = False) -> Path:
    with open(path, "wb") as fh:
        w = (dpkt.pcapng.Writer if ng else dpkt.pcap.Writer)(fh, snaplen=262144, linktype=linktype)
        for ts, buf in pkts:
            w.writepkt(buf, ts=ts)
    return path


def _ip(buf: bytes) -> bytes:
    """The IPv4 packet inside one of the fixtures' Ethernet frames (tcpdump -i lo)."""
    assert buf[12:14] == b"\x08\x00"
    return buf[14:]


def _udp_payload(buf: bytes) -> bytes | None:
    ip = _ip(buf)
    ihl = (ip[0] & 0x0F) * 4
    return ip[ihl + 8:] if ip[9] == 17 else None


def _failing(report) -> set[str]:
    return {c.check for c in report.failures}


@pytest.mark.parametrize("name", list(EXPECTED))
def test_each_recorded_capture_fails_exactly_the_checks_it_failed_live(name):
    tr = read_pcap(fixture(name))
    report = validate_traffic(tr)
    assert _failing(report) == set(EXPECTED[name]["failing"]), [c.to_json() for c in report.failures]
    assert not report.problems and not tr.malformed
    assert report.ok == (not EXPECTED[name]["failing"])
    # the frame a failure names carries the fault: the same check fails on that frame's samples alone
    by_frame: dict[int, list] = {}
    for s in tr.samples:
        by_frame.setdefault(s.frame, []).append(s)
    ctx = CheckContext(profile=load_profile("dex3"), side="left", params=PARAMS)
    for c in report.failures:
        assert c.frame is not None
        if c.check not in PER_SAMPLE or c.verdict != "failed":
            continue
        kind = "HandCmd_" if c.check.startswith("CMD") else "HandState_"
        got = [Sample(s.t, c.topic, fastdecode.to_json(kind, s.payload)) for s in by_frame[c.frame] if s.writer == c.writer]
        assert got, c.to_json()
        obs = Observation(plan_for("controller" if kind == "HandCmd_" else "hand", c.side), (got[0].t, got[-1].t), got)
        assert observation_impl(c.check)(obs, ctx).verdict == "failed", c.to_json()


def test_the_failing_frame_is_the_first_sample_that_carries_the_fault():
    tr = read_pcap(fixture("driver_nan_target"))
    report = validate_traffic(tr)
    (f,) = report.failures
    driver = [s for s in tr.samples if s.writer == f.writer]
    assert f.frame == driver[0].frame  # the mutant's every command has q = NaN: its first
    msg = fastdecode.to_json("HandCmd_", driver[0].payload)
    assert str(msg["motor_cmd"][3]["q"]).startswith("f32:")  # NaN in the JSON mapping
    assert "frame" not in f.detail and f.detail.startswith("command 0 ")


def test_the_cli_prints_the_frame_and_exits_by_the_verdict(tmp_path):
    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "conformance", "capture", "validate", *args], cwd=ROOT,
                              capture_output=True, text=True, timeout=120, check=False)

    bad = run(str(fixture("driver_mode_ids_shifted")))
    assert bad.returncode == 1, bad.stderr
    assert "CMD-002" in bad.stdout and "ids shifted by one" in bad.stdout
    frame = validate_traffic(read_pcap(fixture("driver_mode_ids_shifted"))).failures[0].frame
    assert f"frame.number == {frame}" in bad.stdout
    good = run(str(fixture("sim_hand")), "--json")
    assert good.returncode == 0, good.stdout + good.stderr
    doc = json.loads(good.stdout)
    assert doc["ok"] and {c["check"] for c in doc["checks"]} >= {"TYPE-002", "STATE-001", "STATE-007"}
    empty = write(tmp_path / "empty.pcap", [])
    none = run(str(empty))
    assert none.returncode == 2 and "nothing to judge" in none.stderr
    plain = tmp_path / "plain.pcap"
    plain.write_bytes(gzip.decompress(fixture("driver_nan_target").read_bytes()))
    assert run(str(plain)).returncode == 1  # the uncompressed file, as tcpdump wrote it
    cut = tmp_path / "cut.pcap"
    cut.write_bytes(plain.read_bytes()[:-7])  # the last record cut short: said, with its frame number
    got = run(str(cut))
    n = len(frames("driver_nan_target"))
    assert got.returncode == 1 and f"PROBLEM frame {n}: RTPS message does not parse" in got.stdout, got.stdout


LINK = {  # how other tools frame the same IPv4 packet
    "pcapng-ethernet": (dpkt.pcap.DLT_EN10MB, lambda b: b, True),
    "null": (dpkt.pcap.DLT_NULL, lambda b: struct.pack("<I", 2) + _ip(b), False),
    "loop": (108, lambda b: struct.pack(">I", 2) + _ip(b), False),
    "raw": (dpkt.pcap.DLT_RAW, _ip, False),
    # Linux cooked v1: packet type, ARPHRD, address length, 8 address bytes, protocol
    "sll": (113, lambda b: struct.pack(">HHH8sH", 0, 772, 0, b"", 0x0800) + _ip(b), False),
    # Linux cooked v2: protocol, reserved, ifindex, ARPHRD, packet type, address length, 8 address bytes
    "sll2": (276, lambda b: struct.pack(">HHIHBB8s", 0x0800, 0, 1, 772, 0, 6, b"") + _ip(b), False),
}


@pytest.mark.parametrize("link", list(LINK))
def test_every_link_type_and_pcapng_give_the_same_samples_and_verdicts(tmp_path, link):
    linktype, frame, ng = LINK[link]
    name = "driver_nan_target"
    path = write(tmp_path / f"{link}.pcap", [(ts, frame(b)) for ts, b in frames(name)], linktype, ng=ng)
    want, got = read_pcap(fixture(name)), read_pcap(path)
    assert [(s.frame, s.writer, s.sn, s.payload) for s in got.samples] == \
           [(s.frame, s.writer, s.sn, s.payload) for s in want.samples]
    a, b = validate_traffic(want), validate_traffic(got)
    assert [(c.check, c.verdict, c.frame) for c in a.checks] == [(c.check, c.verdict, c.frame) for c in b.checks]


def _fragments(buf: bytes, size: int, ip_id: int) -> list[bytes]:
    """One Ethernet/IPv4 frame as IPv4 fragments of ``size`` payload bytes (RFC 791), written here."""
    eth, ip = buf[:14], _ip(buf)
    ihl = (ip[0] & 0x0F) * 4
    header, data = bytearray(ip[:ihl]), ip[ihl:]
    out = []
    for off in range(0, len(data), size):
        piece = data[off:off + size]
        more = off + size < len(data)
        h = bytearray(header)
        struct.pack_into(">HHH", h, 2, ihl + len(piece), ip_id, (0x2000 if more else 0) | off // 8)
        struct.pack_into(">H", h, 10, 0)
        out.append(eth + bytes(h) + piece)
    return out


def test_ipv4_fragments_are_reassembled_in_any_order(tmp_path):
    """What a G1's Ethernet carries: Cyclone's 14 kB messages cut at the MTU (here every datagram
    over 600 bytes, half of them with their fragments reversed)."""
    name = "sim_hand"
    pkts = []
    for k, (ts, b) in enumerate(frames(name)):
        if len(b) > 700:
            pieces = _fragments(b, 600, k & 0xFFFF)
            pkts += [(ts, p) for p in (pieces[::-1] if k % 2 else pieces)]
        else:
            pkts.append((ts, b))
    got = read_pcap(write(tmp_path / "frag.pcap", pkts))
    want = read_pcap(fixture(name))
    assert got.counts["ipv4_fragments"] > 100 and got.counts["ipv4_fragments_incomplete"] == 0
    assert [(s.writer, s.sn, s.payload) for s in got.samples] == [(s.writer, s.sn, s.payload) for s in want.samples]
    assert _failing(validate_traffic(got)) == set()
    lost = [p for p in pkts if not (len(p[1]) > 600 and p[1][20:22] == b"\x20\x00")]  # drop first fragments
    tr = read_pcap(write(tmp_path / "lost.pcap", lost))
    assert tr.counts["ipv4_fragments_incomplete"] > 0 and len(tr.samples) < len(want.samples)


def test_data_frag_pieces_out_of_order_and_repeated_make_one_sample():
    tr = read_pcap(fixture("c_hand"))
    payload = next(s.payload for s in tr.samples if s.fragments > 1)
    size = 100
    pieces = [payload[i:i + size] for i in range(0, len(payload), size)]

    def frag(first: int, count: int) -> rtps.Fragment:
        data = b"".join(pieces[first - 1:first - 1 + count])
        return rtps.Fragment("w", 0x303, 0, 7, first, count, size, len(payload), data)

    r = rtps.Reassembler()
    order = [frag(3, 2), frag(1, 1), frag(3, 2), frag(len(pieces), 1)]  # a repeat, the last first
    assert all(r.add(f) is None for f in order)
    ((w, sn, have, need),) = r.pending()  # pieces 1, 3, 4 and the last: not yet whole
    assert (w, sn, need) == ("w", 7, len(payload)) and have == 3 * size + len(pieces[-1])
    done = [r.add(frag(k, 1)) for k in range(2, len(pieces))]
    (whole,) = [d for d in done if d is not None]
    assert whole.payload == payload and whole.sn == 7 and not r.pending()


def test_repeats_are_dropped_and_lost_packets_are_gaps_not_failures(tmp_path):
    name = "driver_nan_target"
    pkts = frames(name)
    want = read_pcap(fixture(name))
    writer = next(c.writer for c in validate_traffic(want).failures)
    data_frames = [s.frame for s in want.samples if s.writer == writer]
    drop = set(data_frames[10:13])
    kept = [p for k, p in enumerate(pkts, 1) if k not in drop]
    twice = [q for p in pkts for q in (p, p)]  # every packet twice (a reliable writer's repair, a mirror port)
    lost = validate_traffic(read_pcap(write(tmp_path / "lost.pcap", kept)))
    (w,) = [x for x in lost.writers if x.guid == writer]
    assert w.sn_gaps == 3 and len(w.sn_gap_runs) == 1 and w.samples == len(data_frames) - 3
    assert _failing(lost) == {"CMD-003"} and not lost.problems
    assert any(n.startswith(f"writer {writer}") and "3 sequence numbers missing" in n for n in lost.notes), lost.notes
    assert lost.counts["samples_on:rt/dex3/left/cmd"] == len(data_frames) - 3
    dup = read_pcap(write(tmp_path / "twice.pcap", twice))
    assert len(dup.samples) == len(want.samples) and dup.counts["data_repeated"] > want.counts["data_repeated"]


def _without_sedp(pkts: list[tuple[float, bytes]]) -> list[tuple[float, bytes]]:
    """The capture as if tcpdump started after discovery: no packet carrying SEDP DATA."""
    out = []
    for ts, b in pkts:
        p = _udp_payload(b)
        parsed = rtps.parse_message(p) if p else None
        sedp = parsed and any(isinstance(e, rtps.Data) and e.writer_entity in (
            rtps.SEDP_PUBLICATIONS_WRITER, rtps.SEDP_SUBSCRIPTIONS_WRITER) for e in parsed[1])
        if not sedp:
            out.append((ts, b))
    return out


def test_without_sedp_the_user_names_the_topic_or_the_writer(tmp_path):
    name = "driver_nan_target"
    path = write(tmp_path / "late.pcap", _without_sedp(frames(name)))
    tr = read_pcap(path)
    assert not tr.endpoints
    with pytest.raises(MissingDiscovery) as exc:
        validate_traffic(tr)
    writer = next(c.writer for c in validate_traffic(read_pcap(fixture(name))).failures)
    assert writer in str(exc.value) and "--writer" in str(exc.value)
    for kw in ({"topics": ("rt/dex3/left/cmd", "rt/dex3/left/state")}, {"writers": {writer: "rt/dex3/left/cmd"}}):
        report = validate_traffic(tr, **kw)
        assert _failing(report) == {"CMD-003"}, kw
        assert {c.check: c.verdict for c in report.checks}["TYPE-001"] == "skipped"
    with pytest.raises(MissingDiscovery, match="name it with --writer"):
        validate_traffic(tr, topics=("rt/dex3/left/cmd", "rt/dex3/right/cmd"))
    cli = subprocess.run([sys.executable, "-m", "conformance", "capture", "validate", str(path)], cwd=ROOT,
                         capture_output=True, text=True, timeout=120, check=False)
    assert cli.returncode == 2 and "--writer" in cli.stderr
    cli = subprocess.run([sys.executable, "-m", "conformance", "capture", "validate", str(path), "--topic",
                          "rt/dex3/left/cmd"], cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)
    assert cli.returncode == 1 and "CMD-003" in cli.stdout


def test_a_file_with_only_this_harness_or_nothing_dex3_is_nothing_to_judge(tmp_path):
    pkts = frames("driver_nan_target")
    tr = read_pcap(fixture("driver_nan_target"))
    driver = {s.writer[:24] for s in tr.samples}
    only_harness = [(ts, b) for ts, b in pkts if not ((p := _udp_payload(b)) and p[8:20].hex() in driver)]
    with pytest.raises(NothingToJudge):
        validate_traffic(read_pcap(write(tmp_path / "h.pcap", only_harness)))
    with pytest.raises(NothingToJudge):
        validate_traffic(read_pcap(write(tmp_path / "n.pcap", [(1.0, b"\x00" * 60)])))


# ------------------------------------------------------------------ fast decoder == strict decoder
def _vectors(kind: str) -> list[bytes]:
    doc = json.loads((ROOT / "vectors" / ("hand_cmd.json" if kind == "HandCmd_" else "hand_state.json")).read_text())
    return [bytes.fromhex(t["cdr"]) for g in doc["testGroups"] for t in g["tests"]]


def _same(kind: str, data: bytes) -> None:
    fast = fastdecode.FAST[kind](data)
    try:
        strict = fastdecode.strict_json(kind, data)
    except cdr.CdrError:
        assert fast is None, data.hex()
        return
    if fast is not None:
        assert json.dumps(fast) == json.dumps(strict)  # same values, same field order, same NaN bits
    assert fastdecode.to_json(kind, data) == strict


@pytest.mark.parametrize("kind", ["HandCmd_", "HandState_"])
def test_fast_decoder_equals_the_strict_one_on_every_vector(kind):
    vecs = _vectors(kind)
    assert len(vecs) > 10
    for data in vecs:
        _same(kind, data)
    assert sum(fastdecode.FAST[kind](d) is not None for d in vecs) >= 5  # the fast path is taken


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cmd=messages(HandCmd_, max_seq=9), state=messages(HandState_, max_seq=9))
def test_fast_decoder_equals_the_strict_one_on_drawn_messages(cmd, state):
    for kind, msg in (("HandCmd_", cmd), ("HandState_", state)):
        for endianness in ("little", "big"):
            data = cdr.encode(msg, endianness=endianness)
            fast = fastdecode.FAST[kind](data)
            assert fast is not None  # every such layout takes the fast path
            want = jsonmap.to_json(msg)
            assert json.dumps(fast) == json.dumps(want) == json.dumps(fastdecode.strict_json(kind, data))
            for cut in (data[:-1], data + b"\x00", data[:4] + b"\xff" * 4 + data[8:]):
                _same(kind, cut)


def test_fast_decoder_on_the_recorded_samples():
    for name in EXPECTED:
        for s in read_pcap(fixture(name)).samples[:400]:
            if s.payload and len(s.payload) > 8:
                kind = "HandCmd_" if fastdecode.fast_hand_cmd(s.payload) is not None else "HandState_"
                _same(kind, s.payload)


def test_the_pcap_reader_refuses_what_is_not_a_capture(tmp_path):
    from conformance.capture.pcap import PcapFormatError, is_pcap

    junk = tmp_path / "x.pcap"
    junk.write_bytes(b"not a capture at all")
    assert not is_pcap(junk) and is_pcap(fixture("sim_hand"))
    with pytest.raises(PcapFormatError):
        read_pcap(junk)
    odd = tmp_path / "odd.pcap"
    odd.write_bytes(io.BytesIO(open(write(tmp_path / "e.pcap", [], 147), "rb").read()).getvalue())
    with pytest.raises(PcapFormatError, match="link type 147"):
        read_pcap(odd)


# ------------------------------------------------------------------ RTPS submessages, built from the spec
def _sub(sid: int, flags: int, body: bytes, little: bool) -> bytes:
    return struct.pack("<BBH" if little else ">BBH", sid, flags | int(little), len(body)) + body


def test_rtps_big_endian_info_src_inline_qos_and_gap_parse_as_the_spec_says():
    """A message as another vendor may write it (DDS-RTPS 2.5, 9.4.5): big-endian submessages, an
    INFO_SRC that changes the source prefix mid-message, a DATA with inline QoS (PID_STATUS_INFO:
    disposed) and no payload, a DATA with a payload, a GAP with a bitmap."""
    p1, p2 = bytes(range(1, 13)), bytes(range(21, 33))
    payload = b"\x00\x01\x00\x00" + b"\xaa" * 8
    status = struct.pack(">HH", rtps.PID_STATUS_INFO, 4) + b"\x00\x00\x00\x01" + struct.pack(">HH", rtps.PID_SENTINEL, 0)
    data_q = struct.pack(">HH", 0, 16) + struct.pack(">II", 0x104, 0x203) + struct.pack(">iI", 0, 9) + status
    data_d = struct.pack(">HH", 0, 16) + struct.pack(">II", 0x104, 0x203) + struct.pack(">iI", 1, 2) + payload
    gap = struct.pack(">II", 0x104, 0x203) + struct.pack(">iIiII", 0, 10, 0, 12, 3) + struct.pack(">I", 0xA0000000)
    info_src = b"\x00" * 4 + b"\x02\x05\x01\x10" + p2
    msg = (b"RTPS\x02\x05\x01\x10" + p1 + _sub(rtps.DATA, 0x02, data_q, False) +
           _sub(rtps.INFO_SRC, 0, info_src, False) + _sub(rtps.DATA, 0x04, data_d, False) + _sub(rtps.GAP, 0, gap, False))
    prefix, events = rtps.parse_message(msg)
    assert prefix == p1
    disposed, sample, g = events
    assert disposed.writer == p1.hex() + "00000203" and disposed.sn == 9 and disposed.status_info == 1
    assert disposed.payload is None
    assert sample.writer == p2.hex() + "00000203" and sample.sn == (1 << 32) | 2 and sample.payload == payload
    assert g.writer == p2.hex() + "00000203" and (g.start, g.base, g.bits) == (10, 12, (12, 14))  # bits 0, 2
    assert rtps.parse_message(b"RTPX" + msg[4:]) is None
    with pytest.raises(rtps.RtpsError):
        rtps.parse_message(msg[:-3])  # the GAP claims more bytes than the message has


def test_gaps_declared_by_a_writer_are_not_counted_missing():
    from conformance.capture.pcap import RtpsSample
    from conformance.capture.pcap_validate import WriterStats, _stats

    got = [RtpsSample(k, float(k), "w", sn, b"") for k, sn in enumerate((1, 2, 6, 10, 2**40), 1)]
    st = WriterStats("w", None, None, "p")
    _stats(st, got, [rtps.Gap("w", 3, 5, (8,)), rtps.Gap("w", 4, 6, ())])  # 3..5 and 8 declared
    # between 2 and 6: none missing; between 6 and 10: 7 and 9; then 2**40 - 11 (a damaged sn: counted, not listed)
    assert st.sn_gap_runs == [(3, 7, 2), (4, 11, 2**40 - 11)] and st.sn_gaps == 2 + 2**40 - 11


def test_corrupted_frames_are_problems_never_a_crash(tmp_path):
    """Bytes flipped anywhere in the frames (a damaged file, a sniffer's bit errors): the reader and
    the checks report what does not parse, they do not fail with an exception of their own."""
    import random

    rng = random.Random(11)
    pkts = frames("c_hand")  # DATA_FRAG, SEDP with type information, HEARTBEATs, INFO_DST
    for round_ in range(40):
        bad = []
        for ts, b in pkts:
            b = bytearray(b)
            for _ in range(rng.choice((0, 0, 1, 3))):
                b[rng.randrange(14, len(b))] ^= 1 << rng.randrange(8)
            if rng.random() < 0.05:
                b = b[:rng.randrange(14, len(b))]
            bad.append((ts, bytes(b)))
        tr = read_pcap(write(tmp_path / f"bad{round_}.pcap", bad))
        try:
            report = validate_traffic(tr)
        except (MissingDiscovery, NothingToJudge):
            continue
        json.dumps(report.to_json())  # the report itself is well formed


def test_state_002_judges_a_phase_whose_first_state_is_malformed():
    """Found by the corruption test above: a phase opening with a state that does not decode (kept
    as {"malformed": ...}, as live) left STATE-002 without starting distances (IndexError)."""
    from conformance.checks.observation import hold_command
    from conformance.idl.jsonmap import hand_state_to_json
    from conformance.idl.types import make_hand_state

    cmd = hold_command("left", 0.5)
    good = hand_state_to_json(make_hand_state(q=[m["q"] for m in cmd["motor_cmd"]], press_sensors=7))
    samples = [Sample(0.0, "rt/dex3/left/cmd", cmd, "harness"),
               Sample(0.01, "rt/dex3/left/state", {"malformed": "truncated", "cdr": ""}),
               *(Sample(0.02 + 0.01 * k, "rt/dex3/left/state", good) for k in range(80))]
    obs = Observation(plan_for("hand", "left"), (0.0, 0.9), samples)
    ctx = CheckContext(profile=load_profile("dex3"), side="left", params=PARAMS)
    assert observation_impl("STATE-002")(obs, ctx).verdict == "passed"
    assert observation_impl("STATE-001")(obs, ctx).verdict == "failed"  # the malformed state is reported there


# --- at scale: the lazy path (messages decoded when read) against the simple one ---------------------


def _reports(tr, **kw) -> tuple[str, str]:
    """The JSON and the text report of the lazy path and of the simple one (equal, asserted)."""
    from conformance.capture.pcap_validate import render_text

    a, b = validate_traffic(tr, lazy=True, **kw), validate_traffic(tr, lazy=False, **kw)
    assert json.dumps(a.to_json()) == json.dumps(b.to_json())
    assert render_text(a) == render_text(b)
    return a, b


@pytest.mark.parametrize("name", list(EXPECTED))
def test_the_lazy_path_gives_the_simple_paths_report_on_every_recorded_capture(name):
    _reports(read_pcap(fixture(name)))


def _plant(name: str, kind: str, nth: int, fault) -> tuple[list[tuple[float, bytes]], int]:
    """The fixture's frames with the ``nth`` unfragmented ``kind`` sample changed by ``fault`` (a
    function of its JSON message), and the frame number that now carries the fault."""
    tr = read_pcap(fixture(name))
    pkts = frames(name)
    enc, dec = ((cdr.encode_hand_cmd, jsonmap.hand_cmd_from_json) if kind == "HandCmd_"
                else (cdr.encode_hand_state, jsonmap.hand_state_from_json))
    size = {"HandCmd_": lambda m: "motor_cmd" in m, "HandState_": lambda m: "motor_state" in m}[kind]
    mine = [s for s in tr.samples if s.fragments == 1 and s.payload
            and size(fastdecode.to_json(kind, s.payload)) and not fastdecode.to_json(kind, s.payload).get("malformed")]
    s = mine[nth]
    msg = fastdecode.to_json(kind, s.payload)
    fault(msg)
    new = enc(dec(msg))
    assert len(new) == len(s.payload) and new[:4] == s.payload[:4]
    ts, buf = pkts[s.frame - 1]
    assert buf.count(s.payload) == 1
    pkts[s.frame - 1] = (ts, buf.replace(s.payload, new))
    return pkts, s.frame


def _set(path: str, value):
    def fault(msg):
        *head, last = path
        node = msg
        for p in head:
            node = node[p]
        node[last] = value
    return fault


PLANTED = [  # (fixture, kind, which sample, fault, the check that must name its frame)
    ("c_controller", "HandCmd_", 40, _set(("motor_cmd", 2, "mode"), 0x13), "CMD-002"),
    ("c_controller", "HandCmd_", 41, _set(("motor_cmd", 3, "q"), "nan"), "CMD-003"),
    ("c_controller", "HandCmd_", 42, _set(("motor_cmd", 1, "q"), 9.0), "CMD-004"),
    ("c_controller", "HandCmd_", 43, _set(("motor_cmd", 0, "kp"), 50.0), "CMD-005"),
    ("c_controller", "HandCmd_", 44, _set(("reserve", 2), 1), "CMD-006"),
    ("sim_hand", "HandState_", 30, _set(("motor_state", 4, "q"), 9.0), "STATE-003"),
    ("sim_hand", "HandState_", 31, _set(("press_sensor_state", 2, "pressure", 5), 3.0), "STATE-004"),
]


@pytest.mark.parametrize("planted", PLANTED, ids=[p[4] for p in PLANTED])
def test_a_planted_fault_is_found_at_its_frame_by_both_paths(tmp_path, planted):
    name, kind, nth, fault, check = planted
    pkts, frame = _plant(name, kind, nth, fault)
    tr = read_pcap(write(tmp_path / "planted.pcap", pkts))
    lazy, _simple = _reports(tr)
    got = next(c for c in lazy.checks if c.check == check)
    assert got.verdict == "failed" and got.frame == frame, got.to_json()


@settings(max_examples=200, deadline=None)
@given(st_keys=hst.lists(hst.tuples(hst.sampled_from("ab"), hst.integers(-3, 40)), max_size=80))
def test_the_readers_seen_set_is_a_set(st_keys):
    from conformance.capture.pcap import _Seen

    seen, want = _Seen(), set()
    for key in st_keys:
        assert (key in seen) == (key in want)
        seen.add(key)
        want.add(key)
        assert key in seen
    assert all((k in seen) == (k in want) for k in [(w, n) for w in "ab" for n in range(-5, 45)])


# --- the screens (conformance/capture/screens.py): every sample a check fails is flagged -------------

_CMD_KEYS = ("CMD-001", "CMD-002", "CMD-002:status6", "CMD-003", "CMD-004", "CMD-005", "CMD-006", "CMD-007",
             "STATE-002:refused")


def _live_fails(key: str, side: str, msg: dict) -> bool:
    """Whether the check behind ``key`` fails (or, for the status-6 scan, counts) this one command
    alone on ``side``'s command topic: the live function, no screen."""
    from conformance.checks import status6
    from conformance.hand.model import cmd_topic

    if key == "CMD-002:status6":
        return status6.uses_status6(msg.get("motor_cmd", []))
    if key == "STATE-002:refused":  # not a check's verdict: the refusal STATE-002 asks of a command
        from conformance.checks.roles.hand import refused

        return refused(Sample(0.5, cmd_topic(side), msg))
    obs = Observation(plan_for("controller", side), (0.0, 1.0), [Sample(0.5, cmd_topic(side), msg)])
    ctx = CheckContext(profile=load_profile("dex3"), side=side, params=PARAMS)
    v = observation_impl(key)(obs, ctx)
    if key == "CMD-002" and "use status 6" in v.detail:  # the status-6 scan's verdict: its own key
        return False
    return v.verdict != "passed"


def _assert_conservative(payload: bytes) -> None:
    from conformance.capture import screens
    from conformance.hand.model import SIDES

    msg = fastdecode.to_json("HandCmd_", payload)
    for side in SIDES:
        (flags,) = screens.cmd_flags([payload], side, PARAMS)
        for key in _CMD_KEYS:
            if _live_fails(key, side, msg):
                assert flags & screens.BITS[key], (key, side, msg)


def _boundary_cmd():
    """HandCmd_ payloads of the common layout with values at and beside every rule's bounds."""
    from conformance.codec.f32 import f32_from_bits, f32_step, to_f32
    from conformance.hand.model import HAND, limits

    env = PARAMS.get("envelope", {})
    tol = float(env.get("q_tolerance", 0.01))
    special = [0.0, -0.0, float("nan"), float("inf"), float("-inf"), f32_from_bits(0x7F800001),
               f32_step(0.0, True), f32_step(0.0, False)]
    near = {}  # per field: the values at and beside its bounds
    q = []
    for side in ("left", "right"):
        lo, hi = limits(side)
        q += [x + d for x in (*lo, *hi) for d in (-tol, 0.0, tol, -2 * tol, 2 * tol, -0.5 * tol, 0.5 * tol)]
        q += [f32_step(to_f32(x + d), up) for x in (*lo, *hi) for d in (-tol, tol) for up in (True, False)]
    near["q"] = near["dq"] = q
    for name, field, default in (("kp_max", "kp", 5), ("kd_max", "kd", 1), ("tau_max", "tau", 2)):
        b = float(env.get(name, default))
        near[field] = [b, -b, f32_step(b, True), f32_step(b, False), f32_step(-b, True), f32_step(-b, False)]

    def values(field):
        return hst.tuples(hst.just(field), hst.one_of(hst.sampled_from(near.get(field, [0.0]) + special),
                                                      hst.floats(width=32)), hst.integers(0, 255),
                          hst.sampled_from([1, 0xFFFFFFFF]))
    change = hst.tuples(hst.integers(0, HAND.motors - 1),
                        hst.sampled_from(["mode", "q", "dq", "tau", "kp", "kd", "reserve", "top"]).flatmap(values))

    def encode(side, fraction, changes):
        from conformance.checks.observation import hold_command

        msg = hold_command(side, fraction)
        for i, (field, v, byte, word) in changes:
            if field == "mode":
                msg["motor_cmd"][i]["mode"] = byte
            elif field == "reserve":
                msg["motor_cmd"][i]["reserve"] = word
            elif field == "top":
                msg["reserve"][i % 4] = word
            else:
                msg["motor_cmd"][i][field] = jsonmap.float_to_json(v)
        return cdr.encode_hand_cmd(jsonmap.hand_cmd_from_json(msg))
    return hst.builds(encode, hst.sampled_from(["left", "right"]), hst.sampled_from([0.0, 0.5, 1.0]),
                      hst.lists(change, min_size=1, max_size=3))


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(payload=_boundary_cmd())
def test_the_command_screens_flag_every_command_a_check_fails_at_the_bounds(payload):
    _assert_conservative(payload)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cmd=messages(HandCmd_, max_seq=9))
def test_the_command_screens_flag_every_drawn_command_a_check_fails(cmd):
    _assert_conservative(cdr.encode_hand_cmd(cmd))


def test_the_command_screens_flag_every_recorded_command_a_check_fails():
    from conformance.capture import screens

    seen = 0
    for name in EXPECTED:
        for s in read_pcap(fixture(name)).samples[:300]:
            if s.payload and fastdecode.fast_hand_cmd(s.payload) is not None:
                _assert_conservative(s.payload)
                seen += 1
    assert seen > 100
    # and a screen can fail: a command with a NaN q is flagged for CMD-003 only (it fits neither
    # hand's limits, so it cannot be the other hand's command, CMD-007), and as one a hand refuses
    bad = fastdecode.to_json("HandCmd_", next(s.payload for s in read_pcap(fixture("driver_nan_target")).samples
                                              if s.payload and len(s.payload) < 400))
    (flags,) = screens.cmd_flags([cdr.encode_hand_cmd(jsonmap.hand_cmd_from_json(bad))], "left", PARAMS)
    assert {k for k, b in screens.BITS.items() if flags & b} == {"CMD-003", "STATE-002:refused"}


_STATE_KEYS = ("STATE-001", "STATE-003:left", "STATE-003:right", "STATE-004", "STATE-005")


def _assert_states_conservative(payload: bytes) -> None:
    from conformance.capture import screens
    from conformance.hand.model import state_topics

    msg = fastdecode.to_json("HandState_", payload)
    (flags,) = screens.state_flags([payload], PARAMS)
    for key in _STATE_KEYS:
        check, _, side = key.partition(":")
        side = side or "left"
        if check == "STATE-005":  # the states that report a timeout (STATE-005 reads those alone)
            from conformance.checks.roles.hand import _timed_out

            if _timed_out(Sample(0.5, state_topics(side)[0], msg)):
                assert flags & screens.BITS[key], (key, msg)
            continue
        obs = Observation(plan_for("hand", side), (0.0, 1.0), [Sample(0.5, state_topics(side)[0], msg)])
        ctx = CheckContext(profile=load_profile("dex3"), side=side, params=PARAMS)
        if observation_impl(check)(obs, ctx).verdict != "passed":
            assert flags & screens.BITS[key], (key, msg)
    if not flags & screens.BITS["STATE-004"]:  # STATE-004 counts such a state's readings from columns
        from conformance.checks.roles.common import num
        from conformance.hand.model import PressureClass, classify_pressure

        kinds = [classify_pressure(num(v)).kind for p in msg.get("press_sensor_state", []) for v in p["pressure"]]
        assert PressureClass.OUT_OF_SPEC not in kinds, msg
        (_f, _c, _q, readings, no_value), = zip(*screens.state_columns([payload], PARAMS))
        assert (readings, no_value) == (len(kinds), kinds.count(PressureClass.NO_VALUE)), msg


def _boundary_state():
    """HandState_ payloads of the common layout: q at and beside both hands' limits (tolerance
    included), NaN and infinities, every sensor count 0..10."""
    from conformance.codec.f32 import f32_step, to_f32
    from conformance.hand.model import HAND, limits
    from conformance.idl.types import make_hand_state

    tol = float(PARAMS.get("envelope", {}).get("q_tolerance", 0.01))
    near = [float("nan"), float("inf"), float("-inf"), 0.0]
    for side in ("left", "right"):
        lo, hi = limits(side)
        near += [x + d for x in (*lo, *hi) for d in (-tol, 0.0, tol, -0.5 * tol, 0.5 * tol)]
        near += [f32_step(to_f32(x + d), up) for x in (*lo, *hi) for d in (-tol, tol) for up in (True, False)]
    q = hst.one_of(hst.sampled_from(near), hst.floats(-0.25, 0.25, width=32), hst.floats(width=32))

    from conformance.codec.f32 import f32_step

    vmin, none = float(HAND.pressure_valid_min), float(HAND.pressure_no_value)
    raw = hst.one_of(hst.sampled_from([vmin, f32_step(vmin, False), f32_step(vmin, True), none, f32_step(none, True),
                                       3.0, 0.0, float("nan"), float("inf"), float("-inf"), 1e30]),
                     hst.floats(width=32))

    def encode(side, fraction, changes, sensors, readings, modes):
        lo, hi = limits(side)
        qs = [lo[i] + fraction * (hi[i] - lo[i]) for i in range(HAND.motors)]
        for i, v in changes:
            qs[i] = v
        msg = jsonmap.hand_state_to_json(make_hand_state(q=qs, press_sensors=sensors))
        for p in msg["press_sensor_state"]:  # valid readings, then a few at and beside the rule's values
            p["pressure"] = [vmin] * len(p["pressure"])
        for j, n, v in readings:
            if msg["press_sensor_state"]:
                sensor = msg["press_sensor_state"][j % len(msg["press_sensor_state"])]
                sensor["pressure"][n % len(sensor["pressure"])] = jsonmap.float_to_json(v)
        from conformance.codec.mode import RisMode

        for i, byte in modes:  # the timeout bit from motor i on (every motor's: STATE-005), or one mode byte
            if byte is not None:
                msg["motor_state"][i]["mode"] = byte
                continue
            for m in msg["motor_state"][i:]:
                r = RisMode.from_byte(m["mode"])
                m["mode"] = RisMode(r.motor_id, r.status, 1).byte
        return cdr.encode_hand_state(jsonmap.hand_state_from_json(msg))
    return hst.builds(encode, hst.sampled_from(["left", "right"]), hst.sampled_from([0.0, 0.5, 1.0]),
                      hst.lists(hst.tuples(hst.integers(0, HAND.motors - 1), q), max_size=2), hst.integers(0, 10),
                      hst.lists(hst.tuples(hst.integers(0, 9), hst.integers(0, 11), raw), max_size=2),
                      hst.lists(hst.tuples(hst.integers(0, HAND.motors - 1),
                                           hst.one_of(hst.none(), hst.integers(0, 255))), max_size=2))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(payload=_boundary_state())
def test_the_state_screens_flag_every_state_a_check_fails_at_the_bounds(payload):
    _assert_states_conservative(payload)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(state=messages(HandState_, max_seq=9))
def test_the_state_screens_flag_every_drawn_state_a_check_fails(state):
    _assert_states_conservative(cdr.encode_hand_state(state))


def test_the_state_screens_flag_every_recorded_state_a_check_fails():
    seen = 0
    for name in EXPECTED:
        for s in read_pcap(fixture(name)).samples[:300]:
            if s.payload and fastdecode.fast_hand_state(s.payload) is not None:
                _assert_states_conservative(s.payload)
                seen += 1
    assert seen > 100


def test_the_screens_give_the_same_flags_read_in_chunks(monkeypatch):
    from conformance.capture import screens

    for name, kind in (("c_controller", "HandCmd_"), ("sim_hand", "HandState_"), ("hand_pressure_scaled", "HandState_")):
        payloads = [s.payload for s in read_pcap(fixture(name)).samples
                    if s.payload and "malformed" not in fastdecode.to_json(kind, s.payload)]
        def flags(payloads=payloads, kind=kind):
            return (screens.cmd_flags(payloads, "left", PARAMS) if kind == "HandCmd_"
                    else screens.state_flags(payloads, PARAMS))
        whole = flags()
        monkeypatch.setattr(screens, "CHUNK", 7)
        assert flags() == whole and len(whole) == len(payloads) > 20
        monkeypatch.setattr(screens, "CHUNK", 65536)
