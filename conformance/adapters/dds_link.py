"""One Cyclone DDS participant moving Dex3 samples as raw CDR bytes, with timestamps and capture.

Why raw bytes: cyclonedds-python quiets signalling NaNs in ``write``/``take`` and decodes leniently
(docs/dds-notes.md). Writing the reference codec's bytes with ``ddspy_write`` and taking undecoded
bytes with ``ddspy_take`` keeps every bit, lets the harness send malformed samples, and keeps the
receive path cheap (decoding happens later, off the hot path).

QoS (both directions): RELIABLE, VOLATILE. Readers keep the last 4096 samples (KEEP_LAST 4096: at
2 x 1 kHz that is two seconds of slack for the receiving thread, yet a stalled harness can never
block a real-time writer, as KEEP_ALL would); writers keep the last 64 (64 ms of retransmission
window at 1 kHz, and a writer never blocks its caller). VOLATILE because a late-joining hand must
never act on a stale command; so the adapter waits for a match before it sends. These QoS match
Cyclone's defaults on the other side (reliable writers, best-effort or reliable readers); a
best-effort writer on the IUT side does not match a reliable reader, which discovery reports
(``matched`` stays empty while the endpoint is announced).

Callers may rely on:
- every sample received on a reader, of either layout, is seen exactly once: passed to the
  ``on_rx`` callbacks (in the receiving thread) and, while recording, appended to the recording;
  each written sample is recorded as well (direction ``tx``); both go to the capture if one is set
  (channel ``dds:<topic>``, ``hex`` = the CDR bytes with their 4-byte header, plus ``layout``);
- ``t_ns`` is ``time.monotonic_ns()`` just before the write call (tx) or when the batch was taken
  (rx); the receiving thread wakes within 1 ms of a sample's arrival (when it is scheduled);
- ``source_ns`` is the sample's DDS source timestamp (wall clock): the writer's for rx, and for tx
  the one this link wrote the sample with (``t_ns`` on the wall clock, so the two are one instant);
  :class:`SourceClock` turns source timestamps into times on the monotonic clock, so a timing is
  measured between writes, whenever the harness got round to taking them;
- :meth:`close` is idempotent and bounded; it stops the thread and deletes the participant.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from cyclonedds._clayer import ddspy_take, ddspy_write_ts
from cyclonedds.core import (
    GuardCondition,
    InstanceState,
    Policy,
    Qos,
    ReadCondition,
    SampleState,
    ViewState,
    WaitSet,
)
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from conformance.adapters.capture import CaptureWriter
from conformance.adapters.dds_domain import DomainLease, acquire_domain
from conformance.idl import legacy
from conformance.idl.discovery import Announcements
from conformance.idl.types import HandCmd_, HandState_

Kind = Literal["HandCmd_", "HandState_"]
Layout = Literal["current", "legacy"]
READER_DEPTH = 4096
WRITER_DEPTH = 64
_BLOCK_NS = 1_000_000_000
_TAKE_BATCH = 256
_MASK = SampleState.Any | ViewState.Any | InstanceState.Any
_WAIT_NS = 100_000_000

CLASSES: dict[tuple[Kind, Layout], type] = {
    ("HandCmd_", "current"): HandCmd_,
    ("HandState_", "current"): HandState_,
    ("HandCmd_", "legacy"): legacy.LegacyHandCmd_,
    ("HandState_", "legacy"): legacy.LegacyHandState_,
}


def reader_qos(depth: int = READER_DEPTH) -> Qos:
    return Qos(Policy.Reliability.Reliable(_BLOCK_NS), Policy.Durability.Volatile, Policy.History.KeepLast(depth))


def legacy_state_reader_qos(depth: int = READER_DEPTH) -> Qos:
    """A legacy-layout HandState_ reader's QoS: :func:`reader_qos` that matches only writers
    announcing type information (the legacy identifiers). Matched by type name alone to a hand that
    announces none (Fast DDS types without type objects, ``idlc -t``), it would be handed every
    current-layout state, fail to deserialize each and log one Cyclone line per sample
    ("deserialization ... failed (for reasons unknown)"), thousands in a hand run. The price: a
    name-only hand on the legacy layout is no longer recognised by its samples (docs/dds.md). A
    legacy HandCmd_ reader keeps matching by name: it decodes a current HandCmd_ (the reserve words
    are trailing bytes to it), so it floods nothing. Cyclone's defaults otherwise."""
    return Qos(Policy.Reliability.Reliable(_BLOCK_NS), Policy.Durability.Volatile, Policy.History.KeepLast(depth),
               Policy.TypeConsistency.AllowTypeCoercion(ignore_member_names=False, force_type_validation=True))


