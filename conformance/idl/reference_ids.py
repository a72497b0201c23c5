"""Reference XTypes identifiers, read from what Cyclone DDS 0.10.2's idlc generates (pure parsing).

idlc (C backend) puts, for every struct, a topic descriptor with ``.m_typename`` and the
TypeInformation / TypeMapping as XCDR2 byte arrays (``#define TYPE_INFO_CDR_<name> (unsigned char
[]){ 0x.., ... }``). ``extract_idlc_type_data`` pulls those out of the generated ``.c`` text;
``parse_type_information`` decodes a TypeInformation with a small independent XCDR2 reader (so the
comparison with cyclonedds-python does not reuse cyclonedds-python's own deserialiser).

``conformance.idl.idlc`` runs idlc; ``conformance.idl.gen_reference_ids`` records the result in
``reference_ids.json``; ``load_reference_ids`` reads that file back.

Callers may rely on: identifiers are the hex form of ``conformance.idl.typeids``; any malformed
input raises ``TypeInfoParseError`` (a ``ValueError``).
"""

from __future__ import annotations

import json
import re
import struct
from dataclasses import dataclass
from importlib import resources

from conformance.idl.typeids import EK_COMPLETE, EK_MINIMAL, TypeIds

#: TypeInformation member ids (XTypes 1.3, 7.6.3.2.2).
_MEMBER_MINIMAL = 0x1001
_MEMBER_COMPLETE = 0x1002
_HASH_SIZE = 14
REFERENCE_IDS_FILE = "reference_ids.json"


class TypeInfoParseError(ValueError):
    """The idlc output or the TypeInformation bytes could not be parsed."""


@dataclass(frozen=True)
class IdlcTypeData:
    """Per struct in an idlc-generated .c file: wire type name, TypeInformation, TypeMapping."""

    type_name: str
    type_information: bytes
    type_mapping: bytes


@dataclass(frozen=True)
class TypeIdWithDeps:
    type_id: str
    typeobject_size: int
    dependent_typeid_count: int
    dependencies: tuple[str, ...]


@dataclass(frozen=True)
class TypeInformation:
    minimal: TypeIdWithDeps
    complete: TypeIdWithDeps


_DEFINE = re.compile(r"#define\s+(TYPE_(?:INFO|MAP)_CDR_\w+)\s+\(unsigned char \[\]\)\{(.*?)\}", re.S)
_DESCRIPTOR = re.compile(r"const\s+dds_topic_descriptor_t\s+\w+\s*=\s*\{(.*?)\n\};", re.S)
_TYPENAME = re.compile(r'\.m_typename\s*=\s*"([^"]+)"')
_INFO_REF = re.compile(r"\.type_information\s*=\s*\{\s*\.data\s*=\s*(\w+)")
_MAP_REF = re.compile(r"\.type_mapping\s*=\s*\{\s*\.data\s*=\s*(\w+)")


def extract_idlc_type_data(c_source: str) -> dict[str, IdlcTypeData]:
    """``{wire type name: IdlcTypeData}`` for every topic descriptor in an idlc-generated .c file.

    Raises ``TypeInfoParseError`` if there is no descriptor, or one without type information
    (idlc run with ``-t``).
    """
    arrays: dict[str, bytes] = {}
    for m in _DEFINE.finditer(c_source):
        try:
            arrays[m.group(1)] = bytes(int(tok, 16) for tok in re.findall(r"0x([0-9a-fA-F]{1,2})\b", m.group(2)))
        except ValueError as e:  # pragma: no cover - the regex only yields hex
            raise TypeInfoParseError(f"bad byte array {m.group(1)}: {e}") from None
    out: dict[str, IdlcTypeData] = {}
    for d in _DESCRIPTOR.finditer(c_source):
        body = d.group(1)
        name, info, tmap = _TYPENAME.search(body), _INFO_REF.search(body), _MAP_REF.search(body)
        if not name:
            raise TypeInfoParseError("topic descriptor without .m_typename")
        if not info or not tmap or info.group(1) not in arrays or tmap.group(1) not in arrays:
            raise TypeInfoParseError(f"{name.group(1)}: no type information (was idlc run with -t?)")
        out[name.group(1)] = IdlcTypeData(name.group(1), arrays[info.group(1)], arrays[tmap.group(1)])
    if not out:
        raise TypeInfoParseError("no topic descriptors found in the idlc output")
    return out


