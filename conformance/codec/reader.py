"""A stream frame reader: bytes in, frames and discarded byte runs out. No I/O inside.

Feed it chunks split anywhere (:meth:`FrameReader.feed`), then :meth:`FrameReader.close` at the end
of the stream. It yields every intact frame exactly once, as a :class:`FrameEvent`, and every byte
it throws away as part of a :class:`Discarded` run with the reason:

- ``noise``: bytes before the next ``FE EE`` header;
- ``crc``: a header whose 20-byte candidate fails the CRC; the run ends where the next ``FE EE``
  inside the candidate starts (so a frame that begins inside a broken one is still found), an
  ``FE`` in the candidate's last byte included when the byte after the candidate is ``EE`` (the
  reader waits for that byte, so the answer does not depend on how the stream was split);
- ``truncated``: a header with fewer than 20 bytes after it when the stream closes.

Frame events and discarded runs together account for every input byte once, in stream order.
Adjacent runs with the same reason are merged; a run is reported when it ends (the next frame, a
different reason, or :meth:`close`).
"""

from __future__ import annotations

import array
import struct
import zlib
from dataclasses import dataclass
from itertools import repeat, starmap
from operator import itemgetter

from conformance.codec.frame import MotorCmdFrame, frame_from_fields
from conformance.codec.layout import FRAME_LENGTH, HEADER, STRUCT

_N = FRAME_LENGTH
_unpack = STRUCT.unpack
_item0, _item1 = itemgetter(0), itemgetter(1)
_iter_frames = struct.Struct(f"{_N}s").iter_unpack  # a buffer of whole frames, one 1-tuple each


def _frame_of(raw: bytes) -> MotorCmdFrame:
    return frame_from_fields(*_unpack(raw))


class FrameEvent(tuple):
    """An intact frame: its stream offset, its 20 bytes and their decoded values.

    A tuple ``(offset, raw, frame)`` with those names, so the reader makes a run of frames in a
    few C calls (``tuple.__new__`` over zipped columns) instead of filling an object per frame;
    ``frame`` is decoded from ``raw`` when read, not kept (the reader's job is the frame search
    and the CRC; a caller that never reads ``frame`` pays nothing for it). An event built with a
    ``frame`` that is not ``raw``'s decode keeps that frame. Equal, hash and repr are by the three
    fields, as for the frozen dataclass this replaces; an event is never equal to a plain tuple.
    """

    __slots__ = ()
    __match_args__ = ("offset", "raw", "frame")

    def __new__(cls, offset: int, raw: bytes, frame: MotorCmdFrame | None = None) -> FrameEvent:
        if frame is not None and len(raw) == _N and frame == _frame_of(raw):
            frame = None  # one form for "the decode of raw", so == and hash need not decode
        return tuple.__new__(cls, (offset, raw, frame))

    offset = property(_item0, doc="stream offset of the frame's first byte")
    raw = property(_item1, doc="the frame's 20 bytes")

    @property
    def frame(self) -> MotorCmdFrame:
        """The frame's values (decoded from ``raw`` on each read, unless given at construction)."""
        f = self[2]
        if f is None:
            f = frame_from_fields(*_unpack(self[1]))
        return f

    def __eq__(self, other: object) -> bool:
        return type(other) is FrameEvent and tuple.__eq__(self, other)  # type: ignore[arg-type]

    def __ne__(self, other: object) -> bool:
        return not self == other

    __hash__ = tuple.__hash__

    def __repr__(self) -> str:
        return f"FrameEvent(offset={self.offset!r}, raw={self.raw!r}, frame={self.frame!r})"

    def __getnewargs__(self) -> tuple[int, bytes, MotorCmdFrame | None]:
        return tuple(self)  # type: ignore[return-value]


@dataclass(frozen=True, slots=True)
class Discarded:
    offset: int  # stream offset of the run's first byte
    data: bytes
    reason: str  # "noise", "crc" or "truncated"


Event = FrameEvent | Discarded


class _DiscardedSlots:
    __slots__ = Discarded.__slots__  # type: ignore[attr-defined]


_new = object.__new__
_tuple_new = tuple.__new__

# The CRC check without a per-frame byte swap. Unitree's CRC is CRC-32/MPEG-2 over the frame's
# little-endian words read most significant byte first; bit-reversing every byte turns that
# non-reflected CRC into the reflected one zlib computes (same polynomial and init). So, for a
# copy of the bytes with every byte bit-reversed and every 4-byte word reversed (made per run of
# back-to-back candidates, which share a word alignment, or after a broken candidate once per feed
# and alignment), a candidate's 16 bytes and its
# CRC word, read there as 20 bytes, give zlib's CRC-32 residue for "CRC word = ~CRC": constant
# (_RESIDUE) exactly when the CRC matches. tests/test_reader.py proves it equal to crc32_bytes.
_BITREV = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))
_crc32 = zlib.crc32


def _crc_view(data: bytes, align: int, stop: int | None = None) -> bytes:
    """``data[align:stop]`` (whole words) bit-reversed per byte, bytes reversed per 4-byte word."""
    end = align + ((len(data) if stop is None else stop) - align) // 4 * 4
    words = array.array("I", data[align:end].translate(_BITREV))
    words.byteswap()  # reverses the bytes of every 4-byte item, whatever the host's byte order
    return words.tobytes()


def _crc_residue() -> int:
    from conformance.codec.frame import frame_crc

    body = HEADER + bytes(_N - len(HEADER) - 4)
    return _crc32(_crc_view(body + frame_crc(body).to_bytes(4, "little"), 0))


