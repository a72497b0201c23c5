"""``bridge_<profile>.json``: one HandCmd_ in, the seven RS485 motor frames out, or none (issue 17.9).

What a firmware bridge (DDS commands -> RS485 frames) must send for a command, per scaling profile:
``BridgeTest`` gives the seven frames (or, under strict saturation, the error ``range``) under the
profile's own policies and under each rounding x saturation policy (the shim's overrides);
``BridgeInvalidTest`` gives commands that must actuate nothing, with the error kind and the
reason (which check, which motor, which field). The reference is :mod:`conformance.bridge`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from conformance.bridge import BridgeRejected, cmd_to_frames
from conformance.codec.f32 import f32_from_bits, to_f32
from conformance.codec.layout import RAW_FIELDS
from conformance.codec.mode import RisMode
from conformance.codec.scaling import (
    PHYSICAL_NAMES,
    ROUNDING_MODES,
    SATURATION_POLICIES,
    ScalingProfile,
    builtin_profiles,
    load_profile,
)
from conformance.hand.command import Rule
from conformance.hand.model import HAND
from conformance.idl import hand_cmd_from_json, hand_cmd_to_json
from conformance.idl.jsondiff import same_json
from conformance.idl.layout import layout_of
from conformance.idl.types import HandCmd_
from conformance.iut import Reply
from conformance.vectors import profile_info
from conformance.vectors import schemas as S
from conformance.vectors.cases import IutCase, Mismatch, Problem, Skipped, expect_error, result_of
from conformance.vectors.dds_file import message_schema
from conformance.vectors.spec import FileSpec, GroupSpec, Note, TestSpec

ALGORITHM = "dex3-bridge"
SCHEMA = "bridge_schema.json"
PER_PROFILE = True
OP = "bridge.cmd_to_frames"
#: The MotorCmd_ fields in the order the bridge checks them for NaN (docs/iut-protocol.md).
VALUE_ORDER = ("q", "dq", "tau", "kp", "kd")
REASONS = ("motor-count", "mode-id", "mode-status", "non-finite")
Message = dict[str, Any]

NOTES = {
    "UnitreeExample": Note("Functionality", "A command as Unitree's examples send it (rotate, grip, stop)."),
    "MotorOrder": Note("Functionality", "Every motor carries different values: frame i must come from "
                       "motor_cmd[i], in motor order."),
    "ModeByte": Note("Functionality", "The mode byte goes into the frame unchanged: LOCK or FOC status, the "
                     "timeout bit set or clear."),
    "ReserveIgnored": Note("Functionality", "Non-zero 'reserve' fields (per motor and per command) carry no "
                           "meaning for the frames: res stays 0 and nothing else changes."),
    "HalfCount": Note("EdgeCase", "A float32 value whose product with the scale is exactly k + 1/2 counts: the "
                      "rounding policies disagree (see 'byPolicy').",
                      "A bridge that rounds otherwise than its profile declares fails here."),
    "RoundingDiffers": Note("EdgeCase", "A product a fraction above a whole count (and its negative): truncation "
                            "and the nearest modes give different frames."),
    "Saturated": Note("EdgeCase", "A value beyond a raw field's range: clamped to the limit under 'clamp'; under "
                      "'strict' the whole command fails with 'range' and no frame is sent."),
    "AllOrNothing": Note("MissingCheck", "Only one motor is out of range: under 'strict' none of the seven frames "
                         "may be sent, not even those of the other motors."),
    "Float32Extreme": Note("EdgeCase", "The largest finite float32, the smallest subnormal, -0.0."),
    "MotorCount": Note("MissingCheck", "motor_cmd does not hold exactly 7 commands: nothing is sent ('invalid')."),
    "ModeId": Note("MissingCheck", "A mode byte's motor id is not its index in motor_cmd (the broadcast id 15 "
                   "included): nothing is sent ('invalid')."),
    "ModeStatus": Note("MissingCheck", "A mode status other than 0 (LOCK) or 1 (FOC), 6 included: nothing is sent "
                       "('invalid')."),
    "NonFinite": Note("MissingCheck", "A NaN (any payload, signalling included) or an infinity in q, dq, tau, kp "
                      "or kd: nothing is sent ('nan'), whatever the saturation policy."),
    "CheckOrder": Note("Functionality", "More than one fault: the motor count first, then the modes of motors "
                       "0..6, only then the values of motors 0..6 in the order q, dq, tau, kp, kd. 'motor' and "
                       "'field' name the first fault in that order."),
}


def file_name(profile: str) -> str:
    return f"bridge_{profile}.json"


# -- commands -------------------------------------------------------------------------------


def _motor(i: int, mode: int | None = None, reserve: int = 0, **values: Any) -> Message:
    m: Message = {"mode": 0x10 + i if mode is None else mode}
    for name in VALUE_ORDER:
        m[name] = values.get(name, 0.0)
    m["reserve"] = reserve
    return m


def _cmd(motors: list[Message], reserve: list[int] | None = None) -> Message:
    return {"motor_cmd": motors, "reserve": reserve or [0, 0, 0, 0]}


def _seven(**values: Any) -> Message:
    return _cmd([_motor(i, **values) for i in range(HAND.motors)])


def _one(motor: int, **values: Any) -> Message:
    return _cmd([_motor(i, **(values if i == motor else {})) for i in range(HAND.motors)])


def _half_counts(p: ScalingProfile, field: str) -> list[float]:
    """Float32 values whose product with the scale is exactly k + 1/2: the first with k even (truncate
    and nearest-even agree, nearest-away differs) and the first with k odd (the nearest modes agree)."""
    s = p.scale(field)
    ks = list(range(0, 64))
    if s.is_integer():  # (2k + 1) / (2 s) is a float32 when the odd part of s divides 2k + 1
        odd = int(s)
        while odd % 2 == 0:
            odd //= 2
        ks += [(odd - 1) // 2 + j * odd for j in range(3)]
    found: dict[int, float] = {}
    for k in ks:
        target = k + 0.5
        if target > p.fields[field].max or k % 2 in found:
            continue
        x = to_f32(target / s)
        for _ in range(4):
            if x * s == target:
                found[k % 2] = x
                break
            x = to_f32(math.nextafter(x, math.inf))
    return [found[k] for k in sorted(found)]


def _above_count(p: ScalingProfile, field: str) -> float | None:
    """A float32 whose product lies strictly between k + 1/2 and k + 1 counts (k a few counts), in range."""
    s = p.scale(field)
    for k in (3, 1, 0):
        x = to_f32((k + 0.75) / s)
        prod = x * s
        if k + 0.5 < prod < k + 1 and k + 1 <= p.fields[field].max:
            return x
    return None


def _beyond(p: ScalingProfile, field: str) -> float:
    """A float32 far beyond the field's raw maximum (twice it), or the largest float32."""
    x = 2.0 * (p.fields[field].max + 1) / p.scale(field)
    return to_f32(x) if abs(x) < 3.4e38 else f32_from_bits(0x7F7FFFFF)


