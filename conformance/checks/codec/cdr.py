"""CDR-*: HandCmd_ / HandState_ as XCDR1 little-endian samples (4-byte encapsulation header)."""

from __future__ import annotations

from typing import Any

from conformance.checks.base import Case, CheckContext, CodecCheck, codec_check
from conformance.checks.compare import diff
from conformance.checks.verdict import Judgement, Verdict
from conformance.shim.outcome import Outcome
from conformance.strategies import messages


def legacy_hand_state_hex(state: dict[str, Any]) -> str | None:
    """The pre-2025 layout's bytes for the same state (what a legacy encoder writes), or None."""
    from conformance.idl.jsonmap import from_json
    from conformance.idl.legacy import LegacyHandState_, encode_legacy_hand_state

    try:
        legacy = {"motor_state": state["motor_state"], "imu_state": state["imu_state"],
                  "press_sensor_state": [{"pressure": p["pressure"], "temperature": p["temperature"]}
                                         for p in state["press_sensor_state"]],
                  "power_v": state["power_v"], "power_a": state["power_a"], "reserve": state["reserve"]}
        return encode_legacy_hand_state(from_json(LegacyHandState_, legacy)).hex()
    except (KeyError, TypeError, ValueError):
        return None


def legacy_hand_cmd_hex(cmd: dict[str, Any]) -> str | None:
    from conformance.idl.jsonmap import from_json
    from conformance.idl.legacy import LegacyHandCmd_, encode_legacy_hand_cmd

    try:
        return encode_legacy_hand_cmd(from_json(LegacyHandCmd_, {"motor_cmd": cmd["motor_cmd"]})).hex()
    except (KeyError, TypeError, ValueError):
        return None


class _Encode(CodecCheck):
    batch = 8
    msg_key = ""

    def legacy(self, msg: dict[str, Any]) -> str | None:
        """The message in the legacy layout (hex), for diagnosis; each encode check defines it."""
        raise TypeError(f"{type(self).__name__} must say how its message looks in the legacy layout")

    def judge(self, args: dict[str, Any], expected: Outcome, got: Outcome,
              variants: dict[str, Outcome], ctx: CheckContext) -> Judgement:
        d = diff(expected, got)
        if d is None:
            return Judgement.passed()
        if got.ok and got.result.get("cdr") == self.legacy(args[self.msg_key]):  # type: ignore[union-attr]
            return Judgement(Verdict.TYPE_MISMATCH, d, diagnosis=f"the bytes are the legacy (pre-2025) "
                             f"{self.msg_key} layout; a current hand or driver cannot read them")
        diagnosis = None
        if got.ok and isinstance(got.result.get("cdr"), str) and expected.ok:  # type: ignore[union-attr]
            e, g = expected.result["cdr"], got.result["cdr"]  # type: ignore[index]
            if len(e) != len(g):
                diagnosis = f"sample is {len(g) // 2} bytes, the reference {len(e) // 2}"
            elif g[:8] != e[:8]:
                diagnosis = f"encapsulation header {g[:8]}, expected {e[:8]} (XCDR1 little endian)"
        return Judgement.failed(d, diagnosis)


class _Decode(CodecCheck):
    batch = 8
    floats = "f32"


@codec_check("CDR-001")
class HandCmdEncode(_Encode):
    op = "hand_cmd.encode"
    msg_key = "hand_cmd"

    def legacy(self, msg: dict[str, Any]) -> str | None:
        return legacy_hand_cmd_hex(msg)

    def strategy(self, ctx: CheckContext) -> Any:
        return messages.any_hand_cmds().map(lambda m: {"hand_cmd": m})


def _hand_cmd_cdr(msg: dict[str, Any]) -> dict[str, str]:
    from conformance.idl import encode_hand_cmd, hand_cmd_from_json

    return {"cdr": encode_hand_cmd(hand_cmd_from_json(msg)).hex()}


def _hand_state_cdr(msg: dict[str, Any]) -> dict[str, str]:
    from conformance.idl import encode_hand_state, hand_state_from_json

    return {"cdr": encode_hand_state(hand_state_from_json(msg)).hex()}


@codec_check("CDR-002")
class HandCmdDecode(_Decode):
    op = "hand_cmd.decode"

    def strategy(self, ctx: CheckContext) -> Any:
        return messages.any_hand_cmds().map(_hand_cmd_cdr)


@codec_check("CDR-003")
class HandStateEncode(_Encode):
    op = "hand_state.encode"
    msg_key = "hand_state"
    batch = 3

    def legacy(self, msg: dict[str, Any]) -> str | None:
        return legacy_hand_state_hex(msg)

    def strategy(self, ctx: CheckContext) -> Any:
        return messages.any_hand_states().map(lambda m: {"hand_state": m})


@codec_check("CDR-004")
class HandStateDecode(_Decode):
    op = "hand_state.decode"
    batch = 3

    def strategy(self, ctx: CheckContext) -> Any:
        return messages.any_hand_states().map(_hand_state_cdr)


@codec_check("CDR-005")
class KnownSizes(CodecCheck):
    """The sizes dex3-facts.md states: 220 bytes (HandCmd_, 7 motors), 1220 (HandState_, 7 + 7)."""

    op = "hand_cmd.encode"

    def cases(self, ctx: CheckContext) -> list[Case]:
        from conformance.idl import (
            hand_cmd_to_json,
            hand_state_to_json,
            make_hand_cmd,
            make_hand_state,
        )

        return [Case("hand_cmd-7", {"hand_cmd": hand_cmd_to_json(make_hand_cmd(kp=1.5, kd=0.1))}),
                Case("hand_state-7-7", {"hand_state": hand_state_to_json(make_hand_state(press_sensors=7))},
                     op="hand_state.encode")]

    def judge(self, args: dict[str, Any], expected: Outcome, got: Outcome,
              variants: dict[str, Outcome], ctx: CheckContext) -> Judgement:
        want = 220 if "hand_cmd" in args else 1220
        cdr = got.result.get("cdr") if got.ok else None  # type: ignore[union-attr]
        if not isinstance(cdr, str):
            return Judgement.failed(f"expected a {want}-byte sample, got {got.to_json()}")
        if len(cdr) != 2 * want:
            legacy = 204 if want == 220 else 1148
            diag = "the legacy (pre-2025) layout's size" if len(cdr) == 2 * legacy else None
            return Judgement.failed(f"expected {want} bytes, got {len(cdr) // 2}", diag)
        return Judgement.passed()
