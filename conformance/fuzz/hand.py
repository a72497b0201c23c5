"""What a Dex3-1 hand must report after a sequence of commands, judged from the HandState_ samples
it publishes and their timestamps. Pure: times are integers (ns of one monotonic clock), passed in.

:class:`HandJudge` is fed, in the order they happened, the commands the harness sent (with the
time just before the write) and the states it received (with the time they were taken). It keeps
a model of each motor (docs/dds.md, "The simulated hand"; docs/protocol.md P-BRIDGE-2, P-STATE-3,
P-MODE-4, P-TIMEOUT-1, A13) and returns a :class:`Violation` for the first state that contradicts
it. Command acceptance is the one rule (``conformance.hand.command.command_refusal`` with a hand's
A22 choice, as the simulated hand applies it: 7 motors, id == index, status LOCK/FOC, finite
floats, kp, kd >= 0); a rejected command changes the model in nothing, not even the timeout timers.

Per motor, after an accepted command (its status, timeout bit, target q clamped into the limits):

- the reported mode byte has id == index and the status of the last accepted command;
- timeout: with the bit set, bit 7 of the reported mode must not appear before ``timeout_s``
  (1.0 s) after that command and must have appeared by ``timeout_s + tolerance_s`` (1.25 s); once
  reported it stays until a command with bit 0 clears it (a command with bit 1 is ignored by a
  timed-out motor); with the bit clear (or before any command) it must never appear;
- motion (``motion=True``): a driven joint (FOC, kp > 0) approaches and settles, whatever its
  curve (first-order, an overshoot that rings down, a dead band, a rate limit): from
  ``settle_s`` after its target was set it stays within ``settle_tolerance`` of it, before that
  it gets no farther from it than at the first judged state, plus ``approach_tolerance``
  (``conformance.checks.roles.common.Motion``, ``[params.motion]`` of checks.toml, A26; a command
  repeating a joint's target does not restart its settle time); a held one (LOCK, kp == 0, or
  timed out) does not move;
- every state decodes, has 7 motor states, every q is finite and inside the joint limits
  (P-STATE-3, with the catalogue's ``q_tolerance``), and every pressure value is a reading
  (>= 100000) or exactly the no-value marker 30000 (P-PRESS-1).

Times are source times: when the harness wrote a command, and when the hand wrote a state (its
DDS source timestamp, on the harness's clock), not when the harness got round to taking it. The
harness tells the judge how late it was (:meth:`HandJudge.late`: its loops' late wake-ups, and
reception minus source time of each state); a timeout reported past ``timeout_s + tolerance_s``
by no more than the harness was late since the command (docs/fuzzing.md, "A busy harness:
inconclusive, never a finding") is no violation: it is recorded in ``inconclusive``, and the
violation ``timeout-late`` comes only once the report is later than the limit plus that lateness.

States taken less than ``settle_s`` after an accepted command are checked for the last point only
(the hand may not have applied the command yet): the delivery latency is assumed below it, plus
however late the harness was since (a harness stopped just after a write delivers it late, and
an in-process simulator applies it late); the motion's settle time is counted likewise. A state
taken before an event already judged (the receiving thread stamps a batch before handing it over)
is skipped. Timing that cannot be judged unambiguously is avoided by the driver, not guessed: a
command with the timeout bit for a motor whose timeout is due within ``guard`` of now is held back
until the timeout must have been reported (:meth:`HandJudge.hold_until`).
"""

from __future__ import annotations

import math
from bisect import bisect_left
from dataclasses import dataclass, field
from typing import Any

from conformance.checks.roles.common import Motion
from conformance.codec.mode import RisMode, Status
from conformance.data.checks_toml import PARAMS
from conformance.hand.command import HAND_NEGATIVE_GAINS, command_refusal, mode_byte
from conformance.hand.model import HAND, PressureClass, classify_pressure, limits

NS = 1_000_000_000
STATUS_LOCK, STATUS_FOC = Status.LOCK, Status.FOC


_PARAMS = PARAMS
TIMEOUT_S = float(_PARAMS.get("timing", {}).get("timeout_s", 1.0))  # seed: "Default 1s timeout"
TOLERANCE_S = float(_PARAMS.get("timing", {}).get("timeout_tolerance_s", 0.25))  # A13: report within 1.25 s
Q_TOLERANCE = float(_PARAMS.get("envelope", {}).get("q_tolerance", 0.01))
SETTLE_S = 0.1  # assumed bound on delivering and applying a command (loopback, a loaded 2-core machine)
GUARD_BEFORE_S = 0.1  # a timeout-bit command this close before a due timeout is held back ...
GUARD_AFTER_S = 0.3  # ... until this long after it (past the 1.25 s limit, so the report is due)
SILENCE_LIMIT_S = 1.0  # no state for this long while the judge is asked: the hand went silent
MOTION_TOL = 1e-5  # rad: float32 rounding of a clamped target
LATE_FLOOR_NS = 1_000_000  # the harness's lateness below 1 ms is not recorded (loopback's own latency)
MOTION = Motion.from_params(_PARAMS)


