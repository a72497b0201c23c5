"""Hypothesis strategies read from the codec's declarations (nothing hand-copied).

Sources: ``conformance.codec.layout`` (FIELDS, RAW_FIELDS, MODE_BITS, header, CRC span, status
names), a :class:`~conformance.codec.scaling.ScalingProfile` (limits and counts per unit),
``conformance.hand.model`` (joint limits) and ``conformance.idl`` (HandCmd_ and its JSON mapping).
One small strategy per protocol value, composed into frames, HandCmd_ messages and shim requests.

Three flavours recur: *valid* (inside every declared range), *boundary* (the limits, +-1/2 and
+-1 count around them, sign changes, -0.0, denormals, NaN payloads, infinities) and *invalid*
(outside a declared range or structurally broken).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from hypothesis import strategies as st

from conformance.codec.frame import MotorCmdFrame, encode_frame
from conformance.codec.layout import (
    CRC_SPAN,
    FIELD_BY_NAME,
    FRAME_LENGTH,
    HEADER,
    MODE_BITS,
    RAW_FIELDS,
    STATUS_NAMES,
    raw_range,
)
from conformance.codec.mode import RisMode
from conformance.codec.scaling import PHYSICAL_NAMES, ScalingProfile
from conformance.fuzz.cases import Case
from conformance.idl.f32 import f32_bits, f32_from_bits, to_f32

SearchStrategy = st.SearchStrategy
F32_MAX = f32_from_bits(0x7F7FFFFF)
F32_DENORMAL_MIN = f32_from_bits(0x00000001)
F32_NORMAL_MIN = f32_from_bits(0x00800000)


# -- JSON floats (shim protocol) ----------------------------------------------------------------
def json_float(x: float) -> float | str:
    """A float as the shim carries it: a number, ``"inf"``/``"-inf"``, or ``"f32:HHHHHHHH"`` for NaN."""
    if math.isnan(x):
        return f"f32:{f32_bits(x):08x}"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


# -- mode byte ----------------------------------------------------------------------------------
def mode_field(name: str) -> SearchStrategy[int]:
    """Any value that fits the bit field ``name`` (``id``, ``status``, ``timeout``)."""
    return st.integers(0, MODE_BITS[name].max)


def mode_field_invalid(name: str) -> SearchStrategy[int]:
    """Values that do not fit the bit field: one past its width, far past it, negative."""
    top = MODE_BITS[name].max
    return st.sampled_from([top + 1, top + 2, 2 * (top + 1), 255, 256, -1]) | st.integers(top + 1, 1 << 16)


def ris_modes() -> SearchStrategy[RisMode]:
    return st.builds(RisMode, mode_field("id"), mode_field("status"), mode_field("timeout"))


def mode_bytes() -> SearchStrategy[int]:
    """Every byte is a mode byte (all 256 unpack)."""
    width = sum(b.width for b in MODE_BITS.values())
    return st.integers(0, (1 << width) - 1)


def undefined_statuses() -> list[int]:
    """Status values the declaration neither names nor lists (the bridge must refuse them)."""
    return [s for s in range(MODE_BITS["status"].max + 1) if s not in STATUS_NAMES.values()]


def bridge_modes(index: int) -> SearchStrategy[int]:
    """Mode bytes a bridge must accept for motor ``index``: its id, a named status, either timeout."""
    return st.builds(lambda s, t: RisMode(index, s, t).byte, st.sampled_from(sorted(STATUS_NAMES.values())),
                     mode_field("timeout"))


def bridge_modes_invalid(index: int) -> SearchStrategy[int]:
    """Mode bytes a bridge must refuse for motor ``index``: another id, or a status it does not name."""
    wrong_id = st.builds(lambda i, s, t: RisMode(i, s, t).byte,
                         mode_field("id").filter(lambda i: i != index),
                         st.sampled_from(sorted(STATUS_NAMES.values())), mode_field("timeout"))
    wrong_status = st.builds(lambda s, t: RisMode(index, s, t).byte, st.sampled_from(undefined_statuses()),
                             mode_field("timeout"))
    return wrong_id | wrong_status


# -- raw frame fields ---------------------------------------------------------------------------
def _edges(lo: int, hi: int) -> list[int]:
    vals = {lo, lo + 1, hi - 1, hi, 0, 1, -1, (lo + hi) // 2}
    return sorted(v for v in vals if lo <= v <= hi)


def raw_values(field: str) -> SearchStrategy[int]:
    """A value of the raw field's type (``FIELDS``), edges favoured."""
    lo, hi = raw_range(field)
    return st.sampled_from(_edges(lo, hi)) | st.integers(lo, hi)


