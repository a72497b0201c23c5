"""The live roles' checks over the RTPS traffic of a pcap/pcapng file. Pure: a
``conformance.capture.pcap.Traffic`` in, a :class:`PcapReport` out.

What it does (docs/capture.md, "DDS traffic from pcap files"):

- **Topics and types from SEDP.** Every endpoint announced in the capture (topic, type name,
  XTypes identifiers) on a Dex3 topic is judged by ``conformance.idl.type_judge.judge_endpoint``
  through the TYPE-001/002 checks themselves (``conformance.checks.roles.types``), so a type
  mismatch is judged offline exactly as discovery judges it live. Writer GUIDs map samples to
  topics. A writer whose type is a mismatch would not have matched a reference reader: its samples
  are counted, not judged by the sample checks (said in a note).
- **This harness's own participants.** The harness's DDS adapter reads every Dex3 topic with the
  reference and the legacy layout at once (``conformance.adapters.dds``); a participant with a
  reference-type and a legacy-type endpoint on one topic is taken for it: its endpoints and
  samples are listed but not judged (a capture of ``dex3-conformance run`` judges the IUT, not the
  harness's deliberate stimulus, such as the hand plan's targets beyond the joint limits). Its
  commands still serve as the commands a hand is judged against (STATE-002/003/005).
- **Samples through the live checks.** Per hand side: the controller checks (CMD-001..008) on
  the HandCmd_ samples when some writer other than the harness publishes on that side's command
  topic, the hand checks (STATE-001..007) on the HandState_ samples when one does on its state
  topics, each check the very function the live role runs (``conformance.checks.roles``) on an
  ``Observation`` built from the capture: timestamps are the capture's, every sample decoded by
  the strict reference codec (``conformance.idl.cdr``, via ``conformance.idl.fastdecode``'s
  proven-equal fast path), one that does not decode kept as ``{"malformed": ...}`` as live. The
  hand checks' commands are those on the side's command topic (whoever wrote them); STATE-005
  (timeout) is judged only where commands with the timeout bit set stop and states follow for
  longer than the timeout plus its tolerance, otherwise skipped with the reason. STATE-002's last
  phase ends with the last command (no plan says how long it was held).
- **What DDS put on the wire.** A writer sends samples only to matched readers. Where the side's
  writers (other than this harness's) sent no sample and the capture's SEDP shows no reader of
  their topics outside their own participants, the role's checks other than TYPE-00x are skipped
  with that reason, not failed as "the IUT published nothing" (:func:`_unsent`; a capture that
  started after discovery cannot tell, said in a note, and is judged as before).
- **Per writer:** samples, rate and jitter (standard deviation of the inter-arrival times) from
  the capture timestamps, sequence-number gaps (sns missing between the first and last seen and
  not declared irrelevant by a GAP), repeats dropped, fragments. A gap is a note: a capture that
  dropped packets (tcpdump says so) shows the same gaps as a writer that lost them.
- A failing check names the first failing sample's frame number (Wireshark's ``frame.number``).

A capture with no Dex3 writer at all (other than this harness's) raises :class:`NothingToJudge`:
an empty verdict would read as a pass. Without SEDP (a capture started after discovery) samples
cannot be tied to topics: the caller names them (``writers``: GUID -> topic; ``topics``: topics
the unannounced writers are matched to by their samples' type). :func:`missing_discovery` says
what is missing when neither is given.
"""

from __future__ import annotations

import statistics
from collections import Counter
from dataclasses import dataclass, field
from operator import attrgetter
from typing import Any

from conformance.capture.pcap import RtpsSample, Traffic
from conformance.capture.rtps import Endpoint, type_ids_of
from conformance.hand.model import SIDES, cmd_topic, state_topics

CONTROLLER_CHECKS = ("TYPE-001", "CMD-001", "CMD-002", "CMD-003", "CMD-004", "CMD-005", "CMD-006", "CMD-007",
                     "CMD-008")
HAND_CHECKS = ("TYPE-002", "STATE-001", "STATE-002", "STATE-003", "STATE-004", "STATE-005", "STATE-006",
               "STATE-007", "STATE-008")
CMD_TOPICS = tuple(cmd_topic(s) for s in SIDES)
STATE_TOPICS = tuple(t for s in SIDES for t in state_topics(s))


def kind_of(topic: str) -> str | None:
    return "HandCmd_" if topic in CMD_TOPICS else "HandState_" if topic in STATE_TOPICS else None


@dataclass
class WriterStats:
    guid: str
    topic: str | None
    type_name: str | None
    participant: str
    harness: bool = False
    samples: int = 0
    first_frame: int = 0
    last_frame: int = 0
    rate_hz: float = 0.0
    jitter_ms: float = 0.0
    max_gap_ms: float = 0.0
    sn_gaps: int = 0  # sequence numbers missing
    sn_gap_runs: list[tuple[int, int, int]] = field(default_factory=list)  # (after frame, first missing sn, count)
    fragmented: int = 0
    type_status: str | None = None

    def to_json(self) -> dict[str, Any]:
        return {"writer": self.guid, "topic": self.topic, "type_name": self.type_name,
                "participant": self.participant, "harness": self.harness, "samples": self.samples,
                "first_frame": self.first_frame, "last_frame": self.last_frame, "rate_hz": self.rate_hz,
                "jitter_ms": self.jitter_ms, "max_gap_ms": self.max_gap_ms, "sn_missing": self.sn_gaps,
                "sn_gap_runs": [list(r) for r in self.sn_gap_runs[:20]], "fragmented_samples": self.fragmented,
                "type_status": self.type_status}


