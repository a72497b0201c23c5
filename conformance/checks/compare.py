"""Comparing an IUT's outcome with the reference's. Pure.

:func:`diff` returns ``None`` when two outcomes agree, else one line naming the first difference
(``result.tor_des: expected 5, got 6``). Error kinds compare exactly; results through the one
JSON differ, :func:`conformance.idl.jsondiff.diff_values`, with the ``floats`` rule the caller
names.
"""

from __future__ import annotations

from conformance.idl.jsondiff import diff_values, short_repr
from conformance.shim.outcome import Outcome


def diff(expected: Outcome, got: Outcome, floats: str = "exact") -> str | None:
    """None if ``got`` agrees with ``expected``: the same error kind, or results that agree."""
    if expected.error_kind is not None:
        if got.ok:
            return f"expected an error of kind {expected.error_kind!r}, got result {short_repr(got.result)}"
        if got.error_kind != expected.error_kind:
            return f"expected error kind {expected.error_kind!r}, got {got.error_kind!r} ({got.message})"
        return None
    if not got.ok:
        return f"expected a result, got error {got.error_kind!r}: {got.message}"
    return diff_values(expected.result, got.result, "result", floats)
