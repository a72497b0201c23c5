"""Offline checks of a capture (``dex3-conformance capture validate``). Pure: records in, report out.

Per channel family (the channel name up to its first ``:``):

- ``serial``: the rx chunks of each channel are fed, in order, to a fresh FrameReader, exactly as
  the adapter framed them live. Every discarded run (noise, bad CRC, truncated at the end) is a
  problem; so is a frame whose mode status is undefined (an unnamed but documented status, 6, is a
  note). tx chunks are framed too and counted; they are what the harness sent, so they are notes.
- ``shim``: tx requests and rx replies must pair up in order: each reply a JSON object with the
  id of the oldest unanswered request and a well-formed ``ok``/``result``/``error``, and ``hello``
  results well formed. A ``failure`` event (the adapter's own verdict, e.g. a timeout) is a
  problem and ends the requests in flight, as the restart did live; requests still unanswered at
  the end are problems, except the ``shutdown`` the adapter sends when closing.
- ``dds`` channels: every sample decodes strictly as the topic's type (``conformance.capture.dds``).
- other families: counted only.

Malformed lines, records out of time order and a missing header are problems everywhere.
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from conformance.capture.dds import DdsCheck
from conformance.capture.format import Record
from conformance.codec.mode import StatusClass
from conformance.codec.reader import Discarded, Event, FrameEvent, FrameReader
from conformance.iut import IutError, IutProtocolError
from conformance.shim.protocol import hello_from_result, reply_outcome


@dataclass(frozen=True, slots=True)
class Problem:
    line: int  # line number in the capture file (0: the file as a whole)
    channel: str
    message: str

    def __str__(self) -> str:
        return f"line {self.line} [{self.channel}]: {self.message}"


@dataclass
class CaptureReport:
    """Counts (``counts[name]``), problems (make the capture fail) and notes (informational)."""

    header: dict[str, Any] = field(default_factory=dict)
    counts: Counter[str] = field(default_factory=Counter)
    problems: list[Problem] = field(default_factory=list)
    notes: list[Problem] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def problem(self, line: int, channel: str, message: str) -> None:
        self.problems.append(Problem(line, channel, message))

    def note(self, line: int, channel: str, message: str) -> None:
        self.notes.append(Problem(line, channel, message))

    def to_json(self) -> dict[str, Any]:
        return {"ok": self.ok, "counts": dict(sorted(self.counts.items())),
                "problems": [_p(p) for p in self.problems],
                "notes": [_p(p) for p in self.notes]}


def _p(p: Problem) -> dict[str, Any]:
    return {"line": p.line, "channel": p.channel, "message": p.message}


class StreamCheck(Protocol):
    def feed(self, rec: Record, report: CaptureReport) -> None: ...
    def finish(self, report: CaptureReport) -> None: ...


class SerialCheck:
    """Re-frames one serial channel's rx (problems) and tx (notes) byte streams."""

    def __init__(self, channel: str) -> None:
        self.channel = channel
        self.readers = {"rx": FrameReader(), "tx": FrameReader()}
        self.last_line = {"rx": 0, "tx": 0}

    def feed(self, rec: Record, report: CaptureReport) -> None:
        if rec.dir == "event":
            return
        data = rec.data
        if data is None:
            report.problem(rec.line, rec.ch, "serial record without 'hex' bytes")
            return
        report.counts[f"serial_{rec.dir}_bytes"] += len(data)
        self.last_line[rec.dir] = rec.line
        self._events(rec.dir, self.readers[rec.dir].feed(data), rec.line, report)

    def finish(self, report: CaptureReport) -> None:
        for direction, reader in self.readers.items():
            self._events(direction, reader.close(), self.last_line[direction], report)

    def _events(self, direction: str, events: list[Event], line: int, report: CaptureReport) -> None:
        say = report.problem if direction == "rx" else report.note
        for ev in events:
            if isinstance(ev, FrameEvent):
                report.counts[f"serial_{direction}_frames"] += 1
                cls = ev.frame.mode.status_class
                if cls is StatusClass.UNDEFINED:
                    say(line, self.channel, f"{direction} frame at offset {ev.offset}: mode 0x{ev.frame.mode.byte:02x} "
                                            f"has undefined status {ev.frame.mode.status}")
                elif cls is StatusClass.KNOWN_UNNAMED:
                    report.note(line, self.channel, f"{direction} frame at offset {ev.offset}: mode status "
                                                    f"{ev.frame.mode.status} is listed by the seed but unnamed")
            elif isinstance(ev, Discarded):
                report.counts[f"serial_{direction}_discarded_{ev.reason}_bytes"] += len(ev.data)
                preview = ev.data[:24].hex() + ("..." if len(ev.data) > 24 else "")
                say(line, self.channel, f"{direction}: {len(ev.data)} bytes discarded ({ev.reason}) at offset "
                                        f"{ev.offset}: {preview}")


