"""RTPS traffic out of a pcap or pcapng file (``capture validate FILE.pcap[ng]``).

The file formats and the link, IPv4 and UDP layers are dpkt's (``dpkt.pcap.UniversalReader``
tells pcap from pcapng; ``dpkt.ethernet``, ``dpkt.sll``, ``dpkt.sll2``, ``dpkt.loopback``,
``dpkt.ip``, ``dpkt.udp``); RTPS is ``conformance.capture.rtps`` (pure). This module reads the file
(its only I/O), reassembles IPv4 fragments (dpkt does not) and DATA_FRAG samples, drops the
repeats a reliable writer sends (one sample per writer GUID and sequence number, the first frame
it came in), and returns a :class:`Traffic`: what ``conformance.capture.pcap_validate`` judges.

Speed: dpkt opens the file (its header, a pcapng file's first interface) and reads every packet
outside the common shape of an application sample; the packets of that shape (most of an hour of
two hands) are found and taken by ``conformance.capture.pcap_fast`` with numpy over many records
at once, proved to give what dpkt and ``rtps`` give (tests/test_capture_pcap_fast.py).

Link types read: Ethernet (what ``tcpdump -i lo`` and ``-i eth0`` write on Linux), Linux cooked
SLL and SLL2 (``tcpdump -i any``), BSD loopback/null, raw IPv4. IPv6 and other link types are
counted and skipped, and said so in the report. Frame numbers are 1-based, as Wireshark numbers
them, so ``frame.number == N`` opens the frame a finding names.
"""

from __future__ import annotations

import struct
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from conformance.capture import rtps

# Link-layer header types (tcpdump.org/linktypes.html) this reader knows.
LINKTYPE_NULL, LINKTYPE_ETHERNET, LINKTYPE_RAW, LINKTYPE_LOOP = 0, 1, 101, 108
LINKTYPE_LINUX_SLL, LINKTYPE_IPV4, LINKTYPE_LINUX_SLL2 = 113, 228, 276
LINK_NAMES = {LINKTYPE_NULL: "null/loopback", LINKTYPE_ETHERNET: "ethernet", LINKTYPE_RAW: "raw-ip",
              LINKTYPE_LOOP: "openbsd-loopback", LINKTYPE_LINUX_SLL: "linux-sll", LINKTYPE_IPV4: "raw-ipv4",
              LINKTYPE_LINUX_SLL2: "linux-sll2", 12: "raw-ip", 14: "raw-ip"}


class PcapFormatError(ValueError):
    """Not a pcap/pcapng file dpkt can read, or a link type this reader does not know."""


@dataclass(slots=True)
class RtpsSample:
    """One sample of an application writer: the frame it first arrived in (1-based), the capture
    timestamp (s), the writer's sequence number and its serialized payload (CDR with header)."""

    frame: int
    t: float
    writer: str
    sn: int
    payload: bytes | None
    fragments: int = 1


@dataclass
class Traffic:
    """Everything :func:`read_pcap` found (see the module doc)."""

    path: str = ""
    link_types: set[str] = field(default_factory=set)
    counts: Counter[str] = field(default_factory=Counter)
    endpoints: list[tuple[int, rtps.Endpoint]] = field(default_factory=list)  # (frame, endpoint) in order
    samples: list[RtpsSample] = field(default_factory=list)  # application samples, in capture order
    gaps: dict[str, list[rtps.Gap]] = field(default_factory=dict)  # writer -> its GAPs (irrelevant sns)
    malformed: list[tuple[int, str]] = field(default_factory=list)  # (frame, reason)
    incomplete: list[tuple[str, int, int, int]] = field(default_factory=list)  # DATA_FRAG never completed
    first_t: float | None = None
    last_t: float | None = None