@dataclass
class CheckOutcome:
    check: str
    side: str
    verdict: str
    detail: str
    diagnosis: str | None = None
    frame: int | None = None  # the first failing sample's frame
    topic: str | None = None
    writer: str | None = None
    measurements: dict[str, Any] = field(default_factory=dict)

    @property
    def failing(self) -> bool:
        return self.verdict not in ("passed", "acceptable", "skipped")

    def to_json(self) -> dict[str, Any]:
        return {"check": self.check, "side": self.side, "verdict": self.verdict, "detail": self.detail,
                "diagnosis": self.diagnosis, "frame": self.frame, "topic": self.topic, "writer": self.writer,
                "measurements": self.measurements}


@dataclass
class PcapReport:
    path: str
    counts: Counter[str] = field(default_factory=Counter)
    link_types: list[str] = field(default_factory=list)
    endpoints: list[dict[str, Any]] = field(default_factory=list)
    writers: list[WriterStats] = field(default_factory=list)
    checks: list[CheckOutcome] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)  # besides failing checks: malformed frames
    notes: list[str] = field(default_factory=list)

    @property
    def failures(self) -> list[CheckOutcome]:
        return [c for c in self.checks if c.failing]

    @property
    def ok(self) -> bool:
        return not self.problems and not self.failures

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "file": self.path, "link_types": self.link_types,
                "counts": dict(sorted(self.counts.items())), "endpoints": self.endpoints,
                "writers": [w.to_json() for w in self.writers], "checks": [c.to_json() for c in self.checks],
                "problems": self.problems, "notes": self.notes}


class MissingDiscovery(ValueError):
    """Samples from writers no SEDP announcement names, and no ``--writer``/``--topic`` to say
    which topic they belong to (the message says what is missing and what was seen)."""


class NothingToJudge(ValueError):
    """No Dex3 writer (other than this harness) and nothing malformed in the capture."""


def _participant(guid: str) -> str:
    return guid[:24] + "000001c1"


def _harness_participants(endpoints: list[Endpoint]) -> set[str]:
    """Participants reading or writing one topic with the reference and the legacy layout at once
    (this harness's DDS adapter, see the module doc)."""
    from conformance.idl.type_judge import judge_endpoint

    by: dict[tuple[str, str], set[str]] = {}
    for ep in endpoints:
        kind = kind_of(ep.topic)
        if kind is None:
            continue
        m, c = type_ids_of(ep.type_information)
        f = judge_endpoint(ep.topic, ep.kind, ep.type_name, m, c, kind)
        by.setdefault((_participant(ep.guid), ep.topic), set()).add(f.status)
    return {p for (p, _), st in by.items() if "legacy" in st and "match" in st}


def missing_discovery(traffic: Traffic) -> str | None:
    """What is missing to judge the capture, or None (see the module doc)."""
    announced = {ep.guid for _, ep in traffic.endpoints}
    orphans = Counter({w: n for w, n in Counter(map(attrgetter("writer"), traffic.samples)).items()
                       if w not in announced})  # (most_common keeps the order of first appearance)
    if not orphans:
        return None
    lines = [f"{len(orphans)} writer(s) sent samples but no SEDP announcement in the capture names their topic "
             "(the capture started after discovery?):"]
    named = dict(orphans.most_common(10))
    by_size = Counter((s.writer, len(s.payload or b"")) for s in traffic.samples if s.writer in named)  # one pass
    for w, n in named.items():
        sizes = Counter({size: k for (who, size), k in by_size.items() if who == w})
        lines.append(f"  writer {w}: {n} samples, payload sizes {dict(sizes.most_common(3))}")
    lines.append("name them: --writer GUID=TOPIC (e.g. --writer "
                 f"{orphans.most_common(1)[0][0]}=rt/dex3/left/cmd), or --topic TOPIC to match every unannounced "
                 "writer to the named topic whose type its samples decode as")
    return "\n".join(lines)


def _decodes_as(payload: bytes | None) -> str | None:
    from conformance.idl import cdr

    if payload is None:
        return None
    for kind, fn in (("HandCmd_", cdr.decode_hand_cmd), ("HandState_", cdr.decode_hand_state)):
        try:
            fn(payload)
            return kind
        except cdr.CdrError:
            continue
    return None


def assign_unannounced(traffic: Traffic, writers: dict[str, str], topics: tuple[str, ...]) -> dict[str, str]:
    """writer GUID -> topic for the writers no SEDP names: ``writers`` as given, else the one topic
    of ``topics`` whose type the writer's first sample decodes as. MissingDiscovery when a writer
    stays unassigned because two named topics have its type (name it with --writer)."""
    announced = {ep.guid for _, ep in traffic.endpoints}
    out = {w.lower(): t for w, t in writers.items()}
    firsts: dict[str, RtpsSample] = {}
    for s in traffic.samples:
        if s.writer not in announced and s.writer not in out:
            firsts.setdefault(s.writer, s)
    for w, s in firsts.items():
        kind = _decodes_as(s.payload)
        fit = [t for t in topics if kind_of(t) == kind]
        if len(fit) == 1:
            out[w] = fit[0]
        elif len(fit) > 1:
            raise MissingDiscovery(f"writer {w} sends {kind} samples and {len(fit)} named topics have that type "
                                   f"({', '.join(fit)}): name it with --writer {w}=TOPIC")
    return out


def validate_traffic(traffic: Traffic, *, writers: dict[str, str] | None = None,
                     topics: tuple[str, ...] = (), lazy: bool = True) -> PcapReport:
    """Every check of the module doc over ``traffic`` (MissingDiscovery, see there).

    ``lazy`` (the default): each sample's message is decoded from its payload when a check reads
    it and not kept (:class:`LazySample`), so memory is the payloads the capture holds, not the
    decoded messages (about 9 KB a HandState_). ``lazy=False`` is the simple path: every message
    decoded once and kept; tests/test_capture_pcap.py proves both give the same report."""
    from conformance.idl.fastdecode import gc_paused

    with gc_paused():
        return _validate(traffic, writers, topics, lazy)


