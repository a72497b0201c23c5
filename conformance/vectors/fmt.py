"""How values are written into vector files so that every language reads the same bits.

Callers may rely on:

- :func:`dumps` is deterministic: fixed key order (the order the generator built), two-space
  indent, ASCII only, ``repr`` round-trip floats, no NaN/Infinity literals, trailing newline.
- A double is written twice: as a JSON number (or ``"nan"``/``"inf"``/``"-inf"``) that parses
  back to the same double with any correctly rounding parser (the shim's convention,
  :func:`conformance.shim.values.f64_json`), and as 16 lowercase hex digits of its IEEE-754
  bits, most significant first (:func:`f64_bits`), which is the authority.
"""

from __future__ import annotations

import json
import struct
from typing import Any


def f64_bits(x: float) -> str:
    """The 64 IEEE-754 bits of ``x`` as 16 lowercase hex digits, most significant first."""
    return struct.pack(">d", x).hex()


def f64_from_bits(hex16: str) -> float:
    """Inverse of :func:`f64_bits` (NaN payloads kept)."""
    if len(hex16) != 16:
        raise ValueError(f"expected 16 hex digits, not {hex16!r}")
    return struct.unpack(">d", bytes.fromhex(hex16))[0]


def same_f64(a: float, b: float) -> bool:
    """Bit-for-bit equality (so -0.0 != 0.0 and NaN equals only the same NaN)."""
    return f64_bits(a) == f64_bits(b)


def u32_hex(x: int) -> str:
    """A 32-bit value as 8 lowercase hex digits, most significant first (not wire order)."""
    return f"{x:08x}"


def dumps(doc: Any) -> str:
    """The canonical text of a vector file (see module docstring)."""
    return json.dumps(doc, indent=2, ensure_ascii=True, allow_nan=False) + "\n"
