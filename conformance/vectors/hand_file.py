"""``hand.json``: the hand model: joint maps IDL <-> URDF per hand, normalisation, pressure readings."""

from __future__ import annotations

import math
from typing import Any

from conformance.codec.errors import CodecError
from conformance.hand.model import (
    HAND,
    SIDES,
    classify_pressure,
    idl_to_urdf,
    limits,
    normalise,
)
from conformance.shim.values import f64_from_json, f64_json
from conformance.vectors import schemas as S
from conformance.vectors.cases import IutCase, Mismatch, Problem, problems_per_test
from conformance.vectors.fmt import f64_bits, f64_from_bits
from conformance.vectors.spec import FileSpec, GroupSpec, Note, TestSpec

NAME = "hand.json"
ALGORITHM = "dex3-hand-model"
SCHEMA = "hand_schema.json"
_NUMBERS = ("zero", "one", "two", "three", "four", "five", "six")

NOTES = {
    "UrdfOrderDiffers": Note("EdgeCase", "On the left hand the URDF numbers middle and index the other way round "
                             "from the IDL order (seed, 'Sort by URDF'): IDL index 3 is left_hand_five, not "
                             "left_hand_three."),
    "Clamped": Note("EdgeCase", "q outside the joint's [min, max]: the normalised value is clamped to 0 or 1 "
                    "(the seed's printState uses std::clamp)."),
    "Infinite": Note("EdgeCase", "q is infinite: the quotient is infinite and clamps to 0 or 1."),
    "NotANumber": Note("MissingCheck", "q is NaN: it has no normalised value; clamping a NaN would hide it."),
    "UpstreamTypo": Note("Ambiguous", "Right thumb_1 max is 0.742 in Unitree's example while the left min is "
                         "-0.724: probably a typo upstream; the vectors use the example's numbers."),
    "Threshold": Note("EdgeCase", "Exactly the seed's thresholds: >= 100000 is a valid reading, exactly 30000 "
                      "means no value."),
    "NeighbourOfThreshold": Note("EdgeCase", "The float32 next to a threshold: 99999.9921875 is out of spec, "
                                 "30000.001953125 is not the no-value sentinel."),
    "SeedTypeMax": Note("Ambiguous", "65535, the largest value of the seed's 'unsigned short data[12]', is below "
                        "the valid threshold: the seed's type cannot carry a valid reading; the DDS type is float."),
    "NonFinite": Note("MissingCheck", "NaN or an infinity is out of spec, never a valid reading."),
    "OutOfSpec": Note("MissingCheck", "Neither >= 100000 nor exactly 30000: out of spec, to be reported, not "
                      "guessed."),
}


def _num(x: float) -> dict[str, Any]:
    return {"value": f64_json(x), "valueBits": f64_bits(x)}


def _joint_map() -> list[GroupSpec]:
    groups = []
    for side in SIDES:
        urdf = idl_to_urdf(side)
        tests = []
        for i, joint in enumerate(HAND.joints):
            flags = ["UrdfOrderDiffers"] if not urdf[i].endswith("_" + _NUMBERS[i]) else []
            tests.append(TestSpec(f"map {side} {i}", f"{side} IDL {i} {joint} <-> {urdf[i]}", "valid",
                                  {"idlIndex": i, "joint": joint, "urdf": urdf[i]}, flags))
        groups.append(GroupSpec("JointMapTest", {"side": side}, tests))
    return groups


def normalise_test(side: str, i: int, q: float, comment: str, flags: list[str]) -> TestSpec:
    key = f"normalise {side} {i} {f64_bits(q)}"
    data = {"idlIndex": i, "q": f64_json(q), "qBits": f64_bits(q)}
    try:
        n = normalise(side, i, q)
    except CodecError:
        return TestSpec(key, comment, "invalid", data, [*flags, "NotANumber"])
    return TestSpec(key, comment, "valid", {**data, "normalised": n, "normalisedBits": f64_bits(n)}, flags)


def _normalise() -> list[GroupSpec]:
    groups = []
    for side in SIDES:
        lo, hi = limits(side)
        tests = []
        for i, joint in enumerate(HAND.joints):
            typo = ["UpstreamTypo"] if (side, joint) == ("right", "thumb_1") else []
            cases = [(lo[i], "at min", []), (hi[i], "at max", []), ((lo[i] + hi[i]) / 2, "mid-range", []),
                     (lo[i] + (hi[i] - lo[i]) / 4, "a quarter", []), (lo[i] - 0.25, "0.25 below min", ["Clamped"]),
                     (hi[i] + 0.25, "0.25 above max", ["Clamped"])]
            for q, what, flags in cases:
                tests.append(normalise_test(side, i, q, f"{side} {joint} q = {q!r} ({what})", [*flags, *typo]))
        tests.append(normalise_test(side, 0, math.inf, f"{side} thumb_0 q = +inf", ["Infinite"]))
        tests.append(normalise_test(side, 0, -math.inf, f"{side} thumb_0 q = -inf", ["Infinite"]))
        tests.append(normalise_test(side, 0, math.nan, f"{side} thumb_0 q = NaN", []))
        groups.append(GroupSpec("NormaliseTest", {"side": side, "qMin": list(lo), "qMax": list(hi)}, tests))
    return groups


def pressure_test(raw: float, comment: str, flags: list[str]) -> TestSpec:
    r = classify_pressure(raw)
    data = {"raw": f64_json(raw), "rawBits": f64_bits(raw), "class": r.kind.value,
            "display": r.value, "displayBits": None if r.value is None else f64_bits(r.value)}
    if r.kind.value == "out-of-spec" and "NonFinite" not in flags:
        flags = [*flags, "OutOfSpec"]
    return TestSpec(f"pressure {f64_bits(raw)}", comment, "valid" if r.kind.value == "valid" else "invalid", data,
                    flags)


