"""``dds:role=bridge,side=...,domain=N[,...],launch=CMD``: a firmware bridge under test, DDS in, RS485 out.

The harness plays the controller on DDS and the motors on the serial line: it publishes HandCmd_
on ``rt/dex3/<side>/cmd`` (a real Cyclone participant, ``dds_link.DdsLink``, in the loopback
envelope of ``dds_config``) and reads what the bridge writes on a serial line through the codec's
``FrameReader`` (``conformance.adapters.serial``).

- With ``launch=CMD`` the harness makes a pseudo-terminal pair (``conformance.adapters.pty``),
  keeps the master and gives the bridge the slave: placeholders ``{domain}``, ``{side}``,
  ``{config}`` (the generated Cyclone XML; ``CYCLONEDDS_URI`` is also set), ``{tty}`` (the slave's
  path), ``{baud}``, ``{profile}`` and ``{cmd_topic}``. Whole process group stopped on close.
- Without ``launch``, the ``tty`` option names the serial line of a bridge started by someone
  else (a device, or one end of a pty pair the user made). Anything the harness did not create may
  be real hardware, so it needs ``allow_hardware`` (as ``serial:PATH``). Neither: IutSpecError.

Options: ``tty``, ``baud`` (4 000 000), ``frame_timeout`` (0.05 s), ``profile`` (``{profile}``,
default ``dex3``; ``dex3-conformance run`` sets it to its ``--profile``), ``discovery_timeout`` (10 s),
``allow_hardware``, ``capture`` (one file for the DDS samples and the serial bytes), ``launch``,
``env``, ``cwd``.

:meth:`BridgeIut.observe` (callers may rely on it): discovery first (bounded: the bridge's HandCmd_
reader must match; a wrong announced type is ``IutTypeMismatch``, a reference-type reader that
never matches ``IutProtocolError``, nothing ever ``IutUnreachable`` (exit 3; ``IutTimeout`` when
the bridge was discovered before), a launched bridge that exited before any endpoint appeared
``IutUnreachable``, after ``IutCrashed``; failures carry ``details``), then each planned command at
its offset while the serial line is read for ``plan.duration_s``. Every frame the reader found
becomes a ``WireFrame(t, hex, after_command)`` (``t``: ``time.monotonic()`` when the read returned
it; ``after_command``: the index of the last command sent before ``t``); every discarded run too,
with its ``reason`` (``noise``, ``crc``, ``truncated``), and it is also listed in
``Observation.problems``. With ``allow_hardware`` a
command outside ``conformance.safety``'s envelope (the plan's invalid ones) is not sent; that is
noted in ``problems`` and its ``after_command`` slot stays empty (the checks say skipped).
"""

from __future__ import annotations

import tempfile
import time
from typing import Any, Self

from conformance.adapters.capture import open_capture
from conformance.adapters.dds_config import DdsTarget, target_from_body
from conformance.adapters.dds_link import DdsLink, DdsSample
from conformance.adapters.dds_peer import (
    LaunchesPeer,
    check_discovery_timeout,
    check_envelope,
    construct,
    discovery_details,
    exited_error,
    silence_causes,
)
from conformance.adapters.dds_types import IutTypeMismatch, judge_announced
from conformance.adapters.launch import LaunchedPeer
from conformance.adapters.spec import IutSpecError, reject_unknown
from conformance.errors import SafetyRefusal
from conformance.hand.model import cmd_topic
from conformance.iut import (
    IutProtocolError,
    IutTimeout,
    IutUnreachable,
)

OPTIONS = ("tty", "baud", "frame_timeout", "profile", "discovery_timeout", "allow_hardware", "capture", "launch",
           "env", "cwd")
DEFAULT_DISCOVERY_TIMEOUT = 10.0
_POLL_S = 0.05
_READ_SLICE_S = 0.01  # a frame's timestamp is at most this late
_MISMATCH_SETTLE_S = 0.3


