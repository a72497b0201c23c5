"""Running an ObservationPlan over DDS and turning what crossed the wire into an Observation.

The plan and the observation types belong to the checks (``conformance.checks.observation``);
this module only does the timing and the conversion, so the checks stay pure functions of data.

Conversion (callers may rely on it): every sample of the recording window becomes one
``Sample(t, topic, msg, writer, t_rx)``, in the order seen: ``t`` in seconds of ``time.monotonic``,
the sample's source time (``dds_link.SourceClock``: when its writer wrote it; for the harness's
own samples the ``t_ns`` of ``dds_link.DdsSample``), ``t_rx`` when the harness took a received
one (``t_ns`` / 1e9), ``writer`` ``"iut"`` for received samples and
``"harness"`` for sent ones, ``msg`` the JSON mapping of docs/iut-protocol.md. A received sample
that does not decode by the strict reference codec keeps its place with
``msg = {"malformed": REASON, "cdr": HEX}`` (so the checks see it fail). Samples with identical
bytes share one ``msg`` object: treat messages as read-only. Legacy-layout samples are
not samples of the reference type and are left out; when the received samples of a type decode
only with the legacy layout (a peer without type information, matched by name), the observation
raises ``IutTypeMismatch`` instead (:func:`legacy_evidence`).
``announced`` holds the IUT's endpoints on every Dex3 topic (both hands' command and state
topics, whichever hand the run judges) as discovery saw them; ``endpoints`` every endpoint of the
IUT's participants on any topic, with whether one of the harness's endpoints matched it (what the
checks' silence diagnosis names: :func:`iut_endpoints`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol

from conformance.adapters.dds_link import DdsLink, DdsSample, MatchedEndpoint, SourceClock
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

    def every_finding(self) -> list[TypeFinding]: ...

    def endpoints(self) -> list[Any]: ...

    def _check_peer(self) -> None: ...


def to_samples(recorded: list[DdsSample]) -> list[Any]:
    """``DdsSample`` records -> the checks' ``Sample`` objects (see the module doc)."""
    from conformance.checks.observation import Sample
    from conformance.idl import fastdecode

    out = []
    seen: dict[tuple[str, bytes], dict[str, Any]] = {}  # a hand at rest repeats its state bytes
    clock = SourceClock()
    for s in recorded:
        clock.see(s)
    with fastdecode.gc_paused():  # thousands of acyclic messages kept: no collector walks over them
        for s in recorded:
            if s.layout != "current":
                continue
            msg = seen.get((s.kind, s.cdr))
            if msg is None:
                # the proven-equal fast path of capture.fastdecode (strict decoder for any other layout)
                msg = seen[(s.kind, s.cdr)] = fastdecode.to_json(s.kind, s.cdr)
            rx = s.direction == "rx"
            out.append(Sample(clock.mono_ns(s) / 1e9, s.topic, msg, "iut" if rx else "harness",
                              s.t_ns / 1e9 if rx else None))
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


def iut_endpoints(announced: list[Any], matched: list[MatchedEndpoint], dex3_topics: Any) -> list[Any]:
    """The checks' ``IutEndpoint`` records of every endpoint (``discovery.AnnouncedType``) of the
    participants that have one on a ``dex3_topics`` topic: the IUT's, on any topic (a reader on a
    misspelled state topic is the IUT's too), each with whether a harness endpoint matched it."""
    from conformance.checks.observation import IutEndpoint

    iut = {a.participant_key for a in announced if a.topic_name in dex3_topics}
    ours = {(m.topic, m.kind, m.participant_key) for m in matched}
    found: dict[tuple[str, str], tuple[str, bool]] = {}  # (kind, topic) -> (type name, matched)
    for a in announced:
        if a.participant_key in iut:
            key = ("writer" if a.kind == "publication" else "reader", a.topic_name)
            hit = (a.topic_name, key[0], a.participant_key) in ours
            found[key] = (a.type_name, hit or found.get(key, ("", False))[1])
    return [IutEndpoint(topic, kind, name, hit) for (kind, topic), (name, hit) in sorted(found.items())]


