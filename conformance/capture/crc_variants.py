"""Which CRC a dump's frames do carry, when most of them fail Unitree's crc32_core.

The variants are the checks' own table of known wrong CRC words
(``conformance.checks.codec.frame.FRAME_CRC_VARIANTS``: zlib's CRC-32, register init 0, words
read big-endian, the CRC word stored big-endian, a CRC over other bytes, a final XOR, reflected,
...). Each is evaluated over every failing candidate at once by tables
(``conformance.codec.batch.AffineCrc``, built from the variant's own scalar function), and the
report gives the share of failing candidates each explains. Pure: bytes and offsets in.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from conformance.codec.batch import AffineCrc
from conformance.codec.layout import CRC_SPAN, FRAME_LENGTH

_BODY = CRC_SPAN[1]


@lru_cache(maxsize=1)
def _tables() -> tuple[tuple[str, str, AffineCrc], ...]:
    from conformance.checks.codec.frame import FRAME_CRC_VARIANTS

    return tuple((name, why, AffineCrc(fn, _BODY)) for name, why, fn in FRAME_CRC_VARIANTS)


def diagnose_crc(data: Any, candidates: np.ndarray, intact: int, majority: float = 0.5) -> dict[str, Any]:
    """The variants that explain the candidates at ``candidates`` (offsets of headers whose 20
    bytes fail crc32_core), with counts and shares of those candidates; ``intact`` frames passed.

    ``verdict`` names the variant when it explains more than ``majority`` of the failing
    candidates; several variants can explain one frame (then each counts it)."""
    a = np.frombuffer(data, np.uint8)
    window = np.lib.stride_tricks.sliding_window_view(a, FRAME_LENGTH)
    rows = np.ascontiguousarray(window[candidates])
    stored = rows.view("<u4")[:, _BODY // 4]
    failed = len(candidates)
    explained = np.zeros(failed, bool)
    variants = []
    for name, why, crc in _tables():
        hit = crc(rows) == stored
        n = int(hit.sum())
        explained |= hit
        if n:
            variants.append({"name": name, "why": why, "frames": n, "share": n / failed if failed else 0.0})
    variants.sort(key=lambda v: -v["frames"])
    out: dict[str, Any] = {"candidates": failed + intact, "failed": failed, "intact": intact,
                           "variants": variants, "unexplained": int((~explained).sum())}
    top = variants[0] if variants else None
    if top and top["share"] > majority:
        out["verdict"] = (f"{top['share'] * 100:.1f} % of the failing frames carry this CRC: {top['why']} "
                          f"({top['name']})")
    else:
        out["verdict"] = "no known CRC variant explains most of the failing frames"
    return out
