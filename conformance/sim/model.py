"""The simulated Dex3-1 hand as a pure model: (state, command, time) -> state; state -> HandState_.

No clock, thread or I/O here: times are integers (nanoseconds, any monotonic origin) passed in as
data, so the same inputs always give the same state. ``conformance.sim.loop`` is the thin DDS
adapter that feeds it received commands and publishes what it reports.

Behaviour (docs/dds.md, "The simulated hand"; what callers and the hand-role checks rely on):

- **Commands.** A HandCmd_ is accepted as a whole or not at all (P-BRIDGE-2, "an invalid command
  actuates nothing"): it needs exactly 7 motor commands, mode id == index, status LOCK (0) or
  FOC (1), every float finite, kp >= 0 and kd >= 0, judged in that order over the whole command
  (``conformance.hand.command``, the bridge's rule with a hand's A22 choice). A rejected command
  changes nothing, not even the timeout timers (it is not a command). Reserve words are ignored (A23).
- **Joint response.** Per motor: FOC with kp > 0 drives the joint toward the commanded q, clamped
  into the joint limits, as a first-order system with time constant ``time_constant_s``
  (q(t) = target + (q0 - target) * exp(-t / T), dq = (target - q) / T, ddq = -dq / T). LOCK, or
  FOC with kp == 0 (Unitree's stop command), holds the joint where it is (dq = ddq = 0). q never
  leaves the joint limits (float32 rounding included). Gains, dq and tau only enter tau_est
  (kp * (target - q) + kd * (dq_des - dq) + tau), which is reported, not simulated.
- **Timeout protection (P-MODE-4, P-TIMEOUT-1, A13).** Per motor: when the last accepted command
  had the timeout bit (bit 7) set, and ``timeout_s`` (1 s) passes with no accepted command, the
  motor times out at exactly last_command + timeout_s: it stops driving (holds where it is) and
  reports ``motor_state[i].mode`` bit 7 = 1. Commands with bit 7 = 1 do not clear it (they are
  ignored for that motor, "needs control bit 0 to clear"); the first accepted command with bit
  7 = 0 clears it and drives again. A command with bit 7 = 0 disarms the protection.
- **Reported mode byte.** id | status << 4 | timed_out << 7, where status is the last accepted
  status of that motor (LOCK before any command).
- **Pressure (P-PRESS-1, A14).** ``press_sensors`` sensors (default 9, the C++ example's
  SENSOR_MAX) of 12 cells: cell n of sensor j reads "no value" (exactly 30000) when
  (12 j + n) % 5 == 4, else a valid reading 100000 + 1000 n + 150000 * closure (rounded to an
  integer), closure in [0, 1] the hand's mean normalised joint position. Temperatures 30 degC.
- **The rest.** IMU at rest (identity quaternion), power_v 24.0, power_a 0.3, system_v 24.0,
  device_v 5.0 (plausible constants, not Unitree figures), motor temperatures 30, vol 24.0, every
  error, sensor, motorstate and reserve word 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cache, lru_cache
from typing import Any, NamedTuple

from conformance.codec.f32 import F32_MAX, f32_inside, to_f32_finite
from conformance.codec.mode import RisMode, Status
from conformance.errors import UserError
from conformance.hand.command import HAND_NEGATIVE_GAINS, command_refusal, mode_byte
from conformance.hand.model import HAND, limits
from conformance.idl.types import (
    HandState_,
    IMUState_,
    MotorState_,
    PressSensorState_,
)

NS = 1_000_000_000
STATUS_LOCK, STATUS_FOC = Status.LOCK, Status.FOC
_POWER_A = 0.30000001192092896  # 0.3 as a float32
# IMU at rest (quaternion w x y z, gyroscope, accelerometer, rpy, temperature), then power_v, power_a,
# system_v, device_v, error[2], reserve[2]: constant, in wire order.
_IMU_AND_POWER = (1.0, 0.0, 0.0, 0.0, *[0.0] * 9, 30, 24.0, _POWER_A, 24.0, 5.0, 0, 0, 0, 0)
NO_VALUE = HAND.pressure_no_value
VALID_MIN = HAND.pressure_valid_min


class SimConfigError(UserError):
    """A simulated hand's (or bridge's) setting is out of range: the user's (exit 2)."""


