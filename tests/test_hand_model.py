"""The hand model: the seed's joint tables, the example's limits, topics, pressure rules."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from conformance.codec.errors import CodecError
from conformance.hand import HAND, classify_pressure, idl_to_urdf, normalise, state_topics, urdf_to_idl
from conformance.hand.model import PressureClass, cmd_topic, limits


def test_idl_order_from_the_seed():
    assert HAND.joints == ("thumb_0", "thumb_1", "thumb_2", "middle_0", "middle_1", "index_0", "index_1")
    assert HAND.motors == 7


def test_left_urdf_table():
    assert idl_to_urdf("left") == {0: "left_hand_zero", 1: "left_hand_one", 2: "left_hand_two", 3: "left_hand_five",
                                   4: "left_hand_six", 5: "left_hand_three", 6: "left_hand_four"}


def test_right_urdf_table():
    assert [idl_to_urdf("right")[i] for i in range(7)] == [
        "right_hand_zero", "right_hand_one", "right_hand_two", "right_hand_three", "right_hand_four",
        "right_hand_five", "right_hand_six"]


@pytest.mark.parametrize("side", ["left", "right"])
def test_maps_are_inverse_permutations(side):
    there, back = idl_to_urdf(side), urdf_to_idl(side)
    assert sorted(back.values()) == list(range(7))
    assert all(back[there[i]] == i for i in range(7))


def test_example_limits():
    lo, hi = limits("left")
    assert hi == (1.05, 1.05, 1.75, 0, 0, 0, 0) and lo == (-1.05, -0.724, 0, -1.57, -1.75, -1.57, -1.75)
    lo, hi = limits("right")
    assert hi == (1.05, 0.742, 0, 1.57, 1.75, 1.57, 1.75) and lo == (-1.05, -1.05, -1.75, 0, 0, 0, 0)


def test_hands_mirror_except_the_thumb_1_asymmetry():
    (llo, lhi), (rlo, rhi) = limits("left"), limits("right")
    mirrored = [i for i in range(7) if (llo[i], lhi[i]) == (-rhi[i], -rlo[i])]
    assert mirrored == [0, 2, 3, 4, 5, 6]  # thumb_1: left -0.724..1.05 vs right -1.05..0.742


@given(st.sampled_from(["left", "right"]), st.integers(0, 6), st.floats(allow_nan=False))
def test_normalise_clamps_into_unit_interval(side, i, q):
    n = normalise(side, i, q)
    assert 0.0 <= n <= 1.0
    lo, hi = limits(side)
    if lo[i] <= q <= hi[i]:
        assert n == pytest.approx((q - lo[i]) / (hi[i] - lo[i]))


def test_normalise_examples_and_nan():
    assert normalise("left", 0, 0.0) == 0.5 and normalise("left", 0, 1.05) == 1.0 and normalise("left", 0, -9) == 0.0
    with pytest.raises(CodecError):
        normalise("left", 0, math.nan)


def test_topics():
    assert cmd_topic("left") == "rt/dex3/left/cmd"
    assert state_topics("right") == ("rt/dex3/right/state", "rt/lf/dex3/right/state")
    with pytest.raises(CodecError, match="side"):
        cmd_topic("middle")


@pytest.mark.parametrize(
    "raw, kind, value",
    [(100000.0, PressureClass.VALID, 10.0), (123456.0, PressureClass.VALID, 12.3456),
     (30000.0, PressureClass.NO_VALUE, None), (99999.0, PressureClass.OUT_OF_SPEC, None),
     (30000.5, PressureClass.OUT_OF_SPEC, None), (0.0, PressureClass.OUT_OF_SPEC, None),
     (math.nan, PressureClass.OUT_OF_SPEC, None), (math.inf, PressureClass.OUT_OF_SPEC, None),
     (-100000.0, PressureClass.OUT_OF_SPEC, None)],
)
def test_pressure_rules(raw, kind, value):
    r = classify_pressure(raw)
    assert r.kind is kind and r.value == value
