"""Comparing an IUT's outcome with the reference's. Pure.

:func:`diff` returns ``None`` when two outcomes agree, else one line naming the first difference
(``result.tor_des: expected 5, got 6``). Integers, strings and error kinds compare exactly.
Floats compare by the ``floats`` rule the caller names:

- ``"exact"``: the same double (NaN equals NaN, and -0.0 differs from 0.0);
- ``"f32"``: the same float32 once both are rounded to float32 (JSON text of a float32 printed
  with 9 significant digits reads back as a nearby double);
- ``"ulp4"``: within 4 units in the last place of a double (a C implementation may divide by the
  scale or multiply by its inverse).

Float fields may also arrive as the shim's strings ``"nan"``, ``"inf"``, ``"-inf"``,
``"f32:HHHHHHHH"``; NaNs are equal to NaNs of any payload except under ``"exact"`` with ``f32:``
strings on both sides (then the bits must agree; also under ``"f32"``).
"""

from __future__ import annotations

import math
import struct
from typing import Any

from conformance.shim.outcome import Outcome

_SPECIAL = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


def as_float(v: Any) -> float | None:
    """A JSON float value (number or the shim's special strings) as a float, else None."""
    if isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, str):
        if v in _SPECIAL:
            return _SPECIAL[v]
        if v.startswith("f32:") and len(v) == 12:
            try:
                bits = int(v[4:], 16)
            except ValueError:
                return None
            if (bits >> 23) & 0xFF == 0xFF and bits & 0x7FFFFF:
                return math.nan
            return struct.unpack("<f", bits.to_bytes(4, "little"))[0]
    return None


def _f32(x: float) -> float:
    try:
        return struct.unpack("<f", struct.pack("<f", x))[0]
    except OverflowError:
        return math.copysign(math.inf, x)


def floats_equal(a: float, b: float, rule: str) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if rule == "exact":
        return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)
    if rule == "f32":
        return _f32(a) == _f32(b)
    if rule == "ulp4":
        if a == b:
            return True
        return abs(a - b) <= 4 * math.ulp(max(abs(a), abs(b)))
    raise ValueError(f"unknown float rule {rule!r}")


def _fmt(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 80 else text[:77] + "..."


def diff_values(expected: Any, got: Any, path: str = "", floats: str = "exact") -> str | None:
    """The first difference between two JSON values, or None."""
    if isinstance(expected, dict):
        if not isinstance(got, dict):
            return f"{path or 'value'}: expected an object, got {_fmt(got)}"
        for k in expected:
            if k not in got:
                return f"{path}.{k}".lstrip(".") + ": missing"
        for k, v in expected.items():
            d = diff_values(v, got[k], f"{path}.{k}".lstrip("."), floats)
            if d:
                return d
        return None  # extra keys in an answer are tolerated (an IUT may say more)
    if isinstance(expected, list):
        if not isinstance(got, list):
            return f"{path or 'value'}: expected a list, got {_fmt(got)}"
        if len(expected) != len(got):
            return f"{path or 'value'}: expected {len(expected)} items, got {len(got)}"
        for i, (e, g) in enumerate(zip(expected, got)):
            d = diff_values(e, g, f"{path}[{i}]", floats)
            if d:
                return d
        return None
    if isinstance(expected, bool) or isinstance(got, bool):
        return None if expected is got else f"{path}: expected {_fmt(expected)}, got {_fmt(got)}"
    if isinstance(expected, int) and not isinstance(expected, bool) and isinstance(got, int):
        return None if expected == got else f"{path}: expected {expected}, got {got}"
    fe, fg = as_float(expected), as_float(got)
    if isinstance(expected, float) or (isinstance(expected, str) and fe is not None):
        if fg is None:
            return f"{path}: expected {_fmt(expected)}, got {_fmt(got)}"
        if floats != "ulp4" and isinstance(expected, str) and isinstance(got, str) and expected.startswith("f32:"):
            return None if expected == got else f"{path}: expected {expected}, got {got}"
        assert fe is not None
        return None if floats_equal(fe, fg, floats) else f"{path}: expected {_fmt(expected)}, got {_fmt(got)}"
    return None if expected == got else f"{path}: expected {_fmt(expected)}, got {_fmt(got)}"


def diff(expected: Outcome, got: Outcome, floats: str = "exact") -> str | None:
    """None if ``got`` agrees with ``expected``: the same error kind, or results that agree."""
    if expected.error_kind is not None:
        if got.ok:
            return f"expected an error of kind {expected.error_kind!r}, got result {_fmt(got.result)}"
        if got.error_kind != expected.error_kind:
            return f"expected error kind {expected.error_kind!r}, got {got.error_kind!r} ({got.message})"
        return None
    if not got.ok:
        return f"expected a result, got error {got.error_kind!r}: {got.message}"
    return diff_values(expected.result, got.result, "result", floats)
