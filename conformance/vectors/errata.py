"""Recorded reasons for every change of meaning of an existing tcId (docs/vectors.md, versioning).

An erratum is needed when a published test's inputs, expected values, flags or result change, or
when a published test is retired. Add one entry here, regenerate, and commit both: the entry is
copied into the file's ``errata`` list and the history check (``vectors history``) accepts the
change. ``kind`` is ``changed`` or ``retired``; ``since`` names the project version.
"""

from __future__ import annotations

from typing import Any

ERRATA: dict[str, list[dict[str, Any]]] = {
    # "frame.json": [{"tcId": 12, "kind": "changed", "since": "0.2.0", "reason": "..."}],
}


def errata_for(file: str) -> list[dict[str, Any]]:
    """The errata of one vector file, in the order recorded."""
    return [dict(e) for e in ERRATA.get(file, [])]
