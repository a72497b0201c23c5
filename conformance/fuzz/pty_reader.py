"""A stream reader behind a real pseudo-terminal pair, for ``--target reader``.

    dex3-conformance fuzz --target reader --iut python:conformance.fuzz.pty_reader:PtyFrameReader

Each chunk of a fuzzed stream is written into the slave end of a pty (as a serial device would
send it) and read back from the master by the harness's own path (``conformance.adapters.pty``,
raw 8-bit line, 4 Mbaud), then fed to the reader under test (default the reference
``FrameReader``) in whatever pieces the kernel hands over; :meth:`close` waits (bounded) until
every written byte has come through. So the campaign's oracle (``targets.judge_stream``) checks the
reader's events are those of the reference on the same bytes *after* a real tty re-chunked them.
One pty pair is shared by the readers a campaign makes (streams run one after another); a byte
that does not arrive within ``TIMEOUT_S`` raises (a ``crash`` finding: the line lost data).

``PtyReader(factory)`` wraps any reader class the same way.
"""

from __future__ import annotations

import os
import select
import time
from typing import Any, ClassVar

from conformance.adapters.pty import PtyPair
from conformance.codec.reader import FrameReader

TIMEOUT_S = 1.0
_READ = 1 << 16


class PtyReader:
    """``feed(chunk)`` / ``close()`` like a stream reader; the bytes cross a pty first."""

    _pair: ClassVar[PtyPair | None] = None

    def __init__(self, factory: Any = FrameReader) -> None:
        self.inner = factory()
        self._owed = 0  # bytes written and not yet read back

    @classmethod
    def pair(cls) -> PtyPair:
        if PtyReader._pair is None:
            PtyReader._pair = PtyPair()
        return PtyReader._pair

    def _pump(self, wait: bool) -> list[Any]:
        pair, out = self.pair(), []
        deadline = time.monotonic() + TIMEOUT_S
        while self._owed > 0:
            try:
                data = os.read(pair.master_fd, _READ)
            except BlockingIOError:
                data = b""
            if data:
                self._owed -= len(data)
                out += self.inner.feed(data)
                continue
            if not wait:
                break
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"{self._owed} byte(s) written into the pty never came out")
            select.select([pair.master_fd], [], [], left)
        return out

    def feed(self, chunk: bytes) -> list[Any]:
        if chunk:
            self.pair().slave.write(chunk)
            self._owed += len(chunk)
        return self._pump(wait=False)

    def close(self) -> list[Any]:
        self.pair().slave.flush()
        return self._pump(wait=True) + self.inner.close()


class PtyFrameReader(PtyReader):
    """The reference ``FrameReader`` behind a pty (the ``python:`` target of the module doc)."""

    def __init__(self) -> None:
        super().__init__(FrameReader)