def _pressure() -> GroupSpec:
    cases: list[tuple[float, str, list[str]]] = [
        (100000.0, "the valid threshold: displays 10.0", ["Threshold"]),
        (100000.0078125, "the float32 just above 100000", ["NeighbourOfThreshold"]),
        (99999.9921875, "the float32 just below 100000", ["NeighbourOfThreshold"]),
        (123456.0, "a valid reading: displays 12.3456", []),
        (1000000.0, "a valid reading: displays 100.0", []),
        (3.4028234663852886e38, "the largest float32", []),
        (30000.0, "the no-value sentinel", ["Threshold"]),
        (30000.001953125, "the float32 just above 30000", ["NeighbourOfThreshold"]),
        (29999.998046875, "the float32 just below 30000", ["NeighbourOfThreshold"]),
        (65535.0, "the largest unsigned short", ["SeedTypeMax"]),
        (0.0, "zero", []), (-0.0, "negative zero", []), (-100000.0, "negative", []), (50000.0, "between", []),
        (math.inf, "+infinity", ["NonFinite"]), (-math.inf, "-infinity", ["NonFinite"]), (math.nan, "NaN", ["NonFinite"]),
    ]
    params = {"validMin": HAND.pressure_valid_min, "noValue": HAND.pressure_no_value,
              "displayDivisor": HAND.pressure_divisor}
    return GroupSpec("PressureTest", params, [pressure_test(x, c, f) for x, c, f in cases])


def build() -> list[FileSpec]:
    header = [
        "The Dex3-1 hand model. JointMapTest: IDL index (HandCmd_.motor_cmd / HandState_.motor_state) <-> joint",
        "name <-> URDF joint name, per hand (seed tables). NormaliseTest: q (rad) -> (q - min) / (max - min) clamped",
        "to [0, 1], in IEEE-754 double, with the limits of Unitree's Dex3 example (group qMin/qMax, IDL order).",
        "PressureTest: a raw PressSensorState_ pressure value -> class (valid >= 100000, no-value == 30000,",
        "out-of-spec otherwise) and, for valid readings, the display value raw / 10000. Doubles are given as a",
        "JSON number (or \"nan\"/\"inf\"/\"-inf\") and as their 64 bits in hex ('...Bits'), which is the authority.",
        "'result' is valid when the input has a value (a normalised q, a valid reading), invalid otherwise.",
        "These vectors have no shim operation: 'vectors verify --iut' reports them as not applicable.",
    ]
    return [FileSpec(NAME, ALGORITHM, SCHEMA, header, NOTES, [*_joint_map(), *_normalise(), _pressure()])]


def schema() -> dict[str, Any]:
    joint = S.group_schema("JointMapTest", {"side": S.enum(*SIDES)}, S.test_schema(
        {"idlIndex": S.int_range(0, 6), "joint": S.enum(*HAND.joints), "urdf": S.STR}, results=("valid",)))
    limits7 = S.array({"type": "number"}, 7, 7)
    norm = S.group_schema("NormaliseTest", {"side": S.enum(*SIDES), "qMin": limits7, "qMax": limits7}, S.test_schema(
        {"idlIndex": S.int_range(0, 6), "q": S.F64_JSON, "qBits": S.F64_BITS,
         "normalised": {"type": "number", "minimum": 0, "maximum": 1}, "normalisedBits": S.F64_BITS},
        results=("valid", "invalid"), optional=("normalised", "normalisedBits")))
    press = S.group_schema("PressureTest", {"validMin": {"type": "number"}, "noValue": {"type": "number"},
                                            "displayDivisor": {"type": "number"}}, S.test_schema(
        {"raw": S.F64_JSON, "rawBits": S.F64_BITS, "class": S.enum("valid", "no-value", "out-of-spec"),
         "display": {"type": ["number", "null"]}, "displayBits": {"oneOf": [S.F64_BITS, {"type": "null"}]}},
        results=("valid", "invalid")))
    return S.file_schema("Hand model vectors", ALGORITHM, [joint, norm, press])


def _bits_value(shown: Any, bits: str) -> float:
    x = f64_from_bits(bits)
    if f64_bits(f64_from_json(shown)) != bits and not math.isnan(x):
        raise Mismatch(f"{shown!r} is not the double of {bits}")
    return x


def check(doc: dict[str, Any]) -> list[Problem]:
    return problems_per_test(doc, NAME, _check_test)


def _check_test(g: dict[str, Any], t: dict[str, Any]) -> None:
    if g["type"] == "JointMapTest":
        urdf = idl_to_urdf(g["side"])
        if HAND.joints[t["idlIndex"]] != t["joint"] or urdf[t["idlIndex"]] != t["urdf"]:
            raise Mismatch(f"reference maps {t['idlIndex']} to {HAND.joints[t['idlIndex']]}, "
                           f"{urdf[t['idlIndex']]}")
        return
    if g["type"] == "NormaliseTest":
        lo, hi = limits(g["side"])
        if (list(lo), list(hi)) != (g["qMin"], g["qMax"]):
            raise Mismatch("group limits differ from the hand model")
        want = normalise_test(g["side"], t["idlIndex"], _bits_value(t["q"], t["qBits"]), "", [])
    else:
        want = pressure_test(_bits_value(t["raw"], t["rawBits"]), "", [])
    got = {k: t.get(k) for k in want.data}
    if got != want.data or t["result"] != want.result:
        raise Mismatch(f"reference gives {want.data} ({want.result})")


def iut_cases(doc: dict[str, Any]) -> list[IutCase]:
    """None: the shim protocol has no hand-model operations."""
    return []