def _ipv4_of(linktype: int, buf: bytes):  # -> dpkt.ip.IP | None | str (a reason it is skipped)
    import dpkt

    if linktype == LINKTYPE_ETHERNET:
        eth = dpkt.ethernet.Ethernet(buf)
        return eth.data if isinstance(eth.data, dpkt.ip.IP) else "not IPv4"
    if linktype == LINKTYPE_LINUX_SLL:
        sll = dpkt.sll.SLL(buf)
        return sll.data if isinstance(sll.data, dpkt.ip.IP) else "not IPv4"
    if linktype == LINKTYPE_LINUX_SLL2:
        sll2 = dpkt.sll2.SLL2(buf)
        return sll2.data if isinstance(sll2.data, dpkt.ip.IP) else "not IPv4"
    if linktype in (LINKTYPE_NULL, LINKTYPE_LOOP):
        # The 4-byte address family: host byte order for NULL, network order for LOOP; AF_INET is 2.
        if len(buf) < 4:
            return "truncated loopback header"
        fam = struct.unpack("<I" if linktype == LINKTYPE_NULL and buf[0] else ">I", buf[:4])[0]
        return dpkt.ip.IP(buf[4:]) if fam == 2 else "not IPv4"
    if linktype in (LINKTYPE_RAW, LINKTYPE_IPV4, 12, 14):
        return dpkt.ip.IP(buf) if buf[:1] and buf[0] >> 4 == 4 else "not IPv4"  # one-home: the IP version nibble, no mode byte
    raise PcapFormatError(f"link type {linktype} is not one this reader knows ({sorted(set(LINK_NAMES.values()))})")


class _Seen:
    """The (writer GUID, sequence number) pairs already taken, in memory that does not grow with a
    writer's in-order stream: per writer one contiguous run ``[lo, hi]`` of numbers seen and the
    numbers seen outside it (a set of 5 M tuples was about 0.5 GB for an hour of two hands)."""

    def __init__(self) -> None:
        self.runs: dict[str, list[int]] = {}  # writer -> [lo, hi]
        self.extra: dict[str, set[int]] = {}

    def __contains__(self, key: tuple[str, int]) -> bool:
        w, sn = key
        run = self.runs.get(w)
        return run is not None and (run[0] <= sn <= run[1] or sn in self.extra[w])

    def add(self, key: tuple[str, int]) -> None:
        w, sn = key
        run = self.runs.get(w)
        if run is None:
            self.runs[w], self.extra[w] = [sn, sn], set()
            return
        extra = self.extra[w]
        if sn == run[1] + 1:
            run[1] = sn
            while run[1] + 1 in extra:
                run[1] += 1
                extra.discard(run[1])
        elif sn == run[0] - 1:
            run[0] = sn
            while run[0] - 1 in extra:
                run[0] -= 1
                extra.discard(run[0])
        elif not run[0] <= sn <= run[1]:
            extra.add(sn)


class _Defrag:
    """IPv4 fragments -> whole datagrams (RFC 791), keyed by source, destination, id and protocol."""

    def __init__(self) -> None:
        self.parts: dict[tuple, dict[int, bytes]] = {}
        self.total: dict[tuple, int] = {}
        self.first_frame: dict[tuple, int] = {}

    def add(self, ip, frame: int) -> tuple[bytes, int] | None:  # -> (IP payload, first frame) when whole
        key = (ip.src, ip.dst, ip.id, ip.p)
        off = ip.offset * 8
        payload = bytes(ip.data)  # the first fragment's data dpkt parsed as UDP: its bytes again
        self.parts.setdefault(key, {})[off] = payload
        self.first_frame.setdefault(key, frame)
        if not ip.mf:
            self.total[key] = off + len(payload)
        if key not in self.total:
            return None
        have, pos = self.parts[key], 0
        out = []
        while pos < self.total[key]:
            piece = have.get(pos)
            if piece is None:
                return None
            out.append(piece)
            pos += len(piece)
        del self.parts[key], self.total[key]
        return b"".join(out), self.first_frame.pop(key)


def _open(fh: BinaryIO):
    import dpkt

    try:
        return dpkt.pcap.UniversalReader(fh)
    except (ValueError, dpkt.dpkt.NeedData, dpkt.dpkt.UnpackError, struct.error) as exc:
        raise PcapFormatError(f"not a pcap or pcapng file: {exc}") from None