@dataclass(frozen=True)
class SimParams:
    """What a simulated hand is configured with. ``initial_q`` None: every joint at mid-range."""

    side: str = "left"
    time_constant_s: float = 0.05
    timeout_s: float = 1.0
    press_sensors: int = HAND.pressure_sensors
    initial_q: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.side not in HAND.sides:
            raise SimConfigError(f"side must be left or right, not {self.side!r}")
        if not self.time_constant_s > 0 or not math.isfinite(self.time_constant_s):
            raise SimConfigError(f"time constant must be > 0 s, not {self.time_constant_s!r}")
        if not self.timeout_s > 0:
            raise SimConfigError(f"timeout must be > 0 s, not {self.timeout_s!r}")
        if not 0 <= self.press_sensors <= 64:
            raise SimConfigError(f"pressure sensor count {self.press_sensors} outside 0..64")
        if self.initial_q is not None and len(self.initial_q) != HAND.motors:
            raise SimConfigError(f"initial_q needs {HAND.motors} values")


class MotorSim(NamedTuple):
    """One motor (immutable; a NamedTuple because the 1 kHz loop replaces 7 of them per tick).
    ``target`` None: not driven (held)."""

    q: float
    dq: float = 0.0
    ddq: float = 0.0
    target: float | None = None
    kp: float = 0.0
    kd: float = 0.0
    tau: float = 0.0
    dq_des: float = 0.0
    status: int = STATUS_LOCK
    armed: bool = False  # the last accepted command had the timeout bit set
    last_cmd_ns: int | None = None
    timed_out: bool = False


@dataclass(frozen=True)
class HandSim:
    """The whole hand at time ``t_ns``; ``accepted``/``rejected`` count commands."""

    t_ns: int
    motors: tuple[MotorSim, ...]
    accepted: int = 0
    rejected: int = 0
    last_rejection: str = ""


_f32 = to_f32_finite  # finite values only in the 1 kHz loop
_bounds32 = lru_cache(maxsize=64)(f32_inside)


def _inside(x: float, lo: float, hi: float) -> float:
    """x clamped into [lo, hi] and rounded to a float32 that is still inside."""
    lo32, hi32 = _bounds32(lo, hi)
    return min(max(_f32(min(max(x, lo), hi)), lo32), hi32)


def initial_state(params: SimParams, t_ns: int = 0) -> HandSim:
    lo, hi = limits(params.side)
    qs = params.initial_q or tuple((a + b) / 2 for a, b in zip(lo, hi))
    return HandSim(t_ns, tuple(MotorSim(q=_inside(q, lo[i], hi[i])) for i, q in enumerate(qs)))


def command_problem(cmd: Any) -> str | None:
    """Why a HandCmd_ (the reference dataclass) must not actuate anything, or None if it may
    (:func:`conformance.hand.command.command_refusal`, a hand's choice for A22: refuse)."""
    refusal = command_refusal(cmd, negative_gains=HAND_NEGATIVE_GAINS)
    return None if refusal is None else refusal.message


def _advance_motor(m: MotorSim, t0: int, t1: int, params: SimParams, lo: float, hi: float) -> MotorSim:
    if t1 <= t0:
        return m
    if m.armed and not m.timed_out and m.last_cmd_ns is not None:
        deadline = m.last_cmd_ns + round(params.timeout_s * NS)
        if deadline <= t1:
            # Drive until the deadline, then stop driving and report the timeout; held afterwards.
            m = _respond(m, t0, max(t0, deadline), params, lo, hi)
            return m._replace(timed_out=True, target=None, dq=0.0, ddq=0.0)
    return _respond(m, t0, t1, params, lo, hi)


def _respond(m: MotorSim, t0: int, t1: int, params: SimParams, lo: float, hi: float) -> MotorSim:
    """The first-order response from t0 to t1 with no timeout in between."""
    if t1 <= t0:
        return m
    if m.target is None:
        return m._replace(dq=0.0, ddq=0.0) if (m.dq or m.ddq) else m
    tc = params.time_constant_s
    decay = math.exp(-(t1 - t0) / NS / tc)
    q = _inside(m.target + (m.q - m.target) * decay, lo, hi)
    dq = _f32((m.target - q) / tc)
    return m._replace(q=q, dq=dq, ddq=_f32(-dq / tc))


def advance(state: HandSim, t_ns: int, params: SimParams) -> HandSim:
    """The hand at ``t_ns`` (no earlier than ``state.t_ns``; an earlier time changes nothing)."""
    if t_ns <= state.t_ns:
        return state
    lo, hi = limits(params.side)
    motors = tuple(_advance_motor(m, state.t_ns, t_ns, params, lo[i], hi[i]) for i, m in enumerate(state.motors))
    return replace(state, t_ns=t_ns, motors=motors)


