"""Scaling profiles: physical <-> raw, declared as data."""

import math
import struct

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from conformance.codec import NonFiniteError, ScalingRangeError, load_profile
from conformance.codec.layout import RAW_FIELDS, raw_range
from conformance.codec.scaling import GEAR_EXPONENT, PHYSICAL_NAMES, ProfileError, round_half

DEX3 = load_profile("dex3")
MODES = ("truncate", "nearest-even", "nearest-away")
fields = st.sampled_from(RAW_FIELDS)


def test_dex3_declares_the_seeds_literal_factors():
    # seed: 256 per mN.m; 256/2pi per 100 rad/s; 32768/2pi per rad; 1280 per mN.m/rad; 1280 per mN.m/(100 rad/s)
    assert DEX3.scale("tor_des") == 256 / 1e-3
    assert DEX3.scale("spd_des") == 256 / (2 * math.pi) / 100
    assert DEX3.scale("pos_des") == 32768 / (2 * math.pi)
    assert DEX3.scale("k_pos") == 1280 / 1e-3
    assert math.isclose(DEX3.scale("k_spd"), 1280 / (1e-3 / 100), rel_tol=1e-15)
    assert (DEX3.side, DEX3.rounding, DEX3.saturation, DEX3.source) == ("joint", "truncate", "clamp", "builtin:dex3")


def test_the_examples_kp_saturates_with_literal_factors():
    raw = DEX3.to_raw(tau=0.0, dq=0.0, q=0.0, kp=1.5, kd=0.1)
    assert raw["k_pos"] == 32767 and raw["k_spd"] == 32767
    assert DEX3.limits("k_pos")[1] == pytest.approx(0.0256, rel=1e-4)
    assert DEX3.limits("k_spd")[1] == pytest.approx(0.000256, rel=1e-3)


def test_gear_ratio_moves_kp_into_range():
    rotor = DEX3.with_options(side="rotor", gear_ratio=10.0)
    raw = rotor.to_raw(tau=0.0, dq=0.0, q=0.0, kp=1.5, kd=0.0)
    assert raw["k_pos"] == math.trunc(1.5 / 100 * 1280000.0) == 19200
    assert rotor.to_raw(tau=0, dq=0, q=1.0, kp=0, kd=0)["pos_des"] == math.trunc(10 * 5215.189175235227)
    assert rotor.name != DEX3.name  # results say which variant produced them


@pytest.mark.parametrize("physical, e", GEAR_EXPONENT.items())
def test_gear_factor_exponents(physical, e):
    p = DEX3.with_options(side="rotor", gear_ratio=4.0)
    assert p.gear_factor(physical) == 4.0**e


@given(fields, st.floats(allow_nan=False, allow_infinity=False, width=32), st.sampled_from(MODES))
def test_inverts_within_the_stated_bound_when_not_saturated(field, value, mode):
    p = DEX3.with_options(rounding=mode)
    lo, hi = p.limits(field)
    assume(lo <= value <= hi)
    back = p.field_to_physical(field, p.field_to_raw(field, value))
    assert abs(back - value) <= p.error_bound(field, value)
    count = 1 / p.scale(field)
    assert abs(back - value) < (count if mode == "truncate" else count / 2 + 1e-9 * count)


@given(fields, st.floats(allow_nan=False, allow_infinity=False), st.floats(allow_nan=False, allow_infinity=False),
       st.sampled_from(MODES))
def test_monotonic(field, a, b, mode):
    p = DEX3.with_options(rounding=mode)
    lo, hi = sorted((a, b))
    assert p.field_to_raw(field, lo) <= p.field_to_raw(field, hi)


@given(fields, st.floats(allow_nan=False, allow_infinity=False), st.sampled_from(MODES))
def test_saturates_exactly_at_the_limits(field, value, mode):
    clamp = DEX3.with_options(rounding=mode)
    strict = DEX3.with_options(rounding=mode, saturation="strict")
    rlo, rhi = raw_range(field)
    raw = clamp.field_to_raw(field, value)
    assert rlo <= raw <= rhi
    exact = round_half(value * clamp.scale(field), mode) if math.isfinite(value * clamp.scale(field)) else None
    if exact is not None and rlo <= exact <= rhi:
        assert raw == exact and strict.field_to_raw(field, value) == raw
    else:
        assert raw == (rhi if value > 0 else rlo)
        with pytest.raises(ScalingRangeError) as e:
            strict.field_to_raw(field, value)
        assert e.value.kind == "range" and e.value.field == PHYSICAL_NAMES[field]


@pytest.mark.parametrize("field", RAW_FIELDS)
def test_limits_map_onto_the_raw_limits(field):
    p = DEX3.with_options(rounding="nearest-even")
    lo, hi = p.limits(field)
    rlo, rhi = raw_range(field)
    assert p.field_to_raw(field, hi) == rhi and p.field_to_raw(field, lo) == rlo
    assert DEX3.field_to_raw(field, hi * 1.001) == rhi and DEX3.field_to_raw(field, lo * 1.001) == rlo


