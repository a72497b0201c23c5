"""TYPE-001/002: the type names and XTypes identifiers the IUT's endpoints announce.

Each check judges every endpoint the IUT announced on its role's topics up to the end of the
observation (a driver: its HandCmd_ writers and any HandState_ reader; a hand: its HandCmd_ reader
and HandState_ writers), with the one judgement of ``conformance.idl.type_judge``. A mismatch is
reported on the endpoint and topic it concerns; a pass records the identifiers seen.
"""

from __future__ import annotations

from typing import Any

from conformance.checks.base import CheckContext, observation_check
from conformance.checks.observation import AnnouncedType, Observation, ObservationVerdict
from conformance.idl.type_judge import TypeFinding, judge_endpoint


def _expected(topic: str) -> str | None:
    return "HandCmd_" if topic.endswith("/cmd") else "HandState_" if topic.endswith("/state") else None


def _finding(a: AnnouncedType) -> TypeFinding | None:
    expected = _expected(a.topic)
    if expected is None:
        return None
    return judge_endpoint(a.topic, a.kind, a.type_name, a.minimal, a.complete, expected, names=a.names)


def judge_announced(announced: list[AnnouncedType]) -> ObservationVerdict:
    """The verdict for the IUT's endpoints on the role's topics (see the module doc)."""
    findings = [f for f in (_finding(a) for a in announced) if f is not None]
    seen: list[dict[str, Any]] = [{"topic": f.topic, "endpoint": f.kind, "type_name": f.type_name,
                                   "minimal": f.minimal, "complete": f.complete, "status": f.status}
                                  for f in findings]
    if not findings:
        return ObservationVerdict("failed", "no endpoint of the IUT was discovered on the role's topics",
                                  "silence: nothing announced (distinct from a type mismatch)")
    bad = [f for f in findings if f.mismatch]
    if bad:
        f = bad[0]
        more = f" (and {len(bad) - 1} more endpoint(s))" if len(bad) > 1 else ""
        return ObservationVerdict("type-mismatch", f.describe() + more, f.diagnosis,
                                  evidence={"endpoints": [b.to_json() for b in bad]},
                                  measurements={"endpoints": seen})
    name_only = [f.topic for f in findings if f.status == "name-only"]
    kinds = ", ".join(sorted({f"{f.kind} on {f.topic}" for f in findings}))
    return ObservationVerdict("passed", f"type names and identifiers equal the reference ({kinds})",
                              measurements={"endpoints": seen, "name_only": name_only})


@observation_check("TYPE-001")
def cmd_types(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    return judge_announced(obs.announced)


@observation_check("TYPE-002")
def state_types(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    return judge_announced(obs.announced)