def merge_endpoints(*seen: list[Any]) -> list[Any]:
    """The ``IutEndpoint`` records of several looks at discovery, one per (kind, topic): matched
    if it was matched in any of them."""
    out: dict[tuple[str, str], Any] = {}
    for looks in seen:
        for e in looks:
            key = (e.kind, e.topic)
            out[key] = e if key not in out or e.matched else out[key]
    return [out[k] for k in sorted(out)]


def final_findings(iut: ObservedIut, disc: Discovery) -> list[Any]:
    """Every endpoint announced up to the end of the window, on every Dex3 topic: an endpoint the
    IUT created after discovery (its reader after its writer, late) is judged the same as one
    created first. An endpoint that left keeps its discovery-time finding."""
    now = iut.every_finding()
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
    wakes: list[tuple[float, float]] = []  # how late the harness's loop was (docs/suite.md, "Inconclusive")
    since_launch = iut.link.recording_started_s  # a launched driver's recording (role controller), if any
    before = iut.link.start_recording()
    runq = runq_probe(iut.peer)
    t0 = time.monotonic()
    seen = iut.endpoints()  # as the window opens, too: a driver that exits in it leaves with its endpoints
    try:
        for at_s, cmd in commands:
            _wait_until(t0 + at_s, iut, wakes)
            sent = iut.publish(cmd)
            wakes.append((sent.t_ns / 1e9, sent.t_ns / 1e9 - (t0 + at_s)))  # sent this late after its time
        _wait_until(t0 + plan.duration_s, iut, wakes)
        while not observation_done(plan, time.monotonic() - t0, iut.link.recorded_rx()):
            if iut.peer is not None and iut.peer.exited() is not None:
                break
            _wait_until(time.monotonic() + _POLL_S, iut, wakes)
        t1 = time.monotonic()
    finally:
        recorded = iut.link.stop_recording()
    waited = runq()
    if before and since_launch is not None and iut.peer is not None and iut.peer.exited() == 0 \
            and sum(1 for s in recorded if s.direction == "rx" and s.layout == "current") < plan.min_iut_samples:
        # the driver finished before enough of its run fell in the window (a starved harness
        # discovered it late, or after it exited): it is judged on its whole run, from its launch
        recorded, t0 = before + recorded, since_launch
    time.sleep(_LINGER_S)
    legacy = legacy_evidence(recorded)
    if legacy:
        raise IutTypeMismatch(disc.findings, legacy)
    return Observation(plan, (t0, t1), to_samples(recorded), [], announced_of(final_findings(iut, disc), iut._names),
                       endpoints=merge_endpoints(seen, iut.endpoints()),
                       wakes=[w for w in wakes if w[1] > 0], iut_runq_s=waited)


def runq_probe(peer: Any) -> Any:
    """A function returning the CPU run-queue wait (s) of ``peer``'s process group since this call
    (``launch.LaunchedPeer.runq_wait_ns``), or None when there is no launched peer or no schedstat."""
    read = getattr(peer, "runq_wait_ns", None)
    start = read() if callable(read) else None
    if start is None:
        return lambda: None

    def waited() -> float | None:
        now = read()
        return None if now is None else max(0, now - start) / 1e9
    return waited


def _wait_until(t: float, iut: ObservedIut, wakes: list[tuple[float, float]] | None = None) -> None:
    """Sleep until monotonic ``t`` (checking the peer); each wake-up's lateness against the sleep
    asked for goes into ``wakes`` as (when, how late), s."""
    while True:
        now = time.monotonic()
        left = t - now
        if left <= 0:
            return
        if left > 0.1:
            iut._check_peer()
        nap = min(left, 0.05)
        asked = time.monotonic() + nap
        time.sleep(nap)
        if wakes is not None:
            woke = time.monotonic()
            wakes.append((woke, woke - asked))
