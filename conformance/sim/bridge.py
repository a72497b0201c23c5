"""The reference firmware bridge as a running program: HandCmd_ in over DDS, RS485 frames out on a tty.

A thin adapter around the pure :func:`conformance.bridge.cmd_to_frames`: one Cyclone participant
reads HandCmd_ on ``rt/dex3/<side>/cmd`` (raw CDR, decoded by the strict reference codec) and,
for each command, writes the seven 20-byte frames the reference gives under the profile to the
serial line, in motor order, in one write; a command the reference rejects (``BridgeRejected``:
wrong count, bad mode, NaN, or out of range under a strict profile) and a sample that does not
decode write nothing. Used by ``dex3-conformance bridge`` (``conformance/cli/bridge.py``) and,
with another ``frames`` function, by the bridge mutants of ``fixtures/mutants``.

Order of start-up (callers may rely on it): the tty is open before the DDS reader exists, so a
harness that has matched the reader can send at once and no frame is lost.

Safety: the DDS side stays inside the loopback envelope unless ``allow_hardware``
(``conformance.adapters.dds_config.check_network_envelope``), and the tty must be a pseudo-terminal
unless ``allow_hardware``: anything else may be a real RS485 bus with motors on it.
"""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Callable
from typing import Any

import serial

from conformance.adapters.dds_config import check_network_envelope
from conformance.adapters.dds_link import DdsLink, DdsSample
from conformance.adapters.pty import is_pty_slave
from conformance.bridge import BridgeRejected, cmd_to_frames
from conformance.codec.scaling import ScalingProfile, load_profile
from conformance.errors import SafetyRefusal
from conformance.hand.model import SIDES, cmd_topic
from conformance.idl.cyclone_config import loopback_config
from conformance.sim.model import SimConfigError

Frames = Callable[[Any], list[bytes]]  # HandCmd_ -> frames; raises BridgeRejected for "no frame"


def reference_frames(profile: ScalingProfile) -> Frames:
    return lambda cmd: cmd_to_frames(cmd, profile)


class BridgeNode:
    """A bridge for one hand on ``domain`` writing to ``tty``; :meth:`close` stops it (idempotent)."""

    def __init__(self, domain: int, tty: str, *, side: str = "left", profile: str = "dex3", baud: int = 4_000_000,
                 frames: Frames | None = None, interface: str = "lo", peers: tuple[str, ...] = ("127.0.0.1",),
                 allow_hardware: bool = False) -> None:
        check_network_envelope(domain, interface, peers, allow_hardware=allow_hardware)
        if side not in SIDES:
            raise SimConfigError(f"side must be one of {', '.join(SIDES)}, not {side!r}")
        if not allow_hardware and not is_pty_slave(tty):
            raise SafetyRefusal(f"{tty} is not a pseudo-terminal, so it may be a real RS485 bus with motors on it; "
                                "pass --allow-hardware to write frames to it")
        self.side, self.tty = side, tty
        self.frames = frames or reference_frames(load_profile(profile))
        self.counts: Counter[str] = Counter()
        self._lock = threading.Lock()
        try:
            self.port = serial.Serial(tty, baud, timeout=0, write_timeout=1.0)
        except ValueError as exc:  # pyserial's word for a setting it cannot use (a baud rate): the user's
            raise SimConfigError(f"cannot open {tty} at {baud} baud: {exc}") from None
        try:
            self.link = DdsLink(domain, loopback_config(domain, interface, peers))
        except BaseException:
            self.port.close()
            raise
        try:
            self.link.add_reader(cmd_topic(side), "HandCmd_")
            self.link.on_rx(self._on_cmd)
            self.link.start()
        except BaseException:
            self.link.close()
            self.port.close()
            raise
        self._closed = False

    def _on_cmd(self, sample: DdsSample) -> None:
        with self._lock:
            self.counts["received"] += 1
            try:
                cmd = sample.decode()
            except Exception:  # noqa: BLE001 - CdrError and friends: a sample we cannot read is not actuated
                self.counts["malformed"] += 1
                return
            try:
                out = self.frames(cmd)
            except BridgeRejected as exc:
                self.counts[f"rejected_{exc.kind}"] += 1
                return
            if out:
                self.port.write(b"".join(out))
                self.port.flush()
            self.counts["actuated"] += 1
            self.counts["frames"] += len(out)

    def stats(self) -> dict[str, Any]:
        with self._lock:
            return dict(self.counts, errors=list(self.link.errors))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.link.close()
        with self._lock:
            self.port.close()
