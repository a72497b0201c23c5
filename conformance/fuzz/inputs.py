"""What a fuzz campaign is asked for, as the user writes it: the one usage error type
(:class:`FuzzUsageError`, exit 2) and the time budget (``30s``, ``5m``, ``2h``, ``90``), read once
for ``dex3-conformance fuzz`` and ``pytest --dex3-fuzz``."""

from __future__ import annotations

import re

from conformance.errors import UserError

# The IUT a target fuzzes when none is given (the other targets: conformance.fuzz.campaign.DEFAULT_IUT,
# the in-process reference handler), for ``fuzz --target`` and ``pytest --dex3-fuzz``.
TARGET_IUTS = {"reader": "python:conformance.codec.reader:FrameReader", "hand": "sim"}
_BUDGET = re.compile(r"\s*(\d+(?:\.\d+)?)\s*([smh]?)\s*")
_UNIT_S = {"": 1, "s": 1, "m": 60, "h": 3600}


class FuzzUsageError(UserError):
    """The campaign was asked for something impossible (a bad budget, target, option pairing or
    example database): the user's mistake, exit 2."""


def parse_budget(text: str) -> float:
    """``30s``, ``5m``, ``2h``, ``90`` (seconds) -> seconds."""
    m = _BUDGET.fullmatch(text)
    if not m:
        raise FuzzUsageError(f"budget must look like 30s, 5m or 2h, not {text!r}")
    return float(m.group(1)) * _UNIT_S[m.group(2)]
