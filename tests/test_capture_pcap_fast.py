"""The pcap reader's fast path (``conformance.capture.pcap_fast``) gives the same Traffic as the
general path (dpkt and ``rtps.parse_message`` for every packet, ``read_pcap(_general=True)``): on
every recorded capture, on the benchmark's generated traffic, in every record format (pcap in both
byte orders, micro- and nanosecond; pcapng with its options and other blocks) and link type the
fast path reads, at window and block boundaries, on Hypothesis-drawn packets around the common
shape, and on bit-flipped and truncated files. Planted faults (a wrong payload offset, a shape
test that lets inline QoS through) are shown to be caught.
"""

from __future__ import annotations

import dataclasses
import gzip
import os
import struct
from pathlib import Path

import dpkt
import pytest
from conftest import bench_script
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hst

from conformance.capture import pcap, pcap_fast
from conformance.capture.pcap import read_pcap

ROOT = Path(__file__).resolve().parents[1]
CAPTURES = sorted((ROOT / "fixtures" / "captures").glob("*.pcap.gz"))


BENCH = bench_script("capture")  # its traffic generator


def outcome(path: Path, general: bool):
    """The Traffic of a read, or the exception it raised (type and text)."""
    try:
        return read_pcap(path, _general=general)
    except Exception as exc:  # noqa: BLE001 - compared between the two paths
        return (type(exc).__name__, str(exc))


def assert_same(path: Path) -> object:
    """The general path's Traffic equals the fast path's, with runs of common records taken with
    numpy and one at a time (whatever their length)."""
    general = outcome(path, True)
    short = pcap._SHORT_RUN
    try:
        pcap._SHORT_RUN = 10**9
        one_by_one = outcome(path, False)
        pcap._SHORT_RUN = 1
        fast = outcome(path, False)
    finally:
        pcap._SHORT_RUN = short
    for got in (one_by_one, fast):
        _same(got, general)
    return fast


def _same(fast, general) -> None:
    if isinstance(general, tuple) or isinstance(fast, tuple):
        assert fast == general
        return
    for f in dataclasses.fields(general):
        assert getattr(fast, f.name) == getattr(general, f.name), f.name
    assert dict(fast.counts) == dict(general.counts)  # no zero-valued counts on one side only
    assert [type(s.payload) for s in fast.samples] == [type(s.payload) for s in general.samples]
    assert [e.extra for _, e in fast.endpoints] == [e.extra for _, e in general.endpoints]


@pytest.fixture
def fast_records(monkeypatch):
    """How many records the reads took on the fast path (a spy on pcap._fast_run and _short_run;
    assert_same reads twice on it)."""
    got = [0]
    for name in ("_fast_run", "_short_run"):
        real = getattr(pcap, name)

        def spy(st, buf, w, base, a, b, real=real):
            got[0] += b - a
            return real(st, buf, w, base, a, b)

        monkeypatch.setattr(pcap, name, spy)
    return got


def _records(path: Path) -> list[tuple[float, bytes]]:
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rb") as fh:
        return [(float(ts), bytes(buf)) for ts, buf in dpkt.pcap.Reader(fh)]


def _write(path: Path, recs: list[tuple[int, int, bytes]], *, linktype: int = 1, little: bool = True,
           nano: bool = False, gz: bool = False) -> Path:
    """A classic pcap file of (sec, usec or nsec, packet) records, headers in either byte order."""
    e = "<" if little else ">"
    magic = 0xA1B23C4D if nano else 0xA1B2C3D4
    out = [struct.pack(e + "IHHiIII", magic, 2, 4, 0, 0, 262144, linktype)]
    for sec, frac, pkt in recs:
        out.append(struct.pack(e + "IIII", sec, frac, len(pkt), len(pkt)) + pkt)
    data = b"".join(out)
    path.write_bytes(gzip.compress(data, compresslevel=1) if gz else data)
    return path


def _as_recs(pkts: list[tuple[float, bytes]]) -> list[tuple[int, int, bytes]]:
    return [(int(ts), round((ts - int(ts)) * 1e6) % 1_000_000, buf) for ts, buf in pkts]


