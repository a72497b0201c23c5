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
The rule is :func:`conformance.hand.command.command_refusal`, shared with the simulated hand;
negative gains are actuated here (A22: ``BRIDGE_NEGATIVE_GAINS``), refused by a hand.

Values beyond a raw field's range follow the profile: ``dex3`` clamps, a strict profile rejects
(``range``).
"""

from __future__ import annotations

from typing import Any

from conformance.codec.errors import CodecError, NonFiniteError
from conformance.codec.frame import MotorCmdFrame
from conformance.codec.mode import RisMode
from conformance.codec.scaling import ScalingProfile
from conformance.hand.command import BRIDGE_NEGATIVE_GAINS, Refusal, Rule, command_refusal, mode_byte


class BridgeRejected(CodecError):
    """The bridge must not actuate this command; ``kind`` is ``invalid``, ``nan`` or ``range``.
    ``refusal``: the rule of :func:`conformance.hand.command.command_refusal` the command broke
    (its kind, rule, motor and field), or None for a value a strict profile refuses (``range``)."""

    def __init__(self, kind: str, message: str, refusal: Refusal | None = None) -> None:
        self.kind = kind
        self.refusal = refusal
        super().__init__(message)


def cmd_to_frame_values(cmd: Any, profile: ScalingProfile, *, status6: str = "refuse",
                        **overrides: str) -> list[MotorCmdFrame]:
    """See :func:`cmd_to_frames`."""
    refusal = command_refusal(cmd, negative_gains=BRIDGE_NEGATIVE_GAINS, status6=status6)
    if refusal is not None:
        raise BridgeRejected(refusal.kind, refusal.message, refusal)
    motors = list(cmd.motor_cmd)
    modes = [RisMode.from_byte(mode_byte(m.mode)) for m in motors]
    out = []
    for i, (m, mode) in enumerate(zip(motors, modes)):
        try:
            raw = profile.to_raw(tau=m.tau, dq=m.dq, q=m.q, kp=m.kp, kd=m.kd, **overrides)
        except NonFiniteError as exc:
            why = Refusal("nan", Rule.NON_FINITE, i, exc.field, f"motor_cmd[{i}].{exc.field} is not finite")
            raise BridgeRejected(why.kind, why.message, why) from None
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
