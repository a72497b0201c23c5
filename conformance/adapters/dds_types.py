"""Is a remote endpoint's announced type the reference one? The adapter's side of the judgement.

Cyclone does not say why two endpoints fail to match (P-DDS-2), so the adapter compares what a
peer announced in discovery with the reference; the judgement itself (statuses, diagnoses, the
``TypeFinding`` record) lives once in ``conformance.idl.type_judge`` and is re-exported here. Every
status but ``match`` and ``name-only`` is a type mismatch, reported as :class:`IutTypeMismatch`
(verdict ``type-mismatch``) when it concerns an endpoint the role needs, never as silence.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from conformance.idl.type_judge import (
    MISMATCHES,
    PREFIX,
    Status,
    TypeFinding,
    judge_endpoint,
    reference_ids,
)
from conformance.iut import IutFailure

__all__ = ["MISMATCHES", "PREFIX", "IutTypeMismatch", "Status", "TypeFinding", "judge_announced", "judge_endpoint",
           "reference_ids"]


class IutTypeMismatch(IutFailure):
    """The IUT's endpoints announce a type that is not the reference one (not silence)."""

    verdict = "type-mismatch"

    def __init__(self, findings: list[TypeFinding], message: str | None = None) -> None:
        self.findings = findings
        bad = [f for f in findings if f.mismatch]
        super().__init__(message or "type mismatch: " + "; ".join(f.describe() for f in bad),
                         details={"cause": "type-mismatch", "endpoints": [f.to_json() for f in (bad or findings)]})


Names = Callable[[str, str], "tuple[str, ...] | None"]


def judge_announced(announced: list[Any], expected_for_topic: dict[str, str],
                    names: Names | None = None) -> list[TypeFinding]:
    """Findings for ``discovery.AnnouncedType`` records on the topics of ``expected_for_topic``
    (topic -> ``HandCmd_``/``HandState_``); other topics are ignored. ``names(complete_hex, kind)``
    fetches which names differ when only the complete identifier differs (I/O, optional)."""
    out = []
    for a in announced:
        expected = expected_for_topic.get(a.topic_name)
        if expected is None:
            continue
        kind = "writer" if a.kind == "publication" else "reader"
        f = judge_endpoint(a.topic_name, kind, a.type_name, a.minimal, a.complete, expected, str(a.participant_key))
        if f.status == "names-differ" and names is not None and a.complete:
            f = judge_endpoint(a.topic_name, kind, a.type_name, a.minimal, a.complete, expected,
                               str(a.participant_key), names(a.complete, expected))
        out.append(dataclasses.replace(f, qos=(("reliability", getattr(a, "reliability", None)),
                                               ("durability", getattr(a, "durability", None)))))
    return out