def raw_values_invalid(field: str) -> SearchStrategy[int]:
    """Integers just and far outside the raw field's type."""
    lo, hi = raw_range(field)
    return st.sampled_from([lo - 1, hi + 1, lo - 2, hi + 2, 2 * lo, 2 * hi + 1]) | st.integers(hi + 1, 4 * hi)


# -- physical values ----------------------------------------------------------------------------
def physical_valid(profile: ScalingProfile, field: str) -> SearchStrategy[float]:
    """A finite value inside the profile's limits for the raw field ``field``."""
    lo, hi = profile.limits(field)
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def nan_payloads() -> SearchStrategy[float]:
    """float32 NaNs: quiet and signalling, either sign, any payload (bit-exact through f32)."""
    return st.builds(lambda sign, quiet, payload: f32_from_bits((sign << 31) | 0x7F800000 | (quiet << 22)
                                                                | (payload or (0 if quiet else 1))),
                     st.integers(0, 1), st.integers(0, 1), st.integers(0, (1 << 22) - 1))


def non_finite() -> SearchStrategy[float]:
    return nan_payloads() | st.sampled_from([math.inf, -math.inf, math.nan])


def physical_boundary(profile: ScalingProfile, field: str) -> SearchStrategy[float]:
    """Values where codecs disagree: limits, +-1/2 and +-1 count around them, around zero, sign
    changes, -0.0, denormals (float64 and float32), just past the limits and the float32 range."""
    lo, hi = profile.limits(field)
    count = 1.0 / profile.scale(field)
    points = {lo, hi, 0.0, -0.0, count, count / 2, 5e-324, F32_DENORMAL_MIN, F32_NORMAL_MIN, F32_MAX}
    for edge in (lo, hi, 0.0):
        for k in (-1.0, -0.5, 0.5, 1.0):
            points.add(edge + k * count)
        points.update((math.nextafter(edge, math.inf), math.nextafter(edge, -math.inf)))
    points |= {-p for p in points}
    # A set holds one of 0.0 and -0.0 (they compare equal): key by repr to keep both.
    unique = {repr(p): p for p in (*points, 0.0, -0.0)}
    fixed = st.sampled_from(sorted(unique.values(), key=lambda p: (abs(p), math.copysign(1, p))))
    # Any count, plus a fraction of one: exercises rounding at every magnitude.
    rlo, rhi = raw_range(field)
    between = st.builds(lambda r, f: (r + f) * count, st.integers(rlo - 2, rhi + 2),
                        st.sampled_from([0.0, 0.5, -0.5, 0.25, 0.75, 0.999999, -0.999999]))
    return fixed | between


def physical_any(profile: ScalingProfile, field: str) -> SearchStrategy[float]:
    """Valid, boundary and non-finite values mixed."""
    return physical_valid(profile, field) | physical_boundary(profile, field) | non_finite()


def f32_values(values: SearchStrategy[float]) -> SearchStrategy[float]:
    """Values as a float32 field carries them (rounded; beyond float32 range becomes +-inf)."""
    def cast(x: float) -> float:
        try:
            return to_f32(x)
        except OverflowError:
            return math.copysign(math.inf, x)
    return values.map(cast)


# -- frames -------------------------------------------------------------------------------------
def frame_values(res: SearchStrategy[int] | None = None) -> SearchStrategy[MotorCmdFrame]:
    res_lo, res_hi = FIELD_BY_NAME["res"].range or (0, 0)
    return st.builds(MotorCmdFrame, ris_modes(), *(raw_values(f) for f in RAW_FIELDS),
                     res=res if res is not None else st.just(0) | st.integers(res_lo, res_hi))


def frames() -> SearchStrategy[bytes]:
    """Valid 20-byte frames (CRC computed by the reference encoder)."""
    return frame_values().map(encode_frame)


def _with_crc(body: bytes) -> bytes:
    from conformance.codec.frame import frame_crc

    return body[:CRC_SPAN[1]] + frame_crc(body).to_bytes(4, "little") + body[CRC_SPAN[1] + 4:]


