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
import zlib
from dataclasses import dataclass

from conformance.codec.frame import _MODES, MotorCmdFrame, _FrameSlots
from conformance.codec.layout import FRAME_LENGTH, HEADER, STRUCT

_N = FRAME_LENGTH
_unpack_from = STRUCT.unpack_from


@dataclass(frozen=True, slots=True)
class FrameEvent:
    offset: int  # stream offset of the frame's first byte
    raw: bytes
    frame: MotorCmdFrame


@dataclass(frozen=True, slots=True)
class Discarded:
    offset: int  # stream offset of the run's first byte
    data: bytes
    reason: str  # "noise", "crc" or "truncated"


Event = FrameEvent | Discarded



class _EventSlots:
    """FrameEvent's slot layout: the hot path fills one and assigns ``__class__`` (see
    ``conformance.codec.frame._FrameSlots``), the frozen constructor's per-field setattr costing
    more than the CRC check."""

    __slots__ = FrameEvent.__slots__  # type: ignore[attr-defined]


class _DiscardedSlots:
    __slots__ = Discarded.__slots__  # type: ignore[attr-defined]


_new = object.__new__

# The CRC check without a per-frame byte swap. Unitree's CRC is CRC-32/MPEG-2 over the frame's
# little-endian words read most significant byte first; bit-reversing every byte turns that
# non-reflected CRC into the reflected one zlib computes (same polynomial and init). So, for a
# copy of the buffer with every byte bit-reversed and every 4-byte word reversed (one copy per
# word alignment, made once per feed() when a candidate needs it), a candidate's 16 bytes and its
# CRC word, read there as 20 bytes, give zlib's CRC-32 residue for "CRC word = ~CRC": constant
# (_RESIDUE) exactly when the CRC matches. tests/test_reader.py proves it equal to crc32_bytes.
_BITREV = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))
_crc32 = zlib.crc32


def _crc_view(data: bytes, align: int) -> bytes:
    """``data[align:]`` (whole words) bit-reversed per byte, bytes reversed per 4-byte word."""
    end = align + (len(data) - align) // 4 * 4
    words = array.array("I", data[align:end].translate(_BITREV))
    words.byteswap()  # reverses the bytes of every 4-byte item, whatever the host's byte order
    return words.tobytes()


def _crc_residue() -> int:
    from conformance.codec.frame import frame_crc

    body = HEADER + bytes(_N - len(HEADER) - 4)
    return _crc32(_crc_view(body + frame_crc(body).to_bytes(4, "little"), 0))


_RESIDUE = _crc_residue()
assert array.array("I").itemsize == 4, "the CRC view needs 4-byte array words"


class FrameReader:
    def __init__(self) -> None:
        self._buf = bytearray()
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
        buf = self._buf
        buf += data
        snap = bytes(buf)  # slices of bytes are bytes: raw frames without a second copy
        out: list[Event] = []
        append = out.append
        views: list[bytes | None] = [None, None, None, None]  # _crc_view per alignment, made when needed
        find, base, crc32, residue, unpack_from, discard = snap.find, self._base, _crc32, _RESIDUE, _unpack_from, self._discard
        frames, modes = 0, _MODES
        pos, n = 0, len(snap)
        last, (head0, head1), size = n - _N, HEADER, _N
        new, event_slots, frame_slots, event_cls, frame_cls = _new, _EventSlots, _FrameSlots, FrameEvent, MotorCmdFrame
        while True:
            idx = find(HEADER, pos)
            if idx < 0:
                # Keep a trailing FE: it may be the first half of a header.
                keep = 1 if n > pos and snap[-1] == HEADER[0] else 0
                discard(out, pos, n - keep, "noise", snap)
                pos = n - keep
                break
            if idx > pos:
                discard(out, pos, idx, "noise", snap)
            pos = idx
            if n - idx < _N:
                break
            a = idx & 3
            view = views[a]
            if view is None:
                view = views[a] = _crc_view(snap, a)
            j = idx - a
            if crc32(view[j: j + _N]) == residue:
                if self._pending is not None:
                    self._flush(out)
                while True:  # intact frames back to back: same word alignment, so the same view
                    pos = idx + size
                    event = new(event_slots)
                    event.offset = base + idx
                    event.raw = snap[idx:pos]
                    _, mode, res, tor, spd, p, kp, kd, _ = unpack_from(snap, idx)
                    frame = new(frame_slots)  # frame_from_fields, inlined
                    frame.mode = modes[mode]
                    frame.tor_des = tor
                    frame.spd_des = spd
                    frame.pos_des = p
                    frame.k_pos = kp
                    frame.k_spd = kd
                    frame.res = res
                    frame.__class__ = frame_cls
                    event.frame = frame
                    event.__class__ = event_cls
                    append(event)
                    frames += 1
                    idx = pos
                    if idx > last or snap[idx] != head0 or snap[idx + 1] != head1:
                        break  # anything else: the general path, from the header search on
                    j = idx - a
                    if crc32(view[j: j + size]) != residue:
                        break
            else:
                nxt = find(HEADER, idx + 1, idx + _N + 1)
                if nxt < 0 and n - idx == _N and snap[-1] == HEADER[0]:
                    break  # the last byte may start a header: wait for the next one
                end = nxt if nxt >= 0 else idx + _N
                discard(out, idx, end, "crc", snap)
                pos = end
        self.frames += frames
        del buf[:pos]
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
                del self._buf[:idx + _N]
                self._base += idx + _N
                idx = self._buf.find(HEADER)
            if idx < 0:
                self._discard(out, 0, len(self._buf), "noise")
            else:
                self._discard(out, 0, idx, "noise")
                self._discard(out, idx, len(self._buf), "truncated")
            self._flush(out)
            self._base += len(self._buf)
            self._buf.clear()
        return out

    @property
    def buffered(self) -> int:
        """Bytes held back waiting for more input."""
        return len(self._buf) + (len(self._pending[1]) if self._pending else 0)