def _valid_cases(p: ScalingProfile) -> list[tuple[str, str, Message, list[str]]]:
    lo, hi = HAND.sides["left"].q_min, HAND.sides["left"].q_max
    out = [
        ("zeros", "seven FOC commands (0x10 + i), every value zero", _seven(), []),
        ("unitree rotate", "Unitree's rotate example: mode 0x90 + i, q 0.3, kp 0.5, kd 0.1",
         _cmd([_motor(i, 0x90 + i, q=to_f32(0.3), kp=to_f32(0.5), kd=to_f32(0.1)) for i in range(HAND.motors)]),
         ["UnitreeExample"]),
        ("unitree grip", "Unitree's grip example: mid-range q per joint, kp 1.5, kd 0.1",
         _cmd([_motor(i, q=to_f32((lo[i] + hi[i]) / 2), kp=to_f32(1.5), kd=to_f32(0.1)) for i in range(HAND.motors)]),
         ["UnitreeExample", "MotorOrder"]),
        ("unitree stop", "Unitree's stop: mode 0x90 + i, every value zero",
         _cmd([_motor(i, 0x90 + i) for i in range(HAND.motors)]), ["UnitreeExample", "ModeByte"]),
        ("lock", "LOCK status (0x00 + i)", _cmd([_motor(i, 0x00 + i) for i in range(HAND.motors)]), ["ModeByte"]),
        ("lock timeout", "LOCK status with the timeout bit (0x80 + i)", _cmd([_motor(i, 0x80 + i) for i in range(HAND.motors)]),
         ["ModeByte"]),
        ("reserve", "reserve fields set: 0xffffffff per motor, [1, 2, 3, 0xffffffff] per command",
         _cmd([_motor(i, reserve=0xFFFFFFFF, q=to_f32(0.1)) for i in range(HAND.motors)], [1, 2, 3, 0xFFFFFFFF]),
         ["ReserveIgnored"]),
    ]
    # Distinct small values per motor and field: a permutation or a field swap changes a frame.
    order = []
    for i in range(HAND.motors):
        vals = {}
        for k, name in enumerate(VALUE_ORDER):
            field = next(f for f in RAW_FIELDS if PHYSICAL_NAMES[f] == name)
            counts = (i + 1) * 10 + k + 1
            vals[name] = to_f32((counts + 0.25) / p.scale(field)) if counts < p.fields[field].max else 0.0
        order.append(_motor(i, **vals))
    out.append(("motor order", "motor i, field k: about (i + 1) * 10 + k + 1.25 counts", _cmd(order), ["MotorOrder"]))
    for field in RAW_FIELDS:
        name = PHYSICAL_NAMES[field]
        for half in _half_counts(p, field):
            counts = half * p.scale(field)
            out.append((f"half {field} {counts!r}", f"{name} = {half!r}: exactly {counts!r} counts on motor 2",
                        _one(2, **{name: half}), ["HalfCount"]))
            out.append((f"half {field} {-counts!r}", f"{name} = {-half!r}: exactly {-counts!r} counts on motor 4",
                        _one(4, **{name: -half}), ["HalfCount"]))
        above = _above_count(p, field)
        if above is not None:
            out.append((f"above {field}", f"{name} = {above!r}: {above * p.scale(field)!r} counts on every motor",
                        _seven(**{name: above}), ["RoundingDiffers"]))
            out.append((f"above -{field}", f"{name} = {-above!r}: {-above * p.scale(field)!r} counts on every motor",
                        _seven(**{name: -above}), ["RoundingDiffers"]))
        big = _beyond(p, field)
        out.append((f"beyond {field}", f"{name} = {big!r} on every motor: beyond raw max", _seven(**{name: big}),
                    ["Saturated"]))
        out.append((f"beyond -{field}", f"{name} = {-big!r} on every motor: beyond raw min", _seven(**{name: -big}),
                    ["Saturated"]))
        out.append((f"one beyond {field}", f"{name} = {big!r} on motor 6 only, the others zero", _one(6, **{name: big}),
                    ["Saturated", "AllOrNothing"]))
    out.append(("float32 max", "the largest float32 in every value of motor 3",
                _one(3, **{n: f32_from_bits(0x7F7FFFFF) for n in VALUE_ORDER}), ["Float32Extreme", "Saturated"]))
    out.append(("float32 min", "the most negative float32 in every value of motor 3",
                _one(3, **{n: f32_from_bits(0xFF7FFFFF) for n in VALUE_ORDER}), ["Float32Extreme", "Saturated"]))
    out.append(("float32 subnormal", "the smallest subnormal float32 in every value of every motor",
                _seven(**{n: f32_from_bits(1) for n in VALUE_ORDER}), ["Float32Extreme"]))
    out.append(("negative zero", "-0.0 in every value of every motor",
                _seven(**{n: -0.0 for n in VALUE_ORDER}), ["Float32Extreme"]))
    return out


