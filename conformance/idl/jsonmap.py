"""JSON mapping of the Dex3 messages, as used by the shim protocol.

Mapping (callers may rely on it):
- a struct is a JSON object with exactly the IDL field names (no more, no fewer);
- arrays and sequences are JSON arrays (arrays of exactly their length);
- integers are JSON integers in the IDL type's range (``mode`` is a number 0..255);
- float32 values are a JSON number, or one of the strings ``"nan"`` (quiet NaN 0x7fc00000),
  ``"inf"``, ``"-inf"``, or ``"f32:HHHHHHHH"`` (8 lowercase hex digits: the exact IEEE-754
  binary32 bits). Output uses ``"f32:..."`` for every NaN (payloads survive), ``"inf"``/``"-inf"``
  for infinities, and a plain number otherwise (``-0.0`` stays the number ``-0.0``). Numbers on
  input are rounded to the nearest float32.
- output is plain ``dict``/``list``/``int``/``float``/``str``: ``json.dumps(..., allow_nan=False)``
  accepts it, and ``from_json(cls, to_json(m))`` is bit-exact.
- any bad input raises ``JsonMappingError`` (a ``CodecError``, hence ``ValueError``) whose ``path`` names the field,
  e.g. ``motor_cmd[3].kp``.
"""

from __future__ import annotations

import math
import re
from typing import Any, TypeVar

from conformance.codec.errors import CodecError
from conformance.codec.f32 import f32_bits, f32_from_bits, json_number_as_double
from conformance.idl.layout import Array, Node, Prim, Seq, Struct, join_path, layout_of
from conformance.idl.types import HandCmd_, HandState_

T = TypeVar("T")

_F32_HEX = re.compile(r"f32:([0-9a-f]{8})")
_QUIET_NAN = 0x7FC00000


