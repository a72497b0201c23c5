"""Helpers shared by the observation checks. Pure."""

from __future__ import annotations

import math
import re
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


def fmt(v: Any) -> str:
    """Every value a role check prints, in one notation (6 significant digits; nan, inf as such)."""
    f = as_float(v)
    return repr(v) if f is None else f"{f:.6g}"


def finite(v: Any) -> bool:
    return math.isfinite(num(v))


def no_samples(what: str) -> ObservationVerdict:
    return ObservationVerdict("failed", f"no {what} observed in the window", "the IUT published nothing")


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
