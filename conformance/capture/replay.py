"""``capture replay``: send a capture's tx traffic to an IUT again and compare its replies.

- Shim channels: every recorded request except ``hello`` and ``shutdown`` (the adapter sends
  those itself) is sent again, pipelined, with the same op and args. The recorded outcome of each
  (``ok`` + whole result, ``error`` + kind, or a transport failure's verdict) is compared with the
  new one. Error messages are not compared (docs/iut-protocol.md: they are for people).
  Requests the capture never saw answered (cut off by a restart) are skipped, and counted.
- Serial channels (the IUT must be a serial adapter): the capture is cut into turns, a turn being
  the tx chunks up to the next rx; each turn's bytes are written, and the frames and discarded
  runs read back are compared with what the turn's rx chunks frame to. Replay does not keep the
  recorded pacing: turns follow each other as fast as the IUT answers.
- DDS channels (the IUT must be a ``dds:`` adapter whose harness side writes the capture's tx
  topics, e.g. a capture of the harness as controller replayed to ``dds:role=hand,...``): every tx
  sample is written again, as recorded bytes, at its recorded offset from the first one; samples
  are received meanwhile and for a short tail. A stream of state samples depends on timing, so
  they are not compared one by one: a topic the capture saw samples on must receive samples
  again, every one of which must decode strictly as the current layout.
"""

from __future__ import annotations

import time
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Any

from conformance.capture.format import Record
from conformance.codec.reader import Discarded, FrameEvent, FrameReader
from conformance.iut import AnswersShimOps, IutError, IutProtocolError, Reply, cause_of
from conformance.shim.protocol import reply_outcome

Outcome = tuple[str, Any]  # ("ok", result) | ("error", kind) | ("failure", verdict)
_SKIP_OPS = ("hello", "shutdown")


@dataclass(frozen=True, slots=True)
class Difference:
    line: int  # the capture line of the request (shim) or of the turn's first tx chunk (serial)
    channel: str
    request: Any
    recorded: Any
    replayed: Any

    def __str__(self) -> str:
        return (f"line {self.line} [{self.channel}] {self.request}:\n"
                f"  recorded: {self.recorded}\n  replayed: {self.replayed}")


@dataclass
class ReplayReport:
    counts: Counter[str] = field(default_factory=Counter)
    differences: list[Difference] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.differences


def recorded_shim_requests(records: list[Record], channel: str) -> tuple[list[tuple[int, str, dict[str, Any], Outcome]], int]:
    """([(line, op, args, recorded outcome)], number of requests never answered in the capture).

    The adapter's ``failure`` events are authoritative: the request a failure names gets the
    failure's verdict, and requests in flight at that moment count as never answered (the adapter
    sent them again, as new records). A reply line that does not answer the oldest request is
    not attributed to anything; the failure event that follows it says what happened."""
    pending: deque[tuple[int, dict[str, Any]]] = deque()
    answered: list[tuple[int, str, dict[str, Any], Outcome]] = []
    by_id: dict[Any, int] = {}  # request id -> index in answered, for the current child
    lost = 0
    for rec in records:
        if rec.ch != channel:
            continue
        if rec.dir == "tx" and isinstance(rec.obj, dict):
            pending.append((rec.line, rec.obj))
        elif rec.dir == "rx" and pending:
            line, req = pending[0]
            obj = rec.obj
            if not isinstance(obj, dict) or obj.get("id") != req.get("id"):
                continue
            pending.popleft()
            try:
                out = reply_outcome(obj, None, req)
                outcome: Outcome = ("error", out.kind) if isinstance(out, IutError) else ("ok", out)
            except IutProtocolError:
                outcome = ("failure", "protocol-error")
            by_id[req.get("id")] = len(answered)
            answered.append((line, req.get("op", ""), req.get("args", {}), outcome))
        elif rec.dir == "event" and rec.event == "failure":
            failed_id = (rec.raw.get("last_request") or {}).get("id")
            verdict: Outcome = ("failure", rec.raw.get("verdict", "failure"))
            if failed_id in by_id:
                line, op, args, _ = answered[by_id[failed_id]]
                answered[by_id[failed_id]] = (line, op, args, verdict)
            else:
                for line, req in pending:
                    if req.get("id") == failed_id:
                        answered.append((line, req.get("op", ""), req.get("args", {}), verdict))
                        break
            lost += sum(1 for _, req in pending if req.get("id") != failed_id and req.get("op") not in _SKIP_OPS)
            pending.clear()
            by_id.clear()
    lost += sum(1 for _, req in pending if req.get("op") not in _SKIP_OPS)
    return [a for a in answered if a[1] not in _SKIP_OPS], lost


def _outcome(reply: Reply) -> Outcome:
    if reply.error is None:
        return ("ok", reply.result)
    if isinstance(reply.error, IutError):
        return ("error", reply.error.kind)
    return ("failure", cause_of(reply.error))


def replay_shim(records: list[Record], iut: AnswersShimOps, report: ReplayReport, channel: str = "shim") -> None:
    """Replay one shim channel into ``report`` (see the module docstring)."""
    items, lost = recorded_shim_requests(records, channel)
    report.counts["shim_unanswered_in_capture"] += lost
    replies = iut.call_many([(op, args) for _, op, args, _ in items])
    for (line, op, args, recorded), reply in zip(items, replies, strict=True):
        got = _outcome(reply)
        report.counts["shim_compared"] += 1
        if got != recorded:
            report.differences.append(Difference(line, channel, {"op": op, "args": args}, recorded, got))