@pytest.fixture(scope="module")
def bench_capture(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("bench") / "two-hands.pcap"
    BENCH.generate(str(path), 0.4, 500, 1000)  # 600 samples, 4 SEDP announcements
    return path


# ---------------------------------------------------------------------------------- real traffic
@pytest.mark.parametrize("path", CAPTURES, ids=[p.name for p in CAPTURES])
def test_every_recorded_capture_reads_the_same_both_ways(path, fast_records):
    tr = assert_same(path)
    plain = sum(s.fragments == 1 for s in tr.samples)  # DATA_FRAG samples take the general path
    assert fast_records[0] >= 2 * 0.9 * plain and (plain or "c_hand_wrong_idl" in path.name), (fast_records, plain)


@pytest.mark.parametrize("short_run", [1, 10**9])
def test_repeated_payloads_share_one_copy_on_the_fast_path_too(monkeypatch, short_run):
    monkeypatch.setattr(pcap, "_SHORT_RUN", short_run)
    for path in CAPTURES:
        tr = read_pcap(path)
        values = {s.payload for s in tr.samples}
        assert len({id(s.payload) for s in tr.samples}) == len(values), path.name
    assert len(values) < len(tr.samples) / 1.5  # sim_hand: a hand at rest repeats its bytes


def test_the_benchmark_capture_reads_the_same_and_every_sample_takes_the_fast_path(bench_capture, fast_records):
    tr = assert_same(bench_capture)
    assert len(tr.samples) == 600 and len(tr.endpoints) == 4
    assert fast_records[0] == 2 * 600


@pytest.mark.parametrize("window, block", [(1, 1 << 24), (700, 1 << 24), (3000, 97), (1 << 22, 1000), (1 << 22, 5)])
@pytest.mark.parametrize("gz", [False, True])
def test_window_and_block_boundaries_do_not_matter(tmp_path, bench_capture, monkeypatch, window, block, gz):
    path = _write(tmp_path / "b.pcap", _as_recs(_records(bench_capture))[:150], gz=gz)
    path = path.rename(path.with_suffix(".pcap.gz")) if gz else path  # the name is not what decides
    monkeypatch.setattr(pcap, "_WINDOW", window)
    monkeypatch.setattr(pcap, "_BLOCK", block)
    assert len(assert_same(path).samples) == 146


LINKS = {  # link type -> the link header put before the fixtures' IPv4 packets
    1: lambda ip: b"\x00" * 12 + b"\x08\x00" + ip,
    113: lambda ip: b"\x00\x04\x00\x01\x00\x06" + b"\x00" * 8 + b"\x08\x00" + ip,
    276: lambda ip: b"\x08\x00\x00\x00\x00\x00\x00\x01\x00\x01\x04\x06" + b"\x00" * 8 + ip,
    0: lambda ip: struct.pack("<I", 2) + ip,
    108: lambda ip: struct.pack(">I", 2) + ip,
    101: lambda ip: ip,
    228: lambda ip: ip,
}


@pytest.mark.parametrize("linktype", sorted(LINKS))
@pytest.mark.parametrize("little, nano", [(True, False), (False, False), (True, True), (False, True)])
def test_every_link_type_and_record_format_reads_the_same(tmp_path, linktype, little, nano, fast_records):
    pkts = _records(CAPTURES[-1])[:400]
    recs = [(int(ts), (round((ts % 1) * 1e9) + 7 if nano else round((ts % 1) * 1e6)), LINKS[linktype](buf[14:]))
            for ts, buf in pkts]
    tr = assert_same(_write(tmp_path / "l.pcap", recs, linktype=linktype, little=little, nano=nano))
    assert tr.samples and fast_records[0] > len(tr.samples)  # more than half, twice


def test_null_in_big_endian_host_order_and_a_wrong_family_read_the_same(tmp_path):
    pkts = _records(CAPTURES[-1])[:120]
    recs = [(int(ts), k, (b"\x00\x00\x00\x02", b"\x02\x00\x00\x00", b"\x00\x00\x00\x18", b"\x02\x00\x00\x01")[k % 4]
             + buf[14:]) for k, (ts, buf) in enumerate(pkts)]
    tr = assert_same(_write(tmp_path / "n.pcap", recs, linktype=0))
    assert tr.counts["frames_not_ipv4"] == 60


# ----------------------------------------------------------------- packets around the common shape
def _ip_udp(payload: bytes, *, vhl: int = 0x45, frag: int = 0x4000, proto: int = 17, len_delta: int = 0,
            trailer: bytes = b"") -> bytes:
    opts = b"\x01" * (4 * ((vhl & 0x0F) - 5)) if (vhl & 0x0F) >= 5 else b""
    udp = struct.pack(">HHHH", 7400, 7401, 8 + len(payload), 0) + payload
    total = 20 + len(opts) + len(udp) + len_delta
    return struct.pack(">BBHHHBBH4s4s", vhl, 0, max(0, min(total, 0xFFFF)), 1, frag, 64, proto, 0,
                       b"\x7f\x00\x00\x01", b"\x7f\x00\x00\x01") + opts + udp + trailer


PREFIXES = [bytes([1, 16, 0xAA, k]) + b"\x00" * 8 for k in range(3)]
WRITERS = [0x00000103, 0x00000203, 0x000003C2, 0x000100C2, 0x000004C2, 0x000001C3]


def _pick(draw, common, *others):
    """Mostly the common shape (nine times in ten), else one of the others."""
    return common if draw(hst.integers(0, 9)) else draw(hst.sampled_from(others))


@hst.composite
def rtps_message(draw) -> bytes:
    """An RTPS message of the common shape (INFO_TS, DATA, maybe a HEARTBEAT) with, now and then,
    one part or another changed to what the general path also reads."""
    prefix = draw(hst.sampled_from(PREFIXES))
    out = b"RTPS\x02\x01\x01\x10" + prefix
    if _pick(draw, True, False):
        flags = _pick(draw, 0x01, 0x03, 0x00, 0x05)
        ln = _pick(draw, 8, 0, 4, 12)
        e = "<" if flags & 1 else ">"
        out += struct.pack(e + "BBH", 0x09, flags, ln) + struct.pack(e + "iI", 1_765_000_000, 123) + b"\x00" * max(0, ln - 8)
    kinds = [_pick(draw, "data", "hb", "frag", "gap", "junk")]
    kinds += [_pick(draw, "hb", "data", "frag", "gap", "junk")] if draw(hst.booleans()) else []
    for kind in kinds:
        if kind == "data":
            flags = _pick(draw, 0x05, 0x07, 0x09, 0x04, 0x01, 0x0D, 0x15, 0x06)
            e = "<" if flags & 1 else ">"
            to_qos = _pick(draw, 16, 12, 20, 0)
            payload = draw(hst.sampled_from([b"\x00\x01\x00\x00" + bytes(16), b"\x00\x01\x00\x00abcd", b"",
                                             b"\x00\x01\x00\x00" + bytes(range(40))]))
            qos = struct.pack(e + "HHI", 0x0071, 4, 0x01000000) + struct.pack(e + "HH", 1, 0) if flags & 2 else b""
            sn = draw(hst.integers(-1, 6))
            writer = draw(hst.sampled_from(WRITERS[:2] * 3 + WRITERS))
            body = struct.pack(e + "HH", 0, to_qos) + struct.pack(">II", 0, writer) + \
                struct.pack(e + "iI", sn >> 32 if sn >= 0 else -1, sn & 0xFFFFFFFF) + b"\x00" * max(0, to_qos - 16)
            body = body[:4 + to_qos] + qos + payload
            ln = _pick(draw, "exact", "zero", "short", "long", "tiny")
            length = {"exact": len(body), "zero": 0, "short": max(0, len(body) - 3), "long": len(body) + 4,
                      "tiny": 19}[ln]
            out += struct.pack(e + "BBH", 0x15, flags, length & 0xFFFF) + body
        elif kind == "hb":
            flags = _pick(draw, 0x03, 0x01, 0x02)
            e = "<" if flags & 1 else ">"
            ln = _pick(draw, 28, 0, 24, 40)
            out += struct.pack(e + "BBH", 0x07, flags, ln) + struct.pack(">II", 0, 0x103) + bytes(20)
        elif kind == "frag":
            sn = draw(hst.integers(1, 4))
            first = draw(hst.integers(1, 2))
            piece = bytes([first]) * 8
            body = struct.pack("<HH", 0, 28) + struct.pack(">II", 0, 0x103) + \
                struct.pack("<iIIHHI", 0, sn, first, 1, 8, 16) + piece
            out += struct.pack("<BBH", 0x16, 0x05, len(body)) + body
        elif kind == "gap":
            body = struct.pack(">II", 0, 0x103) + struct.pack("<iIiII", 0, 1, 0, 3, 0)
            out += struct.pack("<BBH", 0x08, 0x01, len(body)) + body
        else:
            out += draw(hst.binary(min_size=0, max_size=12))
    return out


@hst.composite
def packet(draw) -> bytes:
    payload = draw(rtps_message())
    shape = _pick(draw, "plain", "options", "fragment", "more", "tcp", "longer", "shorter", "trailer", "cut",
                  "not-rtps", "ipv6", "len0", "df-clear", "reserved")
    if shape == "not-rtps":
        payload = b"RTPX" + payload[4:]
    kw = {"options": {"vhl": 0x46}, "fragment": {"frag": 0x0001}, "more": {"frag": 0x2000}, "tcp": {"proto": 6},
          "longer": {"len_delta": 5}, "shorter": {"len_delta": -3}, "trailer": {"trailer": b"\x00" * 6},
          "ipv6": {"vhl": 0x65}, "df-clear": {"frag": 0}, "reserved": {"frag": 0x8000}}.get(shape, {})
    ip = _ip_udp(payload, **kw)
    if shape == "cut":
        ip = ip[:draw(hst.integers(0, len(ip)))]
    if shape == "len0":
        ip = ip[:2] + b"\x00\x00" + ip[4:]
    return b"\x00" * 12 + b"\x08\x00" + ip


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(pkts=hst.lists(packet(), min_size=1, max_size=25), gz=hst.booleans(), ng=hst.booleans())
def test_drawn_packets_read_the_same_both_ways(tmp_path, pkts, gz, ng):
    if ng:
        path = _write_ng(tmp_path / "d.pcapng", [(1_765_000_000_000_000 + 10 * k, p) for k, p in enumerate(pkts)],
                         gz=gz, extras=len(pkts) % 2 == 1)
    else:
        path = _write(tmp_path / "d.pcap", [(1_765_000_000, 10 * k, p) for k, p in enumerate(pkts)], gz=gz)
    assert_same(path)


# ------------------------------------------------------------------------- damaged and cut files
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=hst.data())
def test_a_bit_flipped_anywhere_or_a_file_cut_anywhere_reads_the_same(tmp_path, bench_capture, data):
    raw = bytearray(_write(tmp_path / "src.pcap", _as_recs(_records(bench_capture))[:40]).read_bytes())
    for _ in range(data.draw(hst.integers(1, 3))):
        if data.draw(hst.booleans()):  # most flips land in the headers, where the shape is decided
            rec = data.draw(hst.integers(0, 39))
            at = 24 + rec * (16 + 42 + 56 + 220) + data.draw(hst.integers(0, 16 + 42 + 60))
            at = min(at, len(raw) - 1)
        else:
            at = data.draw(hst.integers(0, len(raw) - 1))
        raw[at] ^= 1 << data.draw(hst.integers(0, 7))
    if data.draw(hst.booleans()):
        raw = raw[:data.draw(hst.integers(0, len(raw)))]
    gz = data.draw(hst.booleans())
    path = tmp_path / "flipped.pcap"
    path.write_bytes(gzip.compress(bytes(raw), compresslevel=1) if gz else bytes(raw))
    assert_same(path)


