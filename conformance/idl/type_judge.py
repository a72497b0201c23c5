"""Is an announced type the reference one? The one home of that judgement. Pure.

Both the DDS adapter (``conformance.adapters.dds_types``, while it waits for discovery) and the
TYPE-001/002 checks (``conformance.checks.roles.types``, on the observation) call
:func:`judge_endpoint`, so they cannot disagree. It compares what a peer announced (type name,
minimal and complete XTypes identifiers, read by ``conformance.idl.discovery``) with the reference
identifiers of Cyclone DDS 0.10.2's idlc (``reference_ids.json``) and names the known wrong
layouts: the pre-2025 legacy layout, ``types.uint8`` for IDL ``octet`` on cyclonedds-python 0.11+,
and MotorCmd_ with q/dq swapped. Computing the Python variants' identifiers happens once.

Statuses (callers may rely on them): ``match`` (name and every announced identifier equal the
reference), ``name-only`` (right name, no type information: a peer built with ``idlc -t``, which
Cyclone matches by name alone), ``wrong-name``, ``legacy`` (identifiers equal the legacy layout's),
``names-differ`` (the minimal identifier equals the reference's, the complete one does not: only a
type or member name differs, and :func:`name_differences` says which when the peer's type objects
could be fetched), ``mismatch`` (identifiers differ, with a diagnosis when a known variant explains
them). Every status but ``match`` and ``name-only`` is a type mismatch; ``name-only`` is not a
match either (TYPE-001/002 make it acceptable, docs/protocol.md A27).

Why the ``uint8`` diagnosis names a version: on cyclonedds-python 0.10.x ``types.uint8`` is TK_BYTE,
the robot's IDL ``octet`` (Unitree's ``unitree_sdk2py`` declares it and pins 0.10.2, so it announces
the reference identifiers); only 0.11 and later made it TK_UINT8. An identifier built with TK_UINT8
therefore always comes from cyclonedds-python 0.11+, where ``types.byte`` is the fix (0.10.x has no
``types.byte`` and needs no fix).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal

PREFIX = "unitree_hg::msg::dds_::"
Status = Literal["match", "name-only", "wrong-name", "legacy", "names-differ", "mismatch"]
MISMATCHES: frozenset[str] = frozenset({"wrong-name", "legacy", "names-differ", "mismatch"})
EK_COMPLETE = 0xF2
_TK_STRUCTURE = 0x51
_PLAIN_COLLECTIONS = (0x80, 0x81, 0x90, 0x91)  # TI_PLAIN_SEQUENCE_{S,L}MALL, TI_PLAIN_ARRAY_{S,L}MALL


@dataclass(frozen=True)
class TypeFinding:
    """The verdict on one announced endpoint."""

    topic: str
    kind: str  # "writer" | "reader" (of the remote peer)
    type_name: str
    minimal: str | None
    complete: str | None
    expected: str  # the reference wire type name
    status: Status
    diagnosis: str
    participant: str = ""  # the remote participant's GUID
    qos: tuple[tuple[str, str | None], ...] = ()  # what discovery said of its QoS (reliability, durability)

    @property
    def mismatch(self) -> bool:
        return self.status in MISMATCHES

    def describe(self) -> str:
        return (f"the IUT's {self.kind} on {self.topic} announces {self.type_name!r} "
                f"(minimal {self.minimal}, complete {self.complete}): {self.diagnosis}")

    def to_json(self) -> dict[str, Any]:
        """Structured details for reports: the endpoint, what it announced and what was expected."""
        ref = reference_ids(self.expected.removeprefix(PREFIX)) if self.expected.startswith(PREFIX) else (None, None)
        return {"topic": self.topic, "endpoint": self.kind, "type_name": self.type_name,
                "expected_type_name": self.expected, "minimal": self.minimal, "complete": self.complete,
                "expected_minimal": ref[0], "expected_complete": ref[1], "status": self.status,
                "diagnosis": self.diagnosis, "participant": self.participant, "qos": dict(self.qos)}


@lru_cache(maxsize=1)
def _known() -> dict[str, list[tuple[str, str, str]]]:
    """wire type name -> [(label, minimal, complete)]: reference first, then known wrong layouts."""
    from conformance.idl.reference_ids import load_reference_ids

    out: dict[str, list[tuple[str, str, str]]] = {}
    for layout in ("current", "legacy"):
        for name, ids in load_reference_ids(layout).items():
            out.setdefault(name, []).append((layout, ids.minimal, ids.complete))
    from conformance.idl import variants
    from conformance.idl.typeids import python_type_ids

    for label, cls in (("uint8", variants.Uint8HandCmd_), ("swapped", variants.SwappedHandCmd_)):
        ids = python_type_ids(cls)
        out.setdefault(ids.type_name, []).append((label, ids.minimal, ids.complete))
    return out


LABELS = {
    "legacy": "legacy layout (pre-2025 unitree_sdk2): HandCmd_ without reserve / HandState_ in the old field order",
    "uint8": "`uint8` declared for IDL `octet`: the identifiers use TK_UINT8, which cyclonedds-python 0.11 and "
             "later make of `types.uint8` (on 0.10.x, as Unitree's unitree_sdk2py pins, `types.uint8` is TK_BYTE "
             "and matches); on cyclonedds-python 0.11+ declare `mode: types.byte`",
    "swapped": "MotorCmd_ fields in the wrong order (q and dq swapped)",
}


def reference_ids(kind: str) -> tuple[str, str]:
    """(minimal, complete) of the reference ``kind`` (``HandCmd_`` or ``HandState_``)."""
    return next((m, c) for label, m, c in _known()[PREFIX + kind] if label == "current")


def judge_endpoint(topic: str, kind: str, type_name: str, minimal: str | None, complete: str | None,
                   expected: str, participant: str = "", names: tuple[str, ...] | None = None) -> TypeFinding:
    """The finding for one endpoint that should carry ``expected`` (``HandCmd_``/``HandState_``).
    ``names``: what :func:`name_differences` found in the peer's type objects (None: not fetched)."""
    want = PREFIX + expected

    def finding(status: Status, diagnosis: str) -> TypeFinding:
        return TypeFinding(topic, kind, type_name, minimal, complete, want, status, diagnosis, participant)

    if type_name != want:
        return finding("wrong-name", f"wrong type name, expected {want!r}")
    if minimal is None and complete is None:
        return finding("name-only", "no type information announced (Cyclone idlc -t, or fastddsgen without "
                       "-typeobject?): matched by name only, a wrong field order would go unnoticed")
    ref_min, ref_complete = reference_ids(expected)
    if (minimal in (None, ref_min)) and (complete in (None, ref_complete)):
        return finding("match", "the reference type")
    for label, m, c in _known().get(want, []):
        if label != "current" and (minimal == m or complete == c):
            return finding("legacy" if label == "legacy" else "mismatch", LABELS[label])
    if minimal == ref_min:
        which = ("; ".join(names) if names else
                 "the peer's type objects were not available to say which" if names is None else
                 "no type or member name differs: annotations or other complete-only details do")
        return finding("names-differ", f"the minimal identifier equals the reference's and the complete one "
                       f"differs ({complete}, reference {ref_complete}): only names differ (a type or member "
                       f"name; layout and field types are the reference's): {which}")
    return finding("mismatch", f"identifiers differ from the reference (minimal {ref_min}, complete {ref_complete}): "
                   "field names, types or order differ from conformance/idl/unitree_hg.idl")