def frames_invalid() -> SearchStrategy[tuple[bytes, str]]:
    """Structurally invalid frames, each with the rule it breaks: ``length``, ``header`` (CRC
    recomputed over the damaged header, so only the header is wrong) or ``crc``."""
    wrong_length = st.one_of(
        st.binary(max_size=FRAME_LENGTH - 1),
        st.tuples(frames(), st.binary(min_size=1, max_size=FRAME_LENGTH)).map(lambda t: t[0] + t[1]),
        st.tuples(frames(), st.integers(0, FRAME_LENGTH - 1)).map(lambda t: t[0][: t[1]]),
    ).map(lambda b: (b, "length"))
    bad_header = st.tuples(frames(), st.binary(min_size=len(HEADER), max_size=len(HEADER))
                           .filter(lambda h: h != HEADER)).map(lambda t: (_with_crc(t[1] + t[0][len(HEADER):]), "header"))
    bad_crc = st.tuples(frames(), st.integers(1, 0xFFFFFFFF)).map(
        lambda t: (t[0][:CRC_SPAN[1]] + (int.from_bytes(t[0][CRC_SPAN[1]:], "little") ^ t[1]).to_bytes(4, "little"), "crc"))
    return wrong_length | bad_header | bad_crc


# -- HandCmd_ -----------------------------------------------------------------------------------
def _motor_json(mode: int, values: dict[str, float], reserve: int = 0) -> dict[str, Any]:
    """One MotorCmd_ in the JSON mapping (field order as in the IDL type; floats as float32)."""
    from conformance.idl.jsonmap import float_to_json
    from conformance.idl.types import MotorCmd_

    out: dict[str, Any] = {}
    for name in MotorCmd_.__annotations__:
        if name == "mode":
            out[name] = mode
        elif name == "reserve":
            out[name] = reserve
        else:
            out[name] = float_to_json(to_f32_or_inf(values[name]))
    return out


def to_f32_or_inf(x: float) -> float:
    try:
        return to_f32(x)
    except OverflowError:
        return math.copysign(math.inf, x)


def _hand_cmd_json(motors: list[dict[str, Any]], reserve: list[int] | None = None) -> dict[str, Any]:
    return {"motor_cmd": motors, "reserve": reserve or [0, 0, 0, 0]}


def motor_values(profile: ScalingProfile, value: Callable[[ScalingProfile, str], SearchStrategy[float]],
                 q: SearchStrategy[float] | None = None) -> SearchStrategy[dict[str, float]]:
    """q, dq, tau, kp, kd for one motor, each drawn by ``value(profile, raw_field)``."""
    parts = {PHYSICAL_NAMES[f]: value(profile, f) for f in RAW_FIELDS}
    if q is not None:
        parts["q"] = q
    return st.fixed_dictionaries(parts)


def joint_q(side: str, index: int) -> SearchStrategy[float]:
    from conformance.hand.model import limits

    lo, hi = (x[index] for x in limits(side))
    return st.floats(*f32_inside(lo, hi), allow_nan=False, width=32)


def _f32_step(x: float, up: bool) -> float:
    bits = f32_bits(x)
    if x == 0:
        return F32_DENORMAL_MIN if up else -F32_DENORMAL_MIN
    return f32_from_bits(bits + 1 if (x > 0) == up else bits - 1)


def f32_inside(lo: float, hi: float) -> tuple[float, float]:
    """The smallest and largest float32 values inside [lo, hi]."""
    a, b = to_f32(lo), to_f32(hi)
    if a < lo:
        a = _f32_step(a, up=True)
    if b > hi:
        b = _f32_step(b, up=False)
    return a, b


def hand_cmds(profile: ScalingProfile, side: str | None = None,
              value: Callable[[ScalingProfile, str], SearchStrategy[float]] = physical_valid) -> SearchStrategy[dict]:
    """HandCmd_ (JSON mapping) a bridge must actuate: 7 motors, ids in order, named statuses,
    finite values (q inside the joint limits of ``side`` when given)."""
    from conformance.hand.model import HAND

    motors = [st.builds(_motor_json, bridge_modes(i),
                        motor_values(profile, value, joint_q(side, i) if side else None))
              for i in range(HAND.motors)]
    return st.tuples(*motors).map(lambda ms: _hand_cmd_json(list(ms)))