@pytest.mark.parametrize("cut", [1, 7, 15, 16, 17, 100, 300])
def test_a_file_cut_inside_its_last_record_reads_the_same(tmp_path, bench_capture, cut):
    raw = bench_capture.read_bytes()
    path = tmp_path / "cut.pcap"
    path.write_bytes(raw[:-cut])
    tr = assert_same(path)
    assert tr.counts["frames"] >= 600


def test_a_record_claiming_more_than_the_file_holds_reads_the_same(tmp_path, bench_capture, monkeypatch):
    recs = _as_recs(_records(bench_capture))[:50]
    raw = bytearray(_write(tmp_path / "src.pcap", recs).read_bytes())
    at = 24 + 20 * (16 + len(recs[0][2]))
    struct.pack_into("<I", raw, at + 8, 0x7FFFFFF0)  # record 21 claims 2 GB
    for gz in (False, True):
        path = tmp_path / f"big{gz}.pcap"
        path.write_bytes(gzip.compress(bytes(raw)) if gz else bytes(raw))
        monkeypatch.setattr(pcap, "_BLOCK", 4096)
        assert_same(path)


# ------------------------------------------------------------------------ the tests can fail
def test_a_planted_wrong_payload_offset_is_caught(tmp_path, bench_capture, monkeypatch):
    monkeypatch.setattr(pcap_fast, "PAYLOAD_AT", pcap_fast.PAYLOAD_AT - 4)
    with pytest.raises(AssertionError):
        assert_same(bench_capture)


