"""Running an ObservationPlan over DDS and turning what crossed the wire into an Observation.

The plan and the observation types belong to the checks (``conformance.checks.observation``);
this module only does the timing and the conversion, so the checks stay pure functions of data.

Conversion (callers may rely on it): every sample of the recording window becomes one
``Sample(t, topic, msg, writer)``, in the order seen: ``t`` in seconds of ``time.monotonic``
(the ``t_ns`` of ``dds_link.DdsSample`` / 1e9), ``writer`` ``"iut"`` for received samples and
``"harness"`` for sent ones, ``msg`` the JSON mapping of docs/iut-protocol.md. A received sample
that does not decode by the strict reference codec keeps its place with
``msg = {"malformed": REASON, "cdr": HEX}`` (so the checks see it fail). Samples with identical
bytes share one ``msg`` object: treat messages as read-only. Legacy-layout samples are
not samples of the reference type and are left out; when the received samples of a type decode
only with the legacy layout (a peer without type information, matched by name), the observation
raises ``IutTypeMismatch`` instead (:func:`legacy_evidence`).
``announced`` holds the IUT's endpoints on the plan's topics as discovery saw them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol

from conformance.adapters.dds_link import DdsLink, DdsSample, MatchedEndpoint
from conformance.adapters.dds_types import IutTypeMismatch, TypeFinding

_LINGER_S = 0.2
_POLL_S = 0.05  # how often a prolonged observation asks whether enough has come


@dataclass
class Discovery:
    """What discovery found: the matched IUT endpoints, a finding for every endpoint the IUT
    announced on the role's topics, and the state topic(s) the IUT uses (A10)."""

    matched: list[MatchedEndpoint]
    findings: list[TypeFinding]
    state_topics_used: tuple[str, ...]
    elapsed_s: float
    legacy_samples: int = 0
    notes: list[str] = field(default_factory=list)
    cmd_topics_used: tuple[str, ...] = ()  # role controller: the command topics the IUT writes (both hands')
    stray_state_topics: tuple[str, ...] = ()  # role hand: state topics the run does not expect that the IUT writes


class ObservedIut(Protocol):
    """What :func:`run_plan` needs of the adapter it observes (``dds.DdsIut``)."""

    link: DdsLink
    target: Any
    peer: Any
    _names: dict[str, tuple[str, ...] | None]

    def publish(self, msg: Any, topic: str | None = None) -> DdsSample: ...

    def findings(self) -> list[TypeFinding]: ...

    def _check_peer(self) -> None: ...


def to_samples(recorded: list[DdsSample]) -> list[Any]:
    """``DdsSample`` records -> the checks' ``Sample`` objects (see the module doc)."""
    from conformance.checks.observation import Sample
    from conformance.idl import fastdecode

    out = []
    seen: dict[tuple[str, bytes], dict[str, Any]] = {}  # a hand at rest repeats its state bytes
    with fastdecode.gc_paused():  # thousands of acyclic messages kept: no collector walks over them
        for s in recorded:
            if s.layout != "current":
                continue
            msg = seen.get((s.kind, s.cdr))
            if msg is None:
                # the proven-equal fast path of capture.fastdecode (strict decoder for any other layout)
                msg = seen[(s.kind, s.cdr)] = fastdecode.to_json(s.kind, s.cdr)
            out.append(Sample(s.t_ns / 1e9, s.topic, msg, "iut" if s.direction == "rx" else "harness"))
    return out