def _per_writer(samples: list[RtpsSample]) -> dict[str, list[RtpsSample]]:
    """The samples by writer GUID, in order; the writers in the order they first appear."""
    import numpy as np

    writers = list(map(attrgetter("writer"), samples))
    codes = {w: k for k, w in enumerate(dict.fromkeys(writers))}
    if len(codes) <= 1:
        return {w: list(samples) for w in codes}
    of = np.fromiter(map(codes.__getitem__, writers), dtype=np.int64, count=len(writers))
    return {w: list(map(samples.__getitem__, np.flatnonzero(of == k).tolist())) for w, k in codes.items()}


class _Decoded:
    """The message of a payload, decoded on demand; the last few kept (a check reads one sample's
    message several times in a row, and the next check starts over)."""

    def __init__(self, size: int = 64) -> None:
        from collections import OrderedDict

        self.size = size
        self.recent: OrderedDict[tuple[str, bytes | None], dict[str, Any]] = OrderedDict()

    def __call__(self, kind: str, payload: bytes | None) -> dict[str, Any]:
        from conformance.idl.fastdecode import to_json

        key = (kind, payload)
        msg = self.recent.get(key)
        if msg is None:
            msg = self.recent[key] = to_json(kind, payload)
            if len(self.recent) > self.size:
                self.recent.popitem(last=False)
        return msg


class LazySample:
    """A sample as the checks read it (``t``, ``topic``, ``msg``, ``writer``: the fields of
    :class:`conformance.checks.observation.Sample`), whose ``msg`` is decoded from the capture's
    payload when a check reads it (the same decoder, ``fastdecode.to_json``) instead of being kept;
    ``frame`` and ``guid`` (the writer's) come from the :class:`RtpsSample` it wraps."""

    __slots__ = ("t", "topic", "writer", "src", "kind", "decoded", "flags")

    def __init__(self, src: RtpsSample, topic: str, kind: str, writer: str, decoded: _Decoded,
                 flags: int = -1) -> None:
        self.t, self.topic, self.writer, self.src, self.kind, self.decoded = src.t, topic, writer, src, kind, decoded
        self.flags = flags  # the screens' bits (conformance.capture.screens; -1: every rule flagged)

    @property
    def msg(self) -> dict[str, Any]:
        return self.decoded(self.kind, self.src.payload)

    @property
    def frame(self) -> int:
        return self.src.frame

    @property
    def guid(self) -> str:
        return self.src.writer

    def as_harness(self) -> LazySample:
        return LazySample(self.src, self.topic, self.kind, "harness", self.decoded, self.flags)