def _invalid_cases() -> list[tuple[str, str, Message, list[str]]]:
    zeros = [_motor(i) for i in range(HAND.motors)]
    nan = "f32:7fc00000"
    out = [
        ("count 0", "motor_cmd empty", _cmd([]), ["MotorCount"]),
        ("count 1", "one motor command", _cmd(zeros[:1]), ["MotorCount"]),
        ("count 6", "six motor commands", _cmd(zeros[:6]), ["MotorCount"]),
        ("count 8", "eight motor commands (the eighth with id 7)", _cmd(zeros + [_motor(7)]), ["MotorCount"]),
        ("count 6 bad mode", "six commands, motor 2 with id 3: the count is reported first",
         _cmd([_motor(i, 0x13 if i == 2 else None) for i in range(6)]), ["MotorCount", "CheckOrder"]),
        ("id 3 at 4", "motor 4 carries id 3", _cmd([_motor(i, 0x13 if i == 4 else None) for i in range(HAND.motors)]),
         ["ModeId"]),
        ("id broadcast at 0", "motor 0 carries the broadcast id 15",
         _cmd([_motor(i, 0x1F if i == 0 else None) for i in range(HAND.motors)]), ["ModeId"]),
        ("ids swapped", "motors 5 and 6 swapped (ids 6, 5)",
         _cmd([_motor(i, {5: 0x16, 6: 0x15}.get(i)) for i in range(HAND.motors)]), ["ModeId"]),
    ]
    for status in range(2, 8):
        out.append((f"status {status}", f"motor 2 with status {status}",
                    _cmd([_motor(i, RisMode(i, status, 0).byte if i == 2 else None) for i in range(HAND.motors)]),
                    ["ModeStatus"]))
    for i, name, value, what in ((0, "q", nan, "quiet NaN"), (1, "dq", "inf", "+infinity"),
                                 (6, "tau", "-inf", "-infinity"), (4, "kp", "f32:7f800001", "signalling NaN"),
                                 (5, "kd", "f32:ffc00000", "negative quiet NaN"),
                                 (3, "q", "f32:7fbfffff", "signalling NaN, full payload")):
        out.append((f"nonfinite {i} {name} {value}", f"motor {i} {name} = {what}", _one(i, **{name: value}),
                    ["NonFinite"]))
    out += [
        ("nan 0 and bad id 6", "NaN q on motor 0 and id 5 on motor 6: the mode is reported first",
         _cmd([_motor(0, q=nan)] + zeros[1:6] + [_motor(6, 0x15)]), ["ModeId", "NonFinite", "CheckOrder"]),
        ("nan 1 kd and 3 q", "NaN kd on motor 1 and NaN q on motor 3: motor 1 first",
         _cmd([zeros[0], _motor(1, kd=nan), zeros[2], _motor(3, q=nan)] + zeros[4:]), ["NonFinite", "CheckOrder"]),
        ("nan 2 tau and q", "NaN tau and +inf q on motor 2: q first",
         _one(2, tau=nan, q="inf"), ["NonFinite", "CheckOrder"]),
        ("nan beyond strict", "NaN kd on motor 0 and a huge tau on motor 6: 'nan', under every saturation",
         _cmd([_motor(0, kd=nan)] + zeros[1:6] + [_motor(6, tau=f32_from_bits(0x7F7FFFFF))]),
         ["NonFinite", "CheckOrder"]),
    ]
    return out