def test_a_planted_wrong_shape_test_is_caught(tmp_path, monkeypatch):
    # the fast path taking DATA with inline QoS (flags 0x07) as if it had none: caught by the drawn packets
    real = pcap_fast.Window.__init__

    def lax(self, arr, offs, fmt, linktype):
        real(self, arr, offs, fmt, linktype)
        flags = arr[self.offs + 16 + 14 + 28 + pcap_fast.DATA_AT + 1]
        self.fast |= (flags == 0x07) & (arr[self.offs + 16 + 14 + 28] == ord("R"))

    monkeypatch.setattr(pcap_fast.Window, "__init__", lax)
    e = "<"
    qos = struct.pack(e + "HHI", 0x0071, 4, 0x01000000) + struct.pack(e + "HH", 1, 0)
    body = struct.pack(e + "HH", 0, 16) + struct.pack(">II", 0, 0x103) + struct.pack(e + "iI", 0, 1) + qos + b"\x00\x01\x00\x00ab"
    msg = b"RTPS\x02\x01\x01\x10" + PREFIXES[0] + struct.pack("<BBHiI", 9, 1, 8, 0, 0) + \
        struct.pack("<BBH", 0x15, 0x07, len(body)) + body
    path = _write(tmp_path / "q.pcap", [(1, 0, b"\x00" * 12 + b"\x08\x00" + _ip_udp(msg))])
    with pytest.raises(AssertionError):
        assert_same(path)