def writer_qos(depth: int = WRITER_DEPTH) -> Qos:
    return Qos(Policy.Reliability.Reliable(_BLOCK_NS), Policy.Durability.Volatile, Policy.History.KeepLast(depth))


@dataclass(frozen=True)
class DdsSample:
    """One sample as it crossed the wire. ``cdr`` includes the 4-byte encapsulation header."""

    t_ns: int
    direction: Literal["tx", "rx"]
    topic: str
    kind: Kind
    layout: Layout
    cdr: bytes
    source_ns: int | None = None  # the writer's source timestamp (wall clock), rx only
    writer: int | None = None  # instance handle of the remote writer, rx only

    def decode(self) -> Any:
        """The message, by the strict reference codec (``CdrError`` for malformed bytes)."""
        from conformance.idl import cdr

        return cdr.decode(CLASSES[(self.kind, self.layout)], self.cdr)

    def to_json(self) -> dict[str, Any]:
        """The JSON mapping of docs/iut-protocol.md (current layout only; ``CdrError`` if malformed,
        ``ValueError`` for a legacy sample, which has no JSON mapping)."""
        if self.layout != "current":
            raise ValueError("legacy-layout samples have no JSON mapping")
        from conformance.idl import jsonmap

        msg = self.decode()
        return jsonmap.hand_cmd_to_json(msg) if self.kind == "HandCmd_" else jsonmap.hand_state_to_json(msg)