def _validate(traffic: Traffic, writers: dict[str, str] | None, topics: tuple[str, ...],
              lazy: bool = True) -> PcapReport:
    from conformance.capture.screens import cmd_columns, state_columns
    from conformance.checks.catalogue import PARAMS
    from conformance.checks.observation import AnnouncedType, Sample
    from conformance.idl.fastdecode import to_json_cached
    from conformance.idl.type_judge import judge_endpoint

    report = PcapReport(traffic.path, counts=Counter(traffic.counts), link_types=sorted(traffic.link_types))
    for frame, reason in traffic.malformed:
        report.problems.append(f"frame {frame}: {reason}")
    for w, sn, have, need in traffic.incomplete:
        report.notes.append(f"writer {w} sample sn {sn}: DATA_FRAG never completed ({have} of {need} bytes)")

    endpoints = [ep for _, ep in traffic.endpoints]
    harness = _harness_participants(endpoints)
    by_guid: dict[str, Endpoint] = {}
    findings: dict[str, Any] = {}
    for frame, ep in traffic.endpoints:
        by_guid.setdefault(ep.guid, ep)
        kind = kind_of(ep.topic)
        m, c = type_ids_of(ep.type_information)
        row = {"frame": frame, "endpoint": ep.guid, "participant": ep.participant, "kind": ep.kind,
               "topic": ep.topic, "type_name": ep.type_name, "minimal": m, "complete": c,
               "reliability": ep.reliability, "durability": ep.durability,
               "harness": _participant(ep.guid) in harness}
        if kind is not None:
            f = judge_endpoint(ep.topic, ep.kind, ep.type_name, m, c, kind, participant=ep.participant)
            findings[ep.guid] = f
            row.update(status=f.status, diagnosis=f.diagnosis)
        report.endpoints.append(row)
    if harness:
        report.notes.append(f"participant(s) {', '.join(sorted(harness))} read Dex3 topics with the reference and "
                            "the legacy layout at once: this harness; their endpoints and samples are not judged")

    unannounced = missing_discovery(traffic)
    assigned: dict[str, str] = {}
    if unannounced:
        if not writers and not topics:
            if not any(kind_of(ep.topic) for ep in endpoints):
                raise MissingDiscovery(unannounced)
            report.notes.append(unannounced.splitlines()[0] + " (not judged)")
        else:
            assigned = assign_unannounced(traffic, writers or {}, topics)

    def topic_of(w: str) -> str | None:
        ep = by_guid.get(w)
        return ep.topic if ep is not None and ep.kind == "writer" else assigned.get(w)

    # group the samples per writer; build the checks' samples
    per_writer = _per_writer(traffic.samples)
    frames: dict[tuple[str, float], int] | _StoreWhere = {}
    iut_cmd: list[Any] = []
    iut_state: list[Any] = []
    all_cmd: list[Any] = []
    sample_writer: dict[tuple[str, float], str] | _StoreWhere = {}
    cache: dict[tuple[str, bytes], dict[str, Any]] = {}
    writers_on: dict[str, set[str]] = {}  # topic -> writer GUIDs whose samples are judged or used
    if lazy:  # the judged samples as columns, in the order the simple path fills ``frames``
        store = _Store(_Decoded())
        frames, sample_writer = _StoreWhere(store, "frame"), _StoreWhere(store, "guid")
    for w, got in per_writer.items():
        topic = topic_of(w)
        kind = kind_of(topic) if topic else None
        ep = by_guid.get(w)
        f = findings.get(w)
        st = WriterStats(w, topic, ep.type_name if ep else (kind and f"(unannounced; {kind} by its samples)"),
                         _participant(w), _participant(w) in harness, type_status=f.status if f else None)
        if lazy:
            t_col = _stats_columns(st, got, traffic.gaps.get(w, []))
        else:
            _stats(st, got, traffic.gaps.get(w, []))
        if st.sn_gaps:
            after, first, count = st.sn_gap_runs[0]
            report.notes.append(f"writer {w} on {topic or '?'}: {st.sn_gaps} sequence numbers missing in "
                                f"{len(st.sn_gap_runs)} gap(s), the first {count} from sn {first} after frame {after} "
                                "(lost on the wire, or by the capture: tcpdump reports its drops)")
        report.writers.append(st)
        if kind is None:
            report.counts["samples_other_topics"] += len(got)
            continue
        report.counts[f"samples_{kind}"] += len(got)
        report.counts[f"samples_on:{topic}"] += len(got)
        if f is not None and f.mismatch:
            report.notes.append(f"writer {w} on {topic}: {len(got)} samples not judged: its type is a mismatch "
                                f"({f.status}); a reference reader would not have matched it")
            continue
        writers_on.setdefault(topic, set()).add(w)
        if lazy:
            payloads = list(map(attrgetter("payload"), got))
            if kind == "HandCmd_":
                cols = cmd_columns(payloads, next((x for x in SIDES if cmd_topic(x) == topic), None), PARAMS)
                store.add(got, t_col, topic, kind, st.harness, *cols)
            else:
                store.add(got, t_col, topic, kind, st.harness, *state_columns(payloads, PARAMS))
            continue
        for s in got:
            msg = to_json_cached(kind, s.payload, cache)
            smp = Sample(s.t, topic, msg, "harness" if st.harness else "iut")
            frames.setdefault((topic, s.t), s.frame)
            sample_writer.setdefault((topic, s.t), w)
            if kind == "HandCmd_":
                all_cmd.append(smp)
                if not st.harness:
                    iut_cmd.append(smp)
            elif not st.harness:
                iut_state.append(smp)
    report.writers.sort(key=lambda x: (x.topic or "~", x.guid))
    t0 = traffic.first_t or 0.0
    t1 = traffic.last_t or t0
    announced = [(ep, findings[ep.guid]) for ep in endpoints if ep.guid in findings]

    def role_participants(topics: tuple[str, ...], seen: set[str]) -> set[str]:
        """Participants other than this harness that write on ``topics`` (announced or ``seen``:
        the topics of the samples judged)."""
        parts = {_participant(w) for t in seen for w in writers_on.get(t, ())}
        parts |= {_participant(ep.guid) for ep in endpoints if ep.kind == "writer" and ep.topic in topics}
        return parts - harness

    def announced_by(parts: set[str]) -> list[Any]:
        return [AnnouncedType(ep.topic, ep.type_name, f.minimal, f.complete, ep.kind) for ep, f in announced
                if _participant(ep.guid) in parts]

    unsent = {(role, side): _unsent(report, endpoints, harness, writers_on, topics, unannounced is None)
              for side in SIDES for role, topics in (("controller", (cmd_topic(side),)), ("hand", state_topics(side)))}
    if lazy:
        store.finish()
        _judge_sides(report, store, announced_by, role_participants, t0, t1, frames, sample_writer, unsent)
        return _nothing_to_judge(report, traffic)
    for side in SIDES:
        mine = [s for s in iut_cmd if s.topic == cmd_topic(side)]
        parts = role_participants((cmd_topic(side),), {s.topic for s in mine})
        if parts:
            obs = _observation("controller", side, (t0, t1), sorted(iut_cmd, key=lambda s: s.t), announced_by(parts),
                               lazy)
            _judge(report, CONTROLLER_CHECKS, obs, side, PARAMS, frames, sample_writer,
                   unsent=unsent["controller", side])
        states = [s for s in iut_state if s.topic in state_topics(side)]
        parts = role_participants(state_topics(side), {s.topic for s in states})
        if parts:
            ann = announced_by(parts)
            sent = [Sample(s.t, s.topic, s.msg, "harness") for s in all_cmd if s.topic == cmd_topic(side)]
            end = max((s.t for s in sent), default=t1)
            obs = _observation("hand", side, (t0, end if sent else t1),
                               sorted(iut_state + sent, key=lambda s: s.t), ann, lazy)
            rate_obs = _observation("hand", side, (t0, t1), obs.samples, ann, lazy)
            _judge(report, HAND_CHECKS, obs, side, PARAMS, frames, sample_writer, rate_obs=rate_obs,
                   unsent=unsent["hand", side])
    return _nothing_to_judge(report, traffic)


def _unsent(report: PcapReport, endpoints: list[Endpoint], harness: set[str], writers_on: dict[str, set[str]],
            topics: tuple[str, ...], discovery_complete: bool) -> str | None:
    """Why DDS put none of the samples of the writers on ``topics`` (one side's command topic, or
    its state topics) on the wire, or None: a writer sends only to matched readers, and the
    capture's SEDP shows no reader of these writers' topics outside their own participants (this
    harness's readers count: a recording of a run has them). None as well when a writer other than
    this harness sent samples there (they are judged), when no such writer is announced, or when a
    reader is (its writer published nothing: a failure, as live). When the capture started after
    discovery (``discovery_complete`` false: writers without SEDP) a reader may have been announced
    before it: None, said in a note of ``report``."""
    if any(_participant(w) not in harness for t in topics for w in writers_on.get(t, ())):
        return None
    writers = [ep for ep in endpoints if ep.kind == "writer" and ep.topic in topics and _participant(ep.guid) not in harness]
    if not writers or any(r.kind == "reader" and r.topic == w.topic and _participant(r.guid) != _participant(w.guid)
                          for w in writers for r in endpoints):
        return None
    kind = kind_of(writers[0].topic)
    why = (f"no reader of {kind} on {' or '.join(dict.fromkeys(w.topic for w in writers))} appears in the capture's "
           f"discovery: DDS sent no {'commands' if kind == 'HandCmd_' else 'states'}")
    if discovery_complete:
        return why
    report.notes.append(f"{why}, or the reader was announced before the capture started (writers without SEDP): "
                        "which cannot be told, so the checks of these samples are judged as if DDS had sent them")
    return None


