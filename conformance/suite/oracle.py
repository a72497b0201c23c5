"""The oracle: the reference handler's answer to a request, and the answers of declared variants.

``--accept rounding=nearest-even`` declares that the IUT rounds to nearest-even where the
profile says otherwise; an answer that differs from the reference but equals the variant's is
``acceptable``. Known variants (:data:`VARIANTS`): ``rounding=truncate|nearest-even|nearest-away``,
``saturation=clamp|strict``, ``reserved=reject`` (decoders refuse a non-zero reserved byte),
``status6=forward|refuse`` (what the firmware does with a status-6 command, A3: read by the
bridge and controller checks through ``conformance.checks.status6``, not by the oracle).
"""

from __future__ import annotations

import json
from typing import Any

from conformance.adapters.base import IutError
from conformance.adapters.reference import ReferenceHandler
from conformance.checks.verdict import Outcome
from conformance.codec.frame import decode_frame
from conformance.codec.scaling import (
    ROUNDING_MODES,
    SATURATION_POLICIES,
    ScalingProfile,
)
from conformance.errors import UserError

VARIANTS: dict[str, tuple[str, ...]] = {
    "rounding": ROUNDING_MODES,
    "saturation": SATURATION_POLICIES,
    "reserved": ("reject",),
    "status6": ("forward", "refuse"),  # A3: conformance.checks.status6 reads it (no reference variant)
}


class VariantError(UserError):
    """An --accept value that names no known variant (a usage error)."""


def parse_variant(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    key, value = key.strip(), value.strip()
    if not sep or key not in VARIANTS or value not in VARIANTS[key]:
        known = "; ".join(f"{k}={'|'.join(v)}" for k, v in VARIANTS.items())
        raise VariantError(f"unknown variant {text!r}; known: {known}")
    return key, value


class VariantHandler(ReferenceHandler):
    """The reference with one declared variant applied."""

    def __init__(self, key: str, value: str) -> None:
        super().__init__()
        self.key, self.value = key, value

    def profile(self, name: Any) -> ScalingProfile:
        p = super().profile(name)
        if self.key in ("rounding", "saturation") and getattr(p, self.key) != self.value:
            return p.with_options(**{self.key: self.value})
        return p

    def _frame_decode(self, a: dict[str, Any]) -> dict[str, Any]:
        if self.key == "reserved":
            from conformance.adapters.reference import _hex
            return decode_frame(_hex(a, "frame"), reserved="error").to_dict()
        return super()._frame_decode(a)


def _call(handler: ReferenceHandler, op: str, args: dict[str, Any]) -> Outcome:
    try:
        result = handler.handle(op, json.loads(json.dumps(args)))
    except IutError as exc:
        return Outcome(error_kind=exc.kind, message=exc.message)
    except ValueError as exc:  # the reference's own typed errors that handle() does not map
        return Outcome(error_kind=getattr(exc, "kind", "invalid"), message=str(exc))
    return Outcome(result=json.loads(json.dumps(result, allow_nan=False)))


class Oracle:
    """Expected outcomes. Pure apart from reading the profile files it is asked for."""

    def __init__(self, accepts: tuple[str, ...] = ()) -> None:
        self.reference = ReferenceHandler()
        self.variants = {text: VariantHandler(*parse_variant(text)) for text in accepts}

    def expect(self, op: str, args: dict[str, Any]) -> Outcome:
        return _call(self.reference, op, args)

    def alternatives(self, op: str, args: dict[str, Any], expected: Outcome) -> dict[str, Outcome]:
        """Each declared variant's outcome, where it differs from ``expected``."""
        out = {}
        for name, h in self.variants.items():
            alt = _call(h, op, args)
            if alt != expected:
                out[name] = alt
        return out
