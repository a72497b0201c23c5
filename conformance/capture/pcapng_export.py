"""Serial traffic as a pcapng file with a user link type (``capture export-pcapng``), for Wireshark.

Input: a serial dump (raw bytes, or a DLT_USER pcap/pcapng: ``conformance.capture.serial_dump``)
or one of this harness's JSON-lines captures (its ``serial`` channel, one direction). The bytes
are re-framed by the stream reader's rules and written one **packet per reader event**: each
intact frame a 20-byte packet, each discarded run (noise, crc, truncated) a packet of its bytes
(runs longer than 65 535 bytes in pieces), so Wireshark lists one frame per row and the dissector
(``conformance.capture.wireshark``) decodes it. Every packet carries a comment with its stream
offset and what the reader made of it (``frame``, ``crc run`` ...), so an offset from
``capture validate --serial`` is found with the display filter ``frame.comment contains "offset N:"``.

Times: a JSON-lines capture's record times turned into wall-clock times with its header
(``wall_time_ns`` at ``t0``); a pcap's packet times; a raw dump has none, so every packet is
stamped 0 (1970-01-01). A packet's time is that of the read that completed it (held its last byte).
The file has one interface, the given DLT_USER link type (default 147, DLT_USER0), nanosecond
timestamps. It is written with dpkt's pcapng blocks: dpkt is maintained, pure Python without
dependencies, and the pcap/pcapng reader of ``capture validate`` uses it too (one library for both
directions; its Writer has no per-packet comments or nanosecond stamps, so the blocks are built here).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import numpy as np

from conformance.capture.serial_dump import USER_DLTS, SerialDumpError, read_serial_dump
from conformance.codec.batch import REASONS, validate_buffer
from conformance.codec.layout import FRAME_LENGTH

MAX_PACKET = 65535


def _events(data: bytes, starts: np.ndarray | None, times: np.ndarray | None) -> Iterator[tuple[int, bytes, str]]:
    """(time_ns, payload, comment) per reader event, in stream order."""
    res = validate_buffer(data)
    items = [(int(o), FRAME_LENGTH, "frame") for o in res.frame_offsets.tolist()]
    items += [(int(o), int(n), f"{REASONS[r]} run") for o, n, r in
              zip(res.run_offsets.tolist(), res.run_lengths.tolist(), res.run_reasons.tolist())]
    items.sort()
    view = memoryview(data)
    for off, length, what in items:
        for piece in range(off, off + length, MAX_PACKET):
            end = min(piece + MAX_PACKET, off + length)
            t = 0
            if starts is not None and times is not None and len(starts):
                t = int(times[max(int(np.searchsorted(starts, end - 1, side="right")) - 1, 0)])
            yield t, bytes(view[piece:end]), f"offset {piece}: {what}" + (f", {length} bytes" if what != "frame" else "")


def _from_json_capture(path: Path, direction: str, channel: str | None) -> tuple[bytes, np.ndarray, np.ndarray]:
    from conformance.capture.format import read_capture

    header, records, _ = read_capture(path)
    wall, t0 = header.get("wall_time_ns"), header.get("t0")
    offset = (wall - t0) if isinstance(wall, int) and isinstance(t0, int) else 0
    chunks, starts, times, pos = [], [], [], 0
    chans = set()
    for rec in records:
        if rec.ch.partition(":")[0] != "serial" or rec.dir != direction or rec.data is None:
            continue
        if channel is not None and rec.ch != channel:
            continue
        chans.add(rec.ch)
        chunks.append(rec.data)
        starts.append(pos)
        times.append(rec.t + offset)
        pos += len(rec.data)
    if len(chans) > 1:
        raise SerialDumpError(f"{path}: several serial channels ({', '.join(sorted(chans))}): name one with --channel")
    if not chunks:
        raise SerialDumpError(f"{path}: no serial {direction} records to export")
    return b"".join(chunks), np.array(starts, np.int64), np.array(times, np.int64)


def _is_json_capture(path: Path) -> bool:
    with open(path, "rb") as fh:
        return fh.read(1) == b"{"


def write_pcapng(fh: BinaryIO, packets: Iterator[tuple[int, bytes, str]], linktype: int = 147) -> int:
    """Write the packets (time in ns, payload, comment) as pcapng; returns how many."""
    import dpkt.pcapng as ng

    if linktype not in USER_DLTS:
        raise SerialDumpError(f"link type {linktype} is not a user link type (DLT_USER0..15 are 147..162)")
    end = ng.PcapngOptionLE(code=ng.PCAPNG_OPT_ENDOFOPT)
    idb = ng.InterfaceDescriptionBlockLE(
        snaplen=0, linktype=linktype,
        opts=[ng.PcapngOptionLE(code=ng.PCAPNG_OPT_IF_NAME, data=b"dex3-rs485"),
              ng.PcapngOptionLE(code=ng.PCAPNG_OPT_IF_TSRESOL, data=b"\x09"), end])  # 10^-9 s
    fh.write(bytes(ng.SectionHeaderBlockLE()))
    fh.write(bytes(idb))
    n = 0
    note = ng.PcapngOptionLE(code=ng.PCAPNG_OPT_COMMENT, text="")
    epb = ng.EnhancedPacketBlockLE(opts=[note, end])  # one block, refilled per packet: dpkt packs it anew each time
    for t, payload, comment in packets:
        epb.ts_high, epb.ts_low = t >> 32, t & 0xFFFFFFFF
        epb.caplen = epb.pkt_len = len(payload)
        epb.pkt_data = payload
        note.text = comment
        fh.write(bytes(epb))
        n += 1
    return n


def export_pcapng(src: str | Path, out: str | Path, *, linktype: int = 147, fmt: str = "auto",
                  direction: str = "rx", channel: str | None = None) -> int:
    """Write ``src`` (a serial dump or a JSON-lines capture) to ``out`` as pcapng; returns the
    packet count. Raises SerialDumpError (or OSError) for what cannot be read or written."""
    src = Path(src)
    try:
        json_capture = fmt == "auto" and _is_json_capture(src)
    except OSError as exc:
        raise SerialDumpError(f"{src}: {exc.strerror or exc}") from None
    if json_capture:
        from conformance.capture.format import CaptureFormatError

        try:
            data, starts, times = _from_json_capture(src, direction, channel)
        except (CaptureFormatError, UnicodeDecodeError) as exc:
            raise SerialDumpError(f"{src}: {exc}") from None
    else:
        dump = read_serial_dump(src, fmt)
        data, starts, times = bytes(dump.data), dump.packet_offsets, dump.packet_times_ns
    with open(out, "wb") as fh:
        return write_pcapng(fh, _events(data, starts, times), linktype)
