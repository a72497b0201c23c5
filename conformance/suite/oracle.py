"""The oracle: the reference handler's answer to a request, and the answers of declared variants.

The variants themselves (``--accept``) are :mod:`conformance.shim.reference`'s.
"""

from __future__ import annotations

from typing import Any

from conformance.shim.outcome import Outcome, reference_outcome
from conformance.shim.reference import ReferenceHandler, VariantHandler, parse_variant


class Oracle:
    """Expected outcomes. Pure apart from reading the profile files it is asked for."""

    def __init__(self, accepts: tuple[str, ...] = ()) -> None:
        self.reference = ReferenceHandler()
        self.variants = {text: VariantHandler(*parse_variant(text)) for text in accepts}

    def expect(self, op: str, args: dict[str, Any]) -> Outcome:
        return reference_outcome(self.reference, op, args)

    def alternatives(self, op: str, args: dict[str, Any], expected: Outcome) -> dict[str, Outcome]:
        """Each declared variant's outcome, where it differs from ``expected``."""
        out = {}
        for name, h in self.variants.items():
            alt = reference_outcome(h, op, args)
            if alt != expected:
                out[name] = alt
        return out