def read_pcap(path: str | Path, *, _general: bool = False) -> Traffic:
    """The RTPS traffic of one pcap/pcapng file (PcapFormatError: not such a file; OSError).

    The packets of a pcap or pcapng file that have the common shape of an application sample
    (``conformance.capture.pcap_fast``) take a fast path; every other packet goes through the
    general per-packet path (dpkt, ``rtps.parse_message``) in frame order, so both give the same
    :class:`Traffic` (a modified pcap file, or a link type the fast path does not know, is read by
    the general path alone). ``_general`` forces the general path for every packet (the tests
    compare the two)."""
    from conformance.idl.fastdecode import gc_paused

    with gc_paused():  # one object per sample, all kept: see gc_paused
        return _read(path, _general)


class _Reading:
    """One read in progress: the :class:`Traffic` so far, what the general path keeps across
    packets (seen pairs, DATA_FRAG and IPv4 reassembly, the payloads interned) and the last frame
    number given out."""

    def __init__(self, path: str | Path, linktype: int) -> None:
        self.tr = Traffic(path=str(path))
        self.linktype = linktype
        self.seen = _Seen()
        self.frag = rtps.Reassembler()
        self.defrag = _Defrag()
        self.interned: dict[bytes, bytes] = {}  # a hand at rest repeats its bytes: keep one copy
        self.shared: dict[int, bytes] = {}  # the same on the fast path, by fingerprint (pcap_fast.Window)
        self.names: dict[bytes, str] = {}  # writer GUID bytes -> hex, on the fast path
        self.frame = 0

    def records(self, records) -> None:
        """Frames as dpkt's reader yields them ((timestamp, bytes)), numbered on from ``frame``."""
        tr = self.tr
        for ts, buf in records:
            self.frame += 1
            ts = float(ts)
            if tr.first_t is None:
                tr.first_t = ts
            tr.last_t = ts
            self.packet(self.frame, ts, buf)

    def packet(self, frame: int, ts: float, buf: bytes) -> None:
        """One frame through the general path (dpkt's link, IPv4 and UDP layers, then RTPS)."""
        import dpkt

        tr = self.tr
        try:
            ip = _ipv4_of(self.linktype, buf)
        except (dpkt.dpkt.UnpackError, dpkt.dpkt.NeedData, struct.error, IndexError) as exc:
            tr.counts["frames_undecodable"] += 1
            tr.malformed.append((frame, f"link/IP layer does not decode: {exc}"))
            return
        if isinstance(ip, str):
            tr.counts["frames_not_ipv4"] += 1
            return
        if ip.p != dpkt.ip.IP_PROTO_UDP:
            tr.counts["frames_not_udp"] += 1
            return
        first_frame = frame
        if ip.mf or ip.offset:
            tr.counts["ipv4_fragments"] += 1
            whole = self.defrag.add(ip, frame)
            if whole is None:
                return
            raw, first_frame = whole
            try:
                udp_payload = dpkt.udp.UDP(raw).data
            except (dpkt.dpkt.UnpackError, dpkt.dpkt.NeedData) as exc:
                tr.malformed.append((frame, f"reassembled UDP datagram does not decode: {exc}"))
                return
        else:
            udp = ip.data
            if not isinstance(udp, dpkt.udp.UDP):
                tr.malformed.append((frame, "UDP header does not decode"))
                return
            udp_payload = udp.data
        _rtps(tr, bytes(udp_payload), first_frame, ts, self.seen, self.frag, self.interned)


def _read(path: str | Path, general: bool) -> Traffic:
    import dpkt
    from dpkt import pcapng

    from conformance.capture import pcap_fast

    with _open_file(path) as fh:
        head = fh.read(24)
        fh.seek(0)
        reader = _open(fh)
        linktype = reader.datalink()
        st = _Reading(path, linktype)
        tr = st.tr
        tr.link_types.add(LINK_NAMES.get(linktype, str(linktype)))
        if linktype not in LINK_NAMES:
            raise PcapFormatError(f"link type {linktype} is not one this reader knows "
                                  f"({', '.join(sorted(set(LINK_NAMES.values())))})")
        fmt = None
        if general or linktype not in pcap_fast.LINKS:
            pass
        elif isinstance(reader, dpkt.pcap.Reader) and head[:4] in pcap_fast.PCAP_MAGICS:
            fmt = pcap_fast.Format(False, *pcap_fast.PCAP_MAGICS[head[:4]])
        elif isinstance(reader, pcapng.Reader):
            fmt = pcap_fast.Format(True, head[8:12] == b"\x4d\x3c\x2b\x1a", divisor=reader._divisor,
                                   tsoffset=reader._tsoffset)
        try:
            if fmt is not None:
                _read_fast(st, fh, fmt)
            else:
                st.records(reader)
        except (dpkt.dpkt.NeedData, dpkt.dpkt.UnpackError, struct.error, ValueError) as exc:
            tr.malformed.append((st.frame + 1, f"the file ends in a truncated or corrupt record: {exc}"))
        tr.counts["frames"] = st.frame
    tr.incomplete = st.frag.pending()
    tr.counts["ipv4_fragments_incomplete"] = len(st.defrag.parts)
    return tr


