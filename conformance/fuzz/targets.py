"""Targets: run a batch of cases against the IUT and the reference, and judge every case.

- :class:`CodecTarget` (``--target codec`` and ``--target bridge``): shim requests through any
  adapter (``call_many``, so a process shim is pipelined). In-process adapters get a SIGALRM
  watchdog, so a handler stuck in a loop is a ``hang`` finding instead of a stuck campaign.
- :class:`ReaderTarget` (``--target reader``): byte streams, split across reads, fed to a stream
  reader object (``python:MODULE:CLASS`` with ``feed(bytes)`` and ``close()`` returning
  :class:`~conformance.codec.reader.FrameEvent` / ``Discarded`` events) and to the reference
  :class:`~conformance.codec.reader.FrameReader`.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from conformance.codec.reader import FrameEvent, FrameReader
from conformance.fuzz.oracles import FindingClass, Flag, judge
from conformance.iut import AnswersShimOps, IutBroken, IutError, IutTimeout, Reply
from conformance.shim.outcome import Outcome, outcome_of, reference_outcome
from conformance.shim.reference import ReferenceHandler
from conformance.strategies.cases import Case, StreamCase

DEFAULT_TIMEOUT = 2.0


@dataclass(frozen=True)
class Observation:
    """One judged case: ``flag`` is None when the IUT agreed with the reference."""

    case: Case | StreamCase
    flag: Flag | None
    behaviour: str = ""  # op and the reference's outcome kind: a cheap coverage proxy


class _Alarm(BaseException):
    """Raised by the watchdog; a BaseException so an IUT's ``except Exception`` cannot swallow it."""


@contextmanager
def watchdog(seconds: float) -> Iterator[None]:
    """Interrupt Python code running longer than ``seconds`` (main thread only; else no-op)."""
    if threading.current_thread() is not threading.main_thread() or seconds <= 0:
        yield
        return

    def fire(signum: int, frame: Any) -> None:
        raise _Alarm()

    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _is_in_process(iut: object) -> bool:
    from conformance.adapters.inprocess import InProcessIut

    return isinstance(iut, InProcessIut)


class CodecTarget:
    """Shim requests against ``iut``, judged against ``reference`` (the reference handler)."""

    def __init__(self, iut: AnswersShimOps, reference: ReferenceHandler | None = None, timeout: float = DEFAULT_TIMEOUT,
                 accepts: tuple[str, ...] = ()) -> None:
        from conformance.shim.reference import VariantHandler, parse_variant

        self.iut = iut
        self.reference = reference or ReferenceHandler()
        self.timeout = timeout
        self._in_process = _is_in_process(iut)
        # declared --accept variants: an answer equal to one of theirs is acceptable, as in the suite
        self.variants = {text: VariantHandler(*parse_variant(text)) for text in accepts}

    def replies(self, cases: list[Case]) -> list[Reply]:
        if not self._in_process:
            return self.iut.call_many([(c.op, c.args) for c in cases])
        out: list[Reply] = []
        for c in cases:
            try:
                with watchdog(self.timeout):
                    out.append(Reply(result=self.iut.call(c.op, c.args)))
            except (IutError, *IutBroken) as exc:
                out.append(Reply(error=exc))
            except _Alarm:
                out.append(Reply(error=IutTimeout(f"no answer within {self.timeout} s (in-process)",
                                                  {"op": c.op, "args": c.args})))
        return out

    def run(self, cases: list[Case]) -> list[Observation]:
        got = self.replies(cases)
        out = []
        for c, r in zip(cases, got):
            expected = reference_outcome(self.reference, c.op, c.args)
            mine = outcome_of(r, fuzzing=True)
            alternatives = None
            if self.variants and not mine.failure and mine != expected:
                alternatives = {name: reference_outcome(h, c.op, c.args) for name, h in self.variants.items()}
            out.append(Observation(c, judge(c, expected, mine, alternatives), f"{c.op}:{expected.error_kind or 'ok'}"))
        return out


def events_json(events: list[Any]) -> list[dict[str, Any]]:
    """Reader events as comparable JSON (frames by their bytes, discarded runs with the reason)."""
    out = []
    for e in events:
        if isinstance(e, FrameEvent):
            out.append({"offset": e.offset, "frame": bytes(e.raw).hex()})
        else:
            out.append({"offset": e.offset, "discarded": bytes(e.data).hex(), "reason": e.reason})
    return out


def read_stream(reader: Any, case: StreamCase) -> list[Any]:
    events: list[Any] = []
    for chunk in case.chunks:
        events += reader.feed(chunk)
    return events + reader.close()


class ReaderTarget:
    """Byte streams into a stream reader made by ``factory`` (one new reader per stream)."""

    def __init__(self, factory: Callable[[], Any], timeout: float = DEFAULT_TIMEOUT) -> None:
        self.factory = factory
        self.timeout = timeout

    def _got(self, case: StreamCase) -> Outcome:
        try:
            with watchdog(self.timeout):
                return Outcome(result={"events": events_json(read_stream(self.factory(), case))})
        except _Alarm:
            return Outcome(failure="timeout", message=f"reader did not return within {self.timeout} s")
        except Exception as exc:  # noqa: BLE001 - any exception from the IUT is a crash finding
            return Outcome(failure="crashed", message=f"{type(exc).__name__}: {exc}")

    def run(self, cases: list[StreamCase]) -> list[Observation]:
        out = []
        for c in cases:
            expected = Outcome(result={"events": events_json(read_stream(FrameReader(), c))})
            reasons = sorted({e.get("reason", "frame") for e in expected.result["events"]})  # type: ignore[index]
            out.append(Observation(c, judge_stream(c, expected, self._got(c)), "reader:" + "+".join(reasons)))
        return out


def judge_stream(case: StreamCase, expected: Outcome, got: Outcome) -> Flag | None:
    """Reader oracle: crash/hang, a frame the reference would not emit (actuation), else any
    difference in the events."""
    as_case = Case("reader.feed", {"chunks": [c.hex() for c in case.chunks]}, case.tags)
    if got.failure is not None:
        return judge(as_case, expected, got)
    exp_frames = {e["frame"] for e in expected.result["events"] if "frame" in e}  # type: ignore[index]
    extra = [e["frame"] for e in got.result["events"] if "frame" in e and e["frame"] not in exp_frames]  # type: ignore[index]
    if extra:
        cls = FindingClass.ACTUATION
        return Flag(cls, f"{cls.value}:reader.feed:frame-from-invalid-bytes",
                    f"the reader emitted {len(extra)} frame(s) the reference discards: {extra[0]}",
                    expected.to_json(), got.to_json())
    return judge(as_case, expected, got)

