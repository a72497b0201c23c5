"""The Dex3-1 DDS types (current layout) as cyclonedds-python classes.

Callers may rely on:
- one ``IdlStruct`` dataclass per IDL struct of ``unitree_hg.idl`` (module
  ``unitree_hg::msg::dds_``), with the same name, field names, field order and field types;
- every class is ``@final`` and keyless, so XTypes identifiers and XCDR1 bytes equal what
  Cyclone DDS 0.10.2's idlc produces for ``conformance/idl/unitree_hg.idl`` (proved by
  ``tests/test_idl_typeids.py``);
- ``make_hand_cmd`` / ``make_hand_state`` build well-formed messages whose float fields already
  hold float32 values (so ``decode(encode(m)) == m`` for NaN-free messages).

The pre-2025 layouts live in ``conformance.idl.legacy``; they reuse these type names on purpose.
"""

from collections.abc import Sequence
from dataclasses import dataclass

from cyclonedds.idl import IdlStruct, types
from cyclonedds.idl import annotations as annotate

from conformance.codec.f32 import to_f32
from conformance.codec.mode import RisMode, Status
from conformance.hand.model import HAND

# Prefix for ``typename=``: cyclonedds-python writes the dots as ``::`` on the wire.
TYPENAME_PREFIX = "unitree_hg.msg.dds_."

#: Motor commands / motor states of one Dex3-1 hand (seed: 7 DoF; declared in hand.toml).
MOTOR_COUNT = HAND.motors
#: Pressure sensors per hand as the Python SDK sizes them (the C++ example uses 9).
DEFAULT_PRESS_SENSOR_COUNT = 7  # one-home: the Python SDK's size, not hand.toml's (SENSOR_MAX 9)

#: RIS_Mode status values (seed): bits 4-6 of the mode byte (the one enum: codec.mode.Status).
STATUS_LOCK = Status.LOCK
STATUS_FOC = Status.FOC


@dataclass
@annotate.final
class MotorCmd_(IdlStruct, typename=TYPENAME_PREFIX + "MotorCmd_"):
    # IDL `octet` is TK_BYTE; `types.uint8` would be TK_UINT8 and never match a C peer.
    mode: types.byte
    q: types.float32
    dq: types.float32
    tau: types.float32
    kp: types.float32
    kd: types.float32
    reserve: types.uint32


@dataclass
@annotate.final
class MotorState_(IdlStruct, typename=TYPENAME_PREFIX + "MotorState_"):
    mode: types.byte
    q: types.float32
    dq: types.float32
    ddq: types.float32
    tau_est: types.float32
    temperature: types.array[types.int16, 2]
    vol: types.float32
    sensor: types.array[types.uint32, 2]
    motorstate: types.uint32
    reserve: types.array[types.uint32, 4]


@dataclass
@annotate.final
class PressSensorState_(IdlStruct, typename=TYPENAME_PREFIX + "PressSensorState_"):
    pressure: types.array[types.float32, 12]
    temperature: types.array[types.float32, 12]
    lost: types.uint32
    reserve: types.uint32


@dataclass
@annotate.final
class IMUState_(IdlStruct, typename=TYPENAME_PREFIX + "IMUState_"):
    quaternion: types.array[types.float32, 4]
    gyroscope: types.array[types.float32, 3]
    accelerometer: types.array[types.float32, 3]
    rpy: types.array[types.float32, 3]
    temperature: types.int16


@dataclass
@annotate.final
class HandCmd_(IdlStruct, typename=TYPENAME_PREFIX + "HandCmd_"):
    motor_cmd: types.sequence[MotorCmd_]
    reserve: types.array[types.uint32, 4]


@dataclass
@annotate.final
class HandState_(IdlStruct, typename=TYPENAME_PREFIX + "HandState_"):
    motor_state: types.sequence[MotorState_]
    press_sensor_state: types.sequence[PressSensorState_]
    imu_state: IMUState_
    power_v: types.float32
    power_a: types.float32
    system_v: types.float32
    device_v: types.float32
    error: types.array[types.uint32, 2]
    reserve: types.array[types.uint32, 2]


#: The reference types in dependency order (nested types first).
ALL_TYPES: tuple[type[IdlStruct], ...] = (
    MotorCmd_, MotorState_, PressSensorState_, IMUState_, HandCmd_, HandState_,
)


def wire_type_name(cls: type[IdlStruct]) -> str:
    """The type name as announced on the wire, e.g. ``unitree_hg::msg::dds_::HandCmd_``."""
    return cls.__idl_typename__.replace(".", "::")


