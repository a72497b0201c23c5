"""Hypothesis strategies for single protocol values, read from the declarations (nothing hand-copied).

Sources: ``conformance.codec.layout`` (MODE_BITS, raw field ranges, status names), a
:class:`~conformance.codec.scaling.ScalingProfile` (limits and counts per unit) and
``conformance.codec.f32`` (float32 bit patterns). Three flavours recur: *valid* (inside every
declared range), *boundary* (the limits, +-1/2 and +-1 count around them, sign changes, -0.0,
denormals, NaN payloads, infinities) and *invalid* (outside a declared range).

Callers may rely on: ``f32_values()`` covers every kind of float32 bit pattern (signalling and
quiet NaNs with payloads, infinities, -0.0, subnormals).
"""

from __future__ import annotations

import math

from hypothesis import strategies as st

from conformance.codec.f32 import F32_DENORMAL_MIN, F32_MAX, F32_NORMAL_MIN, f32_bits, f32_from_bits, f32_quieted
from conformance.codec.layout import MODE_BITS, STATUS_NAMES, raw_range
from conformance.codec.mode import RisMode
from conformance.codec.scaling import ScalingProfile

SearchStrategy = st.SearchStrategy


# -- float32 bit patterns -----------------------------------------------------------------------
#: Bit patterns worth hitting on purpose: NaNs random bits would rarely produce.
SPECIAL_F32_BITS = (
    0x7F800001,  # smallest signalling NaN
    0x7FBFFFFF,  # largest-payload signalling NaN
    0xFF800001,  # negative signalling NaN
    0x7FC00000,  # the default quiet NaN
    0x7FC00001,  # quiet NaN with payload
    0xFFFFFFFF,  # all ones: negative quiet NaN, full payload
    0x7F800000, 0xFF800000,  # +-inf
    0x80000000,  # -0.0
    0x00000001, 0x807FFFFF,  # subnormals
    0x7F7FFFFF,  # FLT_MAX
)


def f32_values(*, signalling_nans: bool = True) -> st.SearchStrategy[float]:
    """float32 values (as Python floats) covering all bit-pattern classes. With
    ``signalling_nans=False`` every NaN has its quiet bit set (what cyclonedds-python can carry)."""
    bits = st.one_of(st.sampled_from(SPECIAL_F32_BITS), st.integers(0, 0xFFFFFFFF))
    if not signalling_nans:
        bits = bits.map(f32_quieted)
    return st.one_of(bits.map(f32_from_bits), st.floats(width=32))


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
