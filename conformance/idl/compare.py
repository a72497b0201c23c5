"""Bit-exact comparison of Dex3 messages (``==`` on dataclasses is not: NaN != NaN, -0.0 == 0.0).

Callers may rely on: ``first_difference(a, b)`` returns ``None`` when a and b are instances of the
same class with the same integer values and the same float32 bit patterns everywhere, otherwise
the path of the first difference (e.g. ``motor_cmd[3].kp``, ``""`` for a class mismatch).
"""

from __future__ import annotations

import struct
from typing import Any

from conformance.codec.f32 import f32_bits
from conformance.idl.layout import Array, Node, Prim, Struct, join_path, layout_of


def _diff(node: Node, a: Any, b: Any) -> str | None:
    if isinstance(node, Prim):
        if node.is_float and node.size == 4:
            return None if f32_bits(a) == f32_bits(b) else ""
        if node.is_float:
            return None if struct.pack("<d", a) == struct.pack("<d", b) else ""
        return None if type(a) is type(b) and a == b else ""
    if isinstance(node, Struct):
        if type(a) is not node.cls or type(b) is not node.cls:
            return ""
        for name, sub in node.fields:
            d = _diff(sub, getattr(a, name), getattr(b, name))
            if d is not None:
                return join_path(name, d)
        return None
    if len(a) != len(b) or (isinstance(node, Array) and len(a) != node.length):
        return ""
    for i, (x, y) in enumerate(zip(a, b)):
        d = _diff(node.elem, x, y)
        if d is not None:
            return join_path(f"[{i}]", d)
    return None


def first_difference(a: Any, b: Any) -> str | None:
    """Path of the first field where a and b differ bitwise, or ``None`` if they are identical."""
    if type(a) is not type(b):
        return ""
    return _diff(layout_of(type(a)), a, b)


def bitwise_equal(a: Any, b: Any) -> bool:
    """True when a and b are bit-for-bit the same message (see module doc)."""
    return first_difference(a, b) is None