_WINDOW = 1 << 22  # bytes of records classified at once by pcap_fast.Window
_BLOCK = 1 << 24  # bytes read at a time from the file (plain or gzip'ed)


def _read_fast(st: _Reading, fh: BinaryIO, fmt) -> None:
    """The records after the file's header (``fh`` is where dpkt's reader left it: after the
    pcap file header, or after the first interface description of a pcapng file), the common ones
    on the fast path, the file (plain or gzip'ed) read in blocks. What is left at the end that is
    not a whole record (a truncated file), a record longer than a block and a pcapng block that
    dpkt would read past its length go to dpkt's reader, as they would without the fast path.

    Not mapped into memory: a file that shrinks while it is read (another program rewriting it)
    would kill a mapping's reader with SIGBUS, and no report; read in blocks it ends in a
    truncated record, like any cut file, and as fast (the benchmark's hour, twice each way:
    10.0-13.9 s mapped, 11.9-13.8 s in blocks)."""
    import io

    import dpkt
    import numpy as np
    from dpkt import pcapng

    from conformance.capture import pcap_fast

    start = fh.tell()
    fh.seek(0)
    head = fh.read(start)  # what dpkt's reader reads before the first record: given it again
    walk = pcap_fast.walk_ng if fmt.ng else pcap_fast.walk
    dpkt_reader = pcapng.Reader if fmt.ng else dpkt.pcap.Reader

    def windows(buf, pos: int) -> int:
        arr = np.frombuffer(buf, dtype=np.uint8)
        try:
            while True:
                stop = pos + _WINDOW
                offs, nxt = walk(buf, pos, len(buf), fmt.little, stop)
                if offs:
                    _window(st, buf, pcap_fast.Window(arr, offs, fmt, st.linktype), fmt)
                if nxt <= stop:  # the end of the buffer (or a record past it)
                    return nxt
                pos = nxt
        finally:
            del arr

    carry = b""
    while True:
        chunk = fh.read(_BLOCK)
        if not chunk:
            break
        buf = carry + chunk if carry else chunk
        carry = buf[windows(buf, 0):]
        if len(carry) > _BLOCK:  # a record longer than a block: dpkt reads the rest
            st.records(dpkt_reader(_Chain(head + carry, fh)))
            return
    if carry:
        st.records(dpkt_reader(io.BufferedReader(io.BytesIO(head + carry))))


class _Chain:
    """Bytes already read, then the rest of a file: what dpkt's reader reads from."""

    def __init__(self, first: bytes, rest: BinaryIO) -> None:
        self.first, self.rest = first, rest

    def read(self, n: int = -1) -> bytes:
        if n < -1:  # as a BufferedReader (a file, gzip's) says it
            raise ValueError("read length must be non-negative or -1")
        if n == -1:
            got, self.first = self.first, b""
            return got + self.rest.read()
        got, self.first = self.first[:n], self.first[n:]
        return got + self.rest.read(n - len(got)) if len(got) < n else got


def _record(buf, w, i: int, fmt) -> tuple[float, bytes]:
    """Record ``i`` of a window as dpkt's reader yields it (raising what it raises)."""
    o = int(w.offs[i])
    if not fmt.ng:
        return w.ts[i], buf[o + 16:o + 16 + int(w.caplen[i])]
    from dpkt import pcapng

    kind, length = struct.unpack_from("<II" if fmt.little else ">II", buf, o)
    block = buf[o:o + length]
    if kind == 6:
        b = pcapng.EnhancedPacketBlockLE(block) if fmt.little else pcapng.EnhancedPacketBlock(block)
    else:
        b = pcapng.PacketBlockLE(block) if fmt.little else pcapng.PacketBlock(block)
    return float(fmt.tsoffset + (((b.ts_high << 32) | b.ts_low) / fmt.divisor)), b.pkt_data


