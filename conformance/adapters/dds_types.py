"""Is a remote endpoint's announced type the reference one? Name and XTypes identifiers compared.

Cyclone does not say why two endpoints fail to match (P-DDS-2), so the adapter compares what a
peer announced in discovery (type name, minimal and complete identifiers, read by
``conformance.idl.discovery``) with the reference identifiers of Cyclone DDS 0.10.2's idlc
(``reference_ids.json``) and names the known wrong layouts: the pre-2025 legacy layout, Python's
``types.uint8`` for IDL ``octet``, and MotorCmd_ with q/dq swapped. Pure apart from computing the
Python variants' identifiers once.

Statuses (callers may rely on them): ``match`` (name and every announced identifier equal the
reference), ``name-only`` (right name, no type information: a peer built with ``idlc -t``, which
Cyclone matches by name alone), ``wrong-name``, ``legacy`` (identifiers equal the legacy layout's),
``mismatch`` (identifiers differ, with a diagnosis when a known variant explains them). Every
status but ``match`` and ``name-only`` is a type mismatch, reported as :class:`IutTypeMismatch`
(verdict ``type-mismatch``), never as silence.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal

from conformance.adapters.base import IutFailure

PREFIX = "unitree_hg::msg::dds_::"
Status = Literal["match", "name-only", "wrong-name", "legacy", "mismatch"]
MISMATCHES: frozenset[str] = frozenset({"wrong-name", "legacy", "mismatch"})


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

    @property
    def mismatch(self) -> bool:
        return self.status in MISMATCHES

    def describe(self) -> str:
        return (f"the IUT's {self.kind} on {self.topic} announces {self.type_name!r} "
                f"(minimal {self.minimal}, complete {self.complete}): {self.diagnosis}")


class IutTypeMismatch(IutFailure):
    """The IUT's endpoints announce a type that is not the reference one (not silence)."""

    verdict = "type-mismatch"

    def __init__(self, findings: list[TypeFinding], message: str | None = None) -> None:
        self.findings = findings
        bad = [f for f in findings if f.mismatch]
        super().__init__(message or "type mismatch: " + "; ".join(f.describe() for f in bad))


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


_LABELS = {
    "legacy": "legacy layout (pre-2025 unitree_sdk2): HandCmd_ without reserve / HandState_ in the old field order",
    "uint8": "`uint8` declared for IDL `octet` (cyclonedds-python types.uint8 is TK_UINT8, not TK_BYTE): "
             "Unitree's Python SDK declaration",
    "swapped": "MotorCmd_ fields in the wrong order (q and dq swapped)",
}


def reference_ids(kind: str) -> tuple[str, str]:
    """(minimal, complete) of the reference ``kind`` (``HandCmd_`` or ``HandState_``)."""
    return next((m, c) for label, m, c in _known()[PREFIX + kind] if label == "current")


def judge_endpoint(topic: str, kind: str, type_name: str, minimal: str | None, complete: str | None,
                   expected: str, participant: str = "") -> TypeFinding:
    """The finding for one endpoint that should carry ``expected`` (``HandCmd_``/``HandState_``)."""
    want = PREFIX + expected

    def finding(status: Status, diagnosis: str) -> TypeFinding:
        return TypeFinding(topic, kind, type_name, minimal, complete, want, status, diagnosis, participant)

    if type_name != want:
        return finding("wrong-name", f"wrong type name, expected {want!r}")
    if minimal is None and complete is None:
        return finding("name-only", "no type information announced (built with idlc -t?): matched by name only, "
                       "a wrong field order would go unnoticed")
    ref_min, ref_complete = reference_ids(expected)
    if (minimal in (None, ref_min)) and (complete in (None, ref_complete)):
        return finding("match", "the reference type")
    for label, m, c in _known().get(want, []):
        if label != "current" and (minimal == m or complete == c):
            return finding("legacy" if label == "legacy" else "mismatch", _LABELS[label])
    return finding("mismatch", f"identifiers differ from the reference (minimal {ref_min}, complete {ref_complete}): "
                   "field names, types or order differ from conformance/idl/unitree_hg.idl")


def judge_announced(announced: list[Any], expected_for_topic: dict[str, str]) -> list[TypeFinding]:
    """Findings for ``discovery.AnnouncedType`` records on the topics of ``expected_for_topic``
    (topic -> ``HandCmd_``/``HandState_``); other topics are ignored."""
    out = []
    for a in announced:
        expected = expected_for_topic.get(a.topic_name)
        if expected is None:
            continue
        kind = "writer" if a.kind == "publication" else "reader"
        out.append(judge_endpoint(a.topic_name, kind, a.type_name, a.minimal, a.complete, expected,
                                  str(a.participant_key)))
    return out
