"""Helpers shared by the observation checks. Pure."""

from __future__ import annotations

import math
import statistics
from itertools import pairwise
from typing import Any

from conformance.checks.compare import as_float
from conformance.checks.observation import ObservationVerdict, Sample


def rate(samples: list[Sample]) -> dict[str, Any]:
    """Mean rate (Hz), median and worst gap (s) of a sample stream."""
    ts = sorted(s.t for s in samples)
    if len(ts) < 2:
        return {"samples": len(ts), "rate_hz": 0.0}
    gaps = [b - a for a, b in pairwise(ts)]
    span = ts[-1] - ts[0]
    return {"samples": len(ts), "rate_hz": round((len(ts) - 1) / span, 3) if span > 0 else math.inf,
            "median_gap_s": round(statistics.median(gaps), 6), "max_gap_s": round(max(gaps), 6)}


def num(v: Any) -> float:
    f = as_float(v)
    return math.nan if f is None else f


def no_samples(what: str) -> ObservationVerdict:
    return ObservationVerdict("failed", f"no {what} observed in the window", "the IUT published nothing")


def where(s: Sample, index: int, path: str = "") -> dict[str, Any]:
    return {"t": s.t, "topic": s.topic, "sample": index, "field": path}
