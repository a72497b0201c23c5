"""MODE-*: the RIS_Mode byte (id bits 0-3, status bits 4-6, timeout bit 7)."""

from __future__ import annotations

from typing import Any

from conformance.checks.base import Case, CheckContext, CodecCheck, codec_check
from conformance.checks.verdict import Judgement
from conformance.codec.layout import MODE_BITS
from conformance.codec.mode import RisMode
from conformance.hand.model import HAND
from conformance.shim.outcome import Outcome


def mode_diagnosis(fields: dict[str, Any], got: int) -> str | None:
    """Name the packing bug a wrong mode byte shows, if it is a known one."""
    i, s, t = fields.get("motor_id", 0), fields.get("status", 0), fields.get("timeout", 0)
    if t and got == RisMode(i, s, 0).byte:
        return "timeout bit dropped"
    # The layout of a buggy packer, modelled on purpose (not RisMode's):
    if got in ((i << 4 | s | t << 7) & 0xFF, (i << 4 | s) & 0xFF):  # one-home: a wrong layout, modelled
        return "id and status nibbles swapped (id packed into the high nibble)"
    return None


def _all_fields() -> list[Case]:
    out = []
    for t in range(MODE_BITS["timeout"].max + 1):
        for s in range(MODE_BITS["status"].max + 1):
            for i in range(MODE_BITS["id"].max + 1):
                out.append(Case(f"id{i}-status{s}-timeout{t}", {"motor_id": i, "status": s, "timeout": t}))
    return out


class _Pack(CodecCheck):
    op = "mode.pack"

    def diagnose(self, args: dict[str, Any], expected: Outcome, got: Outcome, ctx: CheckContext) -> str | None:
        if got.ok and isinstance(got.result.get("mode"), int):  # type: ignore[union-attr]
            return mode_diagnosis(args, got.result["mode"])  # type: ignore[index]
        return None


@codec_check("MODE-001")
class SeedDemoModes(_Pack):
    """The seed's demos build 0x10+i (FOC, no timeout) and 0x90+i (FOC, timeout) for motors 0..6."""

    def cases(self, ctx: CheckContext) -> list[Case]:
        return [Case(f"motor{i}-timeout{t}", {"motor_id": i, "status": 1, "timeout": t})
                for t in (0, 1) for i in range(HAND.motors)]


@codec_check("MODE-002")
class PackAll(_Pack):
    def cases(self, ctx: CheckContext) -> list[Case]:
        return _all_fields()


@codec_check("MODE-003")
class UnpackAll(CodecCheck):
    op = "mode.unpack"

    def cases(self, ctx: CheckContext) -> list[Case]:
        return [Case(f"0x{b:02x}", {"mode": b}) for b in range(256)]

    def diagnose(self, args: dict[str, Any], expected: Outcome, got: Outcome, ctx: CheckContext) -> str | None:
        if got.ok and expected.ok:
            e, g = expected.result, got.result
            if g.get("motor_id") == e["status"] and g.get("status") == e["motor_id"] & MODE_BITS["status"].max:  # type: ignore[index,union-attr]
                return "id and status nibbles swapped"
            if g.get("timeout") == 0 and e["timeout"] == 1:  # type: ignore[index,union-attr]
                return "timeout bit dropped"
        return None


@codec_check("MODE-004")
class PackRange(CodecCheck):
    """Out-of-range fields must be refused; ``range`` and ``invalid`` are both fair kinds."""

    op = "mode.pack"

    def cases(self, ctx: CheckContext) -> list[Case]:
        bad = [("motor_id", 16), ("motor_id", -1), ("motor_id", 255), ("status", 8), ("status", -1),
               ("timeout", 2), ("timeout", -1)]
        return [Case(f"{f}={v}", {"motor_id": 0, "status": 1, "timeout": 0, f: v}) for f, v in bad]

    def judge(self, args: dict[str, Any], expected: Outcome, got: Outcome,
              variants: dict[str, Outcome], ctx: CheckContext) -> Judgement:
        if not got.ok and got.error_kind in ("range", "invalid"):
            return Judgement.passed()
        if got.ok:
            return Judgement.failed(f"expected an error of kind 'range', got result {got.result}",
                                    "the field is masked or wraps instead of being refused")
        return Judgement.failed(f"expected error kind 'range' (or 'invalid'), got {got.error_kind!r}")