class _X2:
    """Minimal XCDR2 little-endian reader (max alignment 4, offsets from the stream start)."""

    def __init__(self, data: bytes, pos: int = 0, end: int | None = None) -> None:
        self.data, self.pos = data, pos
        self.end = len(data) if end is None else end

    def align(self, n: int) -> None:
        self.pos += -self.pos % min(n, 4)

    def take(self, n: int) -> bytes:
        if self.pos + n > self.end:
            raise TypeInfoParseError(f"truncated at byte {self.pos}: need {n}, have {self.end - self.pos}")
        b = self.data[self.pos:self.pos + n]
        self.pos += n
        return b

    def u32(self) -> int:
        self.align(4)
        return struct.unpack("<I", self.take(4))[0]

    def i32(self) -> int:
        self.align(4)
        return struct.unpack("<i", self.take(4))[0]

    def sub(self, size: int) -> _X2:
        if self.pos + size > self.end:
            raise TypeInfoParseError(f"length {size} at byte {self.pos} runs past the end")
        r = _X2(self.data, self.pos, self.pos + size)
        self.pos += size
        return r


def _type_identifier(r: _X2) -> str:
    kind = r.take(1)[0]
    if kind not in (EK_MINIMAL, EK_COMPLETE):
        # Only hashed identifiers appear at top level and as dependencies of these types.
        raise TypeInfoParseError(f"unsupported TypeIdentifier kind {kind:#04x} at byte {r.pos - 1}")
    return bytes([kind]).hex() + r.take(_HASH_SIZE).hex()


def _typeid_with_size(r: _X2) -> tuple[str, int]:
    body = r.sub(r.u32())  # appendable: DHEADER, extra trailing bytes are allowed and skipped
    tid = _type_identifier(body)
    return tid, body.u32()


def _typeid_with_deps(r: _X2) -> TypeIdWithDeps:
    body = r.sub(r.u32())
    tid, size = _typeid_with_size(body)
    count = body.i32()
    seq = body.sub(body.u32())  # sequence of a non-primitive type: DHEADER, then the length
    deps = tuple(_typeid_with_size(seq)[0] for _ in range(seq.u32()))
    return TypeIdWithDeps(tid, size, count, deps)


def parse_type_information(data: bytes) -> TypeInformation:
    """Decode an XTypes TypeInformation (XCDR2 little endian, no encapsulation header)."""
    r = _X2(bytes(data))
    body = r.sub(r.u32())  # mutable struct: DHEADER then EMHEADER-prefixed members
    members: dict[int, TypeIdWithDeps] = {}
    while body.pos < body.end:
        em = body.u32()
        member_id, lc = em & 0x0FFFFFFF, (em >> 28) & 0x7
        if lc < 4:
            size = 1 << lc
        else:
            nextint = body.u32()
            if lc == 4:
                size = nextint
            else:
                # LC 5..7: NEXTINT is also the member's first word (its DHEADER / length).
                body.pos -= 4
                size = 4 + nextint * {5: 1, 6: 4, 7: 8}[lc]
        member = body.sub(size)
        if member_id in (_MEMBER_MINIMAL, _MEMBER_COMPLETE):
            members[member_id] = _typeid_with_deps(member)
        body.align(4)
    if _MEMBER_MINIMAL not in members or _MEMBER_COMPLETE not in members:
        raise TypeInfoParseError("TypeInformation lacks the minimal or the complete member")
    return TypeInformation(members[_MEMBER_MINIMAL], members[_MEMBER_COMPLETE])


def type_ids_from_information(type_name: str, data: bytes) -> TypeIds:
    """``TypeIds`` for ``type_name`` from its TypeInformation bytes."""
    info = parse_type_information(data)
    return TypeIds(type_name, info.minimal.type_id, info.complete.type_id,
                   info.minimal.dependencies, info.complete.dependencies)


def reference_ids_from_idlc_source(c_source: str) -> dict[str, TypeIds]:
    """``{wire type name: TypeIds}`` for every struct in an idlc-generated .c file."""
    return {name: type_ids_from_information(name, d.type_information)
            for name, d in extract_idlc_type_data(c_source).items()}


def load_reference_ids(layout: str = "current") -> dict[str, TypeIds]:
    """The recorded 0.10.2 identifiers (``reference_ids.json``) for ``layout`` ("current" or
    "legacy")."""
    doc = json.loads(resources.files("conformance.idl").joinpath(REFERENCE_IDS_FILE).read_text())
    types = doc["layouts"][layout]["types"]
    return {name: TypeIds.from_dict(name, d) for name, d in types.items()}
