"""Raw RS485 dumps, offline (``dex3-conformance capture validate --serial FILE``).

Three input forms (:func:`read_serial_dump`):

- **raw**: the bytes exactly as a sniffer or ``cat /dev/ttyUSB0 > dump.bin`` wrote them; no times.
- **pcap / pcapng with a user link type** (DLT_USER0..15, 147..162): one packet per read, each with
  its capture time. This is how serial sniffers hand traffic to Wireshark (a DLT_USER link type
  plus a dissector) and what ``capture export-pcapng`` writes, so a dump opened in Wireshark and
  the file validated here are the same file. The packets' payloads, concatenated, are the stream;
  a frame may span packets.
- **jpnevulator** text (Debian's serial sniffer, ``jpnevulator --read --timing-print --tty=DEV``):
  ``YYYY-MM-DD HH:MM:SS.uuuuuu:`` lines, each starting a block of reads, then lines of hex bytes.
  A block plays the part of a packet (its time is when its first byte came; jpnevulator prints
  local time without a zone, and only differences are used). Without ``--timing-print`` the file
  is hex lines only, with no times.

:func:`analyse_dump` runs the stream reader's rules over the whole dump (the batch validator,
``conformance.codec.batch``, proved equal to the reader; ``engine="reader"`` runs the reader
itself) and then the frame checks over every intact frame: frames per motor, discarded runs by
reason with their offsets, undefined mode statuses, gaps per motor (a motor's frame missing from
the bus's round, judged from the order the dump itself shows), and with times, frames and rounds
(commands) per second and late frames per motor. When most candidates fail their CRC it names
the CRC variant they match (``conformance.capture.crc_variants``).

Problems (exit 1): every discarded run, a frame with an undefined status, a gap, a dump without
a single frame. Notes: status 6 (listed by the seed, unnamed), a non-zero reserved byte, motor ids
the hand does not have, late frames (from the sniffer's times, which are not the bus's).
"""

from __future__ import annotations

import calendar
import re
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from conformance.codec.batch import REASONS, BatchResult, validate_buffer
from conformance.codec.layout import BROADCAST_ID, FIELD_BY_NAME, FRAME_LENGTH, HEADER, MODE_BITS
from conformance.codec.mode import StatusClass, status_class, status_name
from conformance.codec.reader import Discarded, FrameEvent, FrameReader
from conformance.hand.model import HAND

USER_DLTS = range(147, 163)  # LINKTYPE_USER0..15
_PCAP_MAGICS = {b"\xd4\xc3\xb2\xa1", b"\xa1\xb2\xc3\xd4", b"\x4d\x3c\xb2\xa1", b"\xa1\xb2\x3c\x4d"}
_PCAPNG_MAGIC = b"\x0a\x0d\x0d\x0a"
FORMATS = ("auto", "raw", "pcap", "jpnevulator")
_JPN_TIME = re.compile(rb"^(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d{6}):(.*)$")
_ID, _STATUS, _TIMEOUT = MODE_BITS["id"], MODE_BITS["status"], MODE_BITS["timeout"]
_MODE_AT, _RES_AT = FIELD_BY_NAME["mode"].offset, FIELD_BY_NAME["res"].offset


class SerialDumpError(ValueError):
    """The file cannot be read as a serial dump (the user's mistake: exit 2)."""


@dataclass
class SerialDump:
    """A dump's bytes and, for packet captures, where each packet starts and when it was taken."""

    data: bytes
    format: str  # "raw", "pcap" or "pcapng"
    linktype: int | None = None
    packet_offsets: np.ndarray | None = None  # int64: stream offset of each packet's first byte
    packet_times_ns: np.ndarray | None = None  # int64: capture time of each packet (ns since the epoch)


def _raw(path: Path) -> bytes:
    """The dump's bytes, read whole. Not mapped into memory: a dump that shrinks while it is read
    (a sniffer restarted onto the same file) would kill a mapping's reader with SIGBUS, and no
    report; read, it is the bytes that were there (the batch validator holds arrays the size of
    the dump anyway)."""
    with open(path, "rb") as fh:
        return fh.read()


