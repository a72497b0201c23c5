"""TYPE-001/002: announced type names and XTypes identifiers against the reference ones."""

from __future__ import annotations

from functools import cache

from conformance.checks.base import CheckContext, observation_check
from conformance.checks.observation import (
    AnnouncedType,
    Observation,
    ObservationVerdict,
)

PREFIX = "unitree_hg::msg::dds_::"


@cache
def _known() -> dict[str, dict[str, tuple[str, str]]]:
    """type name -> {label: (minimal, complete)} for the reference and the known wrong layouts."""
    from conformance.idl.reference_ids import load_reference_ids

    out: dict[str, dict[str, tuple[str, str]]] = {}
    for layout, label in (("current", "reference"), ("legacy", "the legacy (pre-2025) layout")):
        for name, ids in load_reference_ids(layout).items():
            out.setdefault(name, {})[label] = (ids.minimal, ids.complete)
    try:
        from conformance.idl import variants
        from conformance.idl.typeids import python_type_ids

        for cls, label in ((variants.Uint8HandCmd_, "`uint8` declared for IDL `octet` (TK_UINT8, not TK_BYTE)"),
                           (variants.SwappedHandCmd_, "MotorCmd_ fields in the wrong order")):
            ids = python_type_ids(cls)
            out.setdefault(ids.type_name, {})[label] = (ids.minimal, ids.complete)
    except (ImportError, AttributeError, TypeError, ValueError):
        # the variants serve diagnosis only; without them a mismatch is still reported
        return out
    return out


def judge_announced(announced: list[AnnouncedType], type_name: str) -> ObservationVerdict:
    """The verdict for the endpoints that should carry ``type_name``."""
    if not announced:
        return ObservationVerdict("failed", "no endpoint of the IUT was discovered on the topic",
                                  "silence: nothing announced (distinct from a type mismatch)")
    known = _known().get(type_name, {})
    ref = known.get("reference")
    for a in announced:
        if a.type_name != type_name:
            return ObservationVerdict("type-mismatch", f"{a.kind} on {a.topic} announces type {a.type_name!r}, "
                                      f"expected {type_name!r}", "wrong type name",
                                      evidence={"topic": a.topic, "type_name": a.type_name})
        if a.minimal is None and a.complete is None:
            continue  # matched by name only (idlc -t); reported below as a measurement
        if ref is not None and ((a.minimal is not None and a.minimal != ref[0])
                                or (a.complete is not None and a.complete != ref[1])):
            label = next((lbl for lbl, ids in known.items() if ids[0] == a.minimal and lbl != "reference"), None)
            return ObservationVerdict("type-mismatch", f"{a.kind} on {a.topic}: identifiers minimal={a.minimal} "
                                      f"complete={a.complete}, reference minimal={ref[0]} complete={ref[1]}",
                                      label or "field types or order differ from the reference IDL",
                                      evidence={"topic": a.topic, "minimal": a.minimal, "complete": a.complete})
    name_only = [a.topic for a in announced if a.minimal is None and a.complete is None]
    return ObservationVerdict("passed", "type name and identifiers equal the reference",
                              measurements={"endpoints": len(announced), "name_only": name_only})


@observation_check("TYPE-001")
def cmd_types(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    eps = [a for a in obs.announced if a.topic.endswith("/cmd") and a.kind == "writer"]
    return judge_announced(eps, PREFIX + "HandCmd_")


@observation_check("TYPE-002")
def state_types(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    eps = [a for a in obs.announced if a.topic.endswith("/state") and a.kind == "writer"]
    return judge_announced(eps, PREFIX + "HandState_")
