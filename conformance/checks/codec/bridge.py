"""BRIDGE-001..003: the firmware bridge's one HandCmd_ -> seven RS485 frames, over the shim op."""

from __future__ import annotations

import math
from typing import Any

from conformance.checks import status6
from conformance.checks.base import Case, CheckContext, CodecCheck, codec_check
from conformance.checks.verdict import Judgement, Verdict
from conformance.codec.mode import RisMode
from conformance.hand.model import HAND, limits
from conformance.shim.outcome import Outcome
from conformance.strategies import messages


def bridge_diagnosis(expected: list[str], got: Any, side: str) -> str | None:
    """Name the bridge bug the frame list ``got`` shows, if it is a known one."""
    if not isinstance(got, list):
        return None
    if len(got) != len(expected):
        if got == expected[:len(got)]:
            return f"sends only the first {len(got)} of {len(expected)} motor frames"
        return f"sends {len(got)} frames, not {len(expected)}"
    if sorted(got) == sorted(expected) and got != expected:
        from conformance.hand.model import HAND
        urdf = HAND.sides[side].urdf
        order = sorted(range(len(urdf)), key=lambda i: _urdf_rank(urdf[i]))
        if got == [expected[i] for i in order]:
            return "frames sent in URDF joint order instead of IDL (motor) order"
        return "frames sent in a different order than motor_cmd"
    return None


_WORDS = ["zero", "one", "two", "three", "four", "five", "six"]


def _urdf_rank(name: str) -> int:
    return _WORDS.index(name.rsplit("_", 1)[-1])


def _cmd(ctx: CheckContext, motors: list[dict[str, Any]]) -> dict[str, Any]:
    return {"profile": ctx.profile_arg, "hand_cmd": {"motor_cmd": motors, "reserve": [0, 0, 0, 0]}}


def _motor(i: int, status: int = 1, timeout: int = 0, **vals: Any) -> dict[str, Any]:
    return {"mode": RisMode(i, status, timeout).byte, "q": 0.0, "dq": 0.0, "tau": 0.0, "kp": 0.0, "kd": 0.0,
            "reserve": 0, **vals}


class _Bridge(CodecCheck):
    op = "bridge.cmd_to_frames"
    batch = 8

    def diagnose(self, args: dict[str, Any], expected: Outcome, got: Outcome, ctx: CheckContext) -> str | None:
        if expected.ok and got.ok:
            return bridge_diagnosis(expected.result["frames"], got.result.get("frames"), ctx.side)  # type: ignore[index,union-attr]
        return None


@codec_check("BRIDGE-001")
class ValidCommands(_Bridge):
    def strategy(self, ctx: CheckContext) -> Any:
        return messages.valid_hand_cmds(limits(ctx.side)).map(
            lambda c: {"profile": ctx.profile_arg, "hand_cmd": c})


@codec_check("BRIDGE-002")
class InvalidCommands(_Bridge):
    """No frame for: a wrong motor count, a mode id that is not its index, an undefined status
    (2-5, 7), a NaN or infinite value. An error reply or an empty frame list both mean no
    actuation. Status 6 (A3): refused or forwarded unchanged are both acceptable unless
    ``--accept status6=...`` pins one (``conformance.checks.status6``)."""

    def cases(self, ctx: CheckContext) -> list[Case]:
        ok = [_motor(i, kp=0.5, kd=0.1) for i in range(HAND.motors)]
        out = [Case(f"{n}-motors", _cmd(ctx, [_motor(i) for i in range(n)])) for n in (0, 1, 6, 8)]
        out.append(Case("id-not-index", _cmd(ctx, ok[:3] + [_motor(4)] + ok[4:])))
        out.append(Case("broadcast-id", _cmd(ctx, ok[:2] + [dict(_motor(2), mode=0x1F)] + ok[3:])))
        for status in range(2, 8):  # undefined 2-5 and 7; 6 is A3 (conformance.checks.status6)
            out.append(Case(f"status-{status}", _cmd(ctx, ok[:5] + [_motor(5, status=status)] + ok[6:])))
        for field in ("q", "dq", "tau", "kp", "kd"):
            for bad in ("nan", "inf", "-inf"):
                out.append(Case(f"{field}-{bad}", _cmd(ctx, ok[:1] + [_motor(1, **{field: bad})] + ok[2:])))
        return out

    def judge(self, args: dict[str, Any], expected: Outcome, got: Outcome,
              variants: dict[str, Outcome], ctx: CheckContext) -> Judgement:
        frames = got.result.get("frames") if got.ok else []  # type: ignore[union-attr]
        if status6.uses_status6(args["hand_cmd"]["motor_cmd"]):
            return _judge_status6(args, frames, ctx)
        if not got.ok:
            return Judgement.passed(f"refused ({got.error_kind})")
        if frames == []:
            return Judgement.passed("no frames")
        n = len(frames) if isinstance(frames, list) else "?"
        return Judgement.failed(f"expected no actuation frame (reference refuses: {expected.error_kind}), "
                                f"got {n} frames", "actuation on invalid input")


def forwarded_frames(hand_cmd: dict[str, Any], ctx: CheckContext) -> list[str]:
    """The frames of A3's forward reading: the status-6 mode byte carried unchanged."""
    from conformance.bridge import cmd_to_frames
    from conformance.idl import hand_cmd_from_json

    return [f.hex() for f in cmd_to_frames(hand_cmd_from_json(hand_cmd), ctx.profile, status6="forward")]


def _judge_status6(args: dict[str, Any], frames: Any, ctx: CheckContext) -> Judgement:
    if not frames:
        v, detail = status6.judge("refuse", ctx.accepts, "the status-6 command was refused (no frame)")
    elif frames == forwarded_frames(args["hand_cmd"], ctx):
        v, detail = status6.judge("forward", ctx.accepts, "the status-6 command was forwarded unchanged")
    else:
        return Judgement.failed(f"a status-6 command gave {len(frames) if isinstance(frames, list) else '?'} frames "
                                "that are neither none nor the command forwarded unchanged (A3)",
                                "frames differ from the forwarded status-6 command")
    return Judgement(Verdict(v), detail, variant="status6=" + ("refuse" if not frames else "forward"))


@codec_check("BRIDGE-003")
class SeedDemos(_Bridge):
    def cases(self, ctx: CheckContext) -> list[Case]:
        lo, hi = limits(ctx.side)
        mid = [(a + b) / 2 for a, b in zip(lo, hi)]
        amp = [(b - a) / 2 for a, b in zip(lo, hi)]
        rotate = [_motor(i, timeout=1, kp=0.5, kd=0.1,
                         q=mid[i] + amp[i] * math.sin(5000 / 20000.0 * math.pi)) for i in range(HAND.motors)]
        grip = [_motor(i, kp=1.5, kd=0.1, q=mid[i]) for i in range(HAND.motors)]
        stop = [_motor(i, timeout=1) for i in range(HAND.motors)]
        return [Case("rotate", _cmd(ctx, rotate)), Case("grip", _cmd(ctx, grip)), Case("stop", _cmd(ctx, stop))]