def _frame_all(chunks: list[bytes]) -> tuple[list[str], list[tuple[str, str]]]:
    reader = FrameReader()
    events = [e for c in chunks for e in reader.feed(c)] + reader.close()
    return ([e.raw.hex() for e in events if isinstance(e, FrameEvent)],
            [(e.reason, e.data.hex()) for e in events if isinstance(e, Discarded)])


def serial_turns(records: list[Record], channel: str) -> list[tuple[int, bytes, list[bytes]]]:
    """[(line of first tx chunk, tx bytes, rx chunks)] for one serial channel."""
    turns: list[tuple[int, bytes, list[bytes]]] = []
    tx, rx, line = bytearray(), [], 0
    for rec in records:
        if rec.ch != channel or rec.dir == "event" or rec.data is None:
            continue
        if rec.dir == "tx":
            if rx:
                turns.append((line, bytes(tx), rx))
                tx, rx = bytearray(), []
            if not tx:
                line = rec.line
            tx += rec.data
        else:
            if not tx and not rx:
                line = rec.line
            rx.append(rec.data)
    if tx or rx:
        turns.append((line, bytes(tx), rx))
    return turns


def replay_serial(records: list[Record], iut: Any, report: ReplayReport, channel: str = "serial",
                  timeout: float = 1.0, idle: float = 0.05) -> None:
    """Replay one serial channel into ``report`` (see the module docstring)."""
    for line, tx, rx in serial_turns(records, channel):
        want_frames, want_runs = _frame_all(rx)
        if tx:
            iut.write(tx)
        got = iut.read(frames=len(want_frames), timeout=timeout) if want_frames else iut.read(idle=idle, timeout=idle * 4)
        extra = iut.read(idle=idle, timeout=idle * 4)
        frames = [f.raw.hex() for f in got.frames + extra.frames]
        runs = [(d.reason, d.data.hex()) for d in got.discarded + extra.discarded]
        report.counts["serial_turns_compared"] += 1
        if (frames, runs) != (want_frames, want_runs):
            report.differences.append(Difference(line, channel, {"tx": tx.hex()},
                                                 {"frames": want_frames, "discarded": want_runs},
                                                 {"frames": frames, "discarded": runs}))


def replay_dds(records: list[Record], iut: Any, report: ReplayReport, *, tail_s: float = 0.5) -> None:
    """Replay the DDS channels into ``report`` (see the module docstring)."""
    writable = set(iut.link.writer_topics)
    tx = [(r.t, r.ch.partition(":")[2], r.data, r.line) for r in records
          if r.ch.startswith("dds:") and r.dir == "tx" and r.data is not None]
    sendable = [x for x in tx if x[1] in writable]
    for _, topic, _, _ in tx:
        if topic not in writable:
            report.counts[f"skipped_channel:dds:{topic}"] += 1
    recorded_rx = Counter(r.ch.partition(":")[2] for r in records
                          if r.ch.startswith("dds:") and r.dir == "rx" and r.data is not None)
    if not sendable:
        return
    iut.discover()
    iut.link.start_recording()
    try:
        t0, start = sendable[0][0], time.monotonic()
        for t, topic, data, _ in sendable:
            delay = start + (t - t0) / 1e9 - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            iut.publish(data, topic=topic)
            report.counts["dds_tx_replayed"] += 1
        time.sleep(tail_s)
    finally:
        samples = iut.link.stop_recording()
    got = Counter(s.topic for s in samples if s.direction == "rx")
    for topic in sorted(recorded_rx):
        report.counts[f"dds_rx_recorded:{topic}"] += recorded_rx[topic]
        report.counts[f"dds_rx_replayed:{topic}"] += got.get(topic, 0)
        if not got.get(topic):
            report.differences.append(Difference(sendable[0][3], f"dds:{topic}", {"tx_samples": len(sendable)},
                                                 f"{recorded_rx[topic]} samples", "no sample"))
    for s in samples:
        if s.direction != "rx":
            continue
        try:
            s.decode()
            ok = s.layout == "current"
        except ValueError:
            ok = False
        if not ok:
            report.differences.append(Difference(sendable[0][3], f"dds:{s.topic}", {"rx_sample": s.cdr.hex()[:80]},
                                                 "a sample of the current layout", f"{s.layout} / undecodable"))
            break


def replay_capture(records: list[Record], iut: Any) -> ReplayReport:
    """Replay every channel this IUT can take: serial channels to a serial adapter, DDS channels
    to a DDS adapter, shim ones otherwise."""
    report = ReplayReport()
    channels = list(dict.fromkeys(r.ch for r in records))
    serial_iut = hasattr(iut, "expect_frames")
    dds_iut = hasattr(iut, "publish") and hasattr(iut, "link")
    for ch in channels:
        family = ch.partition(":")[0]
        if family == "serial" and serial_iut:
            replay_serial(records, iut, report, ch)
        elif family == "shim" and not serial_iut and not dds_iut:
            replay_shim(records, iut, report, ch)
        elif family != "dds" or not dds_iut:
            report.counts[f"skipped_channel:{ch}"] += 1
    if dds_iut:
        replay_dds(records, iut, report)
    return report
