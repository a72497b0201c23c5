"""A campaign's time budget as the user writes it (``30s``, ``5m``, ``2h``, ``90``), read once for
``dex3-conformance fuzz --budget`` and ``pytest --dex3-fuzz-budget``."""

from __future__ import annotations

import re

from conformance.errors import UserError

_BUDGET = re.compile(r"\s*(\d+(?:\.\d+)?)\s*([smh]?)\s*")
_UNIT_S = {"": 1, "s": 1, "m": 60, "h": 3600}


class BudgetError(UserError):
    """A budget that is not a number of seconds, minutes or hours (a usage error)."""


def parse_budget(text: str) -> float:
    """``30s``, ``5m``, ``2h``, ``90`` (seconds) -> seconds."""
    m = _BUDGET.fullmatch(text)
    if not m:
        raise BudgetError(f"budget must look like 30s, 5m or 2h, not {text!r}")
    return float(m.group(1)) * _UNIT_S[m.group(2)]
