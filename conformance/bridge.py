"""The reference firmware bridge: one HandCmd_ in, the seven RS485 motor frames out. Pure.

This is how this project reads what Unitree's on-robot service must do (docs/protocol.md, "The
bridge"): frame i carries motor_cmd[i]'s mode byte unchanged, res 0, and the five raw fields
the scaling profile gives for tau, dq, q, kp, kd (float32 widened to double). A command that
cannot be actuated safely produces no frame at all:

- the sequence does not hold exactly 7 motor commands (``invalid``);
- a mode byte's id is not its index, or its status is not LOCK or FOC (``invalid``);
- any of q, dq, tau, kp, kd is NaN or infinite (``nan``).

Checks run in that order over the whole command (structure before values), so an invalid mode
anywhere is reported before a NaN anywhere (docs/iut-protocol.md, ``bridge.cmd_to_frames``).

Values beyond a raw field's range follow the profile: ``dex3`` clamps, a strict profile rejects
(``range``).
"""

from __future__ import annotations

import math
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


def cmd_to_frame_values(cmd: Any, profile: ScalingProfile, *, status6: str = "refuse",
                        **overrides: str) -> list[MotorCmdFrame]:
    """See :func:`cmd_to_frames`."""
    motors = list(cmd.motor_cmd)
    if len(motors) != HAND.motors:
        raise BridgeRejected("invalid", f"motor_cmd holds {len(motors)} commands, expected {HAND.motors}")
    modes = []
    for i, m in enumerate(motors):
        mode = RisMode.from_byte(_mode_byte(m.mode))
        if mode.motor_id != i:
            raise BridgeRejected("invalid", f"motor_cmd[{i}].mode id is {mode.motor_id}, expected {i}")
        forwarded = status6 == "forward" and mode.status_class is StatusClass.KNOWN_UNNAMED
        if mode.status_class is not StatusClass.NAMED and not forwarded:
            raise BridgeRejected("invalid", f"motor_cmd[{i}].mode status {mode.status} is not LOCK or FOC")
        modes.append(mode)
    for i, m in enumerate(motors):
        for name in ("q", "dq", "tau", "kp", "kd"):
            if not math.isfinite(getattr(m, name)):
                raise BridgeRejected("nan", f"motor_cmd[{i}].{name} is not finite")
    out = []
    for i, (m, mode) in enumerate(zip(motors, modes)):
        try:
            raw = profile.to_raw(tau=m.tau, dq=m.dq, q=m.q, kp=m.kp, kd=m.kd, **overrides)
        except NonFiniteError as exc:
            raise BridgeRejected("nan", f"motor_cmd[{i}].{exc.field} is not finite") from None
        except CodecError as exc:
            raise BridgeRejected(exc.kind, f"motor_cmd[{i}]: {exc}") from None
        out.append(MotorCmdFrame(mode, **raw))
    return out


def cmd_to_frames(cmd: Any, profile: ScalingProfile, *, status6: str = "refuse", **overrides: str) -> list[bytes]:
    """The 20-byte frames, in motor order; raises :class:`BridgeRejected` instead of any frame.

    ``overrides`` may set ``rounding`` and ``saturation`` (as in the profile) for this call.
    ``status6="forward"``: the other reading of A3 (``conformance.checks.status6``), a status-6
    mode byte forwarded unchanged like LOCK/FOC; the reference refuses it."""
    return [f.encode() for f in cmd_to_frame_values(cmd, profile, status6=status6, **overrides)]