def hand_cmds_invalid(profile: ScalingProfile) -> SearchStrategy[tuple[dict, str]]:
    """HandCmd_ a bridge must refuse, with the reason: wrong motor count, a mode byte with another
    id or an undefined status, a non-finite value."""
    from conformance.hand.model import HAND

    n = HAND.motors
    one = st.builds(_motor_json, bridge_modes(0), motor_values(profile, physical_valid))

    def motor(i: int, mode: SearchStrategy[int], values: SearchStrategy[dict]) -> SearchStrategy[dict]:
        return st.builds(_motor_json, mode, values)

    @st.composite
    def bad_one(draw: st.DrawFn, how: str) -> tuple[dict, str]:
        k = draw(st.integers(0, n - 1))
        ms = [draw(motor(i, bridge_modes(i), motor_values(profile, physical_valid))) for i in range(n)]
        if how == "mode":
            ms[k] = draw(motor(k, bridge_modes_invalid(k), motor_values(profile, physical_valid)))
        else:
            vals = draw(motor_values(profile, physical_valid))
            vals[draw(st.sampled_from(sorted(vals)))] = draw(non_finite())
            ms[k] = _motor_json(draw(bridge_modes(k)), vals)
        return _hand_cmd_json(ms), how

    count = st.one_of(st.integers(0, n - 1), st.integers(n + 1, 2 * n + 2)).flatmap(
        lambda c: st.lists(one, min_size=c, max_size=c)).map(lambda ms: (_hand_cmd_json(ms), "count"))
    return count | bad_one("mode") | bad_one("nan")


# -- shim requests ------------------------------------------------------------------------------
def _frame_encode_args(values: SearchStrategy[MotorCmdFrame]) -> SearchStrategy[dict[str, Any]]:
    return values.map(lambda f: f.to_dict())


def _physical_args(profile: ScalingProfile, value: Callable[[ScalingProfile, str], SearchStrategy[float]]
                   ) -> SearchStrategy[dict[str, Any]]:
    return motor_values(profile, value).map(
        lambda d: {"profile": profile_arg(profile), **{k: json_float(v) for k, v in d.items()}})


_OPTIONAL_ARGS = ("profile", "res")  # the shim protocol gives these defaults
_MALFORMED_VALUES = st.sampled_from(["1", None, True, 1.5, [], {}, "zz"])


def malformed(args: SearchStrategy[dict[str, Any]]) -> SearchStrategy[dict[str, Any]]:
    """Valid arguments with one replaced by a wrong JSON type, or dropped."""
    @st.composite
    def build(draw: st.DrawFn) -> dict[str, Any]:
        a = dict(draw(args))
        key = draw(st.sampled_from(sorted(k for k in a if k not in _OPTIONAL_ARGS)))
        if draw(st.booleans()):
            del a[key]
        else:
            a[key] = draw(_MALFORMED_VALUES)
        return a
    return build()


def profile_arg(profile: ScalingProfile) -> str:
    """What a request names the profile by: the built-in name, or the file it was loaded from."""
    return profile.name if profile.source.startswith("builtin:") or not profile.source else profile.source


def _cdr_of(cmd: dict) -> str:
    from conformance.idl.cdr import encode_hand_cmd
    from conformance.idl.jsonmap import hand_cmd_from_json

    return encode_hand_cmd(hand_cmd_from_json(cmd)).hex()


def hand_states() -> SearchStrategy[dict]:
    """HandState_ (JSON mapping): 7 motor states at any float32 positions, 7 or 9 pressure sensors."""
    from conformance.idl.jsonmap import hand_state_to_json
    from conformance.idl.types import make_hand_state

    return st.builds(lambda q, n: hand_state_to_json(make_hand_state(q, press_sensors=n)),
                     st.lists(st.floats(-4, 4, width=32), min_size=7, max_size=7), st.sampled_from([7, 9]))


_REQUESTS: dict[tuple[str, str, str], SearchStrategy[Case]] = {}


def requests(op: str, profile: ScalingProfile) -> SearchStrategy[Case]:
    """Shim requests for ``op``: valid, boundary, out-of-range and malformed arguments (built once
    per op and profile: strategies are immutable, and building them costs more than drawing)."""
    key = (op, profile.name, profile.source)
    if key not in _REQUESTS:
        _REQUESTS[key] = _requests(op, profile)
    return _REQUESTS[key]