def apply_command(state: HandSim, cmd: Any, t_ns: int, params: SimParams) -> HandSim:
    """The hand after receiving HandCmd_ ``cmd`` at ``t_ns`` (advanced to ``t_ns`` first)."""
    state = advance(state, t_ns, params)
    problem = command_problem(cmd)
    if problem is not None:
        return replace(state, rejected=state.rejected + 1, last_rejection=problem)
    lo, hi = limits(params.side)
    motors = []
    for i, (m, c) in enumerate(zip(state.motors, cmd.motor_cmd)):
        mode = RisMode.from_byte(mode_byte(c.mode))
        timeout_bit, status = bool(mode.timeout), mode.status
        if m.timed_out and timeout_bit:
            motors.append(m)  # "needs control bit 0 to clear": still timed out, not driven
            continue
        driven = status == STATUS_FOC and c.kp > 0
        motors.append(m._replace(
            target=_inside(c.q, lo[i], hi[i]) if driven else None, kp=c.kp, kd=c.kd, tau=c.tau, dq_des=c.dq,
            status=status, armed=timeout_bit, last_cmd_ns=t_ns, timed_out=False,
            dq=m.dq if driven else 0.0, ddq=m.ddq if driven else 0.0))
    return replace(state, motors=tuple(motors), accepted=state.accepted + 1)


def closure(state: HandSim, side: str) -> float:
    """Mean normalised joint position in [0, 1] (the seed's printState normalisation)."""
    lo, hi = limits(side)
    vals = [min(1.0, max(0.0, (m.q - lo[i]) / (hi[i] - lo[i]))) for i, m in enumerate(state.motors)]
    return sum(vals) / len(vals)


def pressure_cells(sensor: int, closure_value: float) -> list[float]:
    """The 12 raw readings of one sensor: valid (>= 100000) or exactly 30000 (see module doc)."""
    return [NO_VALUE if (12 * sensor + n) % 5 == 4 else float(VALID_MIN + 1000 * n + round(150000 * closure_value))
            for n in range(12)]




def _tau_est(m: MotorSim) -> float:
    if m.target is None:
        return 0.0
    tau = m.kp * (m.target - m.q) + m.kd * (m.dq_des - m.dq) + m.tau
    return _f32(min(max(tau, -F32_MAX), F32_MAX))


@cache
def _mode_of(i: int, status: int, timed_out: bool) -> int:
    return RisMode(i, status, int(timed_out)).byte


def _mode(i: int, m: MotorSim) -> int:
    return _mode_of(i, m.status, m.timed_out)


@lru_cache(maxsize=16)
def _pressure_block(sensors: int, counts: int) -> tuple[float, ...]:
    """The flat (pressure[12], temperature[12], lost, reserve) values of every sensor."""
    c = counts / 150000
    return tuple(v for j in range(sensors) for v in (*pressure_cells(j, c), *[30.0] * 12, 0, 0))


def state_values(state: HandSim, params: SimParams) -> tuple[Any, ...]:
    """The fields of :func:`hand_state` flattened in wire order, for ``sim.wire.StatePacker.pack_values``
    (the fast path of the publishing loop; equal bytes are proved by the tests)."""
    c = closure(state, params.side)
    motors = tuple(v for i, m in enumerate(state.motors)
                   for v in (_mode(i, m), m.q, m.dq, m.ddq, _tau_est(m), 30, 30, 24.0, 0, 0, 0, 0, 0, 0, 0))
    return (len(state.motors), *motors, params.press_sensors, *_pressure_block(params.press_sensors, round(150000 * c)),
            *_IMU_AND_POWER)


def hand_state(state: HandSim, params: SimParams) -> HandState_:
    """The HandState_ the hand reports (reference dataclass; every float a finite float32)."""
    c = closure(state, params.side)
    return HandState_(
        motor_state=[MotorState_(mode=_mode(i, m), q=m.q, dq=m.dq, ddq=m.ddq,
                                 tau_est=_tau_est(m), temperature=[30, 30], vol=24.0, sensor=[0, 0], motorstate=0,
                                 reserve=[0, 0, 0, 0])
                     for i, m in enumerate(state.motors)],
        press_sensor_state=[PressSensorState_(pressure=pressure_cells(j, c), temperature=[30.0] * 12, lost=0, reserve=0)
                            for j in range(params.press_sensors)],
        imu_state=IMUState_(quaternion=[1.0, 0.0, 0.0, 0.0], gyroscope=[0.0] * 3, accelerometer=[0.0] * 3,
                            rpy=[0.0] * 3, temperature=30),
        power_v=24.0, power_a=_POWER_A, system_v=24.0, device_v=5.0, error=[0, 0], reserve=[0, 0])
