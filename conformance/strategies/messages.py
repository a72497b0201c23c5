"""Hypothesis strategies for whole DDS messages (HandCmd_, HandState_ and any IDL struct).

Three families, named by what they promise:

- :func:`messages`: instances of any final ``IdlStruct`` class known to ``conformance.idl.layout``
  with in-range integers, float32 values of every bit-pattern class (``values.f32_values``) and
  sequences from empty up to ``max_seq`` elements;
- ``any_*`` (:func:`any_hand_cmds`, :func:`any_hand_states`, :func:`message_json`): the JSON
  mapping of messages with any field bits, built from one byte blob. Why a blob: a HandState_
  holds about 250 numbers; drawing each with its own strategy costs milliseconds per example, a
  blob is one draw, and it shrinks toward all-zero fields all the same;
- commands a bridge must actuate or refuse (:func:`hand_cmds`, :func:`hand_cmds_invalid`,
  :func:`valid_hand_cmds`) and well-formed states (:func:`hand_states`), in the JSON mapping.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from hypothesis import strategies as st

from conformance.codec.f32 import f32_down, f32_from_bits, f32_inside, f32_up, to_f32, to_f32_or_inf
from conformance.codec.layout import RAW_FIELDS
from conformance.codec.mode import RisMode
from conformance.codec.scaling import PHYSICAL_NAMES, ScalingProfile
from conformance.hand.model import HAND, limits
from conformance.idl.jsonmap import float_to_json, hand_state_to_json
from conformance.idl.layout import Array, Node, Prim, Seq, Struct, layout_of
from conformance.idl.types import HandCmd_, HandState_, MotorCmd_, make_hand_state
from conformance.strategies.values import (
    bridge_modes,
    bridge_modes_invalid,
    f32_values,
    non_finite,
    physical_valid,
)

SearchStrategy = st.SearchStrategy


# -- any IDL struct -----------------------------------------------------------------------------
def _strategy(node: Node, max_seq: int, snan: bool) -> st.SearchStrategy[Any]:
    if isinstance(node, Prim):
        if node.is_float:
            if node.size != 4:
                return st.floats()
            return f32_values(signalling_nans=snan)
        return st.integers(node.lo, node.hi)
    if isinstance(node, Array):
        elem = _strategy(node.elem, max_seq, snan)
        return st.lists(elem, min_size=node.length, max_size=node.length)
    if isinstance(node, Seq):
        hi = max_seq if node.max_length is None else min(max_seq, node.max_length)
        return st.lists(_strategy(node.elem, max_seq, snan), min_size=0, max_size=hi)
    fields = {name: _strategy(sub, max_seq, snan) for name, sub in node.fields}
    return st.builds(node.cls, **fields)


def messages(cls: type, *, max_seq: int = 12, signalling_nans: bool = True) -> st.SearchStrategy[Any]:
    """Instances of ``cls``; every sequence has 0..``max_seq`` elements; see ``f32_values`` for
    ``signalling_nans``."""
    return _strategy(layout_of(cls), max_seq, signalling_nans)


# -- JSON messages with any field bits, from one blob ---------------------------------------------
def f32_json(bits: int) -> float | str:
    """The JSON mapping of the float32 with these bits (``f32:`` hex for NaNs): the mapping's own
    writer, :func:`conformance.idl.jsonmap.float_to_json`, on the value they make."""
    return float_to_json(f32_from_bits(bits))


class _Blob:
    """Reads field values out of a byte string, zero once it runs out."""

    def __init__(self, data: bytes, size: int = 0) -> None:
        self.data, self.pos = data.ljust(size, b"\0"), 0

    def take(self, n: int) -> int:
        chunk = self.data[self.pos:self.pos + n]
        self.pos += n
        return int.from_bytes(chunk.ljust(n, b"\0"), "little")


def _compile(node: Any) -> Any:
    """A function (blob, counts) -> JSON value for one IDL layout node; the fields are read in
    declaration order, so the same blob always gives the same message."""
    if isinstance(node, Prim):
        fmt, size = "<" + node.fmt, node.size
        if node.is_float:
            def read_float(b: _Blob, counts: list[int]) -> Any:
                (bits,) = struct.unpack_from("<I", b.data, b.pos)
                b.pos += 4
                return f32_json(bits)
            return read_float

        def read_int(b: _Blob, counts: list[int]) -> Any:
            (v,) = struct.unpack_from(fmt, b.data, b.pos)
            b.pos += size
            return v
        return read_int
    if isinstance(node, Array):
        if isinstance(node.elem, Prim) and node.elem.is_float:
            n = node.length

            def read_floats(b: _Blob, counts: list[int]) -> Any:
                bits = struct.unpack_from(f"<{n}I", b.data, b.pos)
                b.pos += 4 * n
                return [f32_json(x) for x in bits]
            return read_floats
        elem = _compile(node.elem)
        return lambda b, counts: [elem(b, counts) for _ in range(node.length)]
    if isinstance(node, Seq):
        elem = _compile(node.elem)
        return lambda b, counts: [elem(b, counts) for _ in range(counts.pop(0) if counts else 0)]
    assert isinstance(node, Struct)
    fields = [(name, _compile(sub)) for name, sub in node.fields]
    return lambda b, counts: {name: fn(b, counts) for name, fn in fields}


_COMPILED: dict[type, Any] = {}


def message_json(cls: type, counts: list[int], data: bytes) -> dict[str, Any]:
    """The JSON mapping of a ``cls`` message whose sequences have ``counts`` elements (in field
    order) and whose fields are read from ``data`` (zeros past its end)."""
    fn = _COMPILED.get(cls)
    if fn is None:
        fn = _COMPILED[cls] = _compile(layout_of(cls))
    return fn(_Blob(data, 64 + 200 * (sum(counts) + 1) + 4 * len(data)), list(counts))


def any_hand_cmds(*, motors: st.SearchStrategy[int] | None = None) -> st.SearchStrategy[dict[str, Any]]:
    """HandCmd_ JSON messages with any field bits (any float32 pattern, any mode byte): the motor
    count usually ``HAND.motors``, 0..9 possible. Not necessarily valid: see :func:`hand_cmds`."""
    counts = motors if motors is not None else st.one_of(st.just(HAND.motors), st.integers(0, 9))
    return st.builds(lambda n, b: message_json(HandCmd_, [n], b), counts, st.binary(max_size=9 * 28 + 16))


def any_hand_states() -> st.SearchStrategy[dict[str, Any]]:
    """HandState_ JSON messages with any field bits: ``HAND.motors`` motor states and 7 or 9
    sensors usually, other counts too (compare :func:`hand_states`, well-formed states)."""
    motors = st.one_of(st.just(HAND.motors), st.integers(0, 8))
    sensors = st.one_of(st.sampled_from([7, 9]), st.integers(0, 9))
    return st.builds(lambda m, s, b: message_json(HandState_, [m, s], b), motors, sensors,
                     st.binary(max_size=1400))


def valid_hand_cmds(side_limits: tuple[tuple[float, ...], tuple[float, ...]]) -> st.SearchStrategy[dict[str, Any]]:
    """HandCmd_ JSON a bridge must actuate: ``HAND.motors`` motors, mode id = index, LOCK or FOC, finite values
    (q inside the joint limits, |dq| <= 50, |tau| <= 0.2, kp in [0, 2] (beyond 0.0256 it
    saturates under dex3), kd in [0, 0.5]), float32 throughout. Built from one blob (11 bytes a
    motor) so that drawing is cheap and shrinking goes toward the lower ends."""
    q_min, q_max = side_limits
    spans = [(-50.0, 50.0), (-0.2, 0.2), (0.0, 2.0), (0.0, 0.5)]

    def scaled(lo: float, hi: float, u: int) -> float:
        return min(f32_down(hi), max(f32_up(lo), to_f32(lo + (hi - lo) * u / 0xFFFF)))

    def build(blob: bytes) -> dict[str, Any]:
        b = _Blob(blob)
        motors = []
        for i in range(HAND.motors):
            flags = b.take(1)
            q = scaled(q_min[i], q_max[i], b.take(2))
            dq, tau, kp, kd = (scaled(lo, hi, b.take(2)) for lo, hi in spans)
            motors.append({"mode": RisMode(i, flags & 1, (flags >> 1) & 1).byte, "q": q, "dq": dq, "tau": tau,
                           "kp": kp, "kd": kd, "reserve": 0})
        return {"motor_cmd": motors, "reserve": [0, 0, 0, 0]}

    size = 11 * HAND.motors
    return st.binary(min_size=size, max_size=size).map(build)


# -- HandCmd_ -----------------------------------------------------------------------------------
def motor_cmd_json(mode: int, values: dict[str, float], reserve: int = 0) -> dict[str, Any]:
    """One MotorCmd_ in the JSON mapping (field order as in the IDL type; floats as float32)."""
    out: dict[str, Any] = {}
    for name in MotorCmd_.__annotations__:
        if name == "mode":
            out[name] = mode
        elif name == "reserve":
            out[name] = reserve
        else:
            out[name] = float_to_json(to_f32_or_inf(values[name]))
    return out


def hand_cmd_json(motors: list[dict[str, Any]], reserve: list[int] | None = None) -> dict[str, Any]:
    return {"motor_cmd": motors, "reserve": reserve or [0, 0, 0, 0]}


def motor_values(profile: ScalingProfile, value: Callable[[ScalingProfile, str], SearchStrategy[float]],
                 q: SearchStrategy[float] | None = None) -> SearchStrategy[dict[str, float]]:
    """q, dq, tau, kp, kd for one motor, each drawn by ``value(profile, raw_field)``."""
    parts = {PHYSICAL_NAMES[f]: value(profile, f) for f in RAW_FIELDS}
    if q is not None:
        parts["q"] = q
    return st.fixed_dictionaries(parts)


def joint_q(side: str, index: int) -> SearchStrategy[float]:
    lo, hi = (x[index] for x in limits(side))
    return st.floats(*f32_inside(lo, hi), allow_nan=False, width=32)


def hand_cmds(profile: ScalingProfile, side: str | None = None,
              value: Callable[[ScalingProfile, str], SearchStrategy[float]] = physical_valid) -> SearchStrategy[dict]:
    """HandCmd_ (JSON mapping) a bridge must actuate: ``HAND.motors`` motors, ids in order, named statuses,
    finite values (q inside the joint limits of ``side`` when given)."""
    motors = [st.builds(motor_cmd_json, bridge_modes(i),
                        motor_values(profile, value, joint_q(side, i) if side else None))
              for i in range(HAND.motors)]
    return st.tuples(*motors).map(lambda ms: hand_cmd_json(list(ms)))


def hand_cmds_invalid(profile: ScalingProfile) -> SearchStrategy[tuple[dict, str]]:
    """HandCmd_ a bridge must refuse, with the reason: wrong motor count, a mode byte with another
    id or an undefined status, a non-finite value."""
    n = HAND.motors
    one = st.builds(motor_cmd_json, bridge_modes(0), motor_values(profile, physical_valid))

    def motor(i: int, mode: SearchStrategy[int], values: SearchStrategy[dict]) -> SearchStrategy[dict]:
        return st.builds(motor_cmd_json, mode, values)

    @st.composite
    def bad_one(draw: st.DrawFn, how: str) -> tuple[dict, str]:
        k = draw(st.integers(0, n - 1))
        ms = [draw(motor(i, bridge_modes(i), motor_values(profile, physical_valid))) for i in range(n)]
        if how == "mode":
            ms[k] = draw(motor(k, bridge_modes_invalid(k), motor_values(profile, physical_valid)))
        else:
            vals = draw(motor_values(profile, physical_valid))
            vals[draw(st.sampled_from(sorted(vals)))] = draw(non_finite())
            ms[k] = motor_cmd_json(draw(bridge_modes(k)), vals)
        return hand_cmd_json(ms), how

    count = st.one_of(st.integers(0, n - 1), st.integers(n + 1, 2 * n + 2)).flatmap(
        lambda c: st.lists(one, min_size=c, max_size=c)).map(lambda ms: (hand_cmd_json(ms), "count"))
    return count | bad_one("mode") | bad_one("nan")


def hand_states() -> SearchStrategy[dict]:
    """Well-formed HandState_ (JSON mapping): ``HAND.motors`` motor states at any float32 positions,
    7 or 9 pressure sensors (compare :func:`any_hand_states`, any field bits)."""
    return st.builds(lambda q, n: hand_state_to_json(make_hand_state(q, press_sensors=n)),
                     st.lists(st.floats(-4, 4, width=32), min_size=HAND.motors, max_size=HAND.motors), st.sampled_from([7, 9]))
