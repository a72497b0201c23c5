"""LEGACY: the pre-2025 Dex3-1 layouts (unitree_sdk2 before late 2024 / early 2025).

These classes carry the SAME type names as ``conformance.idl.types`` (``unitree_hg::msg::dds_::
HandCmd_`` etc.) but a different layout: that is the point, a driver built on them announces the
right names and still cannot control a current hand. Use them only as a negative case.

Differences from the current layout (``unitree_hg_legacy.idl``):
- ``HandCmd_``: no ``reserve`` array.
- ``HandState_``: motor_state, imu_state, press_sensor_state, power_v, power_a, reserve[2]
  (no system_v / device_v / error, and imu_state before press_sensor_state).
- ``PressSensorState_``: pressure[12], temperature[12] only (no lost / reserve).
``MotorCmd_``, ``MotorState_`` and ``IMUState_`` did not change; the current classes are reused.

Coexistence (callers may rely on it): both layouts can be used in one process and in one
DomainParticipant, on different topics and even on the same topic name. cyclonedds-python keys
its XTypes cache by class, not by type name, and Cyclone 11 keys topic types by type identifier,
so each reader only matches writers of its own layout (``tests/test_idl_dds.py`` proves it;
``docs/dds-notes.md`` has the details). The harness can therefore listen with both layouts at
once to tell which one a peer speaks.
"""

from collections.abc import Sequence
from dataclasses import dataclass

from cyclonedds.idl import IdlStruct, types
from cyclonedds.idl import annotations as annotate

from conformance.codec.f32 import to_f32
from conformance.idl.types import (
    DEFAULT_PRESS_SENSOR_COUNT,
    MOTOR_COUNT,
    TYPENAME_PREFIX,
    IMUState_,
    MotorCmd_,
    MotorState_,
    make_hand_cmd,
    make_imu_state,
    make_motor_state,
)


@dataclass
@annotate.final
class LegacyPressSensorState_(IdlStruct, typename=TYPENAME_PREFIX + "PressSensorState_"):
    pressure: types.array[types.float32, 12]
    temperature: types.array[types.float32, 12]


@dataclass
@annotate.final
class LegacyHandCmd_(IdlStruct, typename=TYPENAME_PREFIX + "HandCmd_"):
    motor_cmd: types.sequence[MotorCmd_]


@dataclass
@annotate.final
class LegacyHandState_(IdlStruct, typename=TYPENAME_PREFIX + "HandState_"):
    motor_state: types.sequence[MotorState_]
    imu_state: IMUState_
    press_sensor_state: types.sequence[LegacyPressSensorState_]
    power_v: types.float32
    power_a: types.float32
    reserve: types.array[types.uint32, 2]


#: The legacy types whose layout differs from the current one, nested types first.
LEGACY_TYPES: tuple[type[IdlStruct], ...] = (LegacyPressSensorState_, LegacyHandCmd_, LegacyHandState_)


def make_legacy_hand_cmd(
    q: float | Sequence[float] = 0.0,
    dq: float | Sequence[float] = 0.0,
    tau: float | Sequence[float] = 0.0,
    kp: float | Sequence[float] = 0.0,
    kd: float | Sequence[float] = 0.0,
    *,
    timeout: bool = False,
    motors: int = MOTOR_COUNT,
) -> LegacyHandCmd_:
    """A legacy HandCmd_ with the same motor commands ``make_hand_cmd`` would build."""
    current = make_hand_cmd(q, dq, tau, kp, kd, timeout=timeout, motors=motors)
    return LegacyHandCmd_(motor_cmd=current.motor_cmd)


def make_legacy_hand_state(
    *, press_sensors: int = DEFAULT_PRESS_SENSOR_COUNT, motors: int = MOTOR_COUNT,
    power_v: float = 0.0, power_a: float = 0.0,
) -> LegacyHandState_:
    """A legacy HandState_: motor i in FOC mode, zeroed sensors, IMU at rest."""
    return LegacyHandState_(
        motor_state=[make_motor_state(i) for i in range(motors)],
        imu_state=make_imu_state(),
        press_sensor_state=[
            LegacyPressSensorState_(pressure=[0.0] * 12, temperature=[0.0] * 12)
            for _ in range(press_sensors)
        ],
        power_v=to_f32(power_v), power_a=to_f32(power_a), reserve=[0, 0],
    )


def encode_legacy_hand_cmd(msg: LegacyHandCmd_) -> bytes:
    """XCDR1 little-endian bytes of a legacy HandCmd_ (204 bytes for 7 motors)."""
    from conformance.idl.cdr import CdrError, encode

    if type(msg) is not LegacyHandCmd_:
        raise CdrError(f"expected LegacyHandCmd_, got {type(msg).__name__}")
    return encode(msg)


def decode_legacy_hand_cmd(data: bytes) -> LegacyHandCmd_:
    """A legacy HandCmd_ from ``data``; ``CdrError`` for anything else (current layout too)."""
    from conformance.idl.cdr import decode

    return decode(LegacyHandCmd_, data)


def encode_legacy_hand_state(msg: LegacyHandState_) -> bytes:
    """XCDR1 little-endian bytes of a legacy HandState_ (1148 bytes for 7 + 7)."""
    from conformance.idl.cdr import CdrError, encode

    if type(msg) is not LegacyHandState_:
        raise CdrError(f"expected LegacyHandState_, got {type(msg).__name__}")
    return encode(msg)


def decode_legacy_hand_state(data: bytes) -> LegacyHandState_:
    """A legacy HandState_ from ``data``; ``CdrError`` for anything else (current layout too)."""
    from conformance.idl.cdr import decode

    return decode(LegacyHandState_, data)
