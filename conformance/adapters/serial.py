"""``serial:PATH`` and ``serial:pty``: RS485 motor frames over a serial line, framed by FrameReader.

- ``serial:pty``: the harness makes a pseudo-terminal pair (``conformance.adapters.pty``); the IUT
  gets the slave path. With ``launch="CMD ... {tty} ..."`` the harness starts the IUT itself
  (placeholders ``{tty}`` and ``{baud}``) and stops it on close; without it, ``peer_path`` tells
  the caller where to point the IUT.
- ``serial:PATH``: an existing device opened with pyserial (exclusive). Anything that is not a pty
  the harness created may be real hardware on a robot, so it needs ``allow_hardware=True`` (CLI
  ``--allow-hardware``); without it :func:`open_serial` raises IutSpecError before opening anything.

Options: ``baud`` (default 4 000 000, the Unitree RS485 bus rate), ``parity`` (N/E/O/M/S),
``stopbits`` (1, 1.5, 2), ``bytesize``; ``rs485=True`` turns on the kernel's RS485 mode through
pyserial with ``rts_level_for_tx``, ``rts_level_for_rx``, ``delay_before_tx``,
``delay_before_rx`` (a device without RS485 support is IutUnreachable, with the reason);
``timeout`` (s, default 1.0: how long :meth:`SerialIut.read` waits for frames from a silent
peer); ``frame_timeout`` (s, default 0.05: a started frame whose remaining bytes do not arrive in
that time is reported as a ``truncated`` discarded run instead of being held forever);
``capture``; ``launch``, ``env``, ``cwd``, ``ready_timeout`` (pty only: how long to wait, default
5 s, for the launched peer to open its end; bytes written before that would be lost, as opening
a port with pyserial flushes its input; a peer that exits or never opens it is IutUnreachable).

What callers may rely on: every received byte ends up exactly once in a frame or in a discarded
run (reasons ``noise``, ``crc``, ``truncated``), in stream order, with stream offsets that never
restart; ``stats`` counts frames, discarded runs and bytes per reason, read chunks and frames
that arrived split across reads. The adapter speaks the codec interface too: ``hello()`` lists
the ops ``serial.write`` ``{data}``, ``serial.read`` ``{frames, timeout}`` and
``serial.exchange`` ``{data, frames, timeout}`` (see :meth:`SerialIut.call`).
"""

from __future__ import annotations

import os
import select
import time
from bisect import bisect_right
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Any

import serial
import serial.rs485

from conformance.adapters.capture import CaptureWriter, failure_fields, open_capture
from conformance.adapters.launch import LaunchedPeer
from conformance.adapters.lifecycle import AdapterBase
from conformance.adapters.pty import PtyPair
from conformance.adapters.sandbox import sandbox_for_launch
from conformance.adapters.spec import HardwareRefused, IutSpecError, reject_unknown
from conformance.codec.layout import FRAME_LENGTH
from conformance.codec.reader import Discarded, Event, FrameEvent, FrameReader
from conformance.iut import (
    Hello,
    IutCrashed,
    IutError,
    IutTimeout,
    IutUnreachable,
)

DEFAULT_BAUD = 4_000_000
DEFAULT_TIMEOUT = 1.0
DEFAULT_FRAME_TIMEOUT = 0.05
_RS485_KEYS = ("rts_level_for_tx", "rts_level_for_rx", "delay_before_tx", "delay_before_rx")
LINE_OPTIONS = ("baud", "parity", "stopbits", "bytesize", "rs485", *_RS485_KEYS)
OPTIONS = (*LINE_OPTIONS, "timeout", "frame_timeout", "capture", "allow_hardware", "launch", "env", "cwd",
           "ready_timeout")
DEFAULT_READY_TIMEOUT = 5.0
_SETTLE = 0.02  # after the peer's open() shows in /proc, its pyserial still configures and flushes
OPS = ("hello", "serial.write", "serial.read", "serial.exchange")
_CHANNEL = "serial"
_READ = 1 << 16


@dataclass
class SerialRead:
    """What one :meth:`SerialIut.read` collected."""

    frames: list[FrameEvent] = field(default_factory=list)
    discarded: list[Discarded] = field(default_factory=list)
    chunks: int = 0
    timed_out: bool = False  # the wait ended by ``timeout`` before the wanted frames arrived
    elapsed: float = 0.0

    def to_json(self) -> dict[str, Any]:
        return {"frames": [f.raw.hex() for f in self.frames],
                "discarded": [{"offset": d.offset, "data": d.data.hex(), "reason": d.reason} for d in self.discarded],
                "timed_out": self.timed_out}


