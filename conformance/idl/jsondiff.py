"""The one JSON differ: where two JSON values (the shim's and the vector files' mapping) first
differ. Pure.

:func:`diff_values` returns ``None`` when two values agree, else one line naming the first
difference (``result.tor_des: expected 5, got 6``). The checks compare an IUT's reply with the
reference's through it (``conformance.checks.compare.diff``), the vector files compare decoded
messages with it (``floats="bits"``, ``extra_keys=False``). Integers and strings compare exactly.
Floats compare by the ``floats`` rule the caller names:

- ``"exact"``: the same double (NaN equals NaN, and -0.0 differs from 0.0);
- ``"f32"``: the same float32 once both are rounded to float32 (JSON text of a float32 printed
  with 9 significant digits reads back as a nearby double);
- ``"ulp4"``: within 4 units in the last place of a double (a C implementation may divide by the
  scale or multiply by its inverse);
- ``"bits"``: numbers by their double's bits (-0.0 differs from 0.0, an int equals the same
  float), strings (``"nan"``, ``"f32:HHHHHHHH"``) exactly: the vector files' equality.

Float fields may also arrive as the shim's strings ``"nan"``, ``"inf"``, ``"-inf"``,
``"f32:HHHHHHHH"``; NaNs are equal to NaNs of any payload except under ``"exact"`` with ``f32:``
strings on both sides (then the bits must agree; also under ``"f32"``). Extra keys in ``got``
are tolerated (an IUT may say more) unless ``extra_keys=False``.
"""

from __future__ import annotations

import math
import struct
from typing import Any

from conformance.codec.f32 import f32_from_bits, to_f32_or_inf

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
            if not 0 <= bits <= 0xFFFFFFFF:
                return None
            value = f32_from_bits(bits)
            return math.nan if math.isnan(value) else value
    return None


def floats_equal(a: float, b: float, rule: str) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if rule == "exact":
        return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)
    if rule == "f32":
        return to_f32_or_inf(a) == to_f32_or_inf(b)
    if rule == "ulp4":
        if a == b:
            return True
        return abs(a - b) <= 4 * math.ulp(max(abs(a), abs(b)))
    raise ValueError(f"unknown float rule {rule!r}")


def short_repr(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 80 else text[:77] + "..."


def _bits(x: float) -> bytes:
    return struct.pack(">d", x)


def diff_values(expected: Any, got: Any, path: str = "", floats: str = "exact", *,
                extra_keys: bool = True) -> str | None:
    """The first difference between two JSON values, or None (see the module doc)."""
    if isinstance(expected, dict):
        if not isinstance(got, dict):
            return f"{path or 'value'}: expected an object, got {short_repr(got)}"
        if not extra_keys and expected.keys() != got.keys():
            return f"{path or 'value'}: expected fields {sorted(expected)}, got {sorted(got)}"
        for k in expected:
            if k not in got:
                return f"{path}.{k}".lstrip(".") + ": missing"
        for k, v in expected.items():
            d = diff_values(v, got[k], f"{path}.{k}".lstrip("."), floats, extra_keys=extra_keys)
            if d:
                return d
        return None  # extra keys in an answer are tolerated (an IUT may say more)
    if isinstance(expected, list):
        if not isinstance(got, list):
            return f"{path or 'value'}: expected a list, got {short_repr(got)}"
        if len(expected) != len(got):
            return f"{path or 'value'}: expected {len(expected)} items, got {len(got)}"
        for i, (e, g) in enumerate(zip(expected, got)):
            d = diff_values(e, g, f"{path}[{i}]", floats, extra_keys=extra_keys)
            if d:
                return d
        return None
    if isinstance(expected, bool) or isinstance(got, bool):
        return None if expected is got else f"{path}: expected {short_repr(expected)}, got {short_repr(got)}"
    if floats == "bits":
        if isinstance(expected, (int, float)) and isinstance(got, (int, float)):
            same = expected == got if isinstance(expected, int) and isinstance(got, int) else \
                _bits(float(expected)) == _bits(float(got))
        else:
            same = type(expected) is type(got) and expected == got
        return None if same else f"{path}: expected {short_repr(expected)}, got {short_repr(got)}"
    if isinstance(expected, int) and not isinstance(expected, bool) and isinstance(got, int):
        return None if expected == got else f"{path}: expected {expected}, got {got}"
    fe, fg = as_float(expected), as_float(got)
    if isinstance(expected, float) or (isinstance(expected, str) and fe is not None):
        if fg is None:
            return f"{path}: expected {short_repr(expected)}, got {short_repr(got)}"
        if floats != "ulp4" and isinstance(expected, str) and isinstance(got, str) and expected.startswith("f32:"):
            return None if expected == got else f"{path}: expected {expected}, got {got}"
        assert fe is not None
        return None if floats_equal(fe, fg, floats) else f"{path}: expected {short_repr(expected)}, got {short_repr(got)}"
    return None if expected == got else f"{path}: expected {short_repr(expected)}, got {short_repr(got)}"


def same_json(a: Any, b: Any) -> bool:
    """Equality of JSON values where numbers compare by their double's bits (so -0.0 != 0.0), keys
    and strings exactly: ``diff_values(a, b, floats="bits", extra_keys=False) is None``."""
    return diff_values(a, b, floats="bits", extra_keys=False) is None