# -- the reference's answers ------------------------------------------------------------------

def outcome(message: Message, p: ScalingProfile, rounding: str | None = None,
            saturation: str | None = None) -> dict[str, Any]:
    """``{"frames": [...], "error": None}`` or ``{"frames": None, "error": KIND}`` from the reference."""
    overrides = {k: v for k, v in (("rounding", rounding), ("saturation", saturation)) if v is not None}
    try:
        return {"frames": [f.hex() for f in cmd_to_frames(hand_cmd_from_json(message), p, **overrides)],
                "error": None}
    except BridgeRejected as exc:
        return {"frames": None, "error": exc.kind}


def by_policy(message: Message, p: ScalingProfile) -> list[dict[str, Any]]:
    return [{"rounding": r, "saturation": s, **outcome(message, p, r, s)}
            for r in ROUNDING_MODES for s in SATURATION_POLICIES]


def rejection(message: Message, p: ScalingProfile) -> dict[str, Any] | None:
    """Why the reference sends nothing for ``message`` under every policy (kind, reason: the rule of
    ``conformance.hand.command`` it broke, motor, field: the non-finite one), or None when it sends
    frames under some policy or fails only for a policy (range)."""
    try:
        cmd_to_frames(hand_cmd_from_json(message), p)
        return None
    except BridgeRejected as exc:
        why = exc.refusal
    if why is None:  # range: a policy's refusal, not the command's
        return None
    return {"error": why.kind, "reason": why.rule.value, "motor": why.motor,
            "field": why.field if why.rule is Rule.NON_FINITE else None}


def canonical(message: Message) -> Message:
    return hand_cmd_to_json(hand_cmd_from_json(message))


def valid_test(key: str, comment: str, message: Message, p: ScalingProfile, flags: list[str]) -> TestSpec:
    message = canonical(message)
    own = outcome(message, p)
    return TestSpec(key, comment, "valid" if own["error"] is None else "invalid",
                    {"handCmd": message, **own, "byPolicy": by_policy(message, p)}, flags)