def _requests(op: str, profile: ScalingProfile) -> SearchStrategy[Case]:
    def case(args: SearchStrategy[dict[str, Any]], *tags: str) -> SearchStrategy[Case]:
        return args.map(lambda a: Case(op, a, tags))

    def mode_args(valid: bool) -> SearchStrategy[dict[str, Any]]:
        names = {"motor_id": "id", "status": "status", "timeout": "timeout"}
        if valid:
            return st.fixed_dictionaries({k: mode_field(v) for k, v in names.items()})
        return st.sampled_from(sorted(names)).flatmap(lambda bad: st.fixed_dictionaries(
            {k: (mode_field_invalid(v) if k == bad else mode_field(v)) for k, v in names.items()}))

    if op == "mode.pack":
        return case(mode_args(True)) | case(mode_args(False), "range") | case(malformed(mode_args(True)), "malformed")
    if op == "mode.unpack":
        return (case(st.fixed_dictionaries({"mode": mode_bytes()}))
                | case(st.fixed_dictionaries({"mode": st.sampled_from([-1, 256, 1 << 16])}), "range")
                | case(malformed(st.fixed_dictionaries({"mode": mode_bytes()})), "malformed"))
    if op == "crc32":
        words = st.integers(0, 16).flatmap(lambda n: st.binary(min_size=4 * n, max_size=4 * n))
        ragged = st.binary(max_size=40).filter(lambda b: len(b) % 4)
        return (case(words.map(lambda b: {"data": b.hex()})) | case(ragged.map(lambda b: {"data": b.hex()}), "length")
                | case(st.just({"data": "xyz1"}), "malformed"))
    if op == "frame.encode":
        bad = st.sampled_from(RAW_FIELDS).flatmap(lambda f: st.tuples(st.just(f), raw_values_invalid(f)))
        out_of_range = st.tuples(_frame_encode_args(frame_values()), bad).map(lambda t: {**t[0], t[1][0]: t[1][1]})
        return (case(_frame_encode_args(frame_values())) | case(out_of_range, "range")
                | case(malformed(_frame_encode_args(frame_values())), "malformed"))
    if op == "frame.decode":
        from conformance.fuzz.mutators import mutated_frame_cases

        return (case(frames().map(lambda b: {"frame": b.hex()}))
                | frames_invalid().map(lambda t: Case(op, {"frame": t[0].hex()}, ("invalid:" + t[1],)))
                | mutated_frame_cases())
    if op == "scale.to_raw":
        return (case(_physical_args(profile, physical_valid)) | case(_physical_args(profile, physical_boundary), "boundary")
                | case(_physical_args(profile, physical_any), "any"))
    if op == "scale.from_raw":
        raw = st.fixed_dictionaries({f: raw_values(f) for f in RAW_FIELDS}).map(lambda d: {"profile": profile_arg(profile), **d})
        return case(raw) | case(malformed(raw), "malformed")
    if op == "hand_cmd.encode":
        return case(hand_cmds(profile, value=physical_any).map(lambda c: {"hand_cmd": c}))
    if op == "hand_cmd.decode":
        return case(hand_cmds(profile, value=physical_any).map(lambda c: {"cdr": _cdr_of(c)}))
    if op == "hand_state.encode":
        return case(hand_states().map(lambda m: {"hand_state": m}))
    if op == "hand_state.decode":
        from conformance.idl.cdr import encode_hand_state
        from conformance.idl.jsonmap import hand_state_from_json

        return case(hand_states().map(lambda m: {"cdr": encode_hand_state(hand_state_from_json(m)).hex()}))
    if op == "bridge.cmd_to_frames":
        return (case(hand_cmds(profile).map(lambda c: {"profile": profile_arg(profile), "hand_cmd": c}))
                | case(hand_cmds(profile, value=physical_boundary).map(
                    lambda c: {"profile": profile_arg(profile), "hand_cmd": c}), "boundary")
                | hand_cmds_invalid(profile).map(lambda t: Case(op, {"profile": profile_arg(profile), "hand_cmd": t[0]},
                                                               ("invalid:" + t[1],))))
    raise ValueError(f"no request strategy for op {op!r}")


#: The ops each target exercises.
TARGET_OPS: dict[str, tuple[str, ...]] = {
    "codec": ("mode.pack", "mode.unpack", "crc32", "frame.encode", "frame.decode", "scale.to_raw",
              "scale.from_raw", "hand_cmd.encode", "hand_cmd.decode", "hand_state.encode", "hand_state.decode"),
    "bridge": ("bridge.cmd_to_frames",),
}


def target_requests(target: str, profile: ScalingProfile, ops: frozenset[str] | None = None) -> SearchStrategy[Case]:
    """Requests for every op of ``target`` (restricted to ``ops`` the IUT announces, when given)."""
    chosen = [op for op in TARGET_OPS[target] if ops is None or op in ops]
    if not chosen:
        raise ValueError(f"the IUT offers none of the {target} ops {TARGET_OPS[target]}")
    return st.one_of(*(requests(op, profile) for op in chosen))
