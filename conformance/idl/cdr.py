"""Strict XCDR1 (plain CDR) codec for the Dex3 ``@final`` types, with encapsulation header.

Why not just ``IdlStruct.serialize()``: cyclonedds-python 11.0.1 does emit the same bytes for
these types (XCDR1 is its default for final types, ``00 01 00 00`` on little-endian hosts;
``tests/test_cdr.py`` checks the two agree), but it (a) turns signalling NaNs into quiet NaNs,
(b) decodes a buffer with trailing bytes without complaint (so a current HandCmd_ decodes as a
legacy one) and (c) raises ``struct.error``/``IndexError``/... on bad input. A conformance harness
needs bit-exact floats, strictness and one typed error.

Callers may rely on:
- ``encode(msg)`` -> header ``00 01 00 00`` (``00 00 00 00`` for big endian) + XCDR1 body,
  alignment relative to the body, padding bytes zero; a 7-motor HandCmd_ is 220 bytes, a
  HandState_ with 7 motors and 7 pressure sensors 1220 bytes.
- ``decode(cls, data)`` accepts exactly one encoding of one sample: header CDR_BE or CDR_LE,
  options zero except the two padding-count bits, every byte consumed (apart from that padding).
  Padding *values* inside the body are not checked (CDR lets writers leave them unset).
- Any failure, for any input ``bytes``, raises ``CdrError`` (a ``ValueError``) carrying the
  field path and byte offset; nothing else escapes.
- Floats are bit-exact both ways (see ``conformance.codec.f32``).
"""

from __future__ import annotations

import math
import struct
from typing import Any, Literal, TypeVar

from conformance.codec.errors import CodecError
from conformance.codec.f32 import f32_bits, f32_from_bits
from conformance.idl.layout import Array, Node, Prim, Struct, join_path, layout_of, min_size
from conformance.idl.types import HandCmd_, HandState_

T = TypeVar("T")

HEADER_SIZE = 4
#: Representation identifiers (DDSI-RTPS 10.5 / XTypes 7.6.3.1.2).
CDR_BE, CDR_LE = 0x0000, 0x0001
_OTHER_REPRESENTATIONS = {
    0x0002: "PL_CDR_BE", 0x0003: "PL_CDR_LE",
    0x0006: "CDR2_BE (XCDR2)", 0x0007: "CDR2_LE (XCDR2)",
    0x0008: "D_CDR2_BE", 0x0009: "D_CDR2_LE", 0x000A: "PL_CDR2_BE", 0x000B: "PL_CDR2_LE",
}
_PADDING_MASK = 0x0003


