"""The shim operations as data (docs/iut-protocol.md section 6): the one table of them. Pure.

One :class:`Op` per operation, in the order ``hello`` lists them: its arguments (required, then
optional), its result members, whether an ok answer makes something move (``actuating``: motor
frames sent, a frame accepted), the float comparison its answers fall back on when no check of
the catalogue names one (``floats``: ``exact``, ``f32`` or ``ulp4``, see
``conformance.checks.compare``), the fuzz target that exercises it (``target``) and an example
request with, where the docs give one, its documented result.

Read by the reference handler (which ops it serves and in which order), the fuzzer's oracles
(what actuates, the float fallback), :mod:`conformance.shim.examples` (the smoke round) and
tests/test_shim_ops.py, which holds the table against docs/iut-protocol.md section 6.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from conformance.codec.layout import RAW_FIELDS
from conformance.hand import HAND

_MODE = ("motor_id", "status", "timeout")
_SI = ("tau", "dq", "q", "kp", "kd")  # the order scale.to_raw reads them (tau -> tor_des, ...)
_OVERRIDES = ("rounding", "saturation")


@dataclass(frozen=True)
class Op:
    """One shim operation; see the module docstring."""

    name: str
    args: tuple[str, ...] = ()
    optional: tuple[str, ...] = ()
    result: tuple[str, ...] = ()
    actuating: bool = False
    floats: str = "exact"
    target: str | None = None  # "codec" or "bridge": the fuzz target; None: not fuzzed (hello, shutdown)
    example: dict[str, Any] | None = field(default=None, compare=False)  # None: made from another op's example
    expect: dict[str, Any] | None = field(default=None, compare=False)  # the documented result of ``example``


def _hand_cmd() -> dict[str, Any]:
    motors = [{"mode": 0x10 + i, "q": 0.25 * i, "dq": 0.0, "tau": 0.0, "kp": 1.5, "kd": 0.1, "reserve": 0}
              for i in range(HAND.motors)]
    return {"motor_cmd": motors, "reserve": [0, 0, 0, 4294967295]}


def _hand_state() -> dict[str, Any]:
    motor = {"mode": 0x10, "q": 0.5, "dq": 0.0, "ddq": 0.0, "tau_est": 0.0, "temperature": [30, 31],
             "vol": 24.0, "sensor": [0, 0], "motorstate": 0, "reserve": [0, 0, 0, 0]}
    sensor = {"pressure": [100000.0] * 6 + [30000.0] * 6, "temperature": [25.0] * 12, "lost": 0, "reserve": 0}
    imu = {"quaternion": [1.0, 0.0, 0.0, 0.0], "gyroscope": [0.0] * 3, "accelerometer": [0.0, 0.0, 9.8125],
           "rpy": [0.0] * 3, "temperature": 40}
    return {"motor_state": [motor] * 7, "press_sensor_state": [sensor] * 7, "imu_state": imu,
            "power_v": 24.0, "power_a": 0.5, "system_v": 12.0, "device_v": 5.0, "error": [0, 0], "reserve": [0, 0]}


FRAME = "feee1000000000005f140000ff7fff7f1a318e9e"  # the frame.encode example's frame

OPS: tuple[Op, ...] = (
    Op("hello", result=("name", "version", "ops"), example={}),
    Op("mode.pack", args=_MODE, result=("mode",), target="codec",
       example={"motor_id": 3, "status": 1, "timeout": 1}, expect={"mode": 147}),
    Op("mode.unpack", args=("mode",), result=_MODE, target="codec",
       example={"mode": 147}, expect={"motor_id": 3, "status": 1, "timeout": 1}),
    Op("crc32", args=("data",), result=("crc",), target="codec",
       example={"data": "01000000020000000300000004000000"}, expect={"crc": 2505761789}),
    Op("frame.encode", args=(*_MODE, *RAW_FIELDS), optional=("res",), result=("frame",), target="codec",
       example={"motor_id": 0, "status": 1, "timeout": 0, "tor_des": 0, "spd_des": 0, "pos_des": 5215,
                "k_pos": 32767, "k_spd": 32767}, expect={"frame": FRAME}),
    Op("frame.decode", args=("frame",), result=(*_MODE, *RAW_FIELDS, "res"), actuating=True, target="codec",
       example={"frame": FRAME}),
    Op("scale.to_raw", args=("profile", *_SI), optional=_OVERRIDES, result=RAW_FIELDS, target="codec",
       example={"profile": "dex3", "tau": 0.0, "dq": 0.0, "q": 1.0, "kp": 1.5, "kd": 0.1},
       expect={"tor_des": 0, "spd_des": 0, "pos_des": 5215, "k_pos": 32767, "k_spd": 32767}),
    Op("scale.from_raw", args=("profile", *RAW_FIELDS), optional=_OVERRIDES, result=_SI, floats="ulp4",
       target="codec", example={"profile": "dex3", "tor_des": 0, "spd_des": 0, "pos_des": 5215, "k_pos": 100,
                                "k_spd": 100}),
    Op("hand_cmd.encode", args=("hand_cmd",), result=("cdr",), target="codec", example={"hand_cmd": _hand_cmd()}),
    Op("hand_cmd.decode", args=("cdr",), result=("hand_cmd",), target="codec"),
    Op("hand_state.encode", args=("hand_state",), result=("cdr",), target="codec",
       example={"hand_state": _hand_state()}),
    Op("hand_state.decode", args=("cdr",), result=("hand_state",), target="codec"),
    Op("bridge.cmd_to_frames", args=("profile", "hand_cmd"), optional=_OVERRIDES, result=("frames",),
       actuating=True, target="bridge", example={"profile": "dex3", "hand_cmd": _hand_cmd()}),
    Op("shutdown", example={}),
)

BY_NAME: dict[str, Op] = {op.name: op for op in OPS}
NAMES: tuple[str, ...] = tuple(BY_NAME)


def target_ops(target: str) -> tuple[str, ...]:
    """The ops a fuzz target exercises, in table order (``codec`` or ``bridge``)."""
    return tuple(op.name for op in OPS if op.target == target)


def actuating_ops() -> frozenset[str]:
    """The ops whose ok answer makes something move."""
    return frozenset(op.name for op in OPS if op.actuating)
