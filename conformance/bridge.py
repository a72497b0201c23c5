"""The reference firmware bridge: one HandCmd_ in, the seven RS485 motor frames out. Pure.

This is how this project reads what Unitree's on-robot service must do (docs/protocol.md, "The
bridge"): frame i carries motor_cmd[i]'s mode byte unchanged, res 0, and the five raw fields
the scaling profile gives for tau, dq, q, kp, kd (float32 widened to double). A command that
cannot be actuated safely produces no frame at all:

- the sequence does not hold exactly 7 motor commands (``invalid``);
- a mode byte's id is not its index, or its status is not LOCK or FOC (``invalid``);
- any of q, dq, tau, kp, kd is NaN or infinite (``nan``).

Values beyond a raw field's range follow the profile: ``dex3`` clamps, a strict profile rejects
(``range``).
"""

from __future__ import annotations

from typing import Any

from conformance.codec.errors import CodecError, NonFiniteError
from conformance.codec.frame import MotorCmdFrame
from conformance.codec.mode import RisMode, StatusClass
from conformance.codec.scaling import ScalingProfile
from conformance.hand.model import HAND


class BridgeRejected(CodecError):
    """The bridge must not actuate this command; ``kind`` is ``invalid``, ``nan`` or ``range``."""

    def __init__(self, kind: str, message: str) -> None:
        self.kind = kind
        super().__init__(message)


def _mode_byte(m: Any) -> int:
    return m[0] if isinstance(m, (bytes, bytearray)) else int(m)


def cmd_to_frame_values(cmd: Any, profile: ScalingProfile) -> list[MotorCmdFrame]:
    motors = list(cmd.motor_cmd)
    if len(motors) != HAND.motors:
        raise BridgeRejected("invalid", f"motor_cmd holds {len(motors)} commands, expected {HAND.motors}")
    out = []
    for i, m in enumerate(motors):
        mode = RisMode.from_byte(_mode_byte(m.mode))
        if mode.motor_id != i:
            raise BridgeRejected("invalid", f"motor_cmd[{i}].mode id is {mode.motor_id}, expected {i}")
        if mode.status_class is not StatusClass.NAMED:
            raise BridgeRejected("invalid", f"motor_cmd[{i}].mode status {mode.status} is not LOCK or FOC")
        try:
            raw = profile.to_raw(tau=m.tau, dq=m.dq, q=m.q, kp=m.kp, kd=m.kd)
        except NonFiniteError as exc:
            raise BridgeRejected("nan", f"motor_cmd[{i}].{exc.field} is not finite") from None
        except CodecError as exc:
            raise BridgeRejected(exc.kind, f"motor_cmd[{i}]: {exc}") from None
        out.append(MotorCmdFrame(mode, **raw))
    return out


def cmd_to_frames(cmd: Any, profile: ScalingProfile) -> list[bytes]:
    """The 20-byte frames, in motor order; raises :class:`BridgeRejected` instead of any frame."""
    return [f.encode() for f in cmd_to_frame_values(cmd, profile)]
