"""``scaling_<profile>.json``: physical value <-> raw count, one file per shipped scaling profile."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from functools import partial
from typing import Any

from conformance.codec.errors import NonFiniteError, ScalingRangeError
from conformance.codec.layout import RAW_FIELDS, raw_range
from conformance.codec.scaling import (
    PHYSICAL_NAMES,
    ROUNDING_MODES,
    ScalingProfile,
    builtin_profiles,
    load_profile,
)
from conformance.iut import Reply
from conformance.shim.values import f64_from_json, f64_json
from conformance.vectors import profile_info
from conformance.vectors import schemas as S
from conformance.vectors.cases import (
    IutCase,
    Mismatch,
    Problem,
    Skipped,
    expect_error,
    expect_f64,
    expect_reference_error,
    expect_result,
    result_of,
)
from conformance.vectors.fmt import f64_bits, f64_from_bits
from conformance.vectors.spec import FileSpec, GroupSpec, Note, TestSpec

ALGORITHM = "dex3-scaling"
SCHEMA = "scaling_schema.json"
#: One file per scaling profile, with the profile's block (conformance.vectors.profile_info).
PER_PROFILE = True

NOTES = {
    "ExactCount": Note("Functionality", "value * scale is exactly an integer number of counts: every rounding mode "
                       "agrees."),
    "NearestDoubleShort": Note("EdgeCase", "The double nearest to k / scale, whose product with scale lands a hair "
                               "closer to zero than k: truncation gives one count less in magnitude than the "
                               "nearest modes. Inputs written in decimal do this all the time."),
    "HalfCount": Note("EdgeCase", "value * scale is exactly k + 1/2: the rounding modes disagree. 'raw' is the "
                      "profile's own mode; 'rawByRounding' lists each mode's answer.",
                      "An implementation using another rounding mode than the profile declares fails here."),
    "NearHalf": Note("EdgeCase", "One ulp either side of a half count: rounding must use the exact product, not a "
                     "float32 or decimal approximation of it."),
    "Limit": Note("EdgeCase", "The physical value that maps onto a raw limit (raw min or max divided by scale)."),
    "LimitShort": Note("EdgeCase", "raw max / scale, multiplied back by scale, falls a hair below raw max: "
                       "truncation gives one count less than the limit."),
    "JustBeyond": Note("EdgeCase", "Half a count or one count beyond a raw limit: the profile's saturation decides "
                       "(clamp gives the limit, strict refuses)."),
    "Saturated": Note("EdgeCase", "Far beyond the raw range: clamped to the limit by a clamping profile."),
    "ProductOverflows": Note("EdgeCase", "A finite value whose product with scale overflows to infinity. It is still "
                             "a finite, out-of-range input: it saturates like any other, it is not a NaN."),
    "NegativeZero": Note("EdgeCase", "-0.0 gives raw 0."),
    "Tiny": Note("EdgeCase", "A subnormal value: far below one count, gives raw 0 in every mode."),
    "UnitreeExample": Note("Functionality", "A value from Unitree's examples (kp 0.5 and 1.5, kd 0.1, q 1.05)."),
    "StrictSaturation": Note("Functionality", "The same value under saturation 'strict' (the shim's override): a "
                             "raw value inside the field's range is returned, anything beyond it fails with kind "
                             "'range' instead of being clamped."),
    "NonFinite": Note("MissingCheck", "NaN or an infinity has no raw value: conversion must fail (error kind "
                      "'nan'), never produce a number, whatever the saturation policy. 'valueBits' gives the exact "
                      "NaN payload; 'value' can only say \"nan\"."),
}


def file_name(profile: str) -> str:
    return f"scaling_{profile}.json"


def _exact(target: float, scale: float) -> float | None:
    """A double v with v * scale == target exactly (searched near target / scale), or None."""
    up = down = target / scale
    for _ in range(64):
        for cand in (up, down):
            if cand * scale == target:
                return cand
        up, down = math.nextafter(up, math.inf), math.nextafter(down, -math.inf)
    return None


def _value(x: float) -> dict[str, Any]:
    return {"value": f64_json(x), "valueBits": f64_bits(x)}


class _Builder:
    def __init__(self, p: ScalingProfile, field: str) -> None:
        self.p, self.field, self.scale = p, field, p.scale(field)
        self.tests: list[TestSpec] = []
        self.invalid: list[TestSpec] = []
        self.strict: list[TestSpec] = []
        self.seen: set[str] = set()

    def add(self, x: float, comment: str, flags: list[str]) -> None:
        bits = f64_bits(x)
        if bits in self.seen:
            return
        self.seen.add(bits)
        try:
            self.tests.append(to_raw_test(self.p, self.field, x, f"{self.field} {bits}", comment, flags))
        except ScalingRangeError:  # a strict profile refuses it under some rounding: only the strict group has it
            pass
        if set(flags) & _STRICT_FLAGS:
            self.strict.append(strict_test(self.p, self.field, x, f"strict {self.field} {bits}", comment))

    def add_nonfinite(self, x: float, comment: str) -> None:
        self.invalid.append(TestSpec(f"{self.field} {f64_bits(x)}", comment, "invalid",
                                     {**_value(x), "error": "nan"}, ["NonFinite"]))


_STRICT_FLAGS = {"ExactCount", "Limit", "JustBeyond", "Saturated", "ProductOverflows"}


def strict_test(p: ScalingProfile, field: str, x: float, key: str, comment: str) -> TestSpec:
    try:
        raw: int | None = p.field_to_raw(field, x, saturation="strict")
        error, result = None, "valid"
    except ScalingRangeError as exc:
        raw, error, result = None, exc.kind, "invalid"
    return TestSpec(key, f"{comment}, strict", result, {**_value(x), "raw": raw, "error": error},
                    ["StrictSaturation"])


def to_raw_test(p: ScalingProfile, field: str, x: float, key: str, comment: str, flags: list[str]) -> TestSpec:
    by_mode = {m: p.field_to_raw(field, x, rounding=m) for m in ROUNDING_MODES}
    return TestSpec(key, comment, "valid", {**_value(x), "raw": by_mode[p.rounding], "rawByRounding": by_mode}, flags)


def _field_tests(p: ScalingProfile, field: str) -> _Builder:
    b = _Builder(p, field)
    s, (lo, hi) = b.scale, (p.fields[field].min, p.fields[field].max)
    unit = p.fields[field].unit
    b.add(0.0, "zero", ["ExactCount"])
    b.add(-0.0, "negative zero", ["NegativeZero"])
    for k in (1, -1, 2, -2, 7, -7, 100, -100, 1000, -1000, 12345, -12345):
        exact = _exact(float(k), s)
        if lo <= k <= hi and exact is not None:
            b.add(exact, f"exactly {k} count{'' if abs(k) == 1 else 's'}", ["ExactCount"])
    for sign in (1, -1):
        candidates = range(sign, sign * min(hi, -lo, 1 << 15), sign)
        short = list(itertools.islice((k for k in candidates if abs((k / s) * s) < abs(k)), 2))
        for k in short:
            b.add(k / s, f"nearest double to {k} counts ({k / s!r} {unit}); product {(k / s) * s!r}",
                  ["NearestDoubleShort"])
    for k in (0, 1, 2, -1, -2, -3, 100, -101):
        half = _exact(k + 0.5, s)
        if half is None:
            continue
        b.add(half, f"exactly {k + 0.5} counts", ["HalfCount"])
        if k in (0, -1):
            b.add(math.nextafter(half, -math.inf), f"one ulp below {k + 0.5} counts", ["NearHalf"])
            b.add(math.nextafter(half, math.inf), f"one ulp above {k + 0.5} counts", ["NearHalf"])
    for raw, name in ((lo, "min"), (hi, "max")):
        v = raw / s
        flags = ["Limit"] + (["LimitShort"] if p.field_to_raw(field, v, rounding="truncate") != raw else [])
        b.add(v, f"raw {name} / scale = {v!r} {unit} (product {v * s!r})", flags)
        sign = 1 if raw > 0 else -1
        for extra in (0.5, 1.0):
            beyond = _exact(raw + sign * extra, s)
            if beyond is not None:
                b.add(beyond, f"{raw + sign * extra} counts: {extra} beyond raw {name}", ["JustBeyond"])
    for x in (1e300, -1e300):
        b.add(x, f"{x!r} {unit}", ["Saturated"])
    for x in (1.7976931348623157e308, -1.7976931348623157e308):
        if math.isinf(x * s):
            b.add(x, f"largest finite double ({'+' if x > 0 else '-'}), product overflows", ["ProductOverflows"])
    for x in (5e-324, -5e-324):
        b.add(x, f"smallest subnormal, {'positive' if x > 0 else 'negative'}", ["Tiny"])
    for x, phys in ((0.5, "kp"), (1.5, "kp"), (0.1, "kd"), (1.05, "q"), (0.2, "kd")):
        if phys == PHYSICAL_NAMES[field]:
            b.add(x, f"{phys} = {x!r} {unit} (Unitree example)", ["UnitreeExample"])
    b.add_nonfinite(math.nan, "quiet NaN")
    b.add_nonfinite(f64_from_bits("fff8000000000000"), "negative quiet NaN")
    b.add_nonfinite(f64_from_bits("7ff0000000000001"), "signalling NaN, payload 1")
    b.add_nonfinite(math.inf, "+infinity")
    b.add_nonfinite(-math.inf, "-infinity")
    return b


def _params(p: ScalingProfile, field: str, saturation: str | None = None) -> dict[str, Any]:
    f = p.fields[field]
    return {"profile": p.name, "field": field, "physical": f.physical, "unit": f.unit, "side": p.side,
            "gearRatio": p.gear_ratio, "countsPerUnit": f.counts_per_unit, "scale": p.scale(field),
            "scaleBits": f64_bits(p.scale(field)), "rawMin": f.min, "rawMax": f.max, "rounding": p.rounding,
            "saturation": saturation or p.saturation}


def _from_raw_tests(p: ScalingProfile, field: str) -> list[TestSpec]:
    lo, hi = raw_range(field)
    out = []
    for raw in sorted({lo, lo + 1, -12345, -1, 0, 1, 7, 12345, hi - 1, hi}):
        if lo <= raw <= hi:
            x = p.field_to_physical(field, raw)
            out.append(TestSpec(f"from {field} {raw}", f"raw {raw}", "valid", {"raw": raw, **_value(x)}))
    return out


def build_profile(name: str | ScalingProfile) -> FileSpec:
    p = name if isinstance(name, ScalingProfile) else load_profile(name)
    groups = []
    for field in RAW_FIELDS:
        b = _field_tests(p, field)
        groups.append(GroupSpec("ScaleToRawTest", _params(p, field), b.tests))
        groups.append(GroupSpec("ScaleToRawInvalidTest", _params(p, field), b.invalid))
        groups.append(GroupSpec("ScaleToRawStrictTest", _params(p, field, "strict"), b.strict))
    for field in RAW_FIELDS:
        groups.append(GroupSpec("ScaleFromRawTest", _params(p, field), _from_raw_tests(p, field)))
    header = [
        f"Scaling profile {p.name!r} ({p.description}): physical MotorCmd_ values (SI) <-> raw frame counts.",
        "In IEEE-754 double arithmetic: raw = saturate(round(value * scale)); value = raw / scale, where",
        "scale = countsPerUnit * gear factor (1 on the joint side). Every double is given twice: 'value' (a JSON",
        "number that round-trips, or \"nan\"/\"inf\"/\"-inf\") and 'valueBits' (its 64 bits, most significant first),",
        "which is the authority. 'raw' is the answer under the group's rounding and saturation (the profile's own);",
        "'rawByRounding' is each rounding mode's answer under the same saturation: truncate (toward zero, a C",
        "cast), nearest-even, nearest-away (half away from zero).",
        "ScaleToRawTest: value -> raw. ScaleToRawInvalidTest: value -> error kind 'nan'. ScaleToRawStrictTest:",
        "the profile with saturation 'strict' (group 'saturation'): value -> raw, or (raw null) error kind 'range'.",
        "ScaleFromRawTest: raw -> value, bit-exact.",
        profile_info.header_line(p),
    ]
    used = {f for g in groups for t in g.tests for f in t.flags}
    notes = {k: v for k, v in NOTES.items() if k in used}
    return FileSpec(file_name(p.name), ALGORITHM, SCHEMA, header, notes, groups, profile_info.info(p))


def build_for(p: ScalingProfile) -> list[FileSpec]:
    """The files of this kind for one profile."""
    return [build_profile(p)]


def build() -> list[FileSpec]:
    return [build_profile(name) for name in builtin_profiles()]


def schema() -> dict[str, Any]:
    params = {"profile": S.STR, "field": S.enum(*RAW_FIELDS), "physical": S.enum(*PHYSICAL_NAMES.values()),
              "unit": S.STR, "side": S.enum("joint", "rotor"), "gearRatio": {"type": "number"},
              "countsPerUnit": {"type": "number"}, "scale": {"type": "number"}, "scaleBits": S.F64_BITS,
              "rawMin": S.INT, "rawMax": S.INT, "rounding": S.enum(*ROUNDING_MODES),
              "saturation": S.enum("clamp", "strict")}
    value = {"value": S.F64_JSON, "valueBits": S.F64_BITS}
    to_raw = S.group_schema("ScaleToRawTest", params, S.test_schema(
        {**value, "raw": S.INT, "rawByRounding": S.obj({m: S.INT for m in ROUNDING_MODES})}, results=("valid",)))
    invalid = S.group_schema("ScaleToRawInvalidTest", params, S.test_schema(
        {**value, "error": S.enum("nan")}, results=("invalid",)))
    strict = S.group_schema("ScaleToRawStrictTest", params, S.test_schema(
        {**value, "raw": {"type": ["integer", "null"]}, "error": S.enum("range", None)}, results=("valid", "invalid")))
    from_raw = S.group_schema("ScaleFromRawTest", params, S.test_schema({"raw": S.INT, **value}, results=("valid",)))
    return S.file_schema("Scaling profile vectors", ALGORITHM, [to_raw, invalid, strict, from_raw],
                         profile_info.SCHEMA)


def _value_of(t: dict[str, Any]) -> float:
    x = f64_from_bits(t["valueBits"])
    shown = f64_from_json(t["value"])
    if f64_bits(shown) != t["valueBits"] and not (math.isnan(x) and math.isnan(shown)):
        raise Mismatch(f"'value' {t['value']!r} is not the double of 'valueBits' {t['valueBits']}")
    return x


def check(doc: dict[str, Any], profile: ScalingProfile | None = None) -> list[Problem]:
    """Every test recomputed with the reference under the file's profile (``profile``, which must
    be the one the file was generated for, or the shipped profile the file names)."""
    out: list[Problem] = []
    name = doc["testGroups"][0]["profile"]
    fname = file_name(name)
    try:
        p = profile_info.profile_of(doc, fname, profile)
    except ValueError as exc:
        return [Problem(fname, None, str(exc))]
    if name != p.name:
        return [Problem(fname, None, f"the groups name profile {name!r}, the file's profile is {p.name!r}")]
    for g in doc["testGroups"]:
        field = g["field"]
        want_params = _params(p, field, "strict" if g["type"] == "ScaleToRawStrictTest" else None)
        if {k: g.get(k) for k in want_params} != want_params:
            out.append(Problem(fname, None, f"group parameters of {field} differ from profile {name!r}"))
            continue
        for t in g["tests"]:
            try:
                if g["type"] == "ScaleFromRawTest":
                    got = p.field_to_physical(field, t["raw"])
                    if f64_bits(got) != f64_bits(_value_of(t)):
                        raise Mismatch(f"reference gives {got!r} ({f64_bits(got)})")
                    continue
                x = _value_of(t)
                if g["type"] == "ScaleToRawStrictTest":
                    want = strict_test(p, field, x, "", "")
                    if {k: t[k] for k in want.data} != want.data or t["result"] != want.result:
                        raise Mismatch(f"reference gives {want.data} ({want.result})")
                    continue
                if g["type"] == "ScaleToRawInvalidTest":
                    expect_reference_error(partial(p.field_to_raw, field, x), NonFiniteError, t["error"],
                                           lambda raw: f"reference gives raw {raw}")
                    continue
                by_mode = {m: p.field_to_raw(field, x, rounding=m) for m in ROUNDING_MODES}
                if by_mode != t["rawByRounding"] or t["raw"] != by_mode[p.rounding]:
                    raise Mismatch(f"reference gives {by_mode} (profile rounding {p.rounding})")
            except (Mismatch, ValueError) as exc:
                out.append(Problem(fname, t["tcId"], str(exc)))
    return out


def iut_cases(doc: dict[str, Any]) -> list[IutCase]:
    cases = []
    for g in doc["testGroups"]:
        field, phys, profile = g["field"], g["physical"], g["profile"]
        for t in g["tests"]:
            if g["type"] == "ScaleFromRawTest":
                args = {"profile": profile, **{r: 0 for r in RAW_FIELDS}, field: t["raw"]}

                def judge(r: list[Reply], phys: str = phys, bits: str = t["valueBits"]) -> None:
                    expect_f64(result_of(r[0]), phys, bits)

                cases.append(IutCase(t["tcId"], [("scale.from_raw", args)], judge))
                continue
            args = {"profile": profile, **{n: 0.0 for n in PHYSICAL_NAMES.values()}, phys: t["value"]}
            if g["type"] == "ScaleToRawInvalidTest":
                kinds = (t["error"],)
                cases.append(IutCase(t["tcId"], [("scale.to_raw", args)],
                                     lambda r, kinds=kinds: expect_error(r[0], kinds)))
            elif g["type"] == "ScaleToRawStrictTest":
                strict = {**args, "saturation": "strict"}
                cases.append(IutCase(t["tcId"], [("scale.to_raw", strict)], _judge_strict(field, t)))
            else:
                reqs = [("scale.to_raw", args)] + [("scale.to_raw", {**args, "rounding": m}) for m in ROUNDING_MODES]
                variants = {f"rounding={m}": _judge_rounding(field, t, m) for m in ROUNDING_MODES
                            if t["rawByRounding"][m] != t["raw"]}
                cases.append(IutCase(t["tcId"], reqs, _judge_rounding(field, t), variants))
    return cases


def _judge_rounding(field: str, t: dict[str, Any], declared: str | None = None) -> Callable[[list[Reply]], None]:
    """The profile's own answer must match (or, with ``declared``, that rounding mode's answer: an
    IUT declaring the variant); each rounding override too, unless it is unsupported."""
    def judge(r: list[Reply]) -> None:
        expect_result(r[0], {field: t["raw"] if declared is None else t["rawByRounding"][declared]})
        for mode, reply in zip(ROUNDING_MODES, r[1:]):
            try:
                expect_result(reply, {field: t["rawByRounding"][mode]})
            except Skipped:
                continue
            except Mismatch as exc:
                raise Mismatch(f"rounding {mode}: {exc}") from None
    return judge


def _judge_strict(field: str, t: dict[str, Any]) -> Callable[[list[Reply]], None]:
    def judge(r: list[Reply]) -> None:
        if t["error"] is None:
            expect_result(r[0], {field: t["raw"]})
        else:
            expect_error(r[0], (t["error"],))
    return judge
