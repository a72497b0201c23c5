"""TYPE-001/002: the type names and XTypes identifiers the IUT's endpoints announce.

Each check judges every endpoint the IUT announced on its role's topics up to the end of the
observation (a driver: its HandCmd_ writers and any HandState_ reader; a hand: its HandCmd_ reader
and HandState_ writers), with the one judgement of ``conformance.idl.type_judge``. A mismatch is
reported on the endpoint and topic it concerns; a pass records the identifiers seen.

An endpoint that announces no type information (``name-only``: Cyclone matched it by type name
alone) is never passed as having the reference identifiers (docs/protocol.md A27): the check is
*acceptable* with that reason, or *failed* when the user declares ``--accept type-info=required``
(their stack can announce types, so one that does not is a defect). This module is the one home of
that reading.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from conformance.checks.base import CheckContext, observation_check
from conformance.checks.observation import AnnouncedType, Observation, ObservationVerdict
from conformance.idl.type_judge import TypeFinding, judge_endpoint

KEY, REQUIRED = "type-info", "required"
A27 = ("A27: matched by name only, so its field layout cannot be verified from discovery, and a swapped or re-typed "
       "field would be mis-decoded silently by the robot")


def type_info_required(accepts: Iterable[str]) -> bool:
    """True when ``--accept type-info=required`` is declared."""
    return any(a.partition("=")[0].strip() == KEY and a.partition("=")[2].strip() == REQUIRED for a in accepts)


def _expected(topic: str) -> str | None:
    return "HandCmd_" if topic.endswith("/cmd") else "HandState_" if topic.endswith("/state") else None


def _finding(a: AnnouncedType) -> TypeFinding | None:
    expected = _expected(a.topic)
    if expected is None:
        return None
    return judge_endpoint(a.topic, a.kind, a.type_name, a.minimal, a.complete, expected, names=a.names)


def judge_announced(announced: list[AnnouncedType], accepts: Iterable[str] = ()) -> ObservationVerdict:
    """The verdict for the IUT's endpoints on the role's topics (see the module doc); ``accepts``:
    the run's declared variants (``type-info=required`` fails a name-only endpoint)."""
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
    name_only = [f for f in findings if f.status == "name-only"]
    measured = {"endpoints": seen, "name_only": [f.topic for f in name_only]}
    if name_only:
        which = ", ".join(sorted({f"{f.kind} on {f.topic}" for f in name_only}))
        verified = sorted({f"{f.kind} on {f.topic}" for f in findings if f.status == "match"})
        also = f"; the identifiers of the {', '.join(verified)} equal the reference" if verified else ""
        what = f"the type name is the reference's but no type information was announced ({which}): {A27}"
        if type_info_required(accepts):
            return ObservationVerdict("failed", f"{what}{also}; --accept {KEY}={REQUIRED} declares that every "
                                      "endpoint announces its type", "the IUT's DDS stack announces no XTypes type "
                                      "information (Fast DDS: fastddsgen -typeobject; Cyclone: idlc without -t)",
                                      evidence={"endpoints": [f.to_json() for f in name_only]}, measurements=measured)
        return ObservationVerdict("acceptable", f"{what}{also} (require type information with --accept "
                                  f"{KEY}={REQUIRED})", measurements=measured)
    kinds = ", ".join(sorted({f"{f.kind} on {f.topic}" for f in findings}))
    return ObservationVerdict("passed", f"type names and identifiers equal the reference ({kinds})",
                              measurements=measured)


@observation_check("TYPE-001")
def cmd_types(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    return judge_announced(obs.announced, ctx.accepts)


@observation_check("TYPE-002")
def state_types(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    return judge_announced(obs.announced, ctx.accepts)