def ris_mode(motor_id: int, status: int = STATUS_FOC, timeout: bool = False) -> int:
    """The RIS_Mode byte: id in bits 0-3, status in bits 4-6, timeout in bit 7 (seed); a field
    out of range raises ``FieldRangeError`` (a ``ValueError``)."""
    return RisMode(motor_id, status, int(bool(timeout))).byte


def _checked_f32(name: str, value: float) -> float:
    try:
        return to_f32(float(value))
    except OverflowError:
        raise ValueError(f"{name}: {value!r} is outside float32 range") from None


def _per_motor(name: str, value: float | Sequence[float], count: int) -> list[float]:
    # A scalar applies to every motor; a sequence must give one value per motor.
    if isinstance(value, (int, float)):
        return [_checked_f32(name, value)] * count
    values = [_checked_f32(name, v) for v in value]
    if len(values) != count:
        raise ValueError(f"{name}: expected {count} values, got {len(values)}")
    return values


def make_hand_cmd(
    q: float | Sequence[float] = 0.0,
    dq: float | Sequence[float] = 0.0,
    tau: float | Sequence[float] = 0.0,
    kp: float | Sequence[float] = 0.0,
    kd: float | Sequence[float] = 0.0,
    *,
    timeout: bool = False,
    status: int = STATUS_FOC,
    motors: int = MOTOR_COUNT,
) -> HandCmd_:
    """A well-formed HandCmd_: ``motors`` commands, motor i has mode id=i, the given status
    (FOC by default) and timeout bit; q/dq/tau/kp/kd a scalar for all motors or one value per
    motor (rounded to float32); every reserve word zero.

    Raises ``ValueError`` for a wrong per-motor count or a value outside float32 range.
    """
    qs, dqs, taus = _per_motor("q", q, motors), _per_motor("dq", dq, motors), _per_motor("tau", tau, motors)
    kps, kds = _per_motor("kp", kp, motors), _per_motor("kd", kd, motors)
    return HandCmd_(
        motor_cmd=[
            MotorCmd_(mode=ris_mode(i, status, timeout), q=qs[i], dq=dqs[i], tau=taus[i],
                      kp=kps[i], kd=kds[i], reserve=0)
            for i in range(motors)
        ],
        reserve=[0, 0, 0, 0],
    )


def make_motor_state(index: int, q: float = 0.0) -> MotorState_:
    """A plausible MotorState_ for motor ``index``: FOC mode byte, position ``q``, rest zero."""
    return MotorState_(mode=ris_mode(index), q=to_f32(q), dq=0.0, ddq=0.0, tau_est=0.0,
                       temperature=[0, 0], vol=0.0, sensor=[0, 0], motorstate=0,
                       reserve=[0, 0, 0, 0])


def make_press_sensor_state(pressure: float = 0.0, temperature: float = 0.0) -> PressSensorState_:
    """A PressSensorState_ with all 12 pressures and temperatures set to the given values."""
    return PressSensorState_(pressure=[to_f32(pressure)] * 12, temperature=[to_f32(temperature)] * 12,
                             lost=0, reserve=0)


def make_imu_state() -> IMUState_:
    """An IMUState_ at rest: identity quaternion (w, x, y, z), everything else zero."""
    return IMUState_(quaternion=[1.0, 0.0, 0.0, 0.0], gyroscope=[0.0] * 3,
                     accelerometer=[0.0] * 3, rpy=[0.0] * 3, temperature=0)


def make_hand_state(
    q: float | Sequence[float] = 0.0,
    *,
    press_sensors: int = DEFAULT_PRESS_SENSOR_COUNT,
    motors: int = MOTOR_COUNT,
    power_v: float = 0.0,
    power_a: float = 0.0,
    system_v: float = 0.0,
    device_v: float = 0.0,
) -> HandState_:
    """A well-formed HandState_: ``motors`` motor states (position q, FOC mode byte with id=i),
    ``press_sensors`` zeroed pressure sensors (default 7 like the Python SDK; the C++ example
    uses 9), an IMU at rest, the given supply values, error and reserve words zero."""
    qs = _per_motor("q", q, motors)
    return HandState_(
        motor_state=[make_motor_state(i, qs[i]) for i in range(motors)],
        press_sensor_state=[make_press_sensor_state() for _ in range(press_sensors)],
        imu_state=make_imu_state(),
        power_v=_checked_f32("power_v", power_v), power_a=_checked_f32("power_a", power_a),
        system_v=_checked_f32("system_v", system_v), device_v=_checked_f32("device_v", device_v),
        error=[0, 0], reserve=[0, 0],
    )