def _window(st: _Reading, buf, w, fmt) -> None:
    """One pcap_fast.Window: its records in frame order, the common ones a run at a time."""
    import numpy as np

    tr = st.tr
    n = len(w.offs)
    base = st.frame
    start = 0
    for i in np.flatnonzero(~w.fast).tolist() + [n]:
        if start < i and tr.first_t is None:
            tr.first_t = w.ts[start]
        if i - start >= _SHORT_RUN:
            _fast_run(st, buf, w, base, start, i)
        elif i > start:
            _short_run(st, buf, w, base, start, i)
        if i == n:
            break
        ts, data = _record(buf, w, i, fmt)
        st.frame = base + i + 1
        if tr.first_t is None:
            tr.first_t = ts
        tr.last_t = ts
        st.packet(st.frame, ts, data)
        start = i + 1


_SHORT_RUN = 32  # shorter runs of common records are taken one by one (numpy costs more per call)


def _short_run(st: _Reading, buf, w, base: int, a: int, b: int) -> None:
    """As :func:`_fast_run`, one record at a time (a few between general-path packets)."""
    tr, seen, shared, names = st.tr, st.seen, st.shared, st.names
    st.frame = base + b
    tr.last_t = w.ts[b - 1]
    tr.counts["rtps_messages"] += b - a
    sn_l, ps, pe, fp, guid = w.lists()
    ts = w.ts
    add = tr.samples.append
    repeated = 0
    for i in range(a, b):
        g = guid[16 * i:16 * i + 16]
        name = names.get(g)
        if name is None:
            name = names[g] = g.hex()  # rtps.guid_hex: prefix then the entity id, big endian
        sn = sn_l[i]
        if (name, sn) in seen:
            repeated += 1
            continue
        seen.add((name, sn))
        p = buf[ps[i]:pe[i]]
        c = shared.get(fp[i])
        if c is not None and c == p:
            p = c
        else:
            if len(shared) >= _INTERNED:
                shared.clear()
            shared[fp[i]] = p
        add(RtpsSample(base + i + 1, ts[i], name, sn, p))
    if repeated:
        tr.counts["data_repeated"] += repeated


def _fast_run(st: _Reading, buf, w, base: int, a: int, b: int) -> None:
    """Records ``a..b-1`` of a window, all of the common shape: one DATA each, taken as
    :func:`_rtps` takes it (first (writer, sn) only). A payload equal to the last one with its
    fingerprint is shared, as :func:`_rtps` interns them (a hand at rest repeats its bytes)."""
    import numpy as np

    from conformance.capture import pcap_fast

    tr, seen = st.tr, st.seen
    st.frame = base + b
    tr.last_t = w.ts[b - 1]
    tr.counts["rtps_messages"] += b - a
    sns = w.sn[a:b]
    keep = np.ones(b - a, dtype=bool)
    names = []
    which = np.empty(b - a, dtype=np.intp)  # sample -> its writer's name in names
    repeated = 0
    for key, sel in pcap_fast.writers(w.guid[a:b]):
        name = key.hex()  # rtps.guid_hex: prefix then the entity id, big endian
        which[sel] = len(names)
        names.append(name)
        s = sns[sel]
        run = seen.runs.get(name)
        # one after the other, from one past the run seen so far (the span checked in Python ints:
        # int64 differences wrap at the extremes of the sequence numbers)
        if (run is None or (s[0] == run[1] + 1 and not seen.extra[name])) and bool(np.all(np.diff(s) == 1)) \
                and int(s[-1]) - int(s[0]) == len(s) - 1:
            if run is None:
                seen.runs[name], seen.extra[name] = [int(s[0]), int(s[-1])], set()
            else:
                run[1] = int(s[-1])
            continue
        for j, sn in zip(sel.tolist(), s.tolist()):  # repeats or out of order: one at a time
            if (name, sn) in seen:
                keep[j] = False
                repeated += 1
            else:
                seen.add((name, sn))
    if repeated:
        tr.counts["data_repeated"] += repeated
    kept = np.flatnonzero(keep) if repeated else np.arange(b - a)
    idx = (kept + a).tolist()
    ts = w.ts
    shared = st.shared
    payloads = []
    add = payloads.append
    for x, y, f in zip(w.payload_start[kept + a].tolist(), w.payload_end[kept + a].tolist(),
                       w.fingerprint[kept + a].tolist()):
        p = buf[x:y]
        c = shared.get(f)
        if c is not None and c == p:
            p = c
        else:
            if len(shared) >= _INTERNED:
                shared.clear()
            shared[f] = p
        add(p)
    tr.samples.extend(map(RtpsSample, (kept + (base + a + 1)).tolist(), [ts[i] for i in idx],
                          np.array(names, dtype=object)[which[kept]].tolist(), sns[kept].tolist(), payloads))