_RESIDUE = _crc_residue()
_RUN = 256  # frames judged in one pass at most (see feed)
_HEAD0, _HEAD1 = HEADER[:1], HEADER[1:]
assert array.array("I").itemsize == 4, "the CRC view needs 4-byte array words"


class FrameReader:
    def __init__(self) -> None:
        self._buf = b""  # bytes held back: an immutable copy, so frames slice it without copying
        self._base = 0  # stream offset of _buf[0]
        self._pending: tuple[int, bytearray, str] | None = None
        self._closed = False
        self.frames = 0
        self.discarded_bytes = 0

    def _discard(self, out: list[Event], start: int, end: int, reason: str, buf: bytes | bytearray | None = None) -> None:
        if end <= start:
            return
        offset = self._base + start
        data = (self._buf if buf is None else buf)[start:end]
        self.discarded_bytes += end - start
        p = self._pending
        if p is not None and p[2] == reason and p[0] + len(p[1]) == offset:
            p[1].extend(data)
            return
        self._flush(out)
        self._pending = (offset, bytearray(data), reason)

    def _flush(self, out: list[Event]) -> None:
        if self._pending is not None:
            run = _new(_DiscardedSlots)
            run.offset, data, run.reason = self._pending
            run.data = bytes(data)
            run.__class__ = Discarded  # type: ignore[assignment]
            out.append(run)  # type: ignore[arg-type]
            self._pending = None

    def feed(self, data: bytes | bytearray | memoryview) -> list[Event]:
        """Add bytes; return the events they complete, in stream order."""
        if self._closed:
            raise RuntimeError("feed() after close()")
        snap = self._buf + data if self._buf else bytes(data)  # slices of bytes are bytes: raw frames, no copy
        out: list[Event] = []
        find, crc32, residue, size = snap.find, _crc32, _RESIDUE, _N
        frames, pos, n, cap = 0, 0, len(snap), _RUN
        views: list[bytes | None] = [None, None, None, None]  # _crc_view of snap per word alignment
        while True:
            idx = find(HEADER, pos)
            if idx < 0:
                # Keep a trailing FE: it may be the first half of a header.
                keep = 1 if n > pos and snap[-1] == HEADER[0] else 0
                self._discard(out, pos, n - keep, "noise", snap)
                pos = n - keep
                break
            if idx > pos:
                self._discard(out, pos, idx, "noise", snap)
                pos = idx
            if n - idx < size:
                break
            if cap == 1:  # after a broken candidate: one at a time, on views shared by the feed
                a = idx & 3
                view = views[a]
                if view is None:
                    view = views[a] = _crc_view(snap, a)
                k = 1 if crc32(view[idx - a:idx - a + size]) == residue else 0
                end = idx + k * size
            else:
                # The candidates back to back from idx (at most _RUN: a run of broken candidates,
                # from a bridge with another CRC, must not make each one's check look at all the
                # rest): how many start with a header, by stepped slices, then their CRCs in one C
                # pass over the run's view (see _crc_view).
                k = min((n - idx) // size, _RUN)
                end = idx + k * size
                if k > 1:
                    k = min(k - len(snap[idx:end:size].lstrip(_HEAD0)), k - len(snap[idx + 1:end:size].lstrip(_HEAD1)))
                    end = idx + k * size
                crcs = list(starmap(crc32, _iter_frames(_crc_view(snap, idx, end))))
                if crcs.count(residue) != k:
                    k = next(i for i, c in enumerate(crcs) if c != residue)
                    end = idx + k * size
            if k:  # events from zipped columns, in C
                cap = _RUN
                if self._pending is not None:
                    self._flush(out)
                base = self._base
                out.extend(map(_tuple_new, repeat(FrameEvent),
                               zip(range(base + idx, base + end, size), map(_item0, _iter_frames(snap[idx:end])),
                                   repeat(None))))
                frames += k
                pos = end
                continue
            cap = 1  # after a broken candidate, look at one at a time until a frame is intact
            nxt = find(HEADER, idx + 1, idx + _N + 1)
            if nxt < 0 and n - idx == _N and snap[-1] == HEADER[0]:
                break  # the last byte may start a header: wait for the next one
            end = nxt if nxt >= 0 else idx + _N
            self._discard(out, idx, end, "crc", snap)
            pos = end
        self.frames += frames
        self._buf = snap[pos:]
        self._base += pos
        return out

    def close(self) -> list[Event]:
        """End of stream: report what is left (and any run still open)."""
        out: list[Event] = []
        if not self._closed:
            self._closed = True
            idx = self._buf.find(HEADER)
            if idx >= 0 and len(self._buf) - idx >= _N:
                # a candidate that failed its CRC, left waiting for the byte after it: none came
                self._discard(out, 0, idx, "noise")
                self._discard(out, idx, idx + _N, "crc")
                self._buf = self._buf[idx + _N:]
                self._base += idx + _N
                idx = self._buf.find(HEADER)
            if idx < 0:
                self._discard(out, 0, len(self._buf), "noise")
            else:
                self._discard(out, 0, idx, "noise")
                self._discard(out, idx, len(self._buf), "truncated")
            self._flush(out)
            self._base += len(self._buf)
            self._buf = b""
        return out

    @property
    def buffered(self) -> int:
        """Bytes held back waiting for more input."""
        return len(self._buf) + (len(self._pending[1]) if self._pending else 0)
