"""``--target hand``: programs of commands and silences sent to a hand over DDS, judged from the
HandState_ samples it publishes and their timestamps (``conformance.fuzz.hand.HandJudge``).

The IUT is a hand reached over real Cyclone DDS participants: ``sim`` / ``sim:process`` (the
simulated hand of ``plan``'s side) or ``dds:role=hand,side=...,domain=N[,launch=...]``. One IUT
is opened per campaign and reused: every program starts with a reset (every motor LOCK, kp = 0,
timeout bit clear, which clears any timeout and disarms the protection), so each program starts
from a known model whatever the previous one left.

A program is JSON (what a finding stores and ``fuzz replay`` re-sends)::

    [{"do": "command", "cmd": HANDCMD_JSON, "why": "valid|invalid|stop|resume"},
     {"do": "burst", "cmds": [HANDCMD_JSON, ...]},          # 100 us apart (the seed's rotate demo)
     {"do": "silence", "s": 1.2}]

Every state is judged at its source time (when the hand wrote it: ``dds_link.SourceClock``), and
the judge is told how late the harness was (each wake-up of its waits against the time it asked
for, and each state's reception minus source time): a timeout missed by no more than that is
inconclusive (``judge.inconclusive``), never a finding (docs/fuzzing.md).

Every state the harness takes is judged in order; a step ends by waiting until the hand has had
``settle`` to apply its last command and a few states have come, so an invariant is judged after
every step. :meth:`HandTarget.run` executes a whole program and returns the first violation.
"""

from __future__ import annotations

import time
from typing import Any, Self

from conformance.adapters.dds_link import SourceClock
from conformance.adapters.spec import IutSpecError, open_iut
from conformance.fuzz.hand import NS, SETTLE_S, HandJudge, Violation
from conformance.iut import HasHandEndpoint, IutFailure, IutUnreachable

BURST_GAP_S = 0.0001  # the seed's rotate demo publishes every 100 us
AFTER_STEP_S = 0.02  # after the settle time: a few more states (500 Hz: 10) to judge
_CACHE_MAX = 4096


def reset_command() -> dict[str, Any]:
    """Every motor LOCK, kp = kd = 0 (held), timeout bit clear: clears and disarms the protection."""
    from conformance.idl.jsonmap import hand_cmd_to_json
    from conformance.idl.types import STATUS_LOCK, make_hand_cmd

    return hand_cmd_to_json(make_hand_cmd(status=STATUS_LOCK, timeout=False))


def hand_endpoint(iut: object, side: str) -> Any:
    """The harness-as-controller DDS adapter of ``iut`` for ``side`` (IutSpecError if it has none)."""
    from conformance.adapters.dds import DdsIut

    if isinstance(iut, DdsIut):
        if iut.target.role != "hand":
            raise IutSpecError(f"--target hand needs an IUT in role hand, not {iut.target.role!r}")
        if iut.target.side != side:
            raise IutSpecError(f"the IUT is the {iut.target.side} hand; pass --side {iut.target.side}")
        return iut
    if isinstance(iut, HasHandEndpoint) and "hand" in iut.roles:
        return iut.dds(side)
    raise IutSpecError("--target hand needs a hand over DDS: sim, sim:process or dds:role=hand,side=...,domain=N")