def _rtps(tr: Traffic, payload: bytes, frame: int, ts: float, seen: _Seen,
          frag: rtps.Reassembler, interned: dict[bytes, bytes]) -> None:
    try:
        parsed = rtps.parse_message(payload)
    except (rtps.RtpsError, struct.error) as exc:
        tr.counts["rtps_malformed"] += 1
        tr.malformed.append((frame, f"RTPS message does not parse: {exc}"))
        return
    if parsed is None:
        tr.counts["udp_not_rtps"] += 1
        return
    tr.counts["rtps_messages"] += 1
    for ev in parsed[1]:
        if isinstance(ev, rtps.Gap):
            tr.gaps.setdefault(ev.writer, []).append(ev)
            continue
        if isinstance(ev, rtps.Fragment):
            tr.counts["data_frag_submessages"] += 1
            if (ev.writer, ev.sn) in seen:
                continue
            try:
                got = frag.add(ev)
            except rtps.RtpsError as exc:
                tr.malformed.append((frame, str(exc)))
                continue
            if got is None:
                continue
            ev = got
            tr.counts["samples_reassembled"] += 1
        key = (ev.writer, ev.sn)
        if key in seen:
            tr.counts["data_repeated"] += 1
            continue
        seen.add(key)
        if ev.writer_entity in (rtps.SEDP_PUBLICATIONS_WRITER, rtps.SEDP_SUBSCRIPTIONS_WRITER):
            try:
                ep = rtps.endpoint_of(ev)
            except (rtps.RtpsError, struct.error, UnicodeDecodeError) as exc:
                tr.malformed.append((frame, f"SEDP announcement does not parse: {exc}"))
                continue
            if ep is not None:
                tr.endpoints.append((frame, ep))
            continue
        if ev.writer_entity & 0xC0 == 0xC0:  # another built-in endpoint (SPDP, liveliness, type lookup)
            tr.counts["builtin_samples"] += 1
            continue
        p = ev.payload
        if p is not None:
            if len(interned) >= _INTERNED:  # a stream of distinct payloads: keep the table small
                interned.clear()
            p = interned.setdefault(p, p)
        tr.samples.append(RtpsSample(frame, ts, ev.writer, ev.sn, None if ev.key_only or ev.status_info else p,
                                     ev.fragments))


_INTERNED = 4096  # distinct payloads remembered for sharing (a hand at rest repeats a few)


_MAGICS = (b"\xa1\xb2\xc3\xd4", b"\xd4\xc3\xb2\xa1", b"\xa1\xb2\x3c\x4d", b"\x4d\x3c\xb2\xa1", b"\x0a\x0d\x0d\x0a")


_GZIP = b"\x1f\x8b"


def _open_file(path: str | Path) -> BinaryIO:
    """The file, or its decompressed stream when it is gzip'ed (``.pcap.gz``, which Wireshark and
    tshark also open as they are)."""
    import gzip

    fh = open(path, "rb")
    if fh.read(2) == _GZIP:
        fh.close()
        return gzip.open(path, "rb")  # type: ignore[return-value]
    fh.seek(0)
    return fh


def is_pcap(path: str | Path) -> bool:
    """Whether the file starts like a pcap or pcapng file, gzip'ed or not (its magic number, not
    its name)."""
    try:
        with _open_file(path) as fh:
            return fh.read(4) in _MAGICS
    except (OSError, EOFError):
        return False