def _common(sn: int, payload: bytes, heartbeat: bool) -> bytes:
    body = struct.pack("<HH", 0, 16) + struct.pack(">II", 0, 0x103) + struct.pack("<iI", 0, sn) + payload
    msg = b"RTPS\x02\x01\x01\x10" + PREFIXES[0] + struct.pack("<BBHiI", 9, 1, 8, 0, 0) + \
        struct.pack("<BBH", 0x15, 0x05, len(body)) + body
    if heartbeat:
        msg += struct.pack("<BBH", 0x07, 0x03, 28) + bytes(28)
    return b"\x00" * 12 + b"\x08\x00" + _ip_udp(msg)


@pytest.mark.parametrize("size", range(10))
@pytest.mark.parametrize("heartbeat", [False, True])
@pytest.mark.parametrize("gz", [False, True])
def test_a_short_payload_in_the_last_record_of_a_file_or_block_reads_the_same(tmp_path, monkeypatch, fast_records,
                                                                                size, heartbeat, gz):
    pkts = [_common(k + 1, bytes(range(k, k + size)), heartbeat) for k in range(30)]
    path = _write(tmp_path / "s.pcap", [(1, k, p) for k, p in enumerate(pkts)], gz=gz)
    for block in (1 << 24, 16 + len(pkts[0]) + 3, 2 * (16 + len(pkts[0]))):  # blocks end inside or after a record
        monkeypatch.setattr(pcap, "_BLOCK", block)
        fast_records[0] = 0
        tr = assert_same(path)
        assert [s.payload for s in tr.samples] == [bytes(range(k, k + size)) for k in range(30)]
        assert fast_records[0] == 2 * 30 or gz and block < 16 + len(pkts[0]) + 16