def wall_offset_ns() -> int:
    """Wall clock minus monotonic clock, ns (the closest of a few readings)."""
    best: tuple[int, int] | None = None
    for _ in range(5):
        a = time.monotonic_ns()
        w = time.time_ns()
        b = time.monotonic_ns()
        if best is None or b - a < best[0]:
            best = (b - a, w - (a + b) // 2)
    assert best is not None
    return best[1]


class SourceClock:
    """Source timestamps as times on the harness's monotonic clock, per writer.

    A writer's wall clock may be another host's, offset from ours: each writer's offset is the
    smallest reception-minus-source difference of its samples seen so far (a sample taken at once,
    with the transport's latency, which on loopback is well under a millisecond), so a source time
    maps to ``source_ns - offset`` and a sample taken late shows its lateness as
    ``t_ns - mono(sample)``. A sample without a usable source timestamp (none, or a writer whose
    differences spread over more than ``SPREAD_NS``: a clock that jumps) maps to its ``t_ns``."""

    SPREAD_NS = 5_000_000_000

    def __init__(self) -> None:
        self._low: dict[tuple[str, int | None], int] = {}
        self._high: dict[tuple[str, int | None], int] = {}

    def see(self, s: DdsSample) -> None:
        if not s.source_ns:
            return
        key, d = (s.direction, s.writer), s.t_ns - s.source_ns
        self._low[key] = min(self._low.get(key, d), d)
        self._high[key] = max(self._high.get(key, d), d)

    def mono_ns(self, s: DdsSample) -> int:
        """``s``'s source time on the monotonic clock (``see`` it first), never after ``t_ns``."""
        key = (s.direction, s.writer)
        low = self._low.get(key)
        if not s.source_ns or low is None or self._high[key] - low > self.SPREAD_NS:
            return s.t_ns
        return min(s.t_ns, s.source_ns + low)


@dataclass(frozen=True)
class MatchedEndpoint:
    """A remote endpoint Cyclone matched with one of ours (so its type and QoS are compatible)."""

    topic: str
    kind: Literal["writer", "reader"]
    participant_key: uuid.UUID
    type_name: str
    layout: Layout  # the layout of OUR endpoint it matched


class DdsLink:
    """A participant on ``domain_id`` configured by ``xml``; add endpoints, then :meth:`start`."""

    def __init__(self, domain_id: int, xml: str, *, capture: CaptureWriter | None = None,
                 sandbox: Any = None) -> None:
        self.domain_id = domain_id
        self._lease: DomainLease | None = acquire_domain(domain_id, xml, sandbox)
        try:
            make = lambda: DomainParticipant(domain_id)  # noqa: E731
            self.participant = sandbox.run(make) if sandbox is not None else make()
        except Exception:
            self._lease.release()
            raise
        self.guid: uuid.UUID = self.participant.guid
        # created with the participant, before any peer is launched: every endpoint a peer
        # announces is remembered, even one gone before the harness got round to asking
        self._announcements = Announcements(self.participant)
        self._capture = capture
        self._topics: dict[tuple[str, type], Topic] = {}
        self._readers: list[tuple[DataReader, str, Kind, Layout]] = []
        self._writers: dict[str, tuple[DataWriter, Kind]] = {}
        self._legacy_writers: dict[str, tuple[DataWriter, Kind]] = {}
        self._callbacks: list[Callable[[DdsSample], None]] = []
        self._recording: list[DdsSample] | None = None
        self.recording_started_s: float | None = None  # time.monotonic() when the recording began
        self._rec_lock = threading.Lock()
        self._waitset = WaitSet(self.participant)
        self._guard = GuardCondition(self.participant)
        self._waitset.attach(self._guard)
        self._stop = False
        self._thread: threading.Thread | None = None
        self.rx_count = 0
        self.legacy_rx = 0  # samples received with the legacy layout
        self.wall_offset_ns = wall_offset_ns()
        self.errors: list[str] = []

    # -- endpoints ---------------------------------------------------------------------------
    def _topic(self, name: str, cls: type) -> Topic:
        key = (name, cls)
        if key not in self._topics:
            self._topics[key] = Topic(self.participant, name, cls)
        return self._topics[key]

    def add_reader(self, topic: str, kind: Kind, layout: Layout = "current", depth: int = READER_DEPTH) -> None:
        """A reader of ``kind`` in ``layout`` on ``topic`` (before :meth:`start`)."""
        if self._thread is not None:
            raise RuntimeError("add readers before start()")
        qos = legacy_state_reader_qos(depth) if (kind, layout) == ("HandState_", "legacy") else reader_qos(depth)
        reader = DataReader(self.participant, self._topic(topic, CLASSES[(kind, layout)]), qos=qos)
        self._waitset.attach(ReadCondition(reader, _MASK))
        self._readers.append((reader, topic, kind, layout))

    def add_writer(self, topic: str, kind: Kind, depth: int = WRITER_DEPTH, layout: Layout = "current") -> None:
        """A writer of ``kind`` in ``layout`` on ``topic`` (at most one of each layout per topic).
        A legacy writer matches only legacy-layout readers (Cyclone matches type identifiers:
        docs/dds-notes.md), so a current-layout reader never sees its samples."""
        writers = self._writers if layout == "current" else self._legacy_writers
        if topic in writers:
            raise ValueError(f"a {layout} writer on {topic} exists already")
        writers[topic] = (DataWriter(self.participant, self._topic(topic, CLASSES[(kind, layout)]),
                                     qos=writer_qos(depth)), kind)

    def writer_matches(self, topic: str, layout: Layout = "current") -> int:
        """How many readers (of other participants too) the ``layout`` writer on ``topic`` matches now."""
        writers = self._writers if layout == "current" else self._legacy_writers
        return len(writers[topic][0].get_matched_subscriptions())

    @property
    def writer_topics(self) -> list[str]:
        return list(self._writers)

    @property
    def reader_topics(self) -> list[str]:
        return list(dict.fromkeys(t for _, t, _, _ in self._readers))

    def on_rx(self, callback: Callable[[DdsSample], None]) -> None:
        """Call ``callback(sample)`` in the receiving thread for every received sample."""
        self._callbacks.append(callback)

    # -- traffic -----------------------------------------------------------------------------
    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._receive, name=f"dds-rx-{self.domain_id}", daemon=True)
            self._thread.start()

    def write(self, topic: str, raw: bytes, layout: Layout = "current") -> DdsSample:
        """Write serialized bytes as they are on ``topic`` with the ``layout`` writer; RuntimeError
        if Cyclone refuses them (cyclonedds-python checks them against the writer's type first:
        ``dds_stream_normalize``; a refusal is DDS_RETCODE_BAD_PARAMETER, -3)."""
        writer, kind = (self._writers if layout == "current" else self._legacy_writers)[topic]
        t = time.monotonic_ns()
        source = t + self.wall_offset_ns  # the source timestamp is the instant t_ns records
        rc = ddspy_write_ts(writer._ref, raw, source)
        if rc is not None and rc < 0:
            raise RuntimeError(f"dds write on {topic} failed: {rc}")
        sample = DdsSample(t, "tx", topic, kind, layout, bytes(raw), source)
        self._record(sample)
        return sample

    def _record(self, sample: DdsSample) -> None:
        if self._recording is not None:
            with self._rec_lock:
                if self._recording is not None:
                    self._recording.append(sample)
        if self._capture is not None:
            extra = {"layout": sample.layout} if sample.layout != "current" else {}
            self._capture.bytes(sample.direction, f"dds:{sample.topic}", sample.cdr, **extra)

    def _receive(self) -> None:
        while not self._stop:
            try:
                self._waitset.wait(_WAIT_NS)
            except Exception as exc:  # noqa: BLE001 - a deleted waitset at close, or worse: stop, say so
                if not self._stop:
                    self.errors.append(f"waitset: {exc}")
                return
            if self._stop:
                return
            for reader, topic, kind, layout in self._readers:
                while True:
                    got = ddspy_take(reader._ref, _MASK, _TAKE_BATCH)
                    if isinstance(got, int) or not got:
                        break
                    t = time.monotonic_ns()
                    for raw, info in got:
                        if not info.valid_data:
                            continue  # a writer left or disposed: no data
                        self.rx_count += 1
                        if layout == "legacy":
                            self.legacy_rx += 1
                        s = DdsSample(t, "rx", topic, kind, layout, bytes(raw), info.source_timestamp,
                                      info.publication_handle)
                        self._record(s)
                        for cb in self._callbacks:
                            try:
                                cb(s)
                            except Exception as exc:  # noqa: BLE001 - a callback must not kill the receiver
                                self.errors.append(f"callback: {type(exc).__name__}: {exc}")
                    if len(got) < _TAKE_BATCH:
                        break

    def start_recording(self) -> list[DdsSample]:
        """From now on, append every sample sent or received to a new recording; returns what a
        recording already running held (it ends here, atomically: no sample falls between)."""
        with self._rec_lock:
            before, self._recording = self._recording or [], []
            self.recording_started_s = time.monotonic()
        return before

    def recorded_rx(self) -> int:
        """How many received samples of the reference layout the recording holds so far."""
        with self._rec_lock:
            rec = self._recording or []
            return sum(1 for s in rec if s.direction == "rx" and s.layout == "current")

    def recorded(self) -> list[DdsSample]:
        """A copy of the samples recorded so far (empty when not recording)."""
        with self._rec_lock:
            return list(self._recording or [])

    def stop_recording(self) -> list[DdsSample]:
        """The samples recorded since :meth:`start_recording`, in the order they were seen."""
        with self._rec_lock:
            out, self._recording = self._recording or [], None
        return out

    # -- discovery ---------------------------------------------------------------------------
    def matched(self) -> list[MatchedEndpoint]:
        """Remote endpoints currently matched with our readers and writers."""
        out: list[MatchedEndpoint] = []
        for reader, topic, _, layout in self._readers:
            for h in reader.get_matched_publications():
                ep = reader.get_matched_publication_data(h)
                if ep is not None and ep.participant_key != self.guid:
                    out.append(MatchedEndpoint(topic, "writer", ep.participant_key, ep.type_name, layout))
        for topic, (writer, _) in self._writers.items():
            for h in writer.get_matched_subscriptions():
                ep = writer.get_matched_subscription_data(h)
                if ep is not None and ep.participant_key != self.guid:
                    out.append(MatchedEndpoint(topic, "reader", ep.participant_key, ep.type_name, "current"))
        return out

    def announced(self, *, every_topic: bool = False, include_gone: bool = False) -> list[Any]:
        """Remote endpoints discovery knows on this link's topics (``discovery.AnnouncedType``);
        ``every_topic``: on any topic; ``include_gone``: also those that left since the link was
        created."""
        topics = set(self.reader_topics) | set(self._writers)
        found = self._announcements.snapshot(exclude_participant=self.guid, include_gone=include_gone)
        return found if every_topic else [a for a in found if a.topic_name in topics]

    def reached(self) -> bool:
        """Whether a remote peer ever announced an endpoint on this link's topics or sent it a
        sample: what DDS itself saw, however late the caller asks (a peer may have come, run and
        gone while the harness was starved of CPU)."""
        return self.rx_count > 0 or bool(self.announced(include_gone=True))

    # -- end ---------------------------------------------------------------------------------
    def close(self) -> None:
        """Idempotent: stop the receiving thread, delete the participant, release the domain."""
        if self._lease is None:
            return
        self._stop = True
        try:
            self._guard.set(True)
        except Exception:  # noqa: BLE001, S110 - already deleted: the thread stops on the flag alone
            pass
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._announcements.close()
        self.participant.__del__()  # dds_delete: the participant and all its endpoints, now
        lease, self._lease = self._lease, None
        lease.release()
