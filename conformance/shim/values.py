"""The shim's JSON convention for float fields (docs/iut-protocol.md section 4). Pure.

A float field is written as a JSON number, as ``"nan"``, ``"inf"``, ``"-inf"``, or as
``"f32:xxxxxxxx"`` (the exact binary32 bits, most significant first). Two kinds of field:

- **double fields** (the SI values of ``scale.*``), here: :func:`f64_json` writes one,
  :func:`f64_from_json` reads the number/``nan``/``inf`` forms back (the vector files write
  doubles so too) and :func:`double_from_json` reads every form a shim may send (``f32:`` means
  that binary32 value widened to double, through :mod:`conformance.codec.f32`, so a signalling
  NaN keeps its bits);
- **binary32 fields** (every ``float`` of the DDS messages): ``float_to_json`` and
  ``float_from_json`` of :mod:`conformance.idl.jsonmap`, beside the message mapping that needs
  them and the binary32 bit casts of :mod:`conformance.codec.f32`.

A JSON number beyond the double range means +-infinity in both kinds, as C's ``strtod`` reads
it (:func:`json_number_as_double`, which the binary32 reader uses too). Every reader raises
``ValueError`` (with the reason) for anything else; the reference handler turns it into
``invalid``.
"""

from __future__ import annotations

import math
import re
from typing import Any

from conformance.codec.f32 import f32_from_bits, json_number_as_double

_F32_HEX_ANY_CASE = re.compile(r"f32:([0-9a-fA-F]{8})")  # hex input SHOULD be accepted in either case
_SPECIAL = ("nan", "inf", "-inf")


# -- double fields ------------------------------------------------------------------------------
def f64_json(x: float) -> float | str:
    """A double as the shim protocol writes it: a number, or ``"nan"``, ``"inf"``, ``"-inf"``."""
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def f64_from_json(value: Any) -> float:
    """Inverse of :func:`f64_json`; ``ValueError`` for anything else."""
    if isinstance(value, bool):
        raise ValueError("a boolean is not a number")  # noqa: TRY004 - callers catch one error type
    if isinstance(value, (int, float)):
        return json_number_as_double(value)
    if value in _SPECIAL:
        return float(value)
    raise ValueError(f"not a number or 'nan'/'inf'/'-inf': {value!r}")


def double_from_json(value: Any) -> float:
    """A double field as a shim may send it: what :func:`f64_from_json` reads, or
    ``"f32:xxxxxxxx"`` (that binary32 value widened to double); ``ValueError`` for anything else."""
    if isinstance(value, str):
        m = _F32_HEX_ANY_CASE.fullmatch(value)
        if m:

            return f32_from_bits(int(m.group(1), 16))
    try:
        return f64_from_json(value)
    except ValueError:
        raise ValueError(f"must be a number, 'nan', 'inf', '-inf' or 'f32:HHHHHHHH', not {value!r}") from None
