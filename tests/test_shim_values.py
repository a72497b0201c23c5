"""The shim's JSON convention for double fields (conformance/shim/values.py, docs/iut-protocol.md section 4)."""

from __future__ import annotations

import math
import struct

import pytest

from conformance.iut import IutError
from conformance.shim.reference import ReferenceHandler
from conformance.shim.values import double_from_json, f64_from_json, f64_json


def _bits(x: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", x))[0]


@pytest.mark.parametrize("x, shown", [(1.5, 1.5), (-0.0, -0.0), (math.inf, "inf"), (-math.inf, "-inf")])
def test_f64_round_trip(x: float, shown: object) -> None:
    assert f64_json(x) == shown
    assert _bits(f64_from_json(f64_json(x))) == _bits(x)
    assert f64_json(math.nan) == "nan" and math.isnan(f64_from_json("nan"))


def test_a_number_beyond_the_double_range_is_infinite() -> None:
    assert f64_from_json(10**400) == math.inf and f64_from_json(-(10**400)) == -math.inf


def test_f32_in_a_double_field_is_that_binary32_widened_with_its_nan_bits() -> None:
    assert double_from_json("f32:bf800000") == -1.0
    assert double_from_json("f32:3F800000") == 1.0  # hex input in either case
    # a signalling NaN widened keeps its sign, its payload and its quiet bit clear
    snan = double_from_json("f32:ff800001")
    assert math.isnan(snan) and _bits(snan) == 0xFFF0000000000000 | (1 << 29)


@pytest.mark.parametrize("bad", ["f32:7f 8000 ", "f32:7f80000", "f32:7f8000001", "f32:zzzzzzzz", "one", None, [1.0]])
def test_anything_else_is_a_value_error(bad: object) -> None:
    with pytest.raises(ValueError, match="must be a number"):
        double_from_json(bad)


def test_a_malformed_f32_double_is_invalid_not_a_harness_crash() -> None:
    # Found moving the convention here: the reference read "f32:" + 8 characters with
    # bytes.fromhex, which skips spaces, and struct.unpack then raised struct.error (no IutError).
    args = {"profile": "dex3", "tau": "f32:7f 8000 ", "dq": 0.0, "q": 0.0, "kp": 0.0, "kd": 0.0}
    with pytest.raises(IutError) as err:
        ReferenceHandler().handle("scale.to_raw", args)
    assert err.value.kind == "invalid" and "tau" in err.value.message