class _Link:
    """The harness's byte pipe: a pty master fd, or a pyserial port. Non-blocking reads."""

    def __init__(self, *, fd: int | None = None, port: serial.Serial | None = None) -> None:
        self.fd, self.port = fd, port

    def fileno(self) -> int:
        return self.fd if self.fd is not None else self.port.fileno()  # type: ignore[union-attr]

    def read(self) -> bytes:
        if self.port is not None:
            return self.port.read(self.port.in_waiting or 1)  # timeout=0: never blocks
        try:
            return os.read(self.fd, _READ)  # type: ignore[arg-type]
        except BlockingIOError:
            return b""

    def write(self, data: bytes, deadline: float) -> None:
        view = memoryview(data)
        while view:
            if self.port is not None:
                n = self.port.write(view) or 0
            else:
                try:
                    n = os.write(self.fd, view)  # type: ignore[arg-type]
                except BlockingIOError:
                    n = 0
            view = view[n:]
            if view:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise IutTimeout(f"serial write stalled with {len(view)} of {len(data)} bytes unsent")
                select.select([], [self.fileno()], [], left)


class SerialIut(AdapterBase):
    """A framed serial line to an IUT; see the module docstring."""

    def __init__(self, link: _Link, *, label: str, timeout: float = DEFAULT_TIMEOUT,
                 frame_timeout: float = DEFAULT_FRAME_TIMEOUT, capture: Any = None,
                 pty: PtyPair | None = None, peer: LaunchedPeer | None = None,
                 port: serial.Serial | None = None, baud: int = DEFAULT_BAUD) -> None:
        self.label = label
        self.timeout = float(timeout)
        self.frame_timeout = float(frame_timeout)
        self.baud = baud
        self._link, self._pty, self._peer, self._port = link, pty, peer, port
        self.peer_path = pty.peer_path if pty else None
        self._reader = FrameReader()
        self._base = 0  # stream offset where the current FrameReader started
        self._rx_total = 0
        self._chunk_starts: list[int] = []  # stream offsets where recent read chunks began
        self._last_rx = time.monotonic()
        self.stats: Counter[str] = Counter()
        self._closed = False
        self._cap: CaptureWriter | None
        self._cap, self._own_cap = open_capture(capture, iut=label, adapter="serial",
                                                extra={"baud": baud, "peer_path": self.peer_path})

    # -- bytes out -----------------------------------------------------------------------------
    def write(self, data: bytes) -> None:
        """Write all of ``data`` (bounded by ``timeout``); raises IutTimeout if the line stalls."""
        self._check_open()
        if self._cap is not None:
            self._cap.bytes("tx", _CHANNEL, data)
        self._link.write(data, time.monotonic() + self.timeout)
        self.stats["tx_bytes"] += len(data)

    def send_frames(self, frames: list[bytes]) -> None:
        self.write(b"".join(frames))

    # -- bytes in ------------------------------------------------------------------------------
    def read(self, frames: int | None = None, timeout: float | None = None, idle: float | None = None) -> SerialRead:
        """Collect received frames and discarded runs.

        Returns when ``frames`` frames have arrived, when nothing has arrived for ``idle`` seconds
        (if given), or after ``timeout`` seconds (default: the adapter's), whichever is first;
        ``timed_out`` says the last case happened while frames were still wanted. With neither
        ``frames`` nor ``idle``, it takes what arrives within ``timeout``."""
        self._check_open()
        t0 = time.monotonic()
        deadline = t0 + (self.timeout if timeout is None else timeout)
        out = SerialRead()
        fd = self._link.fileno()
        while True:
            data = self._link.read()
            now = time.monotonic()
            if data:
                self._take(data, out, now)
            elif self._reader.buffered and now - self._last_rx >= self.frame_timeout:
                self._flush_partial(out)  # a started frame that stopped: report it, do not hold it
            if frames is not None and len(out.frames) >= frames:
                break
            if idle is not None and now - self._last_rx >= idle and (out.frames or out.discarded or out.chunks):
                break
            if now >= deadline:
                out.timed_out = frames is not None
                break
            if data:
                continue  # drain everything already readable before sleeping
            wait = deadline - now
            if self._reader.buffered:
                wait = min(wait, max(0.0, self._last_rx + self.frame_timeout - now) + 1e-4)
            if idle is not None:
                wait = min(wait, max(0.0, self._last_rx + idle - now) + 1e-4)
            select.select([fd], [], [], wait)
        out.elapsed = time.monotonic() - t0
        return out

    @property
    def buffered(self) -> int:
        """Bytes the frame reader holds back (a started frame, an open discarded run): a read
        after ``frame_timeout`` of silence reports them."""
        return self._reader.buffered

    def expect_frames(self, n: int, timeout: float | None = None) -> SerialRead:
        """Like read(frames=n) but a shortfall raises: IutCrashed if a launched peer has exited,
        else IutTimeout; the exception carries the partial SerialRead as ``partial``."""
        got = self.read(frames=n, timeout=timeout)
        if len(got.frames) < n:
            exc = self._silence(f"{len(got.frames)} of {n} frames within {got.elapsed:.3f} s "
                                f"({sum(len(d.data) for d in got.discarded)} bytes discarded)")
            exc.partial = got  # type: ignore[attr-defined]
            if self._cap is not None:
                self._cap.event(_CHANNEL, "failure", **failure_fields(exc))
            raise exc
        return got

    def _take(self, data: bytes, out: SerialRead, now: float) -> None:
        if self._cap is not None:
            self._cap.bytes("rx", _CHANNEL, data)
        start = self._rx_total
        self._rx_total += len(data)
        self._last_rx = now
        self._chunk_starts.append(start)
        del self._chunk_starts[:-64]
        out.chunks += 1
        self.stats["chunks"] += 1
        self.stats["rx_bytes"] += len(data)
        self._account(self._reader.feed(data), out)

    def _flush_partial(self, out: SerialRead) -> None:
        consumed = self._rx_total - self._base
        self._account(self._reader.close(), out)
        self._reader = FrameReader()
        self._base += consumed

    def _account(self, events: list[Event], out: SerialRead) -> None:
        for ev in events:
            if self._base:  # offsets in the whole line's stream, not this reader's
                ev = (FrameEvent(ev.offset + self._base, ev.raw, ev.frame) if isinstance(ev, FrameEvent)
                      else replace(ev, offset=ev.offset + self._base))
            if isinstance(ev, FrameEvent):
                out.frames.append(ev)
                self.stats["frames"] += 1
                # Split across reads iff a later read chunk starts inside the frame.
                k = bisect_right(self._chunk_starts, ev.offset)
                if k < len(self._chunk_starts) and self._chunk_starts[k] < ev.offset + FRAME_LENGTH:
                    self.stats["split_frames"] += 1
            else:
                out.discarded.append(ev)
                self.stats[f"discarded_{ev.reason}_runs"] += 1
                self.stats[f"discarded_{ev.reason}_bytes"] += len(ev.data)

    def _silence(self, what: str) -> IutCrashed | IutTimeout:
        if self._peer is not None and self._peer.exited() is not None:
            tail = self._peer.output_tail()
            return IutCrashed(f"{self.label}: peer {self._peer.describe_exit()}: {what}"
                              + (f"; output tail:\n{tail}" if tail else ""))
        return IutTimeout(f"{self.label}: {what}")

    # -- the codec interface ---------------------------------------------------------------------
    def hello(self) -> Hello:
        return Hello(self.label, "", frozenset(OPS))

    def call(self, op: str, args: dict[str, Any] | None = None) -> dict[str, Any]:
        """``serial.write {data: hex}`` -> ``{written}``; ``serial.read {frames?, timeout?, idle?}``
        and ``serial.exchange {data, frames?, timeout?, idle?}`` -> ``SerialRead.to_json()``.
        A read that wanted ``frames`` and got fewer raises IutTimeout / IutCrashed."""
        args = args or {}
        if op == "hello":
            h = self.hello()
            return {"name": h.name, "version": h.version, "ops": sorted(h.ops)}
        if op not in OPS:
            raise IutError("unsupported", f"unknown op {op!r}")
        if op in ("serial.write", "serial.exchange"):
            try:
                data = bytes.fromhex(args["data"])
            except (KeyError, TypeError, ValueError):
                raise IutError("invalid", "data must be a hex string") from None
            self.write(data)
            if op == "serial.write":
                return {"written": len(data)}
        n, timeout, idle = args.get("frames"), args.get("timeout"), args.get("idle")
        got = self.expect_frames(n, timeout) if n is not None else self.read(None, timeout, idle)
        return got.to_json()

    def _check_open(self) -> None:
        if self._closed:
            raise IutUnreachable(f"{self.label}: adapter is closed")

    def close(self) -> None:
        """Idempotent and bounded: stops a launched peer, closes the port or pty, the capture."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._peer is not None:
                self._peer.close()
        finally:
            if self._port is not None:
                self._port.close()
            if self._pty is not None:
                self._pty.close()
            if self._cap is not None:
                self._cap.event(_CHANNEL, "close", **{k: v for k, v in self.stats.items()})
                if self._own_cap:
                    self._cap.close()


def _line_settings(options: dict[str, Any]) -> dict[str, Any]:
    """pyserial keyword arguments for the line options (parity, stop bits, byte size)."""
    out: dict[str, Any] = {}
    if "parity" in options:
        parity = str(options["parity"]).upper()[:1]
        if parity not in serial.PARITY_NAMES:
            raise IutSpecError(f"parity must be one of {', '.join(serial.PARITY_NAMES)}, not {options['parity']!r}")
        out["parity"] = parity
    if "stopbits" in options:
        if options["stopbits"] not in (1, 1.5, 2):
            raise IutSpecError("stopbits must be 1, 1.5 or 2")
        out["stopbits"] = options["stopbits"]
    if "bytesize" in options:
        if options["bytesize"] not in (5, 6, 7, 8):
            raise IutSpecError("bytesize must be 5..8")
        out["bytesize"] = options["bytesize"]
    return out


def _apply_rs485(port: serial.Serial, options: dict[str, Any], label: str) -> None:
    if not options.get("rs485"):
        if any(k in options for k in _RS485_KEYS):
            raise IutSpecError(f"{', '.join(k for k in _RS485_KEYS if k in options)} need rs485=true")
        return
    settings = serial.rs485.RS485Settings(**{k: options[k] for k in _RS485_KEYS if k in options})
    try:
        port.rs485_mode = settings
    except (ValueError, OSError, serial.SerialException) as exc:
        raise IutUnreachable(f"{label}: the device refuses RS485 mode: {exc}") from None


def open_serial(body: str, **options: Any) -> SerialIut:
    """Factory for ``serial:pty`` and ``serial:PATH`` (options in the module docstring)."""
    reject_unknown("serial", options, OPTIONS)
    if not body:
        raise IutSpecError("serial IUT needs a device: serial:PATH or serial:pty")
    baud = options.get("baud", DEFAULT_BAUD)
    if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
        raise IutSpecError(f"baud must be a positive integer, not {baud!r}")
    line = _line_settings(options)
    common = {k: options[k] for k in ("timeout", "frame_timeout", "capture") if k in options}
    if body == "pty":
        return _open_pty(baud, line, options, common)
    if "launch" in options or "ready_timeout" in options:
        raise IutSpecError("launch and ready_timeout are for serial:pty; an existing device's IUT is started by its owner")
    if not options.get("allow_hardware"):
        raise HardwareRefused(f"serial:{body} is not a pty this harness created, so it may be real hardware: "
                           "pass allow_hardware=True (CLI --allow-hardware) to use it")
    label = f"serial:{body}"
    try:
        port = serial.Serial(body, baud, timeout=0, write_timeout=None, exclusive=True, **line)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise IutUnreachable(f"{label}: cannot open: {exc}") from None
    try:
        _apply_rs485(port, options, label)
    except BaseException:
        port.close()
        raise
    return SerialIut(_Link(port=port), label=label, port=port, baud=baud, **common)


def _open_pty(baud: int, line: dict[str, Any], options: dict[str, Any], common: dict[str, Any]) -> SerialIut:
    if options.get("rs485"):
        raise IutSpecError("a pty has no RS485 mode; rs485 is for real devices")
    try:
        pair = PtyPair(baud, **line)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise IutUnreachable(f"serial:pty: cannot create a pseudo-terminal: {exc}") from None
    peer = None
    try:
        if "launch" in options:
            peer = LaunchedPeer(options["launch"], env=options.get("env"), cwd=options.get("cwd"),
                                sandbox=sandbox_for_launch(), tty=pair.peer_path, baud=baud)
            _wait_peer_open(peer, pair, float(options.get("ready_timeout", DEFAULT_READY_TIMEOUT)))
        return SerialIut(_Link(fd=pair.master_fd), label=f"serial:pty({pair.peer_path})", pty=pair, peer=peer,
                         baud=baud, **common)
    except BaseException:
        if peer is not None:
            peer.close()
        pair.close()
        raise


def _wait_peer_open(peer: LaunchedPeer, pair: PtyPair, timeout: float) -> None:
    """Return once the launched peer has its end open (or has written to it already, in case it
    came and went between two looks); IutUnreachable if it exits or never opens it."""
    path = pair.peer_path
    deadline = time.monotonic() + timeout
    while True:
        if peer.has_open(path):
            time.sleep(_SETTLE)
            return
        if select.select([pair.master_fd], [], [], 0)[0]:
            return
        if peer.exited() is not None:
            tail = peer.output_tail()
            raise IutUnreachable(f"serial:pty: the launched peer {peer.describe_exit()} without opening {path}"
                                 + (f"; output tail:\n{tail}" if tail else ""))
        if time.monotonic() >= deadline:
            raise IutUnreachable(f"serial:pty: the launched peer did not open {path} within {timeout:g} s")
        time.sleep(0.01)