def invalid_test(key: str, comment: str, message: Message, p: ScalingProfile, flags: list[str]) -> TestSpec:
    message = canonical(message)
    why = rejection(message, p)
    if why is None:
        raise ValueError(f"{key}: the reference sends frames for this command")
    return TestSpec(key, comment, "invalid", {"handCmd": message, **why}, flags)


def _params(p: ScalingProfile) -> dict[str, Any]:
    return {"profile": p.name, "side": p.side, "gearRatio": p.gear_ratio,
            "countsPerUnit": {f: p.fields[f].counts_per_unit for f in RAW_FIELDS},
            "rawMin": {f: p.fields[f].min for f in RAW_FIELDS}, "rawMax": {f: p.fields[f].max for f in RAW_FIELDS},
            "rounding": p.rounding, "saturation": p.saturation}


def build_profile(name: str | ScalingProfile) -> FileSpec:
    p = name if isinstance(name, ScalingProfile) else load_profile(name)
    valid = [valid_test(f"cmd {k}", c, m, p, fl) for k, c, m, fl in _valid_cases(p)]
    invalid = [invalid_test(f"invalid {k}", c, m, p, fl) for k, c, m, fl in _invalid_cases()]
    groups = [GroupSpec("BridgeTest", _params(p), valid), GroupSpec("BridgeInvalidTest", _params(p), invalid)]
    used = {f for g in groups for t in g.tests for f in t.flags}
    header = [
        f"The firmware bridge under scaling profile {p.name!r} ({p.description}): one HandCmd_ (the shim protocol's",
        "JSON mapping, floats are binary32) in, the seven 20-byte RS485 motor frames out, in motor order, or none.",
        "Frame i carries motor_cmd[i].mode unchanged, res 0, and raw = saturate(round(value * scale)) of tau, dq, q,",
        "kp, kd (binary32 widened to double; see the scaling file of the same profile) in tor_des, spd_des, pos_des,",
        "k_pos, k_spd. 'frames' (hex) or 'error' is the answer under the group's rounding and saturation (the",
        "profile's own); 'byPolicy' is the answer under each rounding x saturation pair (the shim's 'rounding' and",
        "'saturation' overrides). Under 'strict' a value beyond a raw field's range fails the whole command: error",
        "'range', no frame. BridgeTest: result 'valid' when the profile's own policies give frames, 'invalid' when",
        "they give 'range'. BridgeInvalidTest: commands that send nothing under every policy: 'error' ('invalid' or",
        "'nan'), 'reason' (motor-count, mode-id, mode-status, non-finite), and the first offending 'motor' and",
        "'field' (null where none) in the order checked: count, modes of motors 0..6, then values of motors 0..6 in",
        "the order q, dq, tau, kp, kd. The group gives the profile: side, gearRatio, countsPerUnit (joint side;",
        "scale = countsPerUnit * gear factor, as in the scaling file), rawMin/rawMax per raw field, rounding, saturation.",
        profile_info.header_line(p),
    ]
    return FileSpec(file_name(p.name), ALGORITHM, SCHEMA, header, {k: NOTES[k] for k in NOTES if k in used}, groups,
                    profile_info.info(p))


def build_for(p: ScalingProfile) -> list[FileSpec]:
    return [build_profile(p)]


def build() -> list[FileSpec]:
    return [build_profile(name) for name in builtin_profiles()]


def schema() -> dict[str, Any]:
    message = message_schema(layout_of(HandCmd_))
    frames = {"oneOf": [S.array({"type": "string", "pattern": "^feee[0-9a-f]{36}$"}, 7, 7), {"type": "null"}]}
    error = S.enum(None, "range")
    params = {"profile": S.STR, "side": S.enum("joint", "rotor"), "gearRatio": {"type": "number"},
              "countsPerUnit": S.obj({f: {"type": "number"} for f in RAW_FIELDS}),
              "rawMin": S.obj({f: S.INT for f in RAW_FIELDS}), "rawMax": S.obj({f: S.INT for f in RAW_FIELDS}),
              "rounding": S.enum(*ROUNDING_MODES), "saturation": S.enum(*SATURATION_POLICIES)}
    policy = S.obj({"rounding": S.enum(*ROUNDING_MODES), "saturation": S.enum(*SATURATION_POLICIES),
                    "frames": frames, "error": error})
    valid = S.group_schema("BridgeTest", params, S.test_schema(
        {"handCmd": message, "frames": frames, "error": error,
         "byPolicy": S.array(policy, len(ROUNDING_MODES) * len(SATURATION_POLICIES),
                             len(ROUNDING_MODES) * len(SATURATION_POLICIES))}, results=("valid", "invalid")))
    invalid = S.group_schema("BridgeInvalidTest", params, S.test_schema(
        {"handCmd": message, "error": S.enum("invalid", "nan"), "reason": S.enum(*REASONS),
         "motor": {"type": ["integer", "null"], "minimum": 0}, "field": S.enum(None, *VALUE_ORDER)},
        results=("invalid",)))
    return S.file_schema("Firmware bridge vectors (HandCmd_ -> 7 motor frames)", ALGORITHM, [valid, invalid],
                         profile_info.SCHEMA)