def test_sequence_numbers_at_the_extremes_read_the_same(tmp_path):
    def common(hi: int, lo: int) -> bytes:
        body = struct.pack("<HH", 0, 16) + struct.pack(">II", 0, 0x103) + struct.pack("<II", hi, lo) + b"\x00\x01\x00\x00ab"
        msg = b"RTPS\x02\x01\x01\x10" + PREFIXES[0] + struct.pack("<BBHiI", 9, 1, 8, 0, 0) + \
            struct.pack("<BBH", 0x15, 0x05, len(body)) + body
        return b"\x00" * 12 + b"\x08\x00" + _ip_udp(msg)

    # 2**63 - 1 then -2**63: one apart in int64 arithmetic, not in the sequence numbers
    words = [(0x7FFFFFFF, 0xFFFFFFFE), (0x7FFFFFFF, 0xFFFFFFFF), (0x80000000, 0), (0x80000000, 1),
             (0x7FFFFFFF, 0xFFFFFFFF), (0x80000000, 0), (0, 1), (0xFFFFFFFF, 0xFFFFFFFF), (0, 0), (0, 1)]
    pkts = [common(hi, lo) for hi, lo in words] * 4
    tr = assert_same(_write(tmp_path / "x.pcap", [(1, k, p) for k, p in enumerate(pkts)]))
    assert tr.counts["data_repeated"] == len(pkts) - 7
    # a run of exactly those four, then (after a heartbeat-only message) the same four again: repeats
    heartbeat = b"\x00" * 12 + b"\x08\x00" + _ip_udp(b"RTPS\x02\x01\x01\x10" + PREFIXES[0] +
                                                    struct.pack("<BBH", 7, 3, 28) + bytes(28))
    pkts = [common(hi, lo) for hi, lo in words[:4]] + [heartbeat] + [common(hi, lo) for hi, lo in words[:4]]
    tr = assert_same(_write(tmp_path / "y.pcap", [(1, k, p) for k, p in enumerate(pkts)]))
    assert tr.counts["data_repeated"] == 4


# ------------------------------------------------------------------------------------------ pcapng
def _block(kind: int, body: bytes, e: str) -> bytes:
    body += b"\x00" * (-len(body) % 4)
    return struct.pack(e + "II", kind, 12 + len(body)) + body + struct.pack(e + "I", 12 + len(body))


def _option(code: int, value: bytes, e: str) -> bytes:
    return struct.pack(e + "HH", code, len(value)) + value + b"\x00" * (-len(value) % 4)