class CdrError(CodecError):
    """Encoding or decoding failed. ``path`` names the field (e.g. ``motor_cmd[3].kp``, empty for
    the whole sample), ``offset`` the byte offset in the full buffer (decode only). A
    ``CodecError`` (so a ``ValueError``) of kind ``"invalid"``, like the project's other codec
    errors, so the shim adapters map it without special cases."""

    def __init__(self, message: str, *, path: str = "", offset: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.path = path
        self.offset = offset

    def _prepend(self, segment: str) -> None:
        self.path = join_path(segment, self.path)

    def __str__(self) -> str:
        where = f"{self.path}: " if self.path else ""
        at = f" (byte {self.offset})" if self.offset is not None else ""
        return f"{where}{self.message}{at}"


# --------------------------------------------------------------------------- encoding


class _Writer:
    def __init__(self, endian: str) -> None:
        self.e = endian
        self.out = bytearray()

    def align(self, n: int) -> None:
        # XCDR1: align to min(size, 8) relative to the start of the body (after the header).
        pad = -len(self.out) % min(n, 8)
        self.out += b"\0" * pad

    def prim(self, p: Prim, value: Any) -> None:
        self.align(p.size)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise CdrError(f"expected a number for {p.name}, got {type(value).__name__}")
        if p.is_float:
            if p.size == 4:
                if math.isnan(value):
                    self.out += struct.pack(self.e + "I", f32_bits(value))
                    return
                try:
                    self.out += struct.pack(self.e + "f", value)
                except OverflowError:
                    raise CdrError(f"{value!r} is outside float32 range") from None
            else:
                self.out += struct.pack(self.e + "d", value)
            return
        if not isinstance(value, int) or not p.lo <= value <= p.hi:  # type: ignore[operator]
            raise CdrError(f"{value!r} is not a valid {p.name} ({p.lo}..{p.hi})")
        self.out += struct.pack(self.e + p.fmt, value)

    def node(self, node: Node, value: Any) -> None:
        if isinstance(node, Prim):
            self.prim(node, value)
        elif isinstance(node, Struct):
            if type(value) is not node.cls:
                # Exact class: a legacy PressSensorState_ has the same name but another layout.
                raise CdrError(f"expected {node.cls.__module__}.{node.cls.__name__}, "
                               f"got {type(value).__module__}.{type(value).__name__}")
            for name, sub in node.fields:
                try:
                    self.node(sub, getattr(value, name))
                except CdrError as e:
                    e._prepend(name)
                    raise
        else:
            if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
                raise CdrError(f"expected a list, got {type(value).__name__}")
            n = len(value)
            if isinstance(node, Array):
                if n != node.length:
                    raise CdrError(f"array needs exactly {node.length} elements, got {n}")
            else:
                if node.max_length is not None and n > node.max_length:
                    raise CdrError(f"sequence longer than its bound {node.max_length}: {n}")
                self.prim(_U32, n)
            for i, item in enumerate(value):
                try:
                    self.node(node.elem, item)
                except CdrError as e:
                    e._prepend(f"[{i}]")
                    raise


_U32 = Prim("uint32", "I", 4, 0, 0xFFFFFFFF)


def encode(msg: Any, *, endianness: Literal["little", "big"] = "little") -> bytes:
    """XCDR1 bytes of ``msg`` (an instance of a final ``IdlStruct`` class), header included."""
    endian = "<" if endianness == "little" else ">"
    try:
        node = layout_of(type(msg))
    except TypeError as e:
        raise CdrError(str(e)) from None
    w = _Writer(endian)
    w.node(node, msg)
    header = struct.pack(">HH", CDR_LE if endian == "<" else CDR_BE, 0)
    return header + bytes(w.out)


# --------------------------------------------------------------------------- decoding


class _Reader:
    def __init__(self, data: bytes, start: int, end: int, endian: str) -> None:
        self.data, self.start, self.pos, self.end, self.e = data, start, start, end, endian

    def need(self, n: int, what: str) -> None:
        if self.pos + n > self.end:
            raise CdrError(f"truncated: {what} needs {n} bytes, {self.end - self.pos} left", offset=self.pos)

    def align(self, n: int) -> None:
        pad = -(self.pos - self.start) % min(n, 8)
        self.need(pad, "alignment")
        self.pos += pad

    def prim(self, p: Prim) -> Any:
        self.align(p.size)
        self.need(p.size, p.name)
        (v,) = struct.unpack_from(self.e + p.fmt, self.data, self.pos)
        if p.fmt == "f" and v != v:
            # Re-read the raw bits: the hardware widening in 'f' quietens signalling NaNs.
            v = f32_from_bits(struct.unpack_from(self.e + "I", self.data, self.pos)[0])
        self.pos += p.size
        return v

    def node(self, node: Node) -> Any:
        if isinstance(node, Prim):
            return self.prim(node)
        if isinstance(node, Struct):
            values = {}
            for name, sub in node.fields:
                try:
                    values[name] = self.node(sub)
                except CdrError as e:
                    e._prepend(name)
                    raise
            return node.cls(**values)
        if isinstance(node, Array):
            n = node.length
        else:
            at = self.pos
            n = self.prim(_U32)
            if node.max_length is not None and n > node.max_length:
                raise CdrError(f"sequence length {n} exceeds its bound {node.max_length}", offset=at)
            # Refuse lengths the rest of the buffer cannot hold before allocating anything.
            if n * min_size(node.elem) > self.end - self.pos:
                raise CdrError(f"sequence length {n} cannot fit in the {self.end - self.pos} bytes left",
                               offset=at)
        items = []
        for i in range(n):
            try:
                items.append(self.node(node.elem))
            except CdrError as e:
                e._prepend(f"[{i}]")
                raise
        return items


def decode(cls: type[T], data: bytes) -> T:
    """Decode one sample of ``cls`` from ``data`` (header included), strictly; see module doc."""
    try:
        node = layout_of(cls)
    except TypeError as e:
        raise CdrError(str(e)) from None
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise CdrError(f"expected bytes, got {type(data).__name__}")
    data = bytes(data)
    if len(data) < HEADER_SIZE:
        raise CdrError(f"truncated: {len(data)} bytes cannot hold the 4-byte encapsulation header", offset=0)
    rep, options = struct.unpack_from(">HH", data, 0)
    if rep not in (CDR_BE, CDR_LE):
        name = _OTHER_REPRESENTATIONS.get(rep, "unknown")
        raise CdrError(f"encapsulation {rep:#06x} ({name}) where XCDR1 CDR_LE/CDR_BE is required", offset=0)
    if options & ~_PADDING_MASK:
        raise CdrError(f"encapsulation options {options:#06x} has reserved bits set", offset=2)
    end = len(data) - (options & _PADDING_MASK)
    if end < HEADER_SIZE:
        raise CdrError("padding count in the options exceeds the body", offset=2)
    r = _Reader(data, HEADER_SIZE, end, "<" if rep == CDR_LE else ">")
    value = r.node(node)
    if r.pos != end:
        raise CdrError(f"{end - r.pos} trailing bytes after a complete {cls.__name__} "
                       f"(another layout of the same type name?)", offset=r.pos)
    return value


def acceptable_either_way(cls: type, data: bytes) -> str | None:
    """Why a strict decoder may refuse ``data`` although :func:`decode` accepts it (docs/protocol.md
    A24: a big-endian header, encapsulation options, non-zero padding), or None when ``data`` is
    the one encoding an encoder writes (or :func:`decode` refuses it: then everyone must)."""
    try:
        value = decode(cls, data)
    except CdrError:
        return None
    data = bytes(data)
    rep, options = struct.unpack_from(">HH", data, 0)
    if rep == CDR_BE:
        return "a big-endian encapsulation header (A24)"
    if options:
        return "encapsulation options (A24)"
    if encode(value) != data:  # same values, other bytes: only padding can differ
        return "non-zero padding (A24)"
    return None


def encode_hand_cmd(msg: HandCmd_) -> bytes:
    """XCDR1 little-endian bytes of a current-layout HandCmd_ (220 bytes for 7 motors)."""
    if type(msg) is not HandCmd_:
        raise CdrError(f"expected conformance.idl.types.HandCmd_, got {type(msg).__name__}")
    return encode(msg)


def decode_hand_cmd(data: bytes) -> HandCmd_:
    """A current-layout HandCmd_ from ``data``; ``CdrError`` for anything else."""
    return decode(HandCmd_, data)


def encode_hand_state(msg: HandState_) -> bytes:
    """XCDR1 little-endian bytes of a current-layout HandState_ (1220 bytes for 7 + 7)."""
    if type(msg) is not HandState_:
        raise CdrError(f"expected conformance.idl.types.HandState_, got {type(msg).__name__}")
    return encode(msg)


def decode_hand_state(data: bytes) -> HandState_:
    """A current-layout HandState_ from ``data``; ``CdrError`` for anything else."""
    return decode(HandState_, data)
