"""A small, explicit description of an ``IdlStruct`` class's layout, shared by the CDR codec and
the JSON mapping so both walk the very fields cyclonedds-python declares (one source of truth).

Callers may rely on: ``layout_of(cls)`` returns a ``Struct`` whose ``fields`` are in declaration
order; nodes are immutable and cached per class. Only the shapes the Dex3 types need (and a few
neighbours) are supported; anything else raises ``TypeError`` when the layout is built.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass
from functools import cache

from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as idl_types


@dataclass(frozen=True)
class Prim:
    """A primitive: ``name`` as cyclonedds-python spells it, ``fmt`` for ``struct``, byte size,
    and the valid range for integers (``None`` for floats)."""

    name: str
    fmt: str
    size: int
    lo: int | None = None
    hi: int | None = None

    @property
    def is_float(self) -> bool:
        return self.lo is None


@dataclass(frozen=True)
class Array:
    elem: Node
    length: int


@dataclass(frozen=True)
class Seq:
    elem: Node
    max_length: int | None


@dataclass(frozen=True)
class Struct:
    cls: type
    fields: tuple[tuple[str, Node], ...]


Node = Prim | Array | Seq | Struct

PRIMS: dict[str, Prim] = {
    p.name: p
    for p in (
        Prim("byte", "B", 1, 0, 0xFF),
        Prim("uint8", "B", 1, 0, 0xFF),
        Prim("int8", "b", 1, -0x80, 0x7F),
        Prim("int16", "h", 2, -0x8000, 0x7FFF),
        Prim("uint16", "H", 2, 0, 0xFFFF),
        Prim("int32", "i", 4, -0x80000000, 0x7FFFFFFF),
        Prim("uint32", "I", 4, 0, 0xFFFFFFFF),
        Prim("int64", "q", 8, -(1 << 63), (1 << 63) - 1),
        Prim("uint64", "Q", 8, 0, (1 << 64) - 1),
        Prim("float32", "f", 4),
        Prim("float64", "d", 8),
    )
}


def _node(hint: object, where: str) -> Node:
    if isinstance(hint, type) and issubclass(hint, IdlStruct):
        return layout_of(hint)
    if typing.get_origin(hint) is typing.Annotated:
        meta = typing.get_args(hint)[1]
        if isinstance(meta, str) and meta in PRIMS:
            return PRIMS[meta]
        if isinstance(meta, idl_types.array):
            return Array(_node(meta.subtype, where), meta.length)
        if isinstance(meta, idl_types.sequence):
            return Seq(_node(meta.subtype, where), meta.max_length)
    raise TypeError(f"{where}: unsupported IDL type {hint!r}")


@cache
def layout_of(cls: type) -> Struct:
    """The layout of an ``IdlStruct`` subclass (fields in declaration order)."""
    if not (isinstance(cls, type) and issubclass(cls, IdlStruct)):
        raise TypeError(f"{cls!r} is not an IdlStruct class")
    extensibility = getattr(cls, "__idl_annotations__", {}).get("extensibility", "final")
    if extensibility != "final":
        # Appendable/mutable types have DHEADERs/EMHEADERs this codec does not write.
        raise TypeError(f"{cls.__name__}: only @final structs are supported, not {extensibility}")
    hints = typing.get_type_hints(cls, include_extras=True)
    return Struct(cls, tuple((name, _node(hint, f"{cls.__name__}.{name}")) for name, hint in hints.items()))


def min_size(node: Node) -> int:
    """A lower bound of the encoded size of ``node`` (no padding): bounds sequence lengths."""
    if isinstance(node, Prim):
        return node.size
    if isinstance(node, Array):
        return node.length * min_size(node.elem)
    if isinstance(node, Seq):
        return 4
    return sum(min_size(n) for _, n in node.fields)


def join_path(head: str, tail: str) -> str:
    """``motor_cmd`` + ``[3].kp`` -> ``motor_cmd[3].kp``; ``[3]`` + ``kp`` -> ``[3].kp``."""
    if not tail:
        return head
    return head + tail if tail.startswith("[") else f"{head}.{tail}"