def _nothing_to_judge(report: PcapReport, traffic: Traffic) -> PcapReport:
    if not report.checks and not report.problems:
        raise NothingToJudge(
            f"nothing to judge: {traffic.counts.get('frames', 0)} frames, {traffic.counts.get('rtps_messages', 0)} RTPS "
            "messages, no HandCmd_ or HandState_ writer other than this harness (wrong file, wrong interface, or a "
            "capture filter that dropped the Dex3 traffic?)")
    return report


def _judge_sides(report: PcapReport, store: _Store, announced_by: Any, role_participants: Any, t0: float, t1: float,
                 frames: Any, sample_writer: Any, unsent: dict[tuple[str, str], str | None]) -> None:
    """The lazy path's per-side observations, as the simple path builds them (``_validate``), over
    the columns of ``store``: the same samples in the same order, as :class:`View` objects."""
    import numpy as np

    from conformance.checks.catalogue import PARAMS

    is_cmd = np.array([k == "HandCmd_" for k in store.kinds], dtype=bool)[store.topic] if len(store.t) else \
        np.zeros(0, bool)
    iut_cmd = np.flatnonzero(is_cmd & ~store.harness)
    all_cmd = np.flatnonzero(is_cmd)
    iut_state = np.flatnonzero(~is_cmd & ~store.harness)

    def on(idx: Any, topics: tuple[str, ...]) -> Any:
        codes = [c for c, t in enumerate(store.topics) if t in topics]
        return idx[np.isin(store.topic[idx], codes)]

    def seen(idx: Any) -> set[str]:
        return {store.topics[c] for c in np.unique(store.topic[idx]).tolist()}

    def by_time(idx: Any, harness: Any) -> View:
        order = np.argsort(store.t[idx], kind="stable")  # sorted(..., key=t) is stable too
        return View(store, idx[order], harness[order])

    for side in SIDES:
        parts = role_participants((cmd_topic(side),), seen(on(iut_cmd, (cmd_topic(side),))))
        if parts:
            obs = _observation("controller", side, (t0, t1), by_time(iut_cmd, np.zeros(len(iut_cmd), bool)),
                               announced_by(parts), True)
            _judge(report, CONTROLLER_CHECKS, obs, side, PARAMS, frames, sample_writer,
                   unsent=unsent["controller", side])
        parts = role_participants(state_topics(side), seen(on(iut_state, state_topics(side))))
        if parts:
            ann = announced_by(parts)
            sent = on(all_cmd, (cmd_topic(side),))
            end = float(store.t[sent].max()) if len(sent) else t1
            both = np.concatenate([iut_state, sent])
            view = by_time(both, np.concatenate([np.zeros(len(iut_state), bool), np.ones(len(sent), bool)]))
            obs = _observation("hand", side, (t0, end if len(sent) else t1), view, ann, True)
            rate_obs = _observation("hand", side, (t0, t1), view, ann, True)
            _judge(report, HAND_CHECKS, obs, side, PARAMS, frames, sample_writer, rate_obs=rate_obs,
                   unsent=unsent["hand", side])


class _Store:
    """The lazy path's judged samples as columns, in the order the simple path fills ``frames``:
    each sample's :class:`RtpsSample`, time, topic (a code into ``topics``), whether its writer is
    this harness, the screens' flags (``conformance.capture.screens``), whether its payload has
    the common layout and, for those, its q and pressure readings count. The checks read them
    through :class:`View` objects; a message is decoded (``decoded``) only when a check reads it."""

    def __init__(self, decoded: _Decoded) -> None:
        self.decoded = decoded
        self.src: list[RtpsSample] = []
        self.topics: list[str] = []
        self.kinds: list[str] = []
        self._parts: list[tuple[Any, ...]] = []

    def add(self, got: list[RtpsSample], t: Any, topic: str, kind: str, harness: bool, flags: Any, common: Any,
            q: Any, readings: Any = None, no_value: Any = None) -> None:
        """One writer's samples ``got`` (``t``: their times, float64) with their screen columns."""
        import numpy as np

        if topic not in self.topics:
            self.topics.append(topic)
            self.kinds.append(kind)
        code = self.topics.index(topic)
        n = len(got)
        if readings is None:
            readings = no_value = np.full(n, -1, dtype=np.int64)
        self._parts.append((t, np.full(n, code, dtype=np.int16), np.full(n, harness, dtype=bool), flags, common, q,
                            readings, no_value))
        self.src.extend(got)

    def finish(self) -> None:
        import numpy as np

        from conformance.hand.model import HAND

        empty = (np.zeros(0), np.zeros(0, np.int16), np.zeros(0, bool), np.zeros(0, np.int64), np.zeros(0, bool),
                 np.zeros((0, HAND.motors), np.float32), np.zeros(0, np.int64), np.zeros(0, np.int64))
        cols = [np.concatenate([p[k] for p in self._parts]) if self._parts else empty[k] for k in range(8)]
        self.t, self.topic, self.harness, self.flags, self.common, self.q, self.readings, self.no_value = cols
        self._parts = []

    def sample(self, i: int, harness: bool) -> LazySample:
        code = int(self.topic[i])
        return LazySample(self.src[i], self.topics[code], self.kinds[code], "harness" if harness else "iut",
                          self.decoded, int(self.flags[i]))

    def first(self, topic: Any, t: Any) -> int | None:
        """The first sample with that topic and time (None: none)."""
        import numpy as np

        if topic not in self.topics or t is None:
            return None
        hit = np.flatnonzero((self.t == t) & (self.topic == self.topics.index(topic)))
        return int(hit[0]) if len(hit) else None