# ------------------------------------------------------------------------ which names differ
def _struct(obj: Any) -> Any:
    """The CompleteStructType inside a TypeObject, or None."""
    if obj is None or obj.discriminator != EK_COMPLETE or obj.value.discriminator != _TK_STRUCTURE:
        return None
    return obj.value.value


def _nested(tid: Any) -> list[Any]:
    """The hashed complete identifiers a member type refers to (itself, or a plain collection's element)."""
    if tid.discriminator == EK_COMPLETE:
        return [tid]
    if tid.discriminator in _PLAIN_COLLECTIONS:
        return _nested(tid.value.element_identifier)
    return []


def name_differences(remote: dict[str, Any], remote_root: str, kind: str) -> tuple[str, ...] | None:
    """The type and member names of the peer's complete type objects (``remote``: complete
    identifier hex -> TypeObject, as ``discovery.fetch_type_objects`` returns them) that differ
    from the reference ``kind``'s, walking both in step; None when the walk cannot pair them (a
    type object missing, or a different shape: then more than names differ)."""
    from conformance.idl.typeids import type_identifier_hex

    reference = _reference_objects(kind)
    out: list[str] = []
    seen: set[str] = set()

    def walk(r_hex: str, f_hex: str) -> bool:
        if r_hex in seen:
            return True
        seen.add(r_hex)
        rs, fs = _struct(remote.get(r_hex)), _struct(reference.get(f_hex))
        if rs is None or fs is None or len(rs.member_seq) != len(fs.member_seq):
            return False
        rn, fn = rs.header.detail.type_name, fs.header.detail.type_name
        if rn != fn:
            out.append(f"type {rn!r} is named {fn!r} in the reference")
        for rm, fm in zip(rs.member_seq, fs.member_seq):
            if rm.detail.name != fm.detail.name:
                out.append(f"member {fn.rsplit('::', 1)[-1]}.{fm.detail.name} is named {rm.detail.name!r}")
            rn_ids, fn_ids = _nested(rm.common.member_type_id), _nested(fm.common.member_type_id)
            if len(rn_ids) != len(fn_ids):
                return False
            for a, b in zip(rn_ids, fn_ids):
                if not walk(type_identifier_hex(a), type_identifier_hex(b)):
                    return False
        return True

    return tuple(out) if walk(remote_root, reference_ids(kind)[1]) else None


@lru_cache(maxsize=2)
def _reference_objects(kind: str) -> dict[str, Any]:
    """complete identifier hex -> TypeObject of the reference ``kind`` and the types it uses."""
    from conformance.idl import types
    from conformance.idl.typeids import type_identifier_hex

    cls = getattr(types, kind)
    mapping = cls.__idl__.get_type_mapping()
    return {type_identifier_hex(p.type_identifier): p.type_object for p in mapping.identifier_object_pair_complete}
