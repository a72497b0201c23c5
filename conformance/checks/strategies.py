"""Hypothesis strategies for the codec-role property checks, read off the declarations.

Every strategy here draws the *request arguments* of one shim op (plain JSON data), so a shrunk
example is exactly what the report prints and what ``--case`` replays. Ranges come from the frame
layout (``conformance.codec.layout``), the scaling profile, and the IDL layout
(``conformance.idl.layout``); nothing is hand-copied.

Why messages are built from one byte blob: a HandState_ holds about 250 numbers; drawing each
with its own strategy costs milliseconds per example, a blob is one draw, and it shrinks toward
all-zero fields all the same.
"""

from __future__ import annotations

import math
import struct
import sys
from typing import Any

from hypothesis import strategies as st

from conformance.codec.frame import MotorCmdFrame
from conformance.codec.layout import MODE_BITS, RAW_FIELDS, raw_range
from conformance.codec.mode import RisMode
from conformance.codec.scaling import ScalingProfile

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


def raw_values() -> st.SearchStrategy[dict[str, int]]:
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


# -- DDS messages -----------------------------------------------------------------------------------


_F32 = struct.Struct("<f")


def f32_json(bits: int) -> float | str:
    """The JSON mapping of the float32 with these bits (``f32:`` hex for NaNs)."""
    if (bits >> 23) & 0xFF != 0xFF:
        return _F32.unpack(bits.to_bytes(4, "little"))[0]
    if bits & 0x7FFFFF:
        return f"f32:{bits:08x}"
    return "-inf" if bits >> 31 else "inf"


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
    from conformance.idl.layout import Array, Prim, Seq, Struct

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
    from conformance.idl.layout import layout_of

    fn = _COMPILED.get(cls)
    if fn is None:
        fn = _COMPILED[cls] = _compile(layout_of(cls))
    return fn(_Blob(data, 64 + 200 * (sum(counts) + 1) + 4 * len(data)), list(counts))


def hand_cmds(*, motors: st.SearchStrategy[int] | None = None) -> st.SearchStrategy[dict[str, Any]]:
    """HandCmd_ JSON messages (7 motors by default weight, 0..9 possible)."""
    from conformance.idl.types import HandCmd_

    counts = motors if motors is not None else st.one_of(st.just(7), st.integers(0, 9))
    return st.builds(lambda n, b: message_json(HandCmd_, [n], b), counts, st.binary(max_size=9 * 28 + 16))


def hand_states() -> st.SearchStrategy[dict[str, Any]]:
    """HandState_ JSON messages: 7 motor states and 7 or 9 sensors usually, other counts too."""
    from conformance.idl.types import HandState_

    motors = st.one_of(st.just(7), st.integers(0, 8))
    sensors = st.one_of(st.sampled_from([7, 9]), st.integers(0, 9))
    return st.builds(lambda m, s, b: message_json(HandState_, [m, s], b), motors, sensors,
                     st.binary(max_size=1400))


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _f32_step(f: float, up: bool) -> float:
    """The float32 next to float32 ``f``, upward or downward."""
    if f == 0:
        return struct.unpack("<f", struct.pack("<I", 1 if up else 0x80000001))[0]
    u = struct.unpack("<I", struct.pack("<f", f))[0]
    u += 1 if (f > 0) == up else -1
    return struct.unpack("<f", struct.pack("<I", u))[0]


def _f32_up(x: float) -> float:
    """The smallest float32 >= x."""
    f = _f32(x)
    return f if f >= x else _f32_step(f, True)


def _f32_down(x: float) -> float:
    """The largest float32 <= x."""
    f = _f32(x)
    return f if f <= x else _f32_step(f, False)


def valid_hand_cmds(side_limits: tuple[tuple[float, ...], tuple[float, ...]]) -> st.SearchStrategy[dict[str, Any]]:
    """HandCmd_ JSON a bridge must actuate: 7 motors, mode id = index, LOCK or FOC, finite values
    (q inside the joint limits, |dq| <= 50, |tau| <= 0.2, kp in [0, 2] (beyond 0.0256 it
    saturates under dex3), kd in [0, 0.5]), float32 throughout. Built from one blob (11 bytes a
    motor) so that drawing is cheap and shrinking goes toward the lower ends."""
    q_min, q_max = side_limits
    spans = [(-50.0, 50.0), (-0.2, 0.2), (0.0, 2.0), (0.0, 0.5)]

    def scaled(lo: float, hi: float, u: int) -> float:
        return min(_f32_down(hi), max(_f32_up(lo), _f32(lo + (hi - lo) * u / 0xFFFF)))

    def build(blob: bytes) -> dict[str, Any]:
        b = _Blob(blob)
        motors = []
        for i in range(7):
            flags = b.take(1)
            q = scaled(q_min[i], q_max[i], b.take(2))
            dq, tau, kp, kd = (scaled(lo, hi, b.take(2)) for lo, hi in spans)
            motors.append({"mode": RisMode(i, flags & 1, (flags >> 1) & 1).byte, "q": q, "dq": dq, "tau": tau,
                           "kp": kp, "kd": kd, "reserve": 0})
        return {"motor_cmd": motors, "reserve": [0, 0, 0, 0]}

    return st.binary(min_size=77, max_size=77).map(build)