def _write_ng(path: Path, pkts: list[tuple[int, bytes]], *, little: bool = True, tsresol: int | None = None,
              tsoffset: int | None = None, extras: bool = False, epb_options: bool = False, gz: bool = False,
              linktype: int = 1) -> Path:
    """A pcapng file as dumpcap writes one (SHB, IDB, EPBs), with what else the format allows: an
    IDB with if_tsresol and if_tsoffset, EPB options, other blocks between the packets (a name
    resolution block, interface statistics, a second IDB), obsolete Packet blocks."""
    e = "<" if little else ">"
    out = [_block(0x0A0D0D0A, struct.pack(e + "IHHq", 0x1A2B3C4D, 1, 0, -1) + _option(0, b"", e), e)]
    opts = b""
    if tsresol is not None:
        opts += _option(9, bytes([tsresol]), e)
    if tsoffset is not None:
        opts += _option(14, struct.pack(e + "q", tsoffset), e)
    out.append(_block(1, struct.pack(e + "HHI", linktype, 0, 262144) + (opts + _option(0, b"", e) if opts else b""), e))
    for k, (ticks, pkt) in enumerate(pkts):
        if extras and k % 5 == 1:
            out.append(_block(4, _option(0, b"", e), e))  # name resolution, empty
        if extras and k % 7 == 3:
            out.append(_block(5, struct.pack(e + "III", 0, ticks >> 32, ticks & 0xFFFFFFFF), e))  # statistics
        if extras and k == 9:
            out.append(_block(1, struct.pack(e + "HHI", 101, 0, 65535), e))  # a second interface: dpkt ignores it
        hdr = struct.pack(e + "IIIII", 0, ticks >> 32, ticks & 0xFFFFFFFF, len(pkt), len(pkt))
        if extras and k % 11 == 4:
            out.append(_block(2, struct.pack(e + "HHIIII", 0, 0, ticks >> 32, ticks & 0xFFFFFFFF, len(pkt), len(pkt)) +
                              pkt + b"\x00" * (-len(pkt) % 4), e))
            continue
        body = hdr + pkt + b"\x00" * (-len(pkt) % 4)
        if epb_options and k % 3 == 0:
            body += _option(1, b"a comment", e) + _option(0, b"", e)
        out.append(_block(6, body, e))
    data = b"".join(out)
    path.write_bytes(gzip.compress(data, compresslevel=1) if gz else data)
    return path


@pytest.mark.parametrize("little", [True, False])
@pytest.mark.parametrize("tsresol, tsoffset", [(None, None), (9, None), (6, 1_765_000_000), (0x80 | 20, -3)])
@pytest.mark.parametrize("extras, epb_options", [(False, False), (True, True)])
def test_pcapng_reads_the_same_both_ways(tmp_path, fast_records, little, tsresol, tsoffset, extras, epb_options):
    scale = {None: 10**6, 9: 10**9, 6: 10**6, 0x80 | 20: 2**20}[tsresol]
    pkts = [(round((ts - (tsoffset or 0)) * scale) + k % 3, buf) for k, (ts, buf) in enumerate(_records(CAPTURES[-1])[:400])]
    tr = assert_same(_write_ng(tmp_path / "x.pcapng", pkts, little=little, tsresol=tsresol, tsoffset=tsoffset,
                               extras=extras, epb_options=epb_options))
    assert tr.samples and fast_records[0] > len(tr.samples) * (1.2 if epb_options else 1.6)


@pytest.mark.parametrize("window, block", [(1, 1 << 24), (3000, 1000), (1 << 22, 1 << 24)])
@pytest.mark.parametrize("gz", [False, True])
def test_pcapng_window_and_block_boundaries_do_not_matter(tmp_path, bench_capture, monkeypatch, window, block, gz):
    pkts = [(round(ts * 1e6), buf) for ts, buf in _records(bench_capture)[:150]]
    monkeypatch.setattr(pcap, "_WINDOW", window)
    monkeypatch.setattr(pcap, "_BLOCK", block)
    assert len(assert_same(_write_ng(tmp_path / "b.pcapng", pkts, extras=True, gz=gz)).samples) >= 140