def legacy_evidence(recorded: list[DdsSample]) -> str | None:
    """Why the received samples show a legacy-layout peer, or None.

    A peer that announces no type information (``idlc -t``) matches by name alone, so its samples
    reach both the reference-layout and the legacy-layout readers. If every received sample of a
    kind decodes only with the legacy layout, the peer speaks the legacy layout."""
    from conformance.idl.cdr import CdrError

    for kind in ("HandCmd_", "HandState_"):
        rx = [s for s in recorded if s.direction == "rx" and s.kind == kind]
        old = [s for s in rx if s.layout == "legacy"]
        if not old:
            continue
        current_ok = 0
        for s in rx:
            if s.layout == "current":
                try:
                    s.decode()
                    current_ok += 1
                except CdrError:
                    pass
        legacy_ok = 0
        for s in old:
            try:
                s.decode()
                legacy_ok += 1
            except CdrError:
                pass
        if legacy_ok and not current_ok:
            return (f"type mismatch: {legacy_ok} {kind} sample(s) decode only with the legacy (pre-2025) layout; the "
                    "peer announced no type information (matched by name alone), so Cyclone could not tell")
    return None


def announced_of(findings: list[Any], names: dict[str, Any] | None = None) -> list[Any]:
    """``TypeFinding`` records as the checks' ``AnnouncedType``; ``names``: complete identifier ->
    the names that differ from the reference (what type lookup found, ``type_judge.name_differences``)."""
    from conformance.checks.observation import AnnouncedType

    names = names or {}
    return [AnnouncedType(f.topic, f.type_name, f.minimal, f.complete, f.kind, names=names.get(f.complete or ""))
            for f in findings]


def final_findings(iut: ObservedIut, disc: Discovery) -> list[Any]:
    """Every endpoint announced up to the end of the window: an endpoint the IUT created after
    discovery (its reader after its writer, late) is judged the same as one created first. An
    endpoint that left keeps its discovery-time finding."""
    now = iut.findings()
    keys = {(f.topic, f.kind, f.participant, f.type_name, f.minimal, f.complete) for f in now}
    return now + [f for f in disc.findings
                  if (f.topic, f.kind, f.participant, f.type_name, f.minimal, f.complete) not in keys]


def run_plan(iut: ObservedIut, plan: Any, disc: Discovery) -> Any:
    """Send ``plan.commands`` at their offsets (harness as controller) while recording for
    ``plan.duration_s``, then on while ``observation_done`` says the IUT has not sent enough
    (bounded by ``plan.max_duration_s``; a launched IUT that has exited sends no more, so the
    wait ends there); the harness as hand keeps publishing its simulated state meanwhile."""
    from conformance.checks.observation import Observation, observation_done
    from conformance.idl.jsonmap import hand_cmd_from_json

    commands = [(c.at_s, hand_cmd_from_json(c.msg)) for c in plan.commands] if plan.commands else []
    if commands and iut.target.role != "hand":
        raise ValueError("only the harness as controller (IUT role hand) sends planned commands")
    since_launch = iut.link.recording_started_s  # a launched driver's recording (role controller), if any
    before = iut.link.start_recording()
    t0 = time.monotonic()
    try:
        for at_s, cmd in commands:
            _wait_until(t0 + at_s, iut)
            iut.publish(cmd)
        _wait_until(t0 + plan.duration_s, iut)
        while not observation_done(plan, time.monotonic() - t0, iut.link.recorded_rx()):
            if iut.peer is not None and iut.peer.exited() is not None:
                break
            _wait_until(time.monotonic() + _POLL_S, iut)
        t1 = time.monotonic()
    finally:
        recorded = iut.link.stop_recording()
    if before and since_launch is not None and iut.peer is not None and iut.peer.exited() == 0 \
            and sum(1 for s in recorded if s.direction == "rx" and s.layout == "current") < plan.min_iut_samples:
        # the driver finished before enough of its run fell in the window (a starved harness
        # discovered it late, or after it exited): it is judged on its whole run, from its launch
        recorded, t0 = before + recorded, since_launch
    time.sleep(_LINGER_S)
    legacy = legacy_evidence(recorded)
    if legacy:
        raise IutTypeMismatch(disc.findings, legacy)
    return Observation(plan, (t0, t1), to_samples(recorded), [], announced_of(final_findings(iut, disc), iut._names))


def _wait_until(t: float, iut: ObservedIut) -> None:
    while True:
        left = t - time.monotonic()
        if left <= 0:
            return
        if left > 0.1:
            iut._check_peer()
        time.sleep(min(left, 0.05))