class HandTarget:
    """One hand IUT; :meth:`run` a program, or :meth:`begin` / :meth:`step` / :meth:`check`."""

    def __init__(self, spec: str, options: dict[str, Any] | None = None, *, side: str = "left",
                 settle_s: float = SETTLE_S, motion: bool = True) -> None:
        self.spec, self.side, self.settle_s, self.motion = spec, side, settle_s, motion
        self.iut = open_iut(spec, **dict(options or {}))
        try:
            self.dds = hand_endpoint(self.iut, side)
            disc = self.dds.discover()
            if not disc.state_topics_used:  # its states come on a wrong topic only (STATE-007's diagnosis)
                raise IutUnreachable(f"{spec}: the {side} hand's states are published on "
                                     f"{', '.join(disc.stray_state_topics)}, not on "
                                     f"{' or '.join(self.dds.target.state_topics)}: nothing to fuzz on this run's "
                                     "topics (dex3-conformance run --role hand says so as STATE-007)")
            self.topic = disc.state_topics_used[0]
        except IutFailure as exc:  # silence, a wrong type, a dead launch: nothing to fuzz (exit 3)
            self.iut.close()
            raise IutUnreachable(f"{spec}: {exc.verdict}: {exc}") from exc
        except BaseException:
            self.iut.close()
            raise
        self._buf: list[Any] = []
        self._next = 0
        self._decoded: dict[bytes, Any] = {}
        self._taken_at = time.monotonic_ns()
        self._clock = SourceClock()
        self._inconclusive: list[dict[str, Any]] = []  # the earlier programs' judge.inconclusive
        self.dds.link.on_rx(self._rx)
        self.judge = HandJudge(side, settle_s=settle_s, motion=motion, start_ns=time.monotonic_ns())
        self.steps: list[dict[str, Any]] = []
        self.violation: Violation | None = None
        self.commands = 0
        self.step_count = 0

    def _rx(self, s: Any) -> None:  # DdsLink's receiving thread
        if s.direction == "rx" and s.kind == "HandState_" and s.layout == "current" and s.topic == self.topic:
            self._buf.append(s)

    # -- one program -------------------------------------------------------------------------
    def begin(self) -> None:
        """A new program: a fresh model, the reset command, and states to judge it by."""
        self._next = len(self._buf)  # what came before belongs to the previous program
        self._inconclusive += self.judge.inconclusive
        self.judge = HandJudge(self.side, settle_s=self.settle_s, motion=self.motion, start_ns=time.monotonic_ns())
        self.steps, self.violation = [], None
        self.step_count += 1  # the reset is a command sent like any other: a case of the budget
        self._command(reset_command())
        self._settle()

    def step(self, step: dict[str, Any]) -> None:
        """Execute one step (see the module doc) and record it."""
        self.steps.append(step)
        self.step_count += 1
        if self.violation is not None:
            return
        kind = step["do"]
        if kind == "command":
            self._command(step["cmd"])
            self._settle()
        elif kind == "burst":
            for k, c in enumerate(step["cmds"]):
                if k:
                    time.sleep(BURST_GAP_S)
                self._command(c)
            self._settle()
        elif kind == "silence" and step.get("why") == "closing":
            self._sleep(self.closing_silence() or 0.0)  # as long as this program's pending timeouts need
        elif kind == "silence":
            self._sleep(float(step["s"]))
        else:
            raise ValueError(f"unknown step {kind!r}")

    def check(self) -> Violation | None:
        """Judge every state taken so far; the first violation of this program (kept)."""
        if self.violation is None:
            self._drain()
        if self.violation is None:
            # silence is judged at the time the judged states were taken from the buffer (decoding
            # them takes time of its own)
            self.violation = self._crashed() or self.judge.silent(self._taken_at)
        return self.violation

    @property
    def inconclusive(self) -> list[dict[str, Any]]:
        """Every program's timeouts missed by no more than the harness was late (never findings)."""
        return self._inconclusive + self.judge.inconclusive

    def closing_silence(self) -> float | None:
        """Seconds of silence after which every pending timeout must have been reported, or None."""
        until = self.judge.pending_until(time.monotonic_ns())
        return None if until is None else round((until - time.monotonic_ns()) / NS, 3)

    def run(self, steps: list[dict[str, Any]]) -> Violation | None:
        """A whole program from a reset; the first violation, or None."""
        self.begin()
        if self.check() is not None:
            return self.violation
        for s in steps:
            self.step(s)
            if self.check() is not None:
                break
        return self.violation

    # -- I/O ---------------------------------------------------------------------------------
    def _command(self, cmd_json: dict[str, Any]) -> None:
        from conformance.idl.jsonmap import hand_cmd_from_json

        msg = hand_cmd_from_json(cmd_json)
        self._drain()  # states taken before this command are judged before it
        until = self.judge.hold_until(msg, time.monotonic_ns())
        if until is not None:
            self._sleep((until - time.monotonic_ns()) / NS)
            self._drain()
        sent = self.dds.publish(msg)  # its t_ns is its source time (dds_link)
        self.commands += 1
        self.judge.command(sent.t_ns, msg)

    def _settle(self) -> None:
        last = self.judge.last_accepted
        if last is not None:
            self._sleep((last - time.monotonic_ns()) / NS + self.settle_s + AFTER_STEP_S)

    def _sleep(self, seconds: float) -> None:
        """Wait, judging the states as they come (so decoding keeps up with the hand)."""
        end = time.monotonic() + max(0.0, seconds)
        while True:
            self._drain()
            left = end - time.monotonic()
            if left <= 0:
                return
            nap = min(left, 0.05)
            asked = time.monotonic_ns() + round(nap * NS)
            time.sleep(nap)
            woke = time.monotonic_ns()
            self.judge.late(woke, woke - asked)  # how late this wake-up was: the harness's own lateness

    def _decode(self, raw: bytes) -> Any:
        msg = self._decoded.get(raw)
        if msg is None:
            from conformance.idl import cdr
            from conformance.idl.types import HandState_

            try:
                msg = cdr.decode(HandState_, raw)
            except Exception as exc:  # noqa: BLE001 - any decoding failure is the finding
                msg = exc
            if len(self._decoded) >= _CACHE_MAX:
                self._decoded.clear()
            self._decoded[raw] = msg
        return msg

    def _drain(self) -> None:
        if self.violation is not None:
            return
        self._taken_at = time.monotonic_ns()
        end = len(self._buf)
        for s in self._buf[self._next:end]:
            self._clock.see(s)
            t = self._clock.mono_ns(s)
            self.judge.late(s.t_ns, s.t_ns - t)  # taken this long after the hand wrote it
            v = self.judge.state(t, self._decode(s.cdr), s.t_ns)
            if v is not None:
                self.violation = v
                break
        self._next = end
        if len(self._buf) > 200_000:  # a long campaign: drop what is judged
            del self._buf[:self._next]
            self._next = 0

    def _crashed(self) -> Violation | None:
        peer = getattr(self.dds, "peer", None) or getattr(self.iut, "child", None)
        rc = peer.exited() if peer is not None else None
        if rc is None:
            return None
        return Violation("crashed", "crash", f"the hand process {peer.describe_exit()}: {peer.output_tail()[-500:]}")

    def close(self) -> None:
        self.iut.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