class JsonMappingError(CodecError):
    """A value could not be mapped; ``path`` is the field path (``""`` for the top level).
    A ``CodecError`` (so a ``ValueError``) of kind ``"invalid"``."""

    def __init__(self, message: str, path: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.path = path

    def _prepend(self, segment: str) -> None:
        self.path = join_path(segment, self.path)

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


def float_to_json(value: float) -> float | str:
    """One float32 value in the JSON mapping (see module doc): the shim's convention for binary32
    fields (for double fields and numbers beyond the double range: :mod:`conformance.shim.values`)."""
    if math.isnan(value):
        return f"f32:{f32_bits(value):08x}"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    try:
        return f32_from_bits(f32_bits(value))
    except OverflowError:
        raise JsonMappingError(f"{value!r} is outside float32 range") from None


def float_from_json(value: Any) -> float:
    """A float32 value (as a Python float) from its JSON form; ``JsonMappingError`` if invalid."""
    if isinstance(value, bool):
        raise JsonMappingError("expected a float (number or string), got a boolean")
    if isinstance(value, (int, float)):
        if isinstance(value, float) and math.isnan(value):
            raise JsonMappingError('NaN is not a JSON number: use "nan" or "f32:HHHHHHHH"')
        x = json_number_as_double(value)
        if math.isinf(x):
            return x  # a number beyond the double range is +-infinity (docs/iut-protocol.md section 4)
        try:
            return f32_from_bits(f32_bits(x))
        except OverflowError:
            raise JsonMappingError(f"{value!r} is outside float32 range") from None
    if isinstance(value, str):
        if value == "nan":
            return f32_from_bits(_QUIET_NAN)
        if value in ("inf", "-inf"):
            return float(value)
        m = _F32_HEX.fullmatch(value)
        if m:
            return f32_from_bits(int(m.group(1), 16))
        raise JsonMappingError(f'{value!r} is not "nan", "inf", "-inf" or "f32:" + 8 lowercase hex digits')
    raise JsonMappingError(f"expected a float (number or string), got {type(value).__name__}")


def _float_prim(p: Prim) -> None:
    if p.is_float and p.size != 4:
        raise TypeError(f"the JSON mapping only knows float32, not {p.name}")


def _to(node: Node, value: Any) -> Any:
    if isinstance(node, Prim):
        if node.is_float:
            _float_prim(node)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise JsonMappingError(f"expected a float, got {type(value).__name__}")
            return float_to_json(float(value))
        if isinstance(value, bool) or not isinstance(value, int) or not node.lo <= value <= node.hi:  # type: ignore[operator]
            raise JsonMappingError(f"{value!r} is not a valid {node.name}")
        return value
    if isinstance(node, Struct):
        if type(value) is not node.cls:
            raise JsonMappingError(f"expected {node.cls.__name__}, got {type(value).__name__}")
        out = {}
        for name, sub in node.fields:
            try:
                out[name] = _to(sub, getattr(value, name))
            except JsonMappingError as e:
                e._prepend(name)
                raise
        return out
    return [_item(node.elem, i, v, _to) for i, v in enumerate(_checked_list(node, value))]


def _from(node: Node, value: Any) -> Any:
    if isinstance(node, Prim):
        if node.is_float:
            _float_prim(node)
            return float_from_json(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise JsonMappingError(f"expected an integer ({node.name}), got {type(value).__name__}")
        if not node.lo <= value <= node.hi:  # type: ignore[operator]
            raise JsonMappingError(f"{value} outside the {node.name} range {node.lo}..{node.hi}")
        return value
    if isinstance(node, Struct):
        if not isinstance(value, dict):
            raise JsonMappingError(f"expected an object ({node.cls.__name__}), got {type(value).__name__}")
        names = [n for n, _ in node.fields]
        for key in value:
            if key not in names:
                raise JsonMappingError(f"unknown field of {node.cls.__name__}", path=str(key))
        values = {}
        for name, sub in node.fields:
            if name not in value:
                raise JsonMappingError(f"missing field of {node.cls.__name__}", path=name)
            try:
                values[name] = _from(sub, value[name])
            except JsonMappingError as e:
                e._prepend(name)
                raise
        return node.cls(**values)
    return [_item(node.elem, i, v, _from) for i, v in enumerate(_checked_list(node, value))]


def _checked_list(node: Array | Seq, value: Any) -> list:
    if isinstance(value, (str, bytes, dict)) or not isinstance(value, (list, tuple)):
        raise JsonMappingError(f"expected an array, got {type(value).__name__}")
    if isinstance(node, Array) and len(value) != node.length:
        raise JsonMappingError(f"array needs exactly {node.length} elements, got {len(value)}")
    if isinstance(node, Seq) and node.max_length is not None and len(value) > node.max_length:
        raise JsonMappingError(f"sequence longer than its bound {node.max_length}: {len(value)}")
    return list(value)


def _item(elem: Node, i: int, v: Any, fn: Any) -> Any:
    try:
        return fn(elem, v)
    except JsonMappingError as e:
        e._prepend(f"[{i}]")
        raise


def to_json(msg: Any) -> dict:
    """The JSON mapping of an instance of a final ``IdlStruct`` class."""
    return _to(layout_of(type(msg)), msg)


def from_json(cls: type[T], obj: Any) -> T:
    """An instance of ``cls`` from its JSON mapping; ``JsonMappingError`` on bad input."""
    return _from(layout_of(cls), obj)


def hand_cmd_to_json(msg: HandCmd_) -> dict:
    """JSON mapping of a current-layout HandCmd_."""
    if type(msg) is not HandCmd_:
        raise JsonMappingError(f"expected HandCmd_, got {type(msg).__name__}")
    return to_json(msg)


def hand_cmd_from_json(obj: Any) -> HandCmd_:
    """A current-layout HandCmd_ from its JSON mapping."""
    return from_json(HandCmd_, obj)


def hand_state_to_json(msg: HandState_) -> dict:
    """JSON mapping of a current-layout HandState_."""
    if type(msg) is not HandState_:
        raise JsonMappingError(f"expected HandState_, got {type(msg).__name__}")
    return to_json(msg)


def hand_state_from_json(obj: Any) -> HandState_:
    """A current-layout HandState_ from its JSON mapping."""
    return from_json(HandState_, obj)
