"""Recorded reasons for every change of meaning of an existing tcId (docs/vectors.md, versioning).

An erratum is needed when a published test's inputs, expected values, flags or result change, or
when a published test is retired. Add one entry here, regenerate, and commit both: the entry is
copied into the file's ``errata`` list and the history check (``vectors history``) accepts the
change. ``kind`` is ``changed`` or ``retired``; ``since`` names the project version; ``tcIds``
lists the tests one reason covers.
"""

from __future__ import annotations

from typing import Any

ERRATA: dict[str, list[dict[str, Any]]] = {
    "crc.json": [{
        "tcIds": list(range(27, 76)), "kind": "changed", "since": "0.1.0",
        "reason": "Input that is not a whole number of 32-bit words must now fail with error kind 'length' "
                  "(docs/iut-protocol.md section 5; the reference said 'invalid' before). The tests gained "
                  "'error': 'length'; which inputs are refused did not change.",
    }],
    "scaling_dex3.json": [{
        "tcIds": [118, 164], "kind": "changed", "since": "0.1.0",
        "reason": "The reference rounded -0.49999999999999994 counts to -1 under nearest-away (it computed "
                  "x - floor(x), which rounds to 0.5 for that double); the right answer, 0, is what the "
                  "independent C implementation gave. Only the nearest-away alternative answer changed.",
    }],
}


def errata_for(file: str) -> list[dict[str, Any]]:
    """The errata of one vector file, in the order recorded."""
    return [dict(e) for e in ERRATA.get(file, [])]