class _StoreWhere:
    """``frames``/``sample_writer`` of the simple path for the lazy one, without a dict entry per
    sample: the frame (``attr="frame"``) or writer GUID (``"guid"``) of the first judged sample with
    that topic and time, found when a report asks for it (once per failing check)."""

    def __init__(self, store: _Store, attr: str) -> None:
        self.store, self.attr = store, attr

    def get(self, key: tuple[Any, Any]) -> Any:
        i = self.store.first(*key)
        return None if i is None else getattr(self.store.src[i], "frame" if self.attr == "frame" else "writer")


class View:
    """A sequence of samples of a :class:`_Store` (indices ``idx``, each with its writer role:
    ``harness``) that the checks read as the list of ``Sample`` they get live: ``len``, indexing,
    slices, iteration (each element a :class:`LazySample`, made when read). It is a
    ``conformance.checks.observation.BulkSamples``: it answers each of that protocol's questions
    as the check's loop over the samples would, from the columns (a question a view cannot answer
    exactly falls back to that loop)."""

    __slots__ = ("store", "idx", "harness", "_memo")

    def __init__(self, store: _Store, idx: Any, harness: Any) -> None:
        self.store, self.idx, self.harness = store, idx, harness
        self._memo: dict[Any, Any] = {}  # answers asked again (a view never changes)

    def __len__(self) -> int:
        return len(self.idx)

    def __getitem__(self, k: Any) -> Any:
        if isinstance(k, slice):
            return View(self.store, self.idx[k], self.harness[k])
        return self.store.sample(int(self.idx[k]), bool(self.harness[k]))

    def __iter__(self) -> Any:
        sample = self.store.sample
        for i, h in zip(self.idx.tolist(), self.harness.tolist()):
            yield sample(i, h)

    def _where(self, mask: Any) -> View:
        return View(self.store, self.idx[mask], self.harness[mask])

    def _codes(self, keep: Any) -> list[int]:
        return [c for c, t in enumerate(self.store.topics) if keep(t)]

    def select(self, writer: str, topic_prefix: str = "") -> View:
        """The samples of ``writer`` (``iut``/``harness``) on topics starting with ``topic_prefix``."""
        import numpy as np

        if ("select", writer, topic_prefix) in self._memo:
            return self._memo["select", writer, topic_prefix]
        mask = self.harness if writer == "harness" else ~self.harness
        if writer not in ("iut", "harness"):
            mask = np.zeros(len(self.idx), bool)
        if topic_prefix:
            mask = mask & np.isin(self.store.topic[self.idx], self._codes(lambda t: t.startswith(topic_prefix)))
        got = self._memo["select", writer, topic_prefix] = self._where(mask)
        return got

    def by_topic(self, keep: Any) -> View:
        """The samples whose topic ``keep(topic)`` is true for."""
        import numpy as np

        codes = tuple(self._codes(keep))
        if ("by_topic", codes) not in self._memo:
            self._memo["by_topic", codes] = self._where(np.isin(self.store.topic[self.idx], codes))
        return self._memo["by_topic", codes]

    def topic_groups(self) -> dict[str, View]:
        """The samples by topic, the topics in the order they first appear."""
        import numpy as np

        codes = self.store.topic[self.idx]
        uniq, first = np.unique(codes, return_index=True)
        return {self.store.topics[int(c)]: self._where(codes == c) for _, c in sorted(zip(first.tolist(), uniq))}

    def times(self) -> Any:
        """The samples' times (float64)."""
        return self.store.t[self.idx]

    def flagged(self, bit: int) -> list[int]:
        """The indices of the samples whose screen flags have ``bit``."""
        import numpy as np

        return np.flatnonzero(self.store.flags[self.idx] & bit).tolist()

    def q_columns(self, kind: str) -> tuple[Any, Any]:
        """(common, q): which samples are ``kind`` in the common layout, and their q (float64,
        (samples, ``HAND.motors``), the values the decoded message holds; meaningless where not
        common)."""
        import numpy as np

        if ("q", kind) not in self._memo:
            is_kind = np.array([k == kind for k in self.store.kinds], dtype=bool)
            codes = self.store.topic[self.idx]
            got = (self.store.common[self.idx] & is_kind[codes] if len(is_kind) else np.zeros(len(self.idx), bool),
                   self.store.q[self.idx].astype(np.float64))
            for a in got:
                a.flags.writeable = False  # shared by the checks that ask
            self._memo["q", kind] = got
        return self._memo["q", kind]

    def readings(self, a: int, b: int) -> tuple[int, int] | None:
        """(all, no-value): the pressure readings the samples ``a:b`` carry and how many of them are
        the no-value marker, or None when one is not a common HandState_."""
        r = self.store.readings[self.idx[a:b]]
        if (r < 0).any():
            return None
        return int(r.sum()), int(self.store.no_value[self.idx[a:b]].sum())


def _observation(plan_name: str, side: str, window: tuple[float, float], samples: list[Any], announced: list[Any],
                 screened: bool = False):
    from conformance.capture.screens import screen
    from conformance.checks.observation import Observation, plan_for

    return Observation(plan_for(plan_name, side), window, samples, [], announced,
                       screen=screen if screened else None)


def _declared(gaps: list[Any]) -> tuple[list[tuple[int, int]], set[int]]:
    """The sequence numbers GAPs declared irrelevant: merged [lo, hi) ranges, and single numbers."""
    ranges = sorted((g.start, g.base) for g in gaps if g.base > g.start)
    merged: list[tuple[int, int]] = []
    for lo, hi in ranges:
        if merged and lo <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], hi))
        else:
            merged.append((lo, hi))
    singles = {x for g in gaps for x in g.bits if not any(lo <= x < hi for lo, hi in merged)}
    return merged, singles


