"""What one shim request came back with (:class:`Outcome`), from an IUT or from the reference. Pure.

The one place that turns an adapter's :class:`~conformance.iut.Reply` into an :class:`Outcome`
(:func:`outcome_of`: the suite, the vectors and the fuzzer judge the same thing) and that asks a
reference handler for its answer (:func:`reference_outcome`: the suite's oracle, its variants,
and the fuzzer's oracle).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from conformance.iut import HandlesShimOps, IutError, IutFailure, IutRestartsExhausted, IutUnreachable, Reply


@dataclass(frozen=True)
class Outcome:
    """What one request came back with: a result, an error reply (``error_kind``), or a broken
    transport (``failure``: the verdict name ``crashed``/``timeout``/``protocol-error``)."""

    result: dict[str, Any] | None = None
    error_kind: str | None = None
    message: str = ""
    failure: str | None = None
    last_request: dict[str, Any] | None = None
    where: str = field(default="", compare=False)  # the reference's field or path at fault (errors)

    @property
    def ok(self) -> bool:
        return self.result is not None

    def to_json(self) -> dict[str, Any]:
        if self.failure:
            return {"failure": self.failure, "message": self.message, "last_request": self.last_request}
        if self.result is not None:
            return {"result": self.result}
        return {"error": {"kind": self.error_kind, "message": self.message}}


def outcome_of(reply: Reply, *, fuzzing: bool = False) -> Outcome:
    """An adapter :class:`Reply` as an :class:`Outcome`.

    An :class:`~conformance.iut.IutUnreachable` is raised again: it is never a verdict, the run
    ends (the CLI exits 3). For the fuzzer (``fuzzing``) an IUT gone for good is instead the
    finding that ends the campaign: an IutUnreachable, or an IutRestartsExhausted (the
    campaign's restart budget is spent), is the failure ``unreachable``, and an error that is no
    adapter exception at all is a crash of the IUT (``crashed``). Without ``fuzzing`` such an
    error is a harness bug (TypeError)."""
    if reply.error is None:
        return Outcome(result=reply.result)
    e = reply.error
    if isinstance(e, IutError):
        return Outcome(error_kind=e.kind, message=e.message)
    if fuzzing and isinstance(e, (IutUnreachable, IutRestartsExhausted)):
        return Outcome(failure=IutUnreachable.reason, message=str(e), last_request=e.last_request)
    if isinstance(e, IutUnreachable):
        raise e
    if isinstance(e, IutFailure):
        return Outcome(failure=e.verdict, message=str(e), last_request=e.last_request)
    if fuzzing:
        return Outcome(failure="crashed", message=f"{type(e).__name__}: {e}")
    raise TypeError(f"adapter returned a Reply with a {type(e).__name__}")


def reference_outcome(handler: HandlesShimOps, op: str, args: dict[str, Any]) -> Outcome:
    """What a reference handler (the reference or a declared variant) answers to ``op`` with
    ``args``, as an IUT would see it: the arguments and the result go through JSON, an error
    reply keeps the field or path at fault (``where``). The reference raises only IutError by
    contract; a ``ValueError`` with a ``kind`` is one of its typed errors (kept as that kind),
    anything else is a harness bug and propagates."""
    try:
        result = handler.handle(op, json.loads(json.dumps(args)))
    except IutError as exc:
        return Outcome(error_kind=exc.kind, message=exc.message, where=exc.where)
    except ValueError as exc:
        kind = getattr(exc, "kind", None)
        if not isinstance(kind, str):
            raise
        return Outcome(error_kind=kind, message=str(exc))
    return Outcome(result=json.loads(json.dumps(result, allow_nan=False)))
