"""Recording what an adapter sent and received, to a capture file (format: docs/capture.md).

Every adapter of this package takes a ``capture`` option: a path (the adapter opens and closes a
:class:`CaptureWriter` itself) or a :class:`CaptureWriter` (shared by several adapters; its owner
closes it). Records are JSON lines; the first line is a header. Writing is thread-safe (a DDS
adapter records from listener threads) and buffered; :meth:`CaptureWriter.close` flushes.
"""

from __future__ import annotations

import json
import os
import platform
import threading
import time
from pathlib import Path
from typing import IO, Any

from conformance import __version__
from conformance.iut import cause_of

#: The capture format's name and the version this writer produces: the one home of both
#: (``conformance.capture.format`` reads them from here).
FORMAT = "dex3-conformance-capture"
FORMAT_VERSION = 1


class CaptureWriter:
    """Appends records to ``path``; see docs/capture.md for each record's fields."""

    def __init__(self, path: str | os.PathLike[str], *, iut: str = "", adapter: str = "",
                 extra: dict[str, Any] | None = None) -> None:
        self.path = Path(path)
        self._lock = threading.Lock()
        self._fh: IO[str] | None = open(self.path, "w", encoding="utf-8")  # noqa: SIM115 (lives as long as the writer)
        self.records = 0
        header = {"format": FORMAT, "format_version": FORMAT_VERSION, "harness_version": __version__,
                  "python": platform.python_version(), "iut": iut, "adapter": adapter,
                  "wall_time_ns": time.time_ns(), "t0": time.monotonic_ns(), **(extra or {})}
        self._write(header, stamp=False)

    def _write(self, obj: dict[str, Any], *, stamp: bool = True) -> None:
        # The timestamp is taken under the lock, so records from several threads (a DDS receive
        # thread and the sender, say) are written in timestamp order.
        with self._lock:
            if self._fh is None:
                return  # closed: late records from a stopping thread are dropped, never raised
            if stamp:
                obj = {"t": time.monotonic_ns(), **obj}
            self._fh.write(json.dumps(obj, separators=(",", ":")) + "\n")
            self.records += 1

    def bytes(self, direction: str, channel: str, data: bytes, **fields: Any) -> None:
        """A raw byte chunk (serial): ``{"t", "dir", "ch", "hex"}``."""
        self._write({"dir": direction, "ch": channel, "hex": data.hex(), **fields})

    def line(self, direction: str, channel: str, line: bytes | str) -> None:
        """One shim line as it crossed the pipe: ``"json"`` if it is a JSON object, else ``"text"``."""
        text = line.decode("utf-8", "surrogateescape") if isinstance(line, bytes) else line
        text = text.rstrip("\n")
        try:
            obj = json.loads(text)
        except ValueError:
            obj = None
        rec: dict[str, Any] = {"dir": direction, "ch": channel}
        if isinstance(obj, dict):
            rec["json"] = obj
        else:
            rec["text"] = text
        self._write(rec)

    def message(self, direction: str, channel: str, obj: dict[str, Any]) -> None:
        """A JSON-able message (an in-process shim request/reply, a DDS sample as JSON)."""
        self._write({"dir": direction, "ch": channel, "json": obj})

    def event(self, channel: str, event: str, **fields: Any) -> None:
        """Something that is not traffic: ``start``, ``restart``, ``failure``, ``close``..."""
        self._write({"dir": "event", "ch": channel, "event": event, **fields})
        self.flush()  # events mark the places a reader of a crashed run most needs to see

    def flush(self) -> None:
        with self._lock:
            if self._fh is not None:
                self._fh.flush()

    def close(self) -> None:
        """Idempotent."""
        with self._lock:
            fh, self._fh = self._fh, None
        if fh is not None:
            fh.close()


def open_capture(capture: Any, *, iut: str, adapter: str,
                 extra: dict[str, Any] | None = None) -> tuple[CaptureWriter | None, bool]:
    """``(writer, owned)`` for an adapter's ``capture`` option (None, a path, or a writer).

    ``owned`` is True when the adapter opened the file and so must close it."""
    if capture is None or capture is False:
        return None, False
    if isinstance(capture, CaptureWriter):
        return capture, False
    return CaptureWriter(capture, iut=iut, adapter=adapter, extra=extra), True


def failure_fields(exc: BaseException) -> dict[str, Any]:
    """What a ``failure`` event records about an IutFailure (or IutUnreachable)."""
    out: dict[str, Any] = {"verdict": cause_of(exc), "message": str(exc)}
    last = getattr(exc, "last_request", None)
    if last is not None:
        out["last_request"] = last
    return out
