"""Helpers shared by the observation checks. Pure."""

from __future__ import annotations

import math
import re
import statistics
from dataclasses import dataclass
from itertools import pairwise
from typing import Any

from conformance.checks.observation import BulkSamples, ObservationVerdict, Sample
from conformance.idl.jsondiff import as_float


def rate(samples: list[Sample]) -> dict[str, Any]:
    """Mean rate (Hz), median and worst gap (s) of a sample stream."""
    if isinstance(samples, BulkSamples):
        return _rate_columns(samples)
    ts = sorted(s.t for s in samples)
    if len(ts) < 2:
        return {"samples": len(ts), "rate_hz": 0.0}
    gaps = [b - a for a, b in pairwise(ts)]
    span = ts[-1] - ts[0]
    return {"samples": len(ts), "rate_hz": round((len(ts) - 1) / span, 3) if span > 0 else math.inf,
            "median_gap_s": round(statistics.median(gaps), 6), "max_gap_s": round(max(gaps), 6)}


def _rate_columns(samples: Any) -> dict[str, Any]:
    """:func:`rate` of a bulk reader's samples, from their time column (numpy): the same sorted
    times, the same differences, the median as ``statistics.median`` takes it."""
    import numpy as np

    ts = np.sort(samples.times())
    if len(ts) < 2:
        return {"samples": len(ts), "rate_hz": 0.0}
    gaps = np.sort(np.diff(ts))
    span = float(ts[-1]) - float(ts[0])
    m = len(gaps)
    median = float(gaps[m // 2]) if m % 2 else (float(gaps[m // 2 - 1]) + float(gaps[m // 2])) / 2
    return {"samples": len(ts), "rate_hz": round((len(ts) - 1) / span, 3) if span > 0 else math.inf,
            "median_gap_s": round(median, 6), "max_gap_s": round(float(gaps[-1]), 6)}


def on_topics(samples: Any, keep: Any) -> Any:
    """``[s for s in samples if keep(s.topic)]``, asked of a bulk reader's samples in bulk."""
    return samples.by_topic(keep) if isinstance(samples, BulkSamples) else [s for s in samples if keep(s.topic)]


def by_topic(samples: Any) -> dict[str, Any]:
    """The samples grouped by topic, the topics in the order they first appear."""
    if isinstance(samples, BulkSamples):
        return samples.topic_groups()
    out: dict[str, list[Sample]] = {}
    for s in samples:
        out.setdefault(s.topic, []).append(s)
    return out


def times(samples: Any) -> Any:
    """The samples' times (a bulk reader's as a numpy column)."""
    return samples.times() if isinstance(samples, BulkSamples) else [s.t for s in samples]


def num(v: Any) -> float:
    f = as_float(v)
    return math.nan if f is None else f


def fmt(v: Any) -> str:
    """Every value a role check prints, in one notation (6 significant digits; nan, inf as such)."""
    f = as_float(v)
    return repr(v) if f is None else f"{f:.6g}"


def finite(v: Any) -> bool:
    return math.isfinite(num(v))


def no_samples(what: str, obs: Any = None) -> ObservationVerdict:
    """Nothing of ``what`` came; the diagnosis names why, from what discovery saw (``obs``)."""
    return ObservationVerdict("failed", f"no {what} observed in the window", silence_diagnosis(obs))


def silence_diagnosis(obs: Any = None) -> str:
    """Why the IUT published nothing, from what discovery saw of it (``Observation.endpoints``):
    the writers and readers it created, which of its readers had no matching writer or got no
    sample from the harness in the window, and the likely cause: a driver that waits for a
    hand's state (Unitree's teleoperation controller waits for both hands') before it commands.
    Without endpoints (an offline capture, an adapter that does not list them): the bare fact."""
    endpoints = list(getattr(obs, "endpoints", None) or [])
    sent = {topic: len(group) for topic, group in by_topic(obs.sent()).items()} if endpoints else {}
    return describe_silence(endpoints, sent)


def describe_silence(endpoints: list[Any], sent: dict[str, int] | None) -> str:
    """:func:`silence_diagnosis` from the IUT's endpoints (``IutEndpoint``) and the samples the
    harness sent per topic (None: not known, as during discovery: a matched reader counts as fed)."""
    bare = "the IUT published nothing"
    if not endpoints:
        return bare
    writers = [e.topic for e in endpoints if e.kind == "writer"]
    readers = [e for e in endpoints if e.kind == "reader"]
    parts = [f"{bare}; discovery saw its writer(s) on {', '.join(writers) or 'no topic'} and its reader(s) on "
             f"{', '.join(e.topic for e in readers) or 'no topic'}"]
    starved = []
    for e in readers:
        if not e.matched:
            starved.append(e.topic)
            parts.append(f"its reader on {e.topic} had no matching writer (the harness publishes nothing there)")
        elif sent is not None and not sent.get(e.topic):
            starved.append(e.topic)
            parts.append(f"its reader on {e.topic} matched the harness's writer but got no sample in the window")
    if starved:
        waits = "; ".join(f"the driver created a reader on {t}; it is probably waiting for "
                          + ("that hand's state" if t.endswith("/state") else "samples there") for t in starved)
        return "; ".join(parts) + f". Likely cause: {waits}"
    fed = ", ".join(e.topic + (f" ({sent[e.topic]} samples)" if sent is not None else "") for e in readers)
    return "; ".join(parts) + (f"; every reader of it got samples ({fed}): the cause is inside the driver (a "
                               "condition the states do not meet? its output may say)" if readers else
                               "; it created no reader, so it waits for nothing from DDS: the cause is inside the "
                               "driver (its output may say)")


def value_at(msg: Any, path: str) -> Any:
    """The value at ``path`` (``motor_cmd[3].q``) in a JSON-mapped message; the whole message for
    ``""``; None when the path does not resolve."""
    v = msg
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", path):
        try:
            v = v[int(part[1:-1])] if part.startswith("[") else v[part]
        except (KeyError, IndexError, TypeError, ValueError):
            return None
    return v


def where(s: Sample, index: int, path: str = "") -> dict[str, Any]:
    """Evidence for the report: when, where, and the offending value itself (``value``)."""
    out = {"t": s.t, "topic": s.topic, "sample": index, "field": path}
    if path:
        out["value"] = value_at(s.msg, path)
    return out


@dataclass(frozen=True)
class Motion:
    """How a driven joint must answer a target (``[params.motion]`` of checks.toml, A26): within
    ``settle_s`` of the target being set it is within ``settle_tolerance`` of it (and stays);
    before that it gets no farther from it than it was when the target was set, plus
    ``approach_tolerance``. The curve in between is free (first-order, overshoot, dead band, rate
    limit). One home for the hand checks (STATE-002) and the hand fuzzer (``fuzz.hand.HandJudge``)."""

    settle_s: float = 0.5
    settle_tolerance: float = 0.05
    approach_tolerance: float = 0.2

    @classmethod
    def from_params(cls, params: dict[str, Any]) -> Motion:
        m = params.get("motion", {})
        return cls(**{k: float(m[k]) for k in ("settle_s", "settle_tolerance", "approach_tolerance") if k in m})

    def bound(self, since_set_s: float, start_distance: float) -> float:
        """The largest distance to the target allowed ``since_set_s`` after it was set, for a joint
        that was ``start_distance`` from it then."""
        if since_set_s >= self.settle_s:
            return self.settle_tolerance
        return max(start_distance, self.settle_tolerance) + self.approach_tolerance

    def settled(self, since_set_s: float) -> bool:
        return since_set_s >= self.settle_s


def judge_rate(samples: list[Sample], what: str, floor_hz: float, tolerance: float, window_s: float,
               extra: dict[str, Any] | None = None, silence: str | None = None,
               late: dict[str, float] | None = None) -> ObservationVerdict:
    """A stream's rate against ``floor_hz`` (passing down to ``floor_hz * (1 - tolerance)``),
    judged from the samples' own timestamps over ``window_s`` of observation. A rate is never
    computed from fewer than two samples: one sample in the window is a stalled stream, said so.
    ``silence``: the diagnosis when none came (:func:`silence_diagnosis`). ``late``: how late the
    harness was in the window (``observation.harness_lateness``, reported with the rate); a rate
    below the floor that the stream's span less that lateness would lift to it is inconclusive,
    not failed."""
    r = {**rate(samples), "window_s": round(window_s, 3), "floor_hz": floor_hz, **(extra or {}), **(late or {})}
    n = r["samples"]
    if n == 0:
        return ObservationVerdict("failed", f"no {what} observed in the {window_s:.1f} s window",
                                  silence or "the IUT published nothing", measurements=r)
    if n == 1:
        return ObservationVerdict("failed", f"1 {what} in the {window_s:.1f} s window: no rate can be computed from "
                                  f"one sample, and a stream at {floor_hz:g} Hz would have sent "
                                  f"{max(2, math.floor(floor_hz * window_s))}", f"the {what} stream stalls: it "
                                  f"stopped after one {what} (or runs slower than once per {window_s:.0f} s)",
                                  measurements=r)
    low = floor_hz * (1 - tolerance)
    if r["rate_hz"] < low and late and _rate_if_on_time(samples, late) >= low:
        return ObservationVerdict("inconclusive", f"{n} {what}s, {r['rate_hz']} Hz (below {floor_hz:g} Hz, "
                                  f"{low:g} Hz with the {tolerance:.0%} tolerance), but the harness itself was up to "
                                  f"{late['harness_late_s']:.3f} s late in the window: too busy to judge",
                                  measurements=r)
    if r["rate_hz"] < low:
        # one diagnosis for one sample or a few: how many land in the window is the IUT's timing
        return ObservationVerdict("failed", f"{n} {what}s, {r['rate_hz']} Hz (below {floor_hz:g} Hz, "
                                  f"{low:g} Hz with the {tolerance:.0%} tolerance)",
                                  f"the {what} stream stalls: {r['rate_hz']} Hz, below the {floor_hz:g} Hz floor",
                                  measurements=r)
    return ObservationVerdict("passed", f"{r['rate_hz']} Hz over {n} {what}s", measurements=r)


def _rate_if_on_time(samples: Any, late: dict[str, float]) -> float:
    """The stream's rate with its span shortened by the harness's lateness (the most the harness's
    own delay can have stretched it)."""
    ts = times(samples)
    span = float(max(ts)) - float(min(ts)) - late.get("harness_late_s", 0.0)
    return math.inf if span <= 0 else (len(ts) - 1) / span