@dataclass(frozen=True)
class Violation:
    """The first state (or silence) that contradicts the model."""

    what: str  # short, stable: the finding's signature ends with it
    cls: str  # a conformance.fuzz.oracles.FindingClass value
    detail: str
    evidence: dict[str, Any] = field(default_factory=dict)

    @property
    def signature(self) -> str:
        return f"{self.cls}:hand:{self.what}"


@dataclass
class MotorModel:
    status: int = STATUS_LOCK
    driven: bool = False
    target: float | None = None
    armed: bool = False
    armed_at: int | None = None  # tx time of the accepted command that set the timeout bit
    seen_at: int | None = None  # first state showing the timeout since then
    held_q: float | None = None  # q a held joint must keep
    set_at: int | None = None  # tx time of the command that set the current target
    start_dist: float | None = None  # distance to the target at the first state judged since


def command_problem(cmd: Any) -> str | None:
    """Why the hand must refuse HandCmd_ ``cmd`` (reference dataclass), or None: the one rule
    (``conformance.hand.command``) with a hand's A22 choice, as the simulated hand applies it."""
    refusal = command_refusal(cmd, negative_gains=HAND_NEGATIVE_GAINS)
    return None if refusal is None else refusal.message


class HandJudge:
    """The model of one hand (``side``); see the module docstring."""

    def __init__(self, side: str = "left", *, settle_s: float = SETTLE_S, timeout_s: float = TIMEOUT_S,
                 tolerance_s: float = TOLERANCE_S, q_tolerance: float = Q_TOLERANCE, motion: bool = True,
                 start_ns: int = 0) -> None:
        self.side = side
        self.lo, self.hi = limits(side)
        self.settle = round(settle_s * NS)
        self.timeout = round(timeout_s * NS)
        self.tolerance = round(tolerance_s * NS)
        self.q_tol = q_tolerance
        self.motion = motion
        self.motors = [MotorModel() for _ in range(HAND.motors)]
        self.start = start_ns
        self.frontier = start_ns  # time of the last event judged
        self.last_accepted: int | None = None
        self.invalid_since_valid = 0
        self.last_state: int | None = None  # when the last state judged was taken
        self.states = 0
        self.skipped_late = 0
        self.accepted = 0
        self.rejected = 0
        self.reports: list[float] = []  # seconds from an armed command to its timeout report
        # timeouts reported (or seen unreported) past the limit by no more than the harness was late
        self.inconclusive: list[dict[str, Any]] = []
        self._late: list[tuple[int, int]] = []  # (when, how late) the harness was, ns
        self._pressure_ok: Any = None

    # -- the harness's own lateness ----------------------------------------------------------
    def late(self, t: int, late_ns: int) -> None:
        """The harness was ``late_ns`` late at ``t`` (a wake-up of its loop, or a state it took
        that long after the hand wrote it). Kept as a staircase: an earlier lateness no larger than
        a later one is dropped (every window reaching the earlier reaches the later), so the list
        stays short and :meth:`late_within` is one bisection."""
        if late_ns <= LATE_FLOOR_NS:
            return
        if self._late and t < self._late[-1][0]:
            t = self._late[-1][0]  # stamped by another thread a little earlier: counted as later
        while self._late and self._late[-1][1] <= late_ns:
            self._late.pop()
        self._late.append((t, late_ns))

    def late_within(self, a: int, b: int) -> int:
        """How late the harness was, at worst, in a delay that ended at or after ``a`` (ns; ``b``,
        the end of the window, is the state being judged: what was recorded after it only makes
        the judgement more lenient)."""
        k = bisect_left(self._late, a, key=lambda e: e[0])
        return self._late[k][1] if k < len(self._late) else 0

    # -- commands --------------------------------------------------------------------------
    def hold_until(self, cmd: Any, now: int) -> int | None:
        """When ``cmd`` may be sent unambiguously, if not now: a motor the command arms whose
        timeout is due within [now - GUARD_AFTER, now + GUARD_BEFORE] (would the hand see it before
        or after its timeout?) holds it until GUARD_AFTER past the due time."""
        if command_problem(cmd) is not None:
            return None
        until = None
        for m, c in zip(self.motors, cmd.motor_cmd, strict=True):
            if not (RisMode.from_byte(mode_byte(c.mode)).timeout and m.armed and m.armed_at is not None):
                continue
            due = m.armed_at + self.timeout
            if due - round(GUARD_BEFORE_S * NS) <= now < due + round(GUARD_AFTER_S * NS):
                until = max(until or 0, due + round(GUARD_AFTER_S * NS))
        return until

    def pending_until(self, now: int) -> int | None:
        """When every timeout still to be reported must have been (GUARD_AFTER past the latest due
        time of an armed motor whose report has not been seen), if that is after ``now``."""
        dues = [m.armed_at + self.timeout + round(GUARD_AFTER_S * NS) for m in self.motors
                if m.armed and m.armed_at is not None and m.seen_at is None]
        until = max(dues, default=None)
        return until if until is not None and until > now else None

    def command(self, t: int, cmd: Any) -> str | None:
        """The harness sent HandCmd_ ``cmd`` at ``t``; returns why the hand must refuse it, or None."""
        problem = command_problem(cmd)
        self.frontier = max(self.frontier, t)
        if problem is not None:
            self.rejected += 1
            self.invalid_since_valid += 1
            return problem
        self.accepted += 1
        self.invalid_since_valid = 0
        self.last_accepted = t
        for i, (m, c) in enumerate(zip(self.motors, cmd.motor_cmd, strict=True)):
            mode = RisMode.from_byte(mode_byte(c.mode))
            bit, status = bool(mode.timeout), mode.status
            timed_out = m.armed and m.armed_at is not None and t >= m.armed_at + self.timeout
            if timed_out and bit:
                continue  # "needs control bit 0 to clear": still timed out, not driven
            driven = status == STATUS_FOC and c.kp > 0
            target = min(max(float(c.q), self.lo[i]), self.hi[i]) if driven else None
            same = driven and m.driven and m.seen_at is None and not timed_out and target == m.target
            self.motors[i] = MotorModel(status=status, driven=driven, target=target, armed=bit,
                                        armed_at=t if bit else None, set_at=m.set_at if same else t,
                                        start_dist=m.start_dist if same else None)
        return None

    # -- states ----------------------------------------------------------------------------
    def state(self, t: int, msg: Any, taken: int | None = None) -> Violation | None:
        """A HandState_ (reference dataclass; or an exception from decoding it) written at ``t``
        and taken by the harness at ``taken`` (default ``t``)."""
        if t < self.frontier:
            self.skipped_late += 1  # stamped before an event already judged: out of order, skip
            return None
        self.frontier = t
        self.states += 1
        self.last_state = t if taken is None else max(t, taken)
        ev = {"t_s": round((t - self.start) / NS, 6)}
        if isinstance(msg, Exception):
            return Violation("malformed-state", "protocol-error", f"a HandState_ that does not decode: {msg}", ev)
        ms = msg.motor_state
        if len(ms) != HAND.motors:
            return Violation("motor-count", "differential", f"{len(ms)} motor states, not {HAND.motors}", ev)
        if msg is not self._pressure_ok:  # identical states share one decoded object: check each once
            for j, p in enumerate(msg.press_sensor_state):
                for n, raw in enumerate(p.pressure):
                    if classify_pressure(raw).kind is PressureClass.OUT_OF_SPEC:
                        return Violation("pressure-out-of-spec", "differential",
                                         f"press_sensor_state[{j}].pressure[{n}] = {raw!r} is neither a reading "
                                         "(>= 100000) nor the no-value marker 30000 (P-PRESS-1)",
                                         {**ev, "sensor": j, "cell": n, "raw": raw})
            self._pressure_ok = msg
        for i, s in enumerate(ms):
            if not (math.isfinite(s.q) and self.lo[i] - self.q_tol <= s.q <= self.hi[i] + self.q_tol):
                return Violation("q-outside-limits", "differential",
                                 f"motor_state[{i}].q = {s.q!r} outside the {self.side} limits "
                                 f"[{self.lo[i]}, {self.hi[i]}] (P-STATE-3)", {**ev, "motor": i, "q": s.q})
        if self.last_accepted is None or t < self.last_accepted + self.settle + self.late_within(self.last_accepted, t):
            return None  # the hand may not have applied the last command yet (nor, if it was late, the harness sent it)
        for i, s in enumerate(ms):
            v = self._motor(i, s, t, ev)
            if v is not None:
                if self.invalid_since_valid and v.what not in ("timeout-early",):
                    v = Violation(v.what + "-after-invalid", "actuation-on-invalid",
                                  f"after {self.invalid_since_valid} invalid command(s) the hand must go on as "
                                  f"before: {v.detail}", v.evidence)
                return v
        return None

    def _motor(self, i: int, s: Any, t: int, ev: dict[str, Any]) -> Violation | None:
        m = self.motors[i]
        rm = RisMode.from_byte(mode_byte(s.mode))
        mode = rm.byte
        ev = {**ev, "motor": i, "mode": f"0x{mode:02x}", "q": s.q}
        if rm.motor_id != i:
            return Violation("mode-id", "differential", f"motor_state[{i}].mode 0x{mode:02x} has id {rm.motor_id}", ev)
        status = rm.status
        if status != m.status:
            return Violation("mode-status", "differential",
                             f"motor_state[{i}].mode 0x{mode:02x} reports status {status}; the last accepted "
                             f"command gave status {m.status}", ev)
        bit = bool(rm.timeout)
        if not m.armed:
            if bit:
                return Violation("timeout-unarmed", "differential",
                                 f"motor {i} reports a timeout (mode 0x{mode:02x}) though its last accepted command "
                                 "had the timeout bit clear (or there was none)", ev)
        else:
            assert m.armed_at is not None
            dt = (t - m.armed_at) / NS
            ev = {**ev, "since_armed_s": round(dt, 6)}
            if bit and m.seen_at is None:
                if t < m.armed_at + self.timeout:
                    return Violation("timeout-early", "differential",
                                     f"motor {i} reported the timeout {dt:.3f} s after the last command with the "
                                     f"timeout bit, before {self.timeout / NS:g} s (P-TIMEOUT-1, A13)", ev)
                m.seen_at = t
                m.held_q = s.q
                self.reports.append(dt)
                excess = t - (m.armed_at + self.timeout + self.tolerance)
                if 0 < excess <= self.late_within(m.armed_at, t):  # late, by no more than the harness was
                    self._inconclusive(i, m, t, dt)
            elif not bit and m.seen_at is not None:
                return Violation("timeout-cleared", "differential",
                                 f"motor {i} stopped reporting its timeout {dt:.3f} s after the last armed command, "
                                 "with no command with the timeout bit clear", ev)
            elif not bit and t > m.armed_at + self.timeout + self.tolerance:
                excess = t - (m.armed_at + self.timeout + self.tolerance)
                if excess <= self.late_within(m.armed_at, t):
                    # the harness's own delay could be the miss: judged on a later state
                    return None if not self.motion else self._motion(i, m, s, t, ev)
                return Violation("timeout-late", "differential",
                                 f"motor {i}: no timeout reported {dt:.3f} s after the last command with the timeout "
                                 f"bit (limit {(self.timeout + self.tolerance) / NS:g} s; P-TIMEOUT-1, A13)", ev)
        if not self.motion:
            return None
        return self._motion(i, m, s, t, ev)

    def _inconclusive(self, i: int, m: MotorModel, t: int, dt: float) -> None:
        assert m.armed_at is not None
        self.inconclusive.append({"motor": i, "what": "timeout-late", "since_armed_s": round(dt, 6),
                                  "limit_s": (self.timeout + self.tolerance) / NS,
                                  "harness_late_s": round(self.late_within(m.armed_at, t) / NS, 4),
                                  "t_s": round((t - self.start) / NS, 6)})

    def _motion(self, i: int, m: MotorModel, s: Any, t: int, ev: dict[str, Any]) -> Violation | None:
        if m.seen_at is not None or not m.driven:
            if m.held_q is None:
                m.held_q = s.q
            elif abs(s.q - m.held_q) > MOTION_TOL:
                why = "timed out" if m.seen_at is not None else "held (LOCK or kp = 0)"
                return Violation("moved-while-held", "differential",
                                 f"motor {i} is {why} but moved from {m.held_q!r} to {s.q!r}", ev)
            return None
        assert m.target is not None and m.set_at is not None
        dist = abs(s.q - m.target)
        if m.start_dist is None:
            m.start_dist = dist
        since = (t - m.set_at - self.late_within(m.set_at, t)) / NS  # the harness's lateness is not the hand's
        bound = MOTION.bound(since, m.start_dist)
        if dist > bound + MOTION_TOL:
            ev = {**ev, "target": m.target, "since_set_s": round(since, 6), "distance": dist}
            if MOTION.settled(since):
                return Violation("not-settled", "differential",
                                 f"motor {i} is {dist:.4f} rad from its target {m.target!r} {since:.3f} s after it was "
                                 f"set (must settle within {MOTION.settle_tolerance} rad by {MOTION.settle_s} s)", ev)
            return Violation("moved-away", "differential",
                             f"motor {i} moved away from its target {m.target!r}: distance {m.start_dist:.4f} -> "
                             f"{dist:.4f} rad, more than {MOTION.approach_tolerance} rad farther", ev)
        return None

    def silent(self, now: int) -> Violation | None:
        """A violation if no state has been taken for SILENCE_LIMIT_S (once the judge is that old),
        not counting how late the harness itself was meanwhile."""
        limit = round(SILENCE_LIMIT_S * NS)
        last = self.last_state if self.last_state is not None else self.start
        if now - last - self.late_within(last, now) > limit:
            return Violation("silent", "hang", f"no HandState_ for {(now - last) / NS:.2f} s", {})
        return None
