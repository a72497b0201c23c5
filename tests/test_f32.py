"""The float32 helpers of conformance/codec/f32.py, the one home of float32 rounding and stepping."""

import math
import struct

from hypothesis import given
from hypothesis import strategies as st

from conformance.codec.f32 import (
    F32_DENORMAL_MIN,
    F32_MAX,
    f32_bits,
    f32_down,
    f32_inside,
    f32_quieted,
    f32_step,
    f32_up,
    to_f32,
    to_f32_finite,
    to_f32_or_inf,
)


def _next32(x: float, up: bool) -> float:
    """The neighbouring float32, found independently of the bits: move away from x by a doubling
    distance d and round to nearest; d hits half the float32 spacing (a tie) and then the spacing
    exactly (both powers of two), so the first value past x is the neighbour. Bounded: d starts at
    the least double and doubles at most 2100 times."""
    d = 5e-324
    for _ in range(2100):
        r = struct.unpack("<f", struct.pack("<f", x + d if up else x - d))[0]
        if (r > x) if up else (r < x):
            return r
        d *= 2
    raise AssertionError(f"no float32 next to {x!r}")


@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e30, max_value=1e30).map(to_f32))
def test_step_is_the_neighbouring_float32(x):
    assert f32_step(x, True) == _next32(x, True)
    assert f32_step(x, False) == _next32(x, False)


@given(st.floats(-1e30, 1e30))
def test_up_and_down_bracket_a_double(x):
    lo, hi = f32_down(x), f32_up(x)
    assert lo <= x <= hi
    assert to_f32(lo) == lo and to_f32(hi) == hi
    assert (lo == hi) == (to_f32(x) == x)
    if lo != hi:
        assert f32_step(lo, True) == hi


def test_inside_keeps_inside_the_interval():
    assert f32_inside(0.1, 0.2) == (f32_up(0.1), f32_down(0.2))
    a, b = f32_inside(0.1, 0.2)
    assert 0.1 <= a and b <= 0.2 and a > 0.1 and b < 0.2  # 0.1, 0.2 are not float32
    assert f32_inside(0.5, 1.5) == (0.5, 1.5)
    assert f32_inside(1e-50, 1.0)[0] == F32_DENORMAL_MIN
    assert f32_step(0.0, False) == -F32_DENORMAL_MIN


def test_or_inf_and_finite():
    assert to_f32_or_inf(1e39) == math.inf and to_f32_or_inf(-1e39) == -math.inf
    assert to_f32_or_inf(F32_MAX) == F32_MAX
    assert to_f32_finite(0.1) == to_f32(0.1) == 0.10000000149011612


def test_quieted():
    assert f32_quieted(0x7F800001) == 0x7FC00001
    assert f32_quieted(0xFF800001) == 0xFFC00001
    for bits in (0x7F800000, 0x7FC00000, 0x3F800000, 0x00000001):
        assert f32_quieted(bits) == bits
    assert f32_bits(math.nan) & 0x00400000
