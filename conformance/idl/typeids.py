"""XTypes type identifiers of the Dex3 types as cyclonedds-python computes (and announces) them.

How cyclonedds-python 11.0.1 gets them: ``cls.__idl__.get_type_info()`` runs its XTypes builder
(``cyclonedds.idl._xt_builder.XTBuilder.process_type``) and returns a ``TypeInformation``; the
same object, serialised as XCDR2 little endian without the 4-byte header, is what the topic hands
to the C library and what goes out in discovery (PID_TYPE_INFORMATION). ``get_type_mapping()`` is
the matching ``TypeMapping`` (the type objects served by type lookup).

Identifier format (callers may rely on it): a hashed TypeIdentifier serialised as XCDR2 little
endian, no header, written as lowercase hex: ``f1`` (EK_MINIMAL) or ``f2`` (EK_COMPLETE) followed
by the 14-byte hash, 30 hex digits in all.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from cyclonedds.idl import Endianness

from conformance.idl.types import ALL_TYPES, wire_type_name

EK_MINIMAL = 0xF1
EK_COMPLETE = 0xF2


@dataclass(frozen=True)
class TypeIds:
    """Type name plus the minimal and complete identifiers of one top-level type, and the
    identifiers its TypeInformation lists as dependencies (order as announced)."""

    type_name: str
    minimal: str
    complete: str
    minimal_dependencies: tuple[str, ...] = ()
    complete_dependencies: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "minimal": self.minimal,
            "complete": self.complete,
            "minimal_dependencies": list(self.minimal_dependencies),
            "complete_dependencies": list(self.complete_dependencies),
        }

    @classmethod
    def from_dict(cls, type_name: str, d: dict[str, Any]) -> TypeIds:
        return cls(type_name, d["minimal"], d["complete"],
                   tuple(d.get("minimal_dependencies", ())), tuple(d.get("complete_dependencies", ())))


def _ser(obj: Any) -> bytes:
    # [4:] drops the encapsulation header: discovery and idlc carry the bare XCDR2 stream.
    return obj.serialize(use_version_2=True, endianness=Endianness.Little)[4:]


def python_type_information(cls: type) -> bytes:
    """The TypeInformation bytes cyclonedds-python announces for topics of type ``cls``."""
    return _ser(cls.__idl__.get_type_info())


def python_type_mapping(cls: type) -> bytes:
    """The TypeMapping bytes (type objects) cyclonedds-python registers for ``cls``."""
    return _ser(cls.__idl__.get_type_mapping())


def type_identifier_hex(type_identifier: Any) -> str:
    """Hex form of a cyclonedds-python ``TypeIdentifier`` object (see module doc)."""
    return _ser(type_identifier).hex()


def python_type_ids(cls: type) -> TypeIds:
    """Type name and identifiers of ``cls`` exactly as cyclonedds-python computes them."""
    info = cls.__idl__.get_type_info()
    return TypeIds(
        type_name=wire_type_name(cls),
        minimal=type_identifier_hex(info.minimal.typeid_with_size.type_id),
        complete=type_identifier_hex(info.complete.typeid_with_size.type_id),
        minimal_dependencies=tuple(type_identifier_hex(d.type_id) for d in info.minimal.dependent_typeids),
        complete_dependencies=tuple(type_identifier_hex(d.type_id) for d in info.complete.dependent_typeids),
    )


def python_reference_ids(types: tuple[type, ...] = ALL_TYPES) -> dict[str, TypeIds]:
    """``{wire type name: TypeIds}`` for the reference types (current layout by default)."""
    return {wire_type_name(c): python_type_ids(c) for c in types}