def test_the_benchmark_capture_as_pcapng_takes_the_fast_path(tmp_path, bench_capture, fast_records):
    pkts = [(round(ts * 1e6), buf) for ts, buf in _records(bench_capture)]
    tr = assert_same(_write_ng(tmp_path / "b.pcapng", pkts))
    assert len(tr.samples) == 600 and fast_records[0] == 2 * 600


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=hst.data())
def test_a_pcapng_file_bit_flipped_or_cut_anywhere_reads_the_same(tmp_path, bench_capture, data):
    pkts = [(round(ts * 1e6), buf) for ts, buf in _records(bench_capture)[:30]]
    raw = bytearray(_write_ng(tmp_path / "src.pcapng", pkts, extras=True, epb_options=True).read_bytes())
    for _ in range(data.draw(hst.integers(1, 3))):
        at = data.draw(hst.integers(0, len(raw) - 1))
        if data.draw(hst.booleans()):  # a block header or length, mostly
            starts = [m for m in range(0, len(raw) - 8, 4) if raw[m:m + 4] in (b"\x06\x00\x00\x00", b"\x02\x00\x00\x00")]
            at = min(data.draw(hst.sampled_from(starts)) + data.draw(hst.integers(0, 100)), len(raw) - 1)
        raw[at] ^= 1 << data.draw(hst.integers(0, 7))
    if data.draw(hst.booleans()):
        raw = raw[:data.draw(hst.integers(0, len(raw)))]
    path = tmp_path / "flipped.pcapng"
    path.write_bytes(gzip.compress(bytes(raw), compresslevel=1) if data.draw(hst.booleans()) else bytes(raw))
    assert_same(path)


@pytest.mark.parametrize("length", [0, 4, 7, 8, 11])
@pytest.mark.parametrize("gz, block", [(False, 1 << 24), (True, 1 << 24), (True, 700)])
def test_a_pcapng_block_length_under_12_reads_the_same(tmp_path, bench_capture, monkeypatch, length, gz, block):
    # dpkt reads length - 8 more bytes: a negative count reads the rest of the file (-1) or is refused
    pkts = [(round(ts * 1e6), buf) for ts, buf in _records(bench_capture)[:40]]
    raw = bytearray(_write_ng(tmp_path / "src.pcapng", pkts).read_bytes())
    starts = [m for m in range(0, len(raw) - 8, 4) if raw[m:m + 4] == b"\x06\x00\x00\x00"]
    struct.pack_into("<I", raw, starts[20] + 4, length)
    path = tmp_path / "odd.pcapng"
    path.write_bytes(gzip.compress(bytes(raw)) if gz else bytes(raw))
    monkeypatch.setattr(pcap, "_BLOCK", block)
    tr = assert_same(path)
    assert tr.counts["frames"] >= 20


def test_a_file_that_shrinks_while_it_is_read_is_reported_not_a_crash(tmp_path, bench_capture, monkeypatch):
    """Another program rewrites the capture while it is validated: the reader reads a file cut
    short, as it reads any cut file (the general path's Traffic of what is left), never a signal. A memory mapping of the
    file would die with SIGBUS on the pages past the new end, so the reader must not map it."""
    import mmap

    def refuse(*_a, **_k):
        raise AssertionError("read_pcap mapped the file: a file that shrinks would kill it with SIGBUS")

    monkeypatch.setattr(mmap, "mmap", refuse)
    monkeypatch.setattr(pcap, "_BLOCK", 4096)  # several reads of the file
    path = tmp_path / "shrinking.pcap"
    whole = bench_capture.read_bytes()
    path.write_bytes(whole)
    opened = pcap._open_file

    class Shrinking:
        """The file, cut to a third of its length (plus 7 bytes, inside a record) after its third read."""

        def __init__(self, fh):
            self.fh, self.reads = fh, 0

        def read(self, n=-1):
            self.reads += 1
            if self.reads == 3:
                os.truncate(path, len(whole) // 3 + 7)
            return self.fh.read(n)

        def __getattr__(self, name):
            return getattr(self.fh, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

    monkeypatch.setattr(pcap, "_open_file", lambda p: Shrinking(opened(p)))
    tr = read_pcap(path)
    assert 0 < tr.counts["frames"] < 600
    cut = tmp_path / "cut.pcap"  # what the reader saw: the file as it is now, read by the general path
    cut.write_bytes(path.read_bytes())
    expected = read_pcap(cut, _general=True)
    expected.path = tr.path
    _same(tr, expected)
