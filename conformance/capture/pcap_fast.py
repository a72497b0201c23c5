"""The fast path of :func:`conformance.capture.pcap.read_pcap`: the records of a classic pcap file
(or the blocks of a pcapng file) walked with ``struct`` (no dpkt object per packet), then the
packets of the common shape found with numpy over all the records of a window at once. Pure:
buffers in, arrays out.

The common shape is what Cyclone DDS sends for one application sample, in a pcap record or a
pcapng Enhanced Packet Block without options, on a link layer the reader knows: IPv4 with a
20-byte header (``0x45``), not a fragment, protocol UDP, its total length within the captured
bytes; the UDP payload an RTPS message of INFO_TS (flags ``0x01``,
8 bytes) then one DATA (flags ``0x05``: little endian, data, no inline QoS, no key;
octetsToInlineQos 16; an application writer, entity kind not built-in) that reaches the
message's end, or is followed by one HEARTBEAT (little endian) that does. Exactly the packets for
which the general path (dpkt, ``rtps.parse_message``) gives one ``rtps.Data`` with the payload
``udp_payload[56:data_end]``, no exception and no other event: ``pcap`` hands every other record
to the general path, in frame order. tests/test_capture_pcap_fast.py proves the two equal.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any

import numpy as np

from conformance.capture import rtps

# Magic numbers (as the file's first four bytes) of the classic pcap files read here:
# (little-endian record headers, nanosecond timestamps). The modified pcap (0xa1b2cd34) is not.
PCAP_MAGICS = {b"\xd4\xc3\xb2\xa1": (True, False), b"\xa1\xb2\xc3\xd4": (False, False),
               b"\x4d\x3c\xb2\xa1": (True, True), b"\xa1\xb2\x3c\x4d": (False, True)}
RECORD_HEADER = 16  # ts_sec, ts_usec (or nsec), caplen, len: four u32

# Link type -> (offset of the IPv4 header, the link-header bytes that say IPv4: (offset, bytes)
# alternatives). As conformance.capture.pcap._ipv4_of (dpkt) reads them: Ethernet type 0x0800
# (dpkt's Ethernet decodes no further tags for it), SLL/SLL2 protocol 0x0800, the NULL family 2 in
# either byte order (host order, read little endian when the first byte is not 0), LOOP's in
# network order, raw IP none (the version nibble is in the 0x45 test).
LINKS: dict[int, tuple[int, tuple[tuple[int, bytes], ...]]] = {
    1: (14, ((12, b"\x08\x00"),)),
    113: (16, ((14, b"\x08\x00"),)),
    276: (20, ((0, b"\x08\x00"),)),
    0: (4, ((0, b"\x02\x00\x00\x00"), (0, b"\x00\x00\x00\x02"))),
    108: (4, ((0, b"\x00\x00\x00\x02"),)),
    101: (0, ()), 228: (0, ()), 12: (0, ()), 14: (0, ()),
}

UDP_HEADER, IP_HEADER = 8, 20
# Offsets inside the RTPS message of the common shape (rtps.HEADER_LEN, then the submessages)
INFO_TS_AT = rtps.HEADER_LEN
DATA_AT = INFO_TS_AT + 4 + 8
DATA_BODY = DATA_AT + 4
PAYLOAD_AT = DATA_BODY + 4 + 16  # extraFlags, octetsToInlineQos, then the 16 bytes it skips
MIN_DATA = 20  # a DATA's fixed part (rtps._data refuses a shorter one)


@dataclass(frozen=True)
class Format:
    """How the records of a file are framed: classic pcap (``ng`` false; ``nano``: nanosecond
    timestamps) or pcapng (its first interface's timestamp ``divisor`` and ``tsoffset``, as dpkt
    reads them); ``little``: the byte order of the record headers."""

    ng: bool
    little: bool
    nano: bool = False
    divisor: float = 1e6
    tsoffset: int = 0

    @property
    def data_at(self) -> int:  # where a record's packet starts
        return EPB_HEADER if self.ng else RECORD_HEADER


EPB, PB = 6, 2  # pcapng block types that carry a packet (Enhanced, the obsolete Packet block)
EPB_HEADER = 28  # type, length, interface, ts high, ts low, caplen, len


def walk(buf: Any, pos: int, end: int, little: bool, stop: int) -> tuple[list[int], int]:
    """Offsets of the whole records in ``buf[pos:end]`` that start at ``stop`` or before, and where
    the first record not taken starts (one that runs past ``end``, or starts after ``stop``)."""
    caplen = struct.Struct("<I" if little else ">I").unpack_from
    offs: list[int] = []
    add = offs.append
    last = min(end - RECORD_HEADER, stop)
    while pos <= last:
        nxt = pos + RECORD_HEADER + caplen(buf, pos + 8)[0]
        if nxt > end:
            break
        add(pos)
        pos = nxt
    return offs, pos


def walk_ng(buf: Any, pos: int, end: int, little: bool, stop: int) -> tuple[list[int], int]:
    """As :func:`walk` for the blocks of a pcapng file: the offsets of the whole packet blocks
    (Enhanced and obsolete Packet blocks: dpkt's reader skips every other type by its length). A
    block length under 8 (dpkt would read the rest of the file as that block) stops the walk."""
    head = struct.Struct("<II" if little else ">II").unpack_from
    offs: list[int] = []
    add = offs.append
    last = min(end - 8, stop)
    while pos <= last:
        kind, length = head(buf, pos)
        nxt = pos + length
        if length < 8 or nxt > end:
            break
        if kind == EPB or kind == PB:
            add(pos)
        pos = nxt
    return offs, pos


class Window:
    """The records of one window (offsets ``offs`` into ``arr``, at least one): their timestamps
    and, for those of the common shape (``fast``), the sample fields."""

    def __init__(self, arr: np.ndarray, offs: list[int], fmt: Format, linktype: int) -> None:
        o = np.asarray(offs, dtype=np.int64)
        n = len(o)
        self.offs = o
        link_len, link_tests = LINKS[linktype]
        d = fmt.data_at  # the packet's first byte, from the record's
        ip = d + link_len
        rt = ip + IP_HEADER + UDP_HEADER  # the RTPS message's
        words = -(-(rt + PAYLOAD_AT) // 8)
        width = 8 * words
        # the first ``width`` bytes of every record, gathered 8 at a time through a view of the
        # buffer as overlapping 8-byte words (one at every byte); the records that end less than
        # ``width`` bytes before the buffer does, a byte at a time, the bytes past its end read as
        # its last (a record that short is refused below by its length)
        every = np.ndarray((len(arr) - 7,), dtype=np.uint64, buffer=arr, strides=(1,))
        idx = o[:, None] + np.arange(0, width, 8, dtype=np.int64)
        np.minimum(idx, len(arr) - 8, out=idx)
        m = every[idx].view(np.uint8)
        late = np.flatnonzero(o + width > len(arr))
        if len(late):
            m[late] = arr[np.minimum(o[late, None] + np.arange(width, dtype=np.int64), len(arr) - 1)]

        def field(at: int, fmt: str) -> np.ndarray:  # one unaligned integer column of m
            return np.ndarray((n,), dtype=fmt, buffer=m, offset=at, strides=(width,)).astype(np.int64)

        e = "<" if fmt.little else ">"
        ok = np.ones(n, dtype=bool)
        if fmt.ng:  # an Enhanced Packet Block without options, its two lengths equal
            self.caplen = caplen = field(20, e + "u4")
            length = field(4, e + "u4")
            ok &= (field(0, e + "u4") == EPB) & (length == EPB_HEADER + 4 + ((caplen + 3) & ~3))
            trailer = np.ndarray((len(arr) - 3,), dtype=e + "u4", buffer=arr, strides=(1,))
            ok &= trailer[np.clip(o + length - 4, 0, len(arr) - 4)] == length
            ticks = (field(12, e + "u4").astype(np.uint64) << np.uint64(32)) | field(16, e + "u4").astype(np.uint64)
            # dpkt: tsoffset + ((ts_high << 32) | ts_low) / divisor, in Python numbers
            self.ts = [fmt.tsoffset + t / fmt.divisor for t in ticks.tolist()]
        else:
            sec, frac = field(0, e + "u4"), field(4, e + "u4")
            self.caplen = caplen = field(8, e + "u4")
            if fmt.nano:  # dpkt: sec + Decimal(nsec) / Decimal('1E9'), exact, then float(): correctly rounded
                self.ts = [t / 1_000_000_000 for t in (sec * 1_000_000_000 + frac).tolist()]
            else:  # dpkt: sec + usec / 1E6 in floats
                self.ts = (sec.astype(np.float64) + frac.astype(np.float64) / 1e6).tolist()
        # the bytes every common packet has, under a mask
        want = np.zeros(width, dtype=np.uint8)
        mask = np.zeros(width, dtype=np.uint8)

        def fixed(at: int, value: bytes, bits: int = 0xFF) -> None:
            want[at:at + len(value)] = np.frombuffer(value, dtype=np.uint8)
            mask[at:at + len(value)] = bits

        if len(link_tests) == 1:
            fixed(d + link_tests[0][0], link_tests[0][1])
        fixed(ip, b"\x45")
        fixed(ip + 6, b"\x00", 0x3F)  # MF clear, fragment offset 0 (DF and the reserved bit: any)
        fixed(ip + 7, b"\x00")
        fixed(ip + 9, b"\x11")  # UDP
        fixed(rt, rtps.PROTOCOL)
        fixed(rt + INFO_TS_AT, bytes([rtps.INFO_TS, 0x01, 8, 0]))
        fixed(rt + DATA_AT, bytes([rtps.DATA, 0x05]))
        fixed(rt + DATA_BODY + 2, b"\x10\x00")  # octetsToInlineQos 16
        cols = np.flatnonzero(mask)
        ok &= ~((m[:, cols] ^ want[cols]) & mask[cols]).any(axis=1)
        if len(link_tests) > 1:
            at, size = d + link_tests[0][0], len(link_tests[0][1])
            got = np.ndarray((n,), dtype=f"V{size}", buffer=m, offset=at, strides=(width,))
            ok &= np.isin(got, np.array([v for _, v in link_tests], dtype=f"V{size}"))
        ok &= caplen >= rt - d + PAYLOAD_AT
        ip_len = field(ip + 2, ">u2")
        size = ip_len - IP_HEADER - UDP_HEADER  # the RTPS message's length (dpkt: IP data cut at len)
        ok &= (size >= PAYLOAD_AT) & (link_len + ip_len <= caplen)
        ok &= (m[:, rt + DATA_BODY + 11] & 0xC0) != 0xC0  # an application writer, not a built-in one
        dlen = field(rt + DATA_AT + 2, "<u2")
        data_end = DATA_BODY + dlen
        alone = (dlen == 0) | ((dlen >= MIN_DATA) & (data_end == size))  # dlen 0: to the message's end
        # or one HEARTBEAT after it, reaching the end (its length little endian: flag bit 0)
        hb_ok = ok & ~alone & (dlen >= MIN_DATA) & (data_end + 4 <= size)
        if hb_ok.any():
            hb_i = np.minimum((o + rt + data_end)[:, None] + np.arange(4, dtype=np.int64), len(arr) - 1)
            h = arr[hb_i]
            hb_ok &= (h[:, 0] == rtps.HEARTBEAT) & ((h[:, 1] & 1) == 1)
            hb_ok &= data_end + 4 + (h[:, 2].astype(np.int64) | (h[:, 3].astype(np.int64) << 8)) == size
        self.fast = ok & (alone | hb_ok)
        self.payload_start = ps = o + rt + PAYLOAD_AT
        self.payload_end = pe = o + rt + np.where(dlen == 0, size, data_end)
        # a fingerprint of each payload (three of its 8-byte words and its length), for sharing
        # one copy of repeated payloads; equal payloads have equal fingerprints (the words of a
        # payload shorter than 16 bytes may reach past it: then they may not, which only costs
        # sharing), and the copies are compared before one is shared
        last = len(arr) - 8
        self.fingerprint = (every[np.minimum(ps + 8, last)] * np.uint64(0x9E3779B97F4A7C15)
                            ^ every[np.minimum((ps + pe) // 2, last)]
                            ^ every[np.clip(pe - 8, 0, last)] * np.uint64(0xC2B2AE3D27D4EB4F)
                            ^ (pe - ps).astype(np.uint64))
        # writer GUID (prefix then entity id) as 16 bytes, and the sequence number
        self.guid = np.concatenate([m[:, rt + 8:rt + 20], m[:, rt + DATA_BODY + 8:rt + DATA_BODY + 12]], axis=1)
        # rtps._sn: (high << 32) | low, the high word signed
        self.sn = field(rt + DATA_BODY + 12, "<i4") * (1 << 32) + field(rt + DATA_BODY + 16, "<u4")

        self._lists: tuple[list[int], list[int], list[int], list[int], bytes] | None = None

    def lists(self) -> tuple[list[int], list[int], list[int], list[int], bytes]:
        """(sn, payload start, payload end, fingerprint) as lists, and the GUIDs as 16-byte runs of
        one bytes object: for taking a few records one at a time."""
        if self._lists is None:
            self._lists = (self.sn.tolist(), self.payload_start.tolist(), self.payload_end.tolist(),
                           self.fingerprint.tolist(), self.guid.tobytes())
        return self._lists


def writers(guid: np.ndarray) -> list[tuple[bytes, np.ndarray]]:
    """The distinct 16-byte rows of ``guid`` (k x 16), each with the row numbers that hold it, in
    order: a few writers found by comparing with each in turn, many by sorting."""
    pairs = guid.view(np.uint64)
    lo, hi = pairs[:, 0], pairs[:, 1]
    rest = np.arange(len(guid))
    out = []
    while len(rest):
        if len(out) == 8:  # many writers in one run: sort the rest
            keys, inv = np.unique(guid[rest].view("V16").ravel(), return_inverse=True)
            out += [(key.tobytes(), rest[inv == u]) for u, key in enumerate(keys)]
            break
        j = rest[0]
        hit = (lo[rest] == lo[j]) & (hi[rest] == hi[j])
        out.append((guid[j].tobytes(), rest[hit]))
        rest = rest[~hit]
    return out