def read_serial_dump(path: str | Path, fmt: str = "auto") -> SerialDump:
    """Read a dump: raw bytes, or a pcap/pcapng with a DLT_USER link type (``fmt="auto"``: by the
    file's magic number). Raises :class:`SerialDumpError` for what cannot be read."""
    path = Path(path)
    if fmt not in FORMATS:
        raise SerialDumpError(f"serial dump format must be one of {FORMATS}, not {fmt!r}")
    try:
        with open(path, "rb") as fh:
            magic = fh.read(4)
    except OSError as exc:
        raise SerialDumpError(f"{path}: {exc.strerror or exc}") from None
    is_pcap = magic in _PCAP_MAGICS or magic == _PCAPNG_MAGIC
    if fmt == "jpnevulator" or (fmt == "auto" and not is_pcap and _looks_like_jpnevulator(path)):
        return _read_jpnevulator(path)
    if fmt == "raw" or (fmt == "auto" and not is_pcap):
        return SerialDump(_raw(path), "raw")
    if not is_pcap:
        raise SerialDumpError(f"{path}: not a pcap or pcapng file (magic {magic.hex()})")
    return _read_pcap(path, "pcapng" if magic == _PCAPNG_MAGIC else "pcap")


def is_serial_capture(path: str | Path) -> bool:
    """Whether ``path`` is a serial dump with a recognisable form: a pcap/pcapng whose link type is
    DLT_USER0..15, or jpnevulator's text (for a ``capture validate`` dispatcher: a raw dump has no
    mark, so it needs ``--serial``). Never raises for an unreadable file: False."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    if head[:4] == _PCAPNG_MAGIC and len(head) >= 40:  # SHB, then the first IDB's link type
        order = "<" if head[8:12] == b"\x4d\x3c\x2b\x1a" else ">"
        shb_len = int.from_bytes(head[4:8], "little" if order == "<" else "big")
        idb = head[shb_len:shb_len + 10]
        return len(idb) == 10 and int.from_bytes(idb[8:10], "little" if order == "<" else "big") in USER_DLTS
    if head[:4] in _PCAP_MAGICS and len(head) >= 24:
        order = "little" if head[:4] in (b"\xd4\xc3\xb2\xa1", b"\x4d\x3c\xb2\xa1") else "big"
        return int.from_bytes(head[20:24], order) & 0x0FFFFFFF in USER_DLTS
    return _looks_like_jpnevulator(path)


def _looks_like_jpnevulator(path: Path) -> bool:
    with open(path, "rb") as fh:
        head = fh.read(64).lstrip(b"\r\n")
    return _JPN_TIME.match(head.split(b"\n", 1)[0].rstrip(b"\r")) is not None


def _read_jpnevulator(path: Path) -> SerialDump:
    chunks: list[bytearray] = []
    times: list[int] = []
    device: bytes | None = None
    timed: bool | None = None
    with open(path, "rb") as fh:
        for no, line in enumerate(fh, 1):
            line = line.strip()
            if not line:
                continue
            m = _JPN_TIME.match(line)
            if m:
                if timed is False:
                    raise SerialDumpError(f"{path}:{no}: a time line after hex lines that had none")
                timed = True
                suffix = m.group(2).strip()
                if device is not None and suffix != device:
                    raise SerialDumpError(f"{path}:{no}: reads of more than one device ({device.decode(errors='replace')!r}, "
                                          f"{suffix.decode(errors='replace')!r}): validate one device at a time")
                device = suffix
                t = datetime.strptime(m.group(1).decode(), "%Y-%m-%d %H:%M:%S.%f")
                times.append(calendar.timegm(t.timetuple()) * 1_000_000_000 + t.microsecond * 1000)
                chunks.append(bytearray())
                continue
            try:
                data = bytes.fromhex(line.decode("ascii"))
            except (UnicodeDecodeError, ValueError):
                raise SerialDumpError(f"{path}:{no}: not a line of hex bytes (jpnevulator's --ascii column is not "
                                      f"read: record without it): {line[:60]!r}") from None
            if timed is None:
                timed = False
                chunks.append(bytearray())
            chunks[-1] += data
    data = b"".join(chunks)
    if not timed:
        return SerialDump(data, "jpnevulator")
    sizes = np.array([len(c) for c in chunks], np.int64)
    offsets = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
    return SerialDump(data, "jpnevulator", None, offsets, np.array(times, np.int64))


def _read_pcap(path: Path, kind: str) -> SerialDump:
    import dpkt

    payloads: list[bytes] = []
    times: list[int] = []
    with open(path, "rb") as fh:
        try:
            reader = dpkt.pcapng.Reader(fh) if kind == "pcapng" else dpkt.pcap.Reader(fh)
            linktype = reader.datalink()
            if linktype not in USER_DLTS:
                raise SerialDumpError(
                    f"{path}: link type {linktype} is not a serial capture: --serial reads DLT_USER0..15 "
                    f"(147..162), as serial sniffers and 'capture export-pcapng' write them")
            for ts, buf in reader:
                times.append(round(float(ts) * 1e9))
                payloads.append(bytes(buf))
        except SerialDumpError:
            raise
        except (ValueError, dpkt.dpkt.Error, EOFError) as exc:
            raise SerialDumpError(f"{path}: not a readable {kind} file: {exc}") from None
    sizes = np.fromiter((len(p) for p in payloads), np.int64, len(payloads))
    offsets = np.concatenate(([0], np.cumsum(sizes)[:-1])) if len(sizes) else np.zeros(0, np.int64)
    return SerialDump(b"".join(payloads), kind, linktype, offsets.astype(np.int64), np.array(times, np.int64))


def reader_result(data: bytes | bytearray | memoryview, chunk: int = 1 << 16) -> BatchResult:
    """The stream reader itself over ``data`` (in ``chunk``-byte pieces), as a BatchResult."""
    r = FrameReader()
    frames: list[int] = []
    runs: list[tuple[int, int, int]] = []
    codes = {reason: i for i, reason in enumerate(REASONS)}

    def take(events: list) -> None:
        for e in events:
            if isinstance(e, FrameEvent):
                frames.append(e.offset)
            elif isinstance(e, Discarded):
                runs.append((e.offset, len(e.data), codes[e.reason]))

    view = memoryview(data)
    for k in range(0, len(view), chunk):
        take(r.feed(view[k:k + chunk]))
    take(r.close())
    # the candidates inside a crc run are exactly the headers in it (the reader resumes at each)
    crc_cands: list[int] = []
    raw = bytes(view)
    for off, length, code in runs:
        if code == codes["crc"]:
            i = raw.find(HEADER, off, off + length)
            while 0 <= i < off + length:
                crc_cands.append(i)
                i = raw.find(HEADER, i + 1, off + length)
    arr = np.array(runs, np.int64).reshape(-1, 3)
    return BatchResult(len(view), np.array(frames, np.int64), arr[:, 0].copy(), arr[:, 1].copy(),
                       arr[:, 2].astype(np.uint8), np.array(crc_cands, np.int64))


@dataclass(frozen=True)
class Finding:
    kind: str
    message: str
    offset: int | None = None  # stream offset (bytes)
    packet: int | None = None  # 1-based packet number in a pcap/pcapng (Wireshark's frame number)

    def __str__(self) -> str:
        where = "" if self.offset is None else f"offset {self.offset}" + (
            f" (packet {self.packet})" if self.packet is not None else "")
        return f"{where + ': ' if where else ''}{self.message}"

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "offset": self.offset, "packet": self.packet, "message": self.message}


@dataclass
class SerialDumpReport:
    """What ``capture validate --serial`` found (module docstring); ``to_json`` for ``--json``."""

    format: str
    engine: str
    counts: dict[str, int] = field(default_factory=dict)
    motors: dict[int, dict[str, Any]] = field(default_factory=dict)
    statuses: dict[str, int] = field(default_factory=dict)
    order: list[int] | None = None
    rates: dict[str, float] | None = None
    discarded: list[dict[str, Any]] = field(default_factory=list)
    crc_variants: dict[str, Any] | None = None
    problems: list[Finding] = field(default_factory=list)
    notes: list[Finding] = field(default_factory=list)
    linktype: int | None = None

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "format": self.format, "linktype": self.linktype, "engine": self.engine,
                "counts": dict(sorted(self.counts.items())),
                "motors": {str(k): v for k, v in sorted(self.motors.items())},
                "statuses": self.statuses, "order": self.order, "rates": self.rates,
                "discarded": self.discarded, "crc_variants": self.crc_variants,
                "problems": [p.to_json() for p in self.problems], "notes": [n.to_json() for n in self.notes]}

    def lines(self, max_problems: int = 50) -> list[str]:
        """The terminal report."""
        out = [f"serial dump ({self.format}{f', link type {self.linktype}' if self.linktype else ''}; "
               f"{self.engine} validator)"]
        out += [f"  {name}: {n}" for name, n in sorted(self.counts.items())]
        if self.motors:
            timed = self.rates is not None
            out.append("  motor  frames  gaps" + ("    rate_hz  max_interval_ms  late" if timed else ""))
            for m, row in sorted(self.motors.items()):
                line = f"  {m:>5}  {row['frames']:>6}  {row['gaps']:>4}"
                if timed and row.get("rate_hz") is not None:
                    line += f"  {row['rate_hz']:>9.1f}  {row['max_interval_s'] * 1e3:>15.3f}  {row['late']:>4}"
                out.append(line)
        if self.order:
            out.append(f"  motor order on the bus: {' '.join(map(str, self.order))}")
        if self.rates:
            out.append(f"  {self.rates['frames_per_s']:.1f} frames/s, {self.rates['rounds_per_s']:.1f} rounds "
                       f"(commands)/s over {self.rates['duration_s']:.3f} s")
        if self.statuses:
            out.append("  statuses: " + ", ".join(f"{k} x{v}" for k, v in self.statuses.items()))
        if self.crc_variants:
            cv = self.crc_variants
            out.append(f"  CRC: {cv['failed']} of {cv['candidates']} candidates fail Unitree's crc32_core")
            for v in cv["variants"]:
                out.append(f"    {v['share'] * 100:6.2f} %  ({v['frames']} frames)  {v['name']}: {v['why']}")
            if cv.get("verdict"):
                out.append(f"  {cv['verdict']}")
        out += [f"PROBLEM {p}" for p in self.problems[:max_problems]]
        if len(self.problems) > max_problems:
            out.append(f"... and {len(self.problems) - max_problems} more problems")
        out += [f"note    {n}" for n in self.notes[:10]]
        if len(self.notes) > 10:
            out.append(f"... and {len(self.notes) - 10} more notes")
        out.append(f"{'OK' if self.ok else 'FAIL'}: {len(self.problems)} problems, {len(self.notes)} notes")
        return out


def _cycle(ids: np.ndarray) -> list[int] | None:
    """The order the motors take turns in, learnt from the dump: each motor's most frequent
    successor, followed round; None when that is not one cycle over every motor seen."""
    seen = np.flatnonzero(np.bincount(ids, minlength=16)).tolist()
    if len(seen) < 2:
        return None
    # how often motor b follows motor a, as a 16 x 16 table (ids are below 16)
    pairs = np.bincount(np.ravel_multi_index((ids[:-1], ids[1:]), (16, 16)), minlength=256).reshape(16, 16)
    succ = {a: int(np.argmax(pairs[a])) for a in seen}
    order = [seen[0]]
    while succ[order[-1]] != order[0] and len(order) <= len(seen):
        order.append(succ[order[-1]])
    if len(order) != len(seen) or set(order) != set(seen):
        return None
    follows = sum(int(pairs[a, succ[a]]) for a in seen)
    return order if follows * 2 >= len(ids) - 1 else None  # most transitions follow it


def analyse_dump(data: bytes | bytearray | memoryview, packet_offsets: np.ndarray | None = None,
                 packet_times_ns: np.ndarray | None = None, *, engine: str = "batch", fmt: str = "raw",
                 linktype: int | None = None, max_listed: int = 20) -> SerialDumpReport:
    """Validate one dump's bytes (module docstring). ``packet_offsets``/``packet_times_ns`` for a
    packet capture; ``engine`` ``batch`` (default) or ``reader``; ``max_listed`` findings per kind."""
    if engine not in ("batch", "reader"):
        raise ValueError(f"engine must be 'batch' or 'reader', not {engine!r}")
    res = validate_buffer(data) if engine == "batch" else reader_result(data)
    rep = SerialDumpReport(fmt, engine, linktype=linktype)

    def packet(offset: int) -> int | None:
        if packet_offsets is None or not len(packet_offsets):
            return None
        return int(np.searchsorted(packet_offsets, offset, side="right"))  # 1-based

    c = rep.counts
    c["bytes"] = res.length
    c["frames"] = res.frames
    if packet_offsets is not None:
        c["packets"] = len(packet_offsets)
    view = memoryview(data) if not isinstance(data, memoryview) else data
    for i, reason in enumerate(REASONS):
        sel = res.run_reasons == i
        c[f"discarded_{reason}_runs"] = int(sel.sum())
        c[f"discarded_{reason}_bytes"] = int(res.run_lengths[sel].sum())
    c["crc_candidates_failed"] = len(res.crc_candidates)
    for reason_code in range(len(REASONS)):
        sel = np.flatnonzero(res.run_reasons == reason_code)
        for k in sel[:max_listed].tolist():
            off, length = int(res.run_offsets[k]), int(res.run_lengths[k])
            preview = bytes(view[off:off + min(length, 24)]).hex() + ("..." if length > 24 else "")
            rep.discarded.append({"offset": off, "length": length, "reason": REASONS[reason_code],
                                  "packet": packet(off), "preview": preview})
            rep.problems.append(Finding("discarded", f"{length} bytes discarded ({REASONS[reason_code]}): {preview}",
                                        off, packet(off)))
        if len(sel) > max_listed:
            rep.problems.append(Finding("discarded", f"... and {len(sel) - max_listed} more {REASONS[reason_code]} runs "
                                                     f"({c[f'discarded_{REASONS[reason_code]}_bytes']} bytes in all)"))
    rep.discarded.sort(key=lambda d: d["offset"])
    if res.frames == 0:
        rep.problems.append(Finding("no-frames", "no intact frame in the dump"))
    _frame_checks(rep, data, res, packet, packet_offsets, packet_times_ns, max_listed)
    if res.crc_candidates.size and len(res.crc_candidates) > res.frames:
        from conformance.capture.crc_variants import diagnose_crc

        rep.crc_variants = diagnose_crc(data, res.crc_candidates, res.frames)
    return rep


def _frame_checks(rep: SerialDumpReport, data: Any, res: BatchResult, packet: Any, packet_offsets: np.ndarray | None,
                  packet_times_ns: np.ndarray | None, max_listed: int) -> None:
    offs = res.frame_offsets
    a = np.frombuffer(data, np.uint8)
    mode = a[offs + _MODE_AT]  # uint8 throughout: a byte per frame is what the passes below read
    ids = (mode >> _ID.lsb) & _ID.max
    status = (mode >> _STATUS.lsb) & _STATUS.max
    rep.counts["frames_timeout_bit"] = int(np.count_nonzero(mode & _TIMEOUT.mask))
    n_broadcast = int(np.count_nonzero(ids == BROADCAST_ID))
    rep.counts["frames_broadcast"] = n_broadcast
    for s, n in enumerate(np.bincount(status, minlength=_STATUS.max + 1).tolist()):
        if not n:
            continue
        rep.statuses[status_name(s)] = n
        cls = status_class(s)
        if cls is StatusClass.NAMED:
            continue
        where = np.flatnonzero(status == s)
        first = int(offs[where[0]])
        if cls is StatusClass.UNDEFINED:
            for k in where[:max_listed].tolist():
                o = int(offs[k])
                rep.problems.append(Finding("undefined-status", f"mode 0x{int(mode[k]):02x} has undefined status {s}",
                                            o, packet(o)))
            if len(where) > max_listed:
                rep.problems.append(Finding("undefined-status", f"... and {len(where) - max_listed} more frames "
                                                                f"with status {s}"))
        else:
            rep.notes.append(Finding("status-unnamed", f"{n} frames with status {s}, listed by the seed but unnamed "
                                                       f"(first here)", first, packet(first)))
    res_nonzero = np.flatnonzero(a[offs + _RES_AT] != 0)
    if len(res_nonzero):
        o = int(offs[res_nonzero[0]])
        rep.notes.append(Finding("reserved", f"{len(res_nonzero)} frames with a non-zero reserved byte (first here)",
                                 o, packet(o)))
    per_id = np.bincount(ids, minlength=16)
    motor_ids = np.flatnonzero(per_id).tolist()
    foreign = [m for m in motor_ids if m >= HAND.motors and m != BROADCAST_ID]
    if foreign:
        rep.notes.append(Finding("motor-id", f"frames for motor ids {foreign}: the Dex3-1 has {HAND.motors} motors "
                                             f"(ids 0..{HAND.motors - 1})"))
    missing = [m for m in range(HAND.motors) if m not in motor_ids]
    if res.frames and missing:
        rep.notes.append(Finding("motor-id", f"no frame for motor ids {missing} of the hand's 0..{HAND.motors - 1}"))
    for m in motor_ids:
        rep.motors[m] = {"frames": int(per_id[m]), "gaps": 0, "first_gaps": []}
    # gaps: a motor skipped in the order the bus keeps (broadcast frames are not part of it)
    # the round: the motors that take turns (broadcast frames, and ids with under a quarter of the
    # busiest motor's frames, such as a stray frame, are not part of it)
    counts = per_id.copy()
    counts[BROADCAST_ID] = 0
    in_round = (counts > 0) & (counts * 4 >= counts.max())
    rare = np.flatnonzero((counts > 0) & ~in_round).tolist()
    if rare:
        rep.notes.append(Finding("order", f"motor ids {rare} send too few frames to be part of the round: "
                                          f"not judged for gaps"))
    if n_broadcast or rare:
        cyc_sel = np.flatnonzero(in_round[ids])
        cids, coffs = ids[cyc_sel], offs[cyc_sel]
    else:
        cids, coffs = ids, offs
    order = _cycle(cids) if len(cids) > 2 else None
    rep.order = order
    if order is None and np.count_nonzero(np.bincount(cids, minlength=16)) > 1:
        rep.notes.append(Finding("order", "the motors do not take turns in one fixed order: gaps are not judged"))
    if order is not None:
        length = len(order)
        pos = np.full(16, -1, np.int8)
        pos[order] = np.arange(length)
        pa, pb = pos[cids[:-1]], pos[cids[1:]]
        missed = (pb - pa - 1) % length  # int8: at most 15
        after = coffs[1:]
        order_arr = np.array(order, np.int64)
        for d in range(1, length):
            sel = np.flatnonzero(missed >= d)
            if not len(sel):
                break
            who = order_arr[(pa[sel].astype(np.int64) + d) % length]
            for m in np.unique(who).tolist():
                hit = sel[who == m]
                row = rep.motors[m]
                row["gaps"] += len(hit)
                row["first_gaps"] = sorted(row["first_gaps"] + after[hit[:max_listed]].tolist())[:max_listed]
        listed = sorted((int(o), m) for m in order for o in rep.motors[m]["first_gaps"])
        rep.problems += [Finding("gap", f"motor {m}'s frame missing from the round before this frame", o, packet(o))
                         for o, m in listed]
        for m in order:
            row = rep.motors[m]
            if row["gaps"] > len(row["first_gaps"]):
                rep.problems.append(Finding("gap", f"... and {row['gaps'] - len(row['first_gaps'])} more gaps for motor {m}"))
        rep.counts["gaps"] = sum(rep.motors[m]["gaps"] for m in order)
    if packet_times_ns is not None and packet_offsets is not None and len(offs):
        # a frame's time: the packet that completed it (holds its last byte)
        idx = np.searchsorted(packet_offsets, offs + FRAME_LENGTH - 1, side="right") - 1
        t = packet_times_ns[idx]
        duration = float(t[-1] - t[0]) / 1e9
        if duration <= 0:
            rep.notes.append(Finding("times", "every frame has the same capture time (a dump exported without "
                                              "times?): rates are not judged"))
            return
        first_motor_frames = rep.motors[order[0]]["frames"] if order else res.frames
        rep.rates = {"duration_s": duration,
                     "frames_per_s": (len(t) - 1) / duration if duration > 0 else 0.0,
                     "rounds_per_s": (first_motor_frames - 1) / duration if duration > 0 else 0.0}
        for m in motor_ids:
            tm = t[ids == m]
            row = rep.motors[m]
            if len(tm) < 2:
                row.update(rate_hz=None, max_interval_s=None, late=0)
                continue
            gaps = np.diff(tm)
            span = float(tm[-1] - tm[0]) / 1e9
            med = float(np.median(gaps))
            late = np.flatnonzero(gaps > 2 * med) if med > 0 else np.zeros(0, np.int64)
            row.update(rate_hz=(len(tm) - 1) / span if span > 0 else None, max_interval_s=float(gaps.max()) / 1e9,
                       late=len(late))
            if len(late):
                o = int(offs[np.flatnonzero(ids == m)[late[0] + 1]])
                rep.notes.append(Finding("late", f"motor {m}: {len(late)} intervals longer than twice its median "
                                                 f"{med / 1e6:.3f} ms (longest {gaps.max() / 1e6:.3f} ms; first ends here)",
                                         o, packet(o)))


def validate_serial_file(path: str | Path, fmt: str = "auto", engine: str = "batch",
                         max_listed: int = 20) -> SerialDumpReport:
    """read_serial_dump + analyse_dump (raises SerialDumpError for an unreadable file)."""
    dump = read_serial_dump(path, fmt)
    return analyse_dump(dump.data, dump.packet_offsets, dump.packet_times_ns, engine=engine, fmt=dump.format,
                        linktype=dump.linktype, max_listed=max_listed)
