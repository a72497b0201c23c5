"""Hypothesis strategies for shim requests: the arguments of one op, as plain JSON data.

Two users: the codec-role property checks (``conformance.checks.codec``: ``mode_fields``,
``frame_fields``, ``valid_frames``, ``crc_data``, ``raw_args``, ``physical_inside``,
``physical_beyond``: arguments inside, or beyond, the declared ranges, so a shrunk example is
exactly what the report prints and what ``--case`` replays), and the fuzzer (:func:`requests`,
:func:`target_requests`: valid, boundary, out-of-range and malformed :class:`Case` requests for
each op of ``TARGET_OPS``). The op names are the shim protocol's (docs/iut-protocol.md section 6).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from typing import Any

from hypothesis import strategies as st

from conformance.codec.frame import MotorCmdFrame
from conformance.codec.layout import MODE_BITS, RAW_FIELDS, raw_range
from conformance.codec.scaling import ScalingProfile
from conformance.idl.cdr import encode_hand_cmd, encode_hand_state
from conformance.idl.jsonmap import hand_cmd_from_json, hand_state_from_json
from conformance.shim.ops import target_ops
from conformance.strategies.cases import Case
from conformance.strategies.frames import frame_values, frames, frames_invalid
from conformance.strategies.messages import hand_cmds, hand_cmds_invalid, hand_states, motor_values
from conformance.strategies.mutators import mutated_frame_cases
from conformance.strategies.values import (
    json_float,
    mode_bytes,
    mode_field,
    mode_field_invalid,
    physical_any,
    physical_boundary,
    physical_valid,
    raw_values,
    raw_values_invalid,
)

SearchStrategy = st.SearchStrategy


# -- codec-role property checks: the arguments of one op, all in range (or all beyond) ----------
# -- mode byte and raw fields ---------------------------------------------------------------------


def mode_fields() -> st.SearchStrategy[dict[str, int]]:
    return st.fixed_dictionaries({
        "motor_id": st.integers(0, MODE_BITS["id"].max),
        "status": st.integers(0, MODE_BITS["status"].max),
        "timeout": st.integers(0, MODE_BITS["timeout"].max),
    })


def _raw(name: str) -> st.SearchStrategy[int]:
    lo, hi = raw_range(name)
    # Extremes and small values are where byte order and sign bugs show first.
    return st.one_of(st.integers(lo, hi), st.sampled_from([lo, hi, 0, -1, 1]))


def frame_fields() -> st.SearchStrategy[dict[str, int]]:
    """frame.encode args: the mode fields and the five raw fields, all in range."""
    return st.builds(lambda m, r: {**m, **r}, mode_fields(),
                     st.fixed_dictionaries({n: _raw(n) for n in RAW_FIELDS}))


def valid_frames() -> st.SearchStrategy[dict[str, str]]:
    """frame.decode args: a valid frame (res usually 0) as hex."""
    def build(fields: dict[str, int], res: int) -> dict[str, str]:
        return {"frame": MotorCmdFrame.from_dict({**fields, "res": res}).encode().hex()}

    return st.builds(build, frame_fields(), st.one_of(st.just(0), st.integers(0, 255)))


def crc_data() -> st.SearchStrategy[dict[str, str]]:
    """crc32 args: 0..16 whole words."""
    return st.integers(0, 16).flatmap(lambda n: st.binary(min_size=4 * n, max_size=4 * n)).map(
        lambda b: {"data": b.hex()})


def raw_args() -> st.SearchStrategy[dict[str, int]]:
    """scale.from_raw args (without the profile): the five raw fields, all in range."""
    return st.fixed_dictionaries({n: _raw(n) for n in RAW_FIELDS})


# -- physical values --------------------------------------------------------------------------------


_FRACS = (0.0, 0.25, 0.5, 0.75, 0.999)


def _inside(profile: ScalingProfile, raw: str) -> st.SearchStrategy[float]:
    """Any double inside the limits, or k + f counts with f in _FRACS (where rounding modes differ)."""
    lo, hi = profile.limits(raw)
    f = profile.fields[raw]
    scale = profile.scale(raw)

    def counts(k: int, frac: float) -> float:
        return min(hi, max(lo, (k + frac) / scale))

    near = st.builds(counts, st.integers(f.min, f.max), st.sampled_from(_FRACS))
    return st.one_of(st.floats(lo, hi, allow_nan=False, allow_infinity=False), near)


def _beyond(profile: ScalingProfile, raw: str) -> st.SearchStrategy[float]:
    lo, hi = profile.limits(raw)
    count = 1.0 / profile.scale(raw)
    over = st.floats(hi + count, max(hi * 1e6, hi + 1e6 * count), allow_nan=False)
    under = st.floats(min(lo * 1e6, lo - 1e6 * count), lo - count, allow_nan=False)
    parts = [over, under, st.sampled_from([1e300, -1e300])]
    factor = profile.scale(raw)
    if factor > 1.0:
        # A25: finite values whose product with the factor overflows a double (x = +-inf, out of range)
        edge = sys.float_info.max / factor
        far = st.floats(min_value=math.nextafter(edge, math.inf) * (1 + 1e-12), max_value=sys.float_info.max,
                        allow_nan=False, allow_infinity=False)
        parts += [far, far.map(lambda x: -x), st.sampled_from([sys.float_info.max, -sys.float_info.max])]
    return st.one_of(*parts)


def physical_inside(profile: ScalingProfile, profile_arg: str) -> st.SearchStrategy[dict[str, Any]]:
    """scale.to_raw args with every value inside the profile's raw limits."""
    phys = {profile.fields[r].physical: _inside(profile, r) for r in RAW_FIELDS}
    return st.fixed_dictionaries(phys).map(lambda d: {"profile": profile_arg, **d})


