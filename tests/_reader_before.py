"""The stream reader as it was before its fast path (issue 11), the oracle tests/test_reader_fast.py
compares the current one with (and bench/codec.py times beside it). Verbatim but for these lines.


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

from dataclasses import dataclass

from conformance.codec.crc import crc32_bytes
from conformance.codec.frame import MotorCmdFrame, frame_from_fields
from conformance.codec.layout import CRC_SPAN, FRAME_LENGTH, HEADER, STRUCT

_N = FRAME_LENGTH
_CRC_END = CRC_SPAN[1]
_unpack = STRUCT.unpack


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


class FrameReader:
    def __init__(self) -> None:
        self._buf = bytearray()
        self._base = 0  # stream offset of _buf[0]
        self._pending: tuple[int, bytearray, str] | None = None
        self._closed = False
        self.frames = 0
        self.discarded_bytes = 0

    def _discard(self, out: list[Event], start: int, end: int, reason: str) -> None:
        if end <= start:
            return
        offset = self._base + start
        data = self._buf[start:end]
        self.discarded_bytes += end - start
        p = self._pending
        if p is not None and p[2] == reason and p[0] + len(p[1]) == offset:
            p[1].extend(data)
            return
        self._flush(out)
        self._pending = (offset, bytearray(data), reason)

    def _flush(self, out: list[Event]) -> None:
        if self._pending is not None:
            offset, data, reason = self._pending
            out.append(Discarded(offset, bytes(data), reason))
            self._pending = None

    def feed(self, data: bytes | bytearray | memoryview) -> list[Event]:
        """Add bytes; return the events they complete, in stream order."""
        if self._closed:
            raise RuntimeError("feed() after close()")
        buf = self._buf
        buf += data
        out: list[Event] = []
        pos, n = 0, len(buf)
        while True:
            idx = buf.find(HEADER, pos)
            if idx < 0:
                # Keep a trailing FE: it may be the first half of a header.
                keep = 1 if n > pos and buf[-1] == HEADER[0] else 0
                self._discard(out, pos, n - keep, "noise")
                pos = n - keep
                break
            self._discard(out, pos, idx, "noise")
            pos = idx
            if n - idx < _N:
                break
            candidate = bytes(buf[idx: idx + _N])
            fields = _unpack(candidate)
            if crc32_bytes(candidate[:_CRC_END]) == fields[-1]:
                self._flush(out)
                out.append(FrameEvent(self._base + idx, candidate, frame_from_fields(*fields)))
                self.frames += 1
                pos = idx + _N
            else:
                nxt = buf.find(HEADER, idx + 1, idx + _N + 1)
                if nxt < 0 and n - idx == _N and buf[-1] == HEADER[0]:
                    break  # the last byte may start a header: wait for the next one
                end = nxt if nxt >= 0 else idx + _N
                self._discard(out, idx, end, "crc")
                pos = end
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