def _missing(a: int, b: int, merged: list[tuple[int, int]], singles: set[int]) -> tuple[int, int | None]:
    """(how many, the first) of the sequence numbers strictly between a and b that no GAP covers."""
    count = b - a - 1
    count -= sum(max(0, min(hi, b) - max(lo, a + 1)) for lo, hi in merged)
    count -= sum(1 for x in singles if a < x < b)
    if count <= 0:
        return 0, None
    x = a + 1
    while True:  # bounded: each step passes one merged range or one single
        r = next(((lo, hi) for lo, hi in merged if lo <= x < hi), None)
        if r is not None:
            x = r[1]
        elif x in singles:
            x += 1
        else:
            return count, x


def _stats(st: WriterStats, got: list[RtpsSample], gaps: list[Any]) -> None:
    st.samples = len(got)
    st.first_frame, st.last_frame = got[0].frame, got[-1].frame
    st.fragmented = sum(s.fragments > 1 for s in got)
    ts = [s.t for s in got]
    if len(ts) >= 2 and ts[-1] > ts[0]:
        st.rate_hz = round((len(ts) - 1) / (ts[-1] - ts[0]), 3)
        d = [b - a for a, b in zip(ts, ts[1:])]
        st.jitter_ms = round(statistics.pstdev(d) * 1e3, 3)
        st.max_gap_ms = round(max(d) * 1e3, 3)
    merged, singles = _declared(gaps)
    order = sorted((s.sn, s.frame) for s in got)
    for (a, fa), (b, _) in zip(order, order[1:]):
        if b - a > 1:
            count, first = _missing(a, b, merged, singles)
            if count:
                st.sn_gaps += count
                st.sn_gap_runs.append((fa, first, count))


def _stats_columns(st: WriterStats, got: list[RtpsSample], gaps: list[Any]) -> Any:
    """:func:`_stats` with numpy (the lazy path), to the same figures; returns the samples' times
    (float64). The jitter is ``statistics.pstdev``'s (exact, then correctly rounded) wherever a
    float64 estimate cannot tell which way its rounding to 3 decimals goes."""
    import numpy as np

    n = len(got)
    ts = np.fromiter(map(attrgetter("t"), got), dtype=np.float64, count=n)
    st.samples = n
    st.first_frame, st.last_frame = got[0].frame, got[-1].frame
    st.fragmented = int(np.count_nonzero(np.fromiter(map(attrgetter("fragments"), got), dtype=np.int64, count=n) > 1))
    if n >= 2 and ts[-1] > ts[0]:
        st.rate_hz = round((n - 1) / (float(ts[-1]) - float(ts[0])), 3)
        d = np.diff(ts)
        st.jitter_ms = _jitter_ms(d)
        st.max_gap_ms = round(float(d.max()) * 1e3, 3)
    merged, singles = _declared(gaps)
    sns = np.fromiter(map(attrgetter("sn"), got), dtype=np.int64, count=n)
    frames = np.fromiter(map(attrgetter("frame"), got), dtype=np.int64, count=n)
    order = np.lexsort((frames, sns))  # sorted((sn, frame) ...)
    sns, frames = sns[order], frames[order]
    for k in np.flatnonzero(np.diff(sns) > 1).tolist():
        count, first = _missing(int(sns[k]), int(sns[k + 1]), merged, singles)
        if count:
            st.sn_gaps += count
            st.sn_gap_runs.append((int(frames[k]), first, count))
    return ts


def _jitter_ms(d: Any) -> float:
    """``round(statistics.pstdev(d) * 1e3, 3)`` of the intervals ``d`` (float64): the two-pass
    float64 standard deviation, when every value within its error bound rounds the same (the
    rounding is monotonic, so the exact value's does too); else ``statistics.pstdev`` itself."""
    import math

    import numpy as np

    mean = float(d.mean())
    s = float(np.sqrt(np.mean((d - mean) ** 2)))
    # the error of the two-pass variance is at most about n*eps relative plus (n*eps*mean)^2
    # absolute (Chan, Golub, LeVeque 1983); a margin of 1000 on both
    n, eps = len(d), np.finfo(np.float64).eps
    err = 1000 * (n * eps * s + n * eps * abs(mean))
    lo, hi = round(max(0.0, s - err) * 1e3, 3), round((s + err) * 1e3, 3)
    if lo == hi and math.isfinite(s):
        return lo
    return round(statistics.pstdev(d.tolist()) * 1e3, 3)