def physical_beyond(profile: ScalingProfile, profile_arg: str) -> st.SearchStrategy[dict[str, Any]]:
    """scale.to_raw args where at least one value (the one ``forced`` names) lies beyond its limits."""
    names = [profile.fields[r].physical for r in RAW_FIELDS]
    beyond = {profile.fields[r].physical: _beyond(profile, r) for r in RAW_FIELDS}
    either = {profile.fields[r].physical: st.one_of(_inside(profile, r), _beyond(profile, r)) for r in RAW_FIELDS}

    def build(vals: dict[str, float], forced: int, far: dict[str, float]) -> dict[str, Any]:
        return {"profile": profile_arg, **vals, names[forced]: far[names[forced]]}

    return st.builds(build, st.fixed_dictionaries(either), st.integers(0, len(names) - 1),
                     st.fixed_dictionaries(beyond))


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
    return encode_hand_cmd(hand_cmd_from_json(cmd)).hex()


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
        return case(hand_states().map(lambda m: {"cdr": encode_hand_state(hand_state_from_json(m)).hex()}))
    if op == "bridge.cmd_to_frames":
        return (case(hand_cmds(profile).map(lambda c: {"profile": profile_arg(profile), "hand_cmd": c}))
                | case(hand_cmds(profile, value=physical_boundary).map(
                    lambda c: {"profile": profile_arg(profile), "hand_cmd": c}), "boundary")
                | hand_cmds_invalid(profile).map(lambda t: Case(op, {"profile": profile_arg(profile), "hand_cmd": t[0]},
                                                               ("invalid:" + t[1],))))
    raise ValueError(f"no request strategy for op {op!r}")


#: The ops each target exercises, in the op table's order (conformance.shim.ops: its one home).
TARGET_OPS: dict[str, tuple[str, ...]] = {t: target_ops(t) for t in ("codec", "bridge")}


def target_requests(target: str, profile: ScalingProfile, ops: frozenset[str] | None = None) -> SearchStrategy[Case]:
    """Requests for every op of ``target`` (restricted to ``ops`` the IUT announces, when given)."""
    chosen = [op for op in TARGET_OPS[target] if ops is None or op in ops]
    if not chosen:
        raise ValueError(f"the IUT offers none of the {target} ops {TARGET_OPS[target]}")
    return st.one_of(*(requests(op, profile) for op in chosen))
