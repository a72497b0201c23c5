"""IEEE-754 binary32 values held in Python floats, bit-exactly (NaN payloads included).

Why this exists: CPython 3.11 converts float32 <-> float64 in hardware (``struct`` 'f'), which
sets the quiet bit of a signalling NaN (0x7f800001 becomes 0x7fc00001). cyclonedds-python
serialises through ``struct``, so it cannot carry a signalling NaN. Here a float32 NaN with
mantissa m is held as the float64 NaN with mantissa ``m << 29`` (same sign, same quiet bit), which
Python stores and copies without touching; the reverse mapping recovers m. Non-NaN values use the
ordinary exact widening.

Callers may rely on: ``f32_bits(f32_from_bits(b)) == b`` for every 32-bit pattern b, and
``to_f32`` being the identity on values that came from ``f32_from_bits``.

:func:`json_number_as_double` is how every JSON number becomes a float before any float32
rounding (the JSON mapping of ``conformance.idl.jsonmap``, the shim's doubles in
``conformance.vectors.fmt``).

This module is the one home of float32 rounding, stepping and bit casts in the package
(tests/test_one_home.py holds every other module to it).
"""

import math
import struct

_F64_EXP_MASK = 0x7FF0000000000000
_F32_QUIET = 0x00400000
_F32 = struct.Struct("<f")


def f32_from_bits(bits: int) -> float:
    """The Python float holding the float32 with these 32 bits."""
    if not 0 <= bits <= 0xFFFFFFFF:
        raise ValueError(f"not a 32-bit pattern: {bits!r}")
    exponent = (bits >> 23) & 0xFF
    mantissa = bits & 0x7FFFFF
    if exponent == 0xFF and mantissa:
        sign = (bits >> 31) << 63
        return struct.unpack("<d", struct.pack("<Q", sign | _F64_EXP_MASK | (mantissa << 29)))[0]
    return struct.unpack("<f", struct.pack("<I", bits))[0]


def f32_bits(value: float) -> int:
    """The 32 bits of ``value`` as a float32 (round to nearest for non-NaN values).

    A NaN keeps its sign and the top 23 bits of its float64 mantissa; if those are all zero the
    quiet bit is set so the result stays a NaN. Raises ``OverflowError`` for a finite value
    beyond float32 range.
    """
    if math.isnan(value):
        raw = struct.unpack("<Q", struct.pack("<d", value))[0]
        mantissa = (raw >> 29) & 0x7FFFFF
        return ((raw >> 63) << 31) | 0x7F800000 | (mantissa or _F32_QUIET)
    # struct.pack raises OverflowError ("float too large to pack with f format") for us.
    return struct.unpack("<I", struct.pack("<f", value))[0]


def f32_quieted(bits: int) -> int:
    """The 32-bit pattern with the quiet bit set if it is a NaN (what a hardware conversion does
    to a signalling NaN); any other pattern unchanged."""
    if (bits & 0x7F800000) == 0x7F800000 and bits & 0x7FFFFF:
        return bits | _F32_QUIET
    return bits


def to_f32(value: float) -> float:
    """``value`` rounded to the nearest float32, as a Python float (NaN payloads kept)."""
    return f32_from_bits(f32_bits(value))


def same_f32(a: float, b: float) -> bool:
    """True when a and b are the same float32 bit pattern (NaN == NaN only if bits agree)."""
    return f32_bits(a) == f32_bits(b)


def json_number_as_double(value: int | float) -> float:
    """A JSON number as the nearest double; beyond the double range (a 400-digit integer, or a
    literal like ``1e400``, which Python's json already reads as inf) it is +-infinity, as C's
    ``strtod`` reads it (docs/iut-protocol.md section 4)."""
    try:
        return float(value)
    except OverflowError:  # an int too large for a double
        return math.inf if value > 0 else -math.inf


def to_f32_finite(value: float) -> float:
    """A finite ``value`` rounded to float32: the fast path for hot loops (a NaN comes back
    quietened, which is why :func:`to_f32` is the general one). ``OverflowError`` beyond range."""
    return _F32.unpack(_F32.pack(value))[0]


def to_f32_or_inf(value: float) -> float:
    """``value`` as a float32 field carries it: rounded, and beyond float32 range +-inf."""
    try:
        return to_f32(value)
    except OverflowError:
        return math.copysign(math.inf, value)


F32_MAX = f32_from_bits(0x7F7FFFFF)
F32_DENORMAL_MIN = f32_from_bits(0x00000001)
F32_NORMAL_MIN = f32_from_bits(0x00800000)


def f32_step(value: float, up: bool) -> float:
    """The float32 next to float32 ``value``, upward or downward (from zero: +-the least denormal)."""
    if value == 0:
        return F32_DENORMAL_MIN if up else -F32_DENORMAL_MIN
    bits = f32_bits(value)
    return f32_from_bits(bits + 1 if (value > 0) == up else bits - 1)


def f32_up(value: float) -> float:
    """The smallest float32 >= ``value``."""
    f = to_f32(value)
    return f if f >= value else f32_step(f, True)


def f32_down(value: float) -> float:
    """The largest float32 <= ``value``."""
    f = to_f32(value)
    return f if f <= value else f32_step(f, False)


def f32_inside(lo: float, hi: float) -> tuple[float, float]:
    """The smallest and largest float32 values inside [lo, hi]."""
    return f32_up(lo), f32_down(hi)