def _judge(report: PcapReport, ids: tuple[str, ...], obs: Any, side: str, params: dict[str, Any],
           frames: Any, sample_writer: Any, rate_obs: Any = None, unsent: str | None = None) -> None:
    """``ids`` on ``obs`` into ``report``; ``unsent``: why DDS sent none of the samples the checks
    other than TYPE-00x judge (:func:`_unsent`), which are then skipped with it."""
    from conformance.checks.base import CheckContext
    from conformance.checks.registry import observation_impl
    from conformance.codec.scaling import load_profile

    ctx = CheckContext(profile=load_profile("dex3"), side=side, params=params)
    mismatch = None
    for cid in ids:
        if mismatch is not None:  # live, discovery stops the observation: every check of it is a type mismatch
            report.checks.append(CheckOutcome(cid, side, "type-mismatch", f"as {mismatch.check}: the types of this "
                                              "observation's endpoints mismatch (not judged on samples)",
                                              mismatch.diagnosis, mismatch.frame, mismatch.topic, mismatch.writer))
            continue
        if unsent and not cid.startswith("TYPE-"):
            report.checks.append(CheckOutcome(cid, side, "skipped", f"{unsent}, so {cid} cannot be judged"))
            continue
        if cid == "STATE-005":
            why = _timeout_unjudgeable(obs, params)
            if why:
                report.checks.append(CheckOutcome(cid, side, "skipped", why))
                continue
        if cid.startswith("TYPE-") and not obs.announced:
            report.checks.append(CheckOutcome(cid, side, "skipped", "no SEDP announcement of these writers in the "
                                              "capture: their types cannot be judged"))
            continue
        use = rate_obs if (cid == "STATE-006" and rate_obs is not None) else obs
        v = observation_impl(cid)(use, ctx)
        if cid == "STATE-005" and v.verdict == "failed":
            why = _timeout_cut_short(obs, params)
            if why:
                report.checks.append(CheckOutcome(cid, side, "skipped", why))
                continue
        ev = v.evidence if isinstance(v.evidence, dict) else {}
        key = (ev.get("topic"), ev.get("t"))
        out = CheckOutcome(cid, side, v.verdict, v.detail, v.diagnosis, frames.get(key), ev.get("topic"),
                           sample_writer.get(key), v.measurements)
        if out.failing and out.frame is None and cid.startswith("TYPE-"):
            eps = ev.get("endpoints") or []
            if eps:  # the frame of the SEDP announcement of the first mismatching endpoint
                e = eps[0]
                out.topic = e.get("topic")
                row = next((r for r in report.endpoints if (r["topic"], r["kind"], r["minimal"], r["complete"]) ==
                            (e.get("topic"), e.get("endpoint"), e.get("minimal"), e.get("complete"))), None)
                if row is not None:
                    out.frame, out.writer = row["frame"], row["endpoint"]
        report.checks.append(out)
        if cid.startswith("TYPE-") and v.verdict == "type-mismatch":
            mismatch = out


def _timeout_unjudgeable(obs: Any, params: dict[str, Any]) -> str | None:
    """Why STATE-005 cannot be judged on this capture before it runs (None: it can)."""
    from conformance.codec.mode import RisMode

    sent = obs.sent()
    if not sent:
        return "no command on the hand's command topic in the capture"
    modes = [m.get("mode", 0) for m in sent[-1].msg.get("motor_cmd", [])]
    if not modes or not all(RisMode.from_byte(int(x) & 0xFF).timeout for x in modes):
        return "the last command does not set the timeout bit: no timeout is due"
    return None


def _timeout_cut_short(obs: Any, params: dict[str, Any]) -> str | None:
    """A STATE-005 failure that is only the capture ending: no timed-out state after the last
    command, and fewer seconds of states after it than the timeout and its tolerance."""
    from conformance.checks.roles.hand import _latest, _states, first_timed_out, seen_after

    timing = params.get("timing", {})
    limit, tol = float(timing.get("timeout_s", 1.0)), float(timing.get("timeout_tolerance_s", 0.25))
    t_last = _latest(obs.sent())
    states = _states(obs)
    if first_timed_out(obs, states, lambda t: t > t_last) is not None:
        return None
    span = seen_after(states, t_last)
    if span > limit + tol:
        return None
    return (f"the capture holds {span:.2f} s of states after the last command, not the {limit + tol:g} s the "
            "timeout needs (it ends too early to tell)")


def render_text(report: PcapReport, max_problems: int = 50) -> str:
    """The human-readable report (``capture validate`` without ``--json``)."""
    c = report.counts
    out = [f"capture {report.path}: {c.get('frames', 0)} frames ({', '.join(report.link_types) or '?'}), "
           f"{c.get('rtps_messages', 0)} RTPS messages, {c.get('samples_HandCmd_', 0)} HandCmd_ and "
           f"{c.get('samples_HandState_', 0)} HandState_ samples"]
    dex3 = [e for e in report.endpoints if e.get("status")]
    if dex3:
        out.append("endpoints (SEDP):")
        for e in dex3:
            who = " (this harness)" if e["harness"] else ""
            out.append(f"  frame {e['frame']}: {e['kind']} {e['endpoint']} on {e['topic']}: {e['status']}{who}")
    if report.writers:
        out.append("writers:")
        for w in report.writers:
            who = " (this harness)" if w.harness else ""
            gaps = f", {w.sn_gaps} sn missing" if w.sn_gaps else ""
            frag = f", {w.fragmented} fragmented" if w.fragmented else ""
            out.append(f"  {w.guid} on {w.topic or '?'}{who}: {w.samples} samples, {w.rate_hz:g} Hz, jitter "
                       f"{w.jitter_ms:g} ms, max gap {w.max_gap_ms:g} ms{gaps}{frag} (frames {w.first_frame}.."
                       f"{w.last_frame})")
    if report.checks:
        out.append("checks:")
        for ch in report.checks:
            where = f" [frame {ch.frame}]" if ch.frame is not None else ""
            out.append(f"  {ch.check:<10} {ch.side:<5} {ch.verdict:<13} {ch.detail}{where}")
            if ch.failing and ch.diagnosis and not ch.detail.startswith("as TYPE-"):
                out.append(f"  {'':<10} {'':<5} {'':<13} diagnosis: {ch.diagnosis}")
    for p in report.problems[:max_problems]:
        out.append(f"PROBLEM {p}")
    if len(report.problems) > max_problems:
        out.append(f"... and {len(report.problems) - max_problems} more problems")
    for n in report.notes[:10]:
        out.append(f"note    {n}")
    fails = report.failures
    if fails:
        f = fails[0]
        where = f" (open frame {f.frame} in Wireshark: frame.number == {f.frame})" if f.frame is not None else ""
        out.append(f"FAIL: {len(fails)} failing checks, {len(report.problems)} problems; first: {f.check}{where}")
    elif report.problems:
        out.append(f"FAIL: {len(report.problems)} problems")
    else:
        out.append(f"OK: {sum(1 for ch in report.checks if ch.verdict == 'passed')} checks passed, "
                   f"{len(report.notes)} notes")
    return "\n".join(out)