def check(doc: dict[str, Any], profile: ScalingProfile | None = None) -> list[Problem]:
    name = doc["testGroups"][0]["profile"]
    fname = file_name(name)
    try:
        p = profile_info.profile_of(doc, fname, profile)
    except ValueError as exc:
        return [Problem(fname, None, str(exc))]
    out: list[Problem] = []
    for g in doc["testGroups"]:
        if {k: g.get(k) for k in _params(p)} != _params(p):
            out.append(Problem(fname, None, f"group parameters differ from profile {p.name!r}"))
            continue
        for t in g["tests"]:
            try:
                message = t["handCmd"]
                if not same_json(canonical(message), message):
                    raise Mismatch("'handCmd' is not in the canonical JSON mapping")
                if g["type"] == "BridgeTest":
                    want = valid_test("", "", message, p, [])
                else:
                    want = invalid_test("", "", message, p, [])
                if {k: t.get(k) for k in want.data} != want.data or t["result"] != want.result:
                    diff = [k for k in want.data if t.get(k) != want.data[k]] or ["result"]
                    raise Mismatch(f"the reference gives other {', '.join(diff)}")
            except (Mismatch, ValueError) as exc:
                out.append(Problem(fname, t["tcId"], str(exc)))
    return out


def _judge_outcome(want: dict[str, Any], reply: Reply) -> None:
    if want["error"] is not None:
        expect_error(reply, (want["error"],))
        return
    got = result_of(reply).get("frames")
    if got != want["frames"]:
        if not isinstance(got, list) or len(got) != len(want["frames"]):
            raise Mismatch(f"frames: expected 7 frames, got {str(got)[:120]}")
        i = next(i for i, (a, b) in enumerate(zip(got, want["frames"])) if a != b)
        raise Mismatch(f"frame {i}: expected {want['frames'][i]}, got {got[i]}")


def _judge_valid(t: dict[str, Any], own: dict[str, Any]) -> Callable[[list[Reply]], None]:
    """The profile's own answer ``own`` must match; each override too, unless unsupported."""
    def judge(r: list[Reply]) -> None:
        _judge_outcome(own, r[0])
        for pol, reply in zip(t["byPolicy"], r[1:]):
            try:
                _judge_outcome(pol, reply)
            except Skipped:
                continue
            except Mismatch as exc:
                raise Mismatch(f"rounding {pol['rounding']}, saturation {pol['saturation']}: {exc}") from None
    return judge


def iut_cases(doc: dict[str, Any]) -> list[IutCase]:
    cases = []
    for g in doc["testGroups"]:
        args = {"profile": g["profile"]}
        for t in g["tests"]:
            own = ("bridge.cmd_to_frames", {**args, "hand_cmd": t["handCmd"]})
            if g["type"] == "BridgeInvalidTest":
                kinds = (t["error"],)
                cases.append(IutCase(t["tcId"], [own], lambda r, kinds=kinds: expect_error(r[0], kinds)))
                continue
            reqs = [own] + [(OP, {**own[1], "rounding": pol["rounding"], "saturation": pol["saturation"]})
                            for pol in t["byPolicy"]]
            variants = {}
            for key in ("rounding", "saturation"):
                for pol in t["byPolicy"]:
                    other = "saturation" if key == "rounding" else "rounding"
                    if pol[other] != g[other] or pol[key] == g[key]:
                        continue
                    if (pol["frames"], pol["error"]) != (t["frames"], t["error"]):
                        variants[f"{key}={pol[key]}"] = _judge_valid(t, pol)
            cases.append(IutCase(t["tcId"], reqs, _judge_valid(t, {"frames": t["frames"], "error": t["error"]}),
                                 variants))
    return cases