class BridgeIut(LaunchesPeer):
    """The bridge behind one ``dds:role=bridge`` spec (see the module docstring)."""

    roles = frozenset({"bridge"})

    def __init__(self, target: DdsTarget, *, tty: str | None = None, baud: int = 4_000_000,
                 frame_timeout: float = 0.05, profile: str = "dex3",
                 discovery_timeout: float = DEFAULT_DISCOVERY_TIMEOUT, allow_hardware: bool = False,
                 capture: Any = None, env: dict[str, str] | None = None, cwd: str | None = None) -> None:
        from conformance.adapters.serial import open_serial

        self.target = target
        self.label = target.spec()
        self.cmd_topic = cmd_topic(target.side)
        self.allow_hardware = allow_hardware
        self.discovery_timeout = float(discovery_timeout)
        self.profile = profile
        self._closed = False
        self._seen = False  # an endpoint of the bridge was discovered at least once (exit 3 vs a verdict)
        self._peer: LaunchedPeer | None = None
        self._config_dir: tempfile.TemporaryDirectory[str] | None = None
        self.link: DdsLink | None = None
        self.serial: Any = None
        self._capture, self._own_capture = open_capture(capture, iut=self.label, adapter="dds-bridge",
                                                        extra={"domain": target.domain, "role": "bridge"})
        try:
            line = {"baud": baud, "frame_timeout": frame_timeout, "capture": self._capture}
            if tty is not None:
                self.serial = open_serial(tty, allow_hardware=allow_hardware, **line)
            else:
                self.serial = open_serial("pty", **line)
            self._choose_sandbox(bool(target.launch))
            self.link = DdsLink(target.domain, target.cyclone_xml(), capture=self._capture, sandbox=self.sandbox)
            self.link.add_writer(self.cmd_topic, "HandCmd_")
            self.link.start()
            if target.launch:
                self._launch(target.launch, env, cwd, baud)
        except BaseException:
            self.close()
            raise

    def _launch(self, cmd: str, env: dict[str, str] | None, cwd: str | None, baud: int) -> None:
        self._launch_peer(cmd, env, cwd, prefix="dex3-bridge-", tty=self.serial.peer_path, baud=baud,
                          profile=self.profile, cmd_topic=self.cmd_topic)

    @property
    def tty(self) -> str | None:
        """The serial line the bridge writes to: the pty slave handed to it, or the ``tty`` option."""
        return self.serial.peer_path or self.serial.label.partition(":")[2]

    # -- discovery ---------------------------------------------------------------------------
    def _check_peer(self) -> None:
        rc = self._peer.exited() if self._peer is not None else None
        if rc is None:
            return
        assert self._peer is not None
        # what DDS saw, not only what a poll noticed: a starved harness may poll after the bridge left
        seen = self._seen or (self.link is not None and self.link.reached())
        raise exited_error(self.label, self._peer, seen)

    def discover(self, timeout: float | None = None) -> Any:
        """Wait (bounded) until the bridge's HandCmd_ reader has matched the harness's writer."""
        from conformance.adapters.dds_observe import Discovery

        assert self.link is not None
        wait = self.discovery_timeout if timeout is None else timeout
        start = time.monotonic()
        deadline = start + wait
        first_bad: float | None = None
        expected = {self.cmd_topic: "HandCmd_"}
        while True:
            self._check_peer()
            matched = [m for m in self.link.matched() if m.topic == self.cmd_topic and m.kind == "reader"]
            findings = judge_announced(self.link.announced(), expected)
            self._seen = self._seen or bool(matched or findings)
            bad = [f for f in findings if f.mismatch]
            now = time.monotonic()
            if matched and not bad:
                return Discovery(matched=matched, findings=findings, state_topics_used=(), elapsed_s=now - start)
            if bad:
                first_bad = first_bad or now
                if matched or now - first_bad >= _MISMATCH_SETTLE_S or now >= deadline:
                    raise IutTypeMismatch(findings)
            if now >= deadline:
                break
            time.sleep(min(_POLL_S, max(0.0, deadline - now)))
        need = f"a HandCmd_ reader on {self.cmd_topic}"
        announced = [a for a in self.link.announced() if a.topic_name == self.cmd_topic]
        if findings:
            raise IutProtocolError(f"{self.label}: the bridge announces {len(findings)} endpoint(s) of the reference "
                                   f"type but none matched within {wait:g} s (needed: {need}): incompatible QoS? "
                                   "The harness writes RELIABLE, VOLATILE",
                                   details=discovery_details("protocol-error", announced, need, wait))
        silence = (f"{self.label}: silence: no endpoint of the bridge was discovered on {self.cmd_topic} "
                   f"within {wait:g} s (needed: {need}); {silence_causes(self.target.domain, self._peer is not None)}")
        if not self._seen:
            raise IutUnreachable(silence)  # nothing at all ever: not reached (exit 3)
        raise IutTimeout(silence, details=discovery_details("timeout", announced, need, wait))

    # -- traffic -----------------------------------------------------------------------------
    def publish(self, msg: Any) -> DdsSample:
        """Write one HandCmd_ (reference dataclass or its JSON mapping). With ``allow_hardware``
        a command outside the safety envelope raises ValueError before any byte goes out."""
        from conformance.idl import cdr, jsonmap

        assert self.link is not None
        if isinstance(msg, dict):
            msg = jsonmap.hand_cmd_from_json(msg)
        if self.allow_hardware:
            check_envelope(jsonmap.hand_cmd_to_json(msg), self.target.side)
        return self.link.write(self.cmd_topic, cdr.encode(msg))

    def observe(self, plan: Any) -> Any:
        """Run the ``bridge`` plan and return the Observation (see the module docstring)."""
        from conformance.adapters.dds_observe import announced_of, runq_probe, to_samples
        from conformance.checks.observation import Observation, WireFrame
        from conformance.checks.roles.wire import split_run

        if self._closed or self.link is None:
            raise IutUnreachable(f"{self.label}: adapter is closed")
        if plan.name != "bridge":
            raise IutUnreachable(f"{self.label}: the IUT's role is 'bridge'; plan {plan.name!r} needs another role")
        if plan.side != self.target.side:
            raise IutUnreachable(f"{self.label}: the IUT is the {self.target.side} hand's bridge but the run asked "
                                 f"for side {plan.side!r} (pass --side {self.target.side})")
        disc = self.discover()
        self.serial.read(timeout=0)  # anything written before the window is not the plan's
        events: list[tuple[float, Any]] = []
        sent: list[float | None] = []
        problems: list[str] = []
        wakes: list[tuple[float, float]] = []  # how late the harness's reads returned (docs/suite.md)
        self.link.start_recording()
        runq = runq_probe(self.peer)
        t0 = time.monotonic()
        try:
            for k, c in enumerate(plan.commands):
                self._pump(t0 + c.at_s, events, wakes)
                try:
                    sent.append(self.publish(c.msg).t_ns / 1e9)
                except SafetyRefusal as exc:  # kept back by the envelope (allow_hardware); nothing else is
                    sent.append(None)
                    problems.append(f"command {k} ({c.label}) not sent: {exc}")
            self._pump(t0 + plan.duration_s, events, wakes)
            t1 = time.monotonic()
        finally:
            recorded = self.link.stop_recording()
        got = self.serial.read(timeout=self.serial.frame_timeout * 2, idle=self.serial.frame_timeout)
        events += [(t1, ev) for ev in (*got.frames, *got.discarded)]
        frames = []
        for t, ev in sorted(events, key=lambda te: te[1].offset):
            after = max((k for k, ts in enumerate(sent) if ts is not None and ts <= t), default=None)
            reason = getattr(ev, "reason", None)
            if reason is None:
                frames.append(WireFrame(t, ev.raw.hex(), after, None))
                continue
            # the reader merges adjacent runs; frame-shaped pieces are kept apart, one per frame
            for offset, data in split_run(ev.offset, ev.data):
                frames.append(WireFrame(t, data.hex(), after, reason))
                problems.append(f"{len(data)} bytes discarded by the frame reader ({reason}) at stream offset "
                                f"{offset}, after command {after}: {data[:24].hex()}{'...' if len(data) > 24 else ''}")
        unsent = tuple(k for k, ts in enumerate(sent) if ts is None)
        return Observation(plan, (t0, t1), to_samples(recorded), frames, announced_of(disc.findings), problems, unsent,
                           wakes=wakes, iut_runq_s=runq())

    def _pump(self, until: float, events: list[tuple[float, Any]],
              wakes: list[tuple[float, float]] | None = None) -> None:
        """Read the serial line until ``until``, stamping what each read returns; a read that
        returned later than its timeout allows goes into ``wakes`` (when, how late)."""
        while True:
            left = until - time.monotonic()
            if left <= 0:
                return
            self._check_peer()
            slice_s = min(left, _READ_SLICE_S)
            asked = time.monotonic() + slice_s
            got = self.serial.read(frames=1, timeout=slice_s)
            now = time.monotonic()
            if wakes is not None and now > asked + 0.001:
                wakes.append((now, now - asked))
            events += [(now, ev) for ev in (*got.frames, *got.discarded)]

    # -- end ---------------------------------------------------------------------------------
    def close(self) -> None:
        """Idempotent and bounded: the launched bridge, the participant, the serial line."""
        if self._closed:
            return
        self._closed = True
        self._stop_peer()
        if self.link is not None:
            self.link.close()
        if self.serial is not None:
            self.serial.close()
        self._release()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_bridge(body: str, **options: Any) -> BridgeIut:
    """Factory for ``dds:role=bridge,...`` (``open_dds`` hands the body over; options above)."""
    reject_unknown("dds (role bridge)", options, OPTIONS)
    allow = bool(options.pop("allow_hardware", False))
    target = target_from_body(body, launch=options.pop("launch", None), allow_hardware=allow)
    tty = options.get("tty")
    if target.launch and tty is not None:
        raise IutSpecError("dds:role=bridge: give launch=CMD (the harness makes a pty and passes it as {tty}) or "
                           "tty=PATH (a bridge started elsewhere), not both")
    if not target.launch and tty is None:
        raise IutSpecError("dds:role=bridge needs launch=CMD (the harness makes a pseudo-terminal and passes its path "
                           "as {tty}, e.g. launch=dex3-conformance bridge --domain {domain} --side {side} --tty {tty}) "
                           "or, for a bridge started elsewhere, the serial line to read: --iut-opt tty=PATH "
                           "(with --iut-opt allow_hardware=true, since the harness did not create it)")
    check_discovery_timeout(options, DEFAULT_DISCOVERY_TIMEOUT)
    if target.state_topic is not None:
        raise IutSpecError("dds:role=bridge: state_topic does not apply (the bridge's output is the serial line)")
    return construct(BridgeIut, target, allow, options)
