"""SCALE-*: physical MotorCmd_ values <-> raw frame counts under the chosen scaling profile."""

from __future__ import annotations

import math
from typing import Any

from conformance.checks.base import Case, CheckContext, CodecCheck, codec_check
from conformance.codec.errors import CodecError
from conformance.codec.layout import RAW_FIELDS
from conformance.codec.scaling import ROUNDING_MODES, ScalingProfile
from conformance.shim.outcome import Outcome
from conformance.strategies import requests

_PHYS = ("tau", "dq", "q", "kp", "kd")


def _raw_of(profile: ScalingProfile, args: dict[str, Any], **kw: Any) -> dict[str, int] | None:
    try:
        return profile.to_raw(**{p: float(args[p]) for p in _PHYS}, **kw)
    except (CodecError, KeyError, TypeError, ValueError):
        return None


def scale_diagnosis(args: dict[str, Any], got: dict[str, Any], profile: ScalingProfile) -> str | None:
    """Name the scaling bug ``got`` shows for ``args``, if it is a known one."""
    for mode in ROUNDING_MODES:
        if mode != profile.rounding and _raw_of(profile, args, rounding=mode) == got:
            return f"rounds {mode} where profile {profile.name!r} says {profile.rounding}"
    # kp scaled with kd's factor and the reverse
    f_kp, f_kd = profile.scale("k_pos"), profile.scale("k_spd")
    try:
        alt = dict(_raw_of(profile, args) or {})
        alt["k_pos"] = profile.field_to_raw("k_pos", float(args["kp"]) * f_kd / f_kp)
        alt["k_spd"] = profile.field_to_raw("k_spd", float(args["kd"]) * f_kp / f_kd)
        if alt == got:
            return "kp and kd scale factors swapped"
    except (CodecError, KeyError, ValueError, ZeroDivisionError):
        pass
    wrapped = {}
    for raw in RAW_FIELDS:
        phys = profile.fields[raw].physical
        try:
            x = float(args[phys]) * profile.scale(raw)
            if not math.isfinite(x):
                return None
            r = math.trunc(x) if profile.rounding == "truncate" else round(x)
        except (KeyError, TypeError, ValueError):
            return None
        lo, hi = profile.fields[raw].min, profile.fields[raw].max
        span = hi - lo + 1
        wrapped[raw] = (r - lo) % span + lo
    if wrapped == got and wrapped != _raw_of(profile, args):
        return "out-of-range values wrap around (integer overflow) instead of saturating"
    return None


class _ToRaw(CodecCheck):
    op = "scale.to_raw"

    def diagnose(self, args: dict[str, Any], expected: Outcome, got: Outcome, ctx: CheckContext) -> str | None:
        if got.ok:
            return scale_diagnosis(args, got.result, ctx.profile)  # type: ignore[arg-type]
        if expected.ok and got.error_kind == "range":
            return "refuses out-of-range values where the profile clamps (saturation=strict)"
        return None


def _zeros(ctx: CheckContext, **vals: float) -> dict[str, Any]:
    return {"profile": ctx.profile_arg, **{p: 0.0 for p in _PHYS}, **vals}


@codec_check("SCALE-001")
class ToRawInside(_ToRaw):
    def strategy(self, ctx: CheckContext) -> Any:
        return requests.physical_inside(ctx.profile, ctx.profile_arg)


def _exact_half(profile: ScalingProfile, raw: str, k: int) -> float:
    """A double x with x * scale == k + 0.5 exactly, when one exists near (k + 0.5) / scale."""
    s = profile.scale(raw)
    x = (k + 0.5) / s
    for _ in range(8):
        p = x * s
        if p == k + 0.5:
            return x
        x = math.nextafter(x, math.inf if p < k + 0.5 else -math.inf)
    return (k + 0.5) / s


@codec_check("SCALE-002")
class ToRawRounding(_ToRaw):
    def cases(self, ctx: CheckContext) -> list[Case]:
        out = []
        for raw in RAW_FIELDS:
            phys = ctx.profile.fields[raw].physical
            count = 1.0 / ctx.profile.scale(raw)
            for k in (-3, -2, -1, 0, 1, 2):
                out.append(Case(f"{phys}-half{k:+d}", _zeros(ctx, **{phys: _exact_half(ctx.profile, raw, k)})))
            for tag, v in (("0.9count", 0.9 * count), ("-0.9count", -0.9 * count), ("1.6count", 1.6 * count),
                           ("-1.6count", -1.6 * count), ("minus-zero", -0.0)):
                out.append(Case(f"{phys}-{tag}", _zeros(ctx, **{phys: v})))
        return out


@codec_check("SCALE-003")
class ToRawSaturation(_ToRaw):
    def strategy(self, ctx: CheckContext) -> Any:
        return requests.physical_beyond(ctx.profile, ctx.profile_arg)


@codec_check("SCALE-004")
class ToRawNonFinite(_ToRaw):
    def cases(self, ctx: CheckContext) -> list[Case]:
        return [Case(f"{p}-{v}", _zeros(ctx, **{p: v})) for p in _PHYS for v in ("nan", "inf", "-inf")]  # type: ignore[arg-type]


@codec_check("SCALE-005")
class FromRaw(CodecCheck):
    op = "scale.from_raw"
    floats = "ulp4"

    def strategy(self, ctx: CheckContext) -> Any:
        return requests.raw_args().map(lambda d: {"profile": ctx.profile_arg, **d})


@codec_check("SCALE-006")
class SeedExamples(_ToRaw):
    def cases(self, ctx: CheckContext) -> list[Case]:
        return [
            Case("q-1rad", _zeros(ctx, q=1.0)),
            Case("q-minus-1.75", _zeros(ctx, q=-1.75)),
            Case("rotate-kp0.5-kd0.1", _zeros(ctx, kp=0.5, kd=0.1)),
            Case("grip-kp1.5-kd0.1", _zeros(ctx, q=0.875, kp=1.5, kd=0.1)),
            Case("teleop-kp1.5-kd0.2", _zeros(ctx, kp=1.5, kd=0.2)),
            Case("stop-all-zero", _zeros(ctx)),
            Case("tau-1mNm", _zeros(ctx, tau=0.001)),
            Case("dq-100rad/s", _zeros(ctx, dq=100.0)),
        ]