class ShimCheck:
    """Pairs one shim channel's requests and replies in order."""

    def __init__(self, channel: str) -> None:
        self.channel = channel
        self.pending: deque[tuple[int, dict[str, Any]]] = deque()  # (line, request)

    def feed(self, rec: Record, report: CaptureReport) -> None:
        if rec.dir == "event":
            report.counts[f"shim_event_{rec.event}"] += 1
            if rec.event == "failure":
                report.problem(rec.line, rec.ch, f"{rec.raw.get('verdict', 'failure')}: {rec.raw.get('message', '')}")
                self.pending.clear()  # the adapter killed the shim: those requests died with it
            elif rec.event in ("restart", "start"):
                self.pending.clear()
            return
        obj = rec.obj
        if rec.dir == "tx":
            if not isinstance(obj, dict) or "id" not in obj or not isinstance(obj.get("op"), str):
                report.problem(rec.line, rec.ch, "request is not an object with 'id' and 'op'")
                return
            report.counts["shim_requests"] += 1
            self.pending.append((rec.line, obj))
            return
        report.counts["shim_replies"] += 1
        if not isinstance(obj, dict):
            report.problem(rec.line, rec.ch, f"reply is not a JSON object: {str(rec.text)[:120]!r}")
            return
        if not self.pending:
            report.problem(rec.line, rec.ch, f"reply with id {obj.get('id')!r} answers no request")
            return
        ids = [r.get("id") for _, r in self.pending]
        if obj.get("id") in ids[1:]:
            # Out of order: requests before the one answered are charged to this one problem.
            skipped = ids.index(obj.get("id"))
            report.problem(rec.line, rec.ch, f"reply id {obj.get('id')!r} where {ids[0]!r} was expected "
                                             f"({skipped} earlier requests left unanswered)")
            for _ in range(skipped + 1):
                self.pending.popleft()
            return
        _, req = self.pending.popleft()
        try:
            outcome = reply_outcome(obj, req["id"], req)
            if req["op"] == "hello" and isinstance(outcome, dict):
                hello_from_result(outcome, req)
        except IutProtocolError as exc:
            report.problem(rec.line, rec.ch, f"reply to {req['op']} (id {req['id']}): {exc}")
            return
        report.counts["shim_error_replies" if isinstance(outcome, IutError) else "shim_ok_replies"] += 1

    def finish(self, report: CaptureReport) -> None:
        for line, req in self.pending:
            if req.get("op") != "shutdown":
                report.problem(line, self.channel, f"request {req.get('op')} (id {req.get('id')}) was never answered")


# Channel family -> checker factory.
CHANNEL_CHECKS: dict[str, Callable[[str], StreamCheck]] = {
    "serial": SerialCheck,
    "shim": ShimCheck,
    "dds": DdsCheck,
}


def validate_capture(header: dict[str, Any], records: list[Record],
                     malformed: list[tuple[int, str]] | None = None) -> CaptureReport:
    """Run every check over one parsed capture (see the module docstring)."""
    report = CaptureReport(header=header)
    for line, reason in malformed or []:
        report.problem(line, "-", f"malformed record: {reason}")
    checks: dict[str, StreamCheck | None] = {}
    last_t = None
    for rec in records:
        report.counts["records"] += 1
        report.counts[f"{rec.dir}:{rec.ch}"] += 1
        if last_t is not None and rec.t < last_t:
            report.problem(rec.line, rec.ch, f"timestamp {rec.t} is earlier than the previous record's {last_t}")
        last_t = rec.t if last_t is None else max(last_t, rec.t)
        if rec.ch not in checks:
            factory = CHANNEL_CHECKS.get(rec.ch.partition(":")[0])
            checks[rec.ch] = factory(rec.ch) if factory else None
            if factory is None:
                report.note(rec.line, rec.ch, "no offline check for this channel yet: counted only")
        check = checks[rec.ch]
        if check is not None:
            check.feed(rec, report)
    for check in checks.values():
        if check is not None:
            check.finish(report)
    return report