@given(fields, st.data())
def test_raw_to_physical_and_back(field, data):
    # Nearest rounding restores every raw value. Truncation can lose one count: raw/scale*scale may
    # land a hair below raw (docs/protocol.md, ambiguity A9), so a bridge that decodes and re-encodes
    # with a C cast drifts toward zero.
    rlo, rhi = raw_range(field)
    raw = data.draw(st.integers(rlo, rhi))
    near = DEX3.with_options(rounding="nearest-even")
    assert near.field_to_raw(field, near.field_to_physical(field, raw)) == raw
    back = DEX3.field_to_raw(field, DEX3.field_to_physical(field, raw))
    assert back in (raw, raw - 1 if raw > 0 else raw + 1)


def test_truncation_drift_is_real_for_the_dex3_profile():
    lost = [r for r in range(0, 32768) if DEX3.field_to_raw("k_spd", DEX3.field_to_physical("k_spd", r)) != r]
    assert lost and 32767 in lost


@pytest.mark.parametrize("saturation", ["clamp", "strict"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, struct.unpack("<f", bytes.fromhex("0100c0ff"))[0]])
@pytest.mark.parametrize("field", RAW_FIELDS)
def test_nan_and_infinities_never_become_numbers(field, bad, saturation):
    p = DEX3.with_options(saturation=saturation)
    with pytest.raises(NonFiniteError) as e:
        p.field_to_raw(field, bad)
    assert e.value.kind == "nan" and e.value.profile == p.name


@pytest.mark.parametrize(
    "x, truncate, even, away",
    [(2.5, 2, 2, 3), (-2.5, -2, -2, -3), (3.5, 3, 4, 4), (-0.5, 0, 0, -1), (0.49999999999999994, 0, 0, 0),
     (-3.7, -3, -4, -4), (1e20, 10**20, 10**20, 10**20),
     # found by the C implementation: x - floor(x) rounds to exactly 0.5 for this one double
     (-0.49999999999999994, 0, 0, 0), (0.5000000000000001, 0, 1, 1), (-1.5, -1, -2, -2)],
)
def test_rounding_modes(x, truncate, even, away):
    assert (round_half(x, "truncate"), round_half(x, "nearest-even"), round_half(x, "nearest-away")) == (truncate, even, away)


def test_half_count_is_where_modes_disagree():
    half = 2.5 / DEX3.scale("pos_des")  # 2.5 counts of position, as nearly as a double can say
    x = half * DEX3.scale("pos_des")
    got = {m: DEX3.field_to_raw("pos_des", half, rounding=m) for m in MODES}
    assert got["truncate"] == math.trunc(x)
    assert len(set(got.values())) >= 2 or x != 2.5


def test_negative_zero_is_zero():
    assert DEX3.to_raw(tau=-0.0, dq=-0.0, q=-0.0, kp=-0.0, kd=-0.0) == dict.fromkeys(RAW_FIELDS, 0)


def test_profiles_are_files_a_user_can_copy_and_edit(tmp_path):
    from importlib import resources

    text = resources.files("conformance.data").joinpath("profiles", "dex3.toml").read_text()
    mine = tmp_path / "mine.toml"
    mine.write_text(text.replace('name = "dex3"', 'name = "mine"').replace('rounding = "truncate"', 'rounding = "nearest-away"'))
    p = load_profile(str(mine))
    assert p.name == "mine" and p.rounding == "nearest-away" and p.source == str(mine)
    assert p.describe()["name"] == "mine"


@pytest.mark.parametrize(
    "edit, message",
    [(('rounding = "truncate"', 'rounding = "banker"'), "rounding"),
     (("counts_per_unit = 256000.0", "counts_per_unit = -1.0"), "counts_per_unit"),
     (('saturation = "clamp"', 'saturation = "wrap"'), "saturation"),
     (("[fields.k_spd]", "[fields.k_spdx]"), "unknown raw fields"),
     (('side = "joint"', 'side = "left"'), "side")],
)
def test_bad_profiles_are_refused_with_a_clear_error(tmp_path, edit, message):
    from importlib import resources

    text = resources.files("conformance.data").joinpath("profiles", "dex3.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(*edit))
    with pytest.raises(ProfileError, match=message):
        load_profile(str(bad))


def test_unknown_profile_name():
    with pytest.raises(ProfileError, match="built-in: dex3"):
        load_profile("nope")


def test_raw_to_physical_refuses_values_outside_the_raw_type():
    with pytest.raises(ValueError):
        DEX3.field_to_physical("tor_des", 40000)


@given(st.floats(-1e15, 1e15))
def test_nearest_away_agrees_with_exact_rational_rounding(x):
    from fractions import Fraction

    f = Fraction(x)
    n, frac = divmod(abs(f), 1)
    expected = int(n) + (1 if frac >= Fraction(1, 2) else 0)
    assert round_half(x, "nearest-away") == (expected if x >= 0 else -expected)
