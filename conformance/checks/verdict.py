"""Verdicts and results: the data the checks produce and the reports consume (what one request
came back with, :class:`~conformance.shim.outcome.Outcome`, is the shim's). Pure.

Verdicts (``Verdict``), from best to worst: passed, acceptable, skipped, inconclusive, failed,
type-mismatch, protocol-error, timeout, crashed. ``skipped`` is never a pass. A check result whose
verdict is in :data:`FAILING` makes a MUST check, and so the IUT, non-conformant.
``inconclusive`` is neither: a timing limit missed by no more than the harness itself was late
while it measured (its loops' wake-ups, its reception of the samples; docs/suite.md, "Inconclusive:
when the harness was too busy to judge"): no failure, never a fuzz finding, and no pass either.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any


class Verdict(str, enum.Enum):
    PASSED = "passed"
    ACCEPTABLE = "acceptable"
    SKIPPED = "skipped"
    INCONCLUSIVE = "inconclusive"  # a timing limit missed by no more than the harness's own lateness
    FAILED = "failed"
    TYPE_MISMATCH = "type-mismatch"
    PROTOCOL_ERROR = "protocol-error"
    TIMEOUT = "timeout"
    CRASHED = "crashed"

    @property
    def failing(self) -> bool:
        return self in FAILING


FAILING = frozenset({Verdict.FAILED, Verdict.TYPE_MISMATCH, Verdict.PROTOCOL_ERROR, Verdict.TIMEOUT,
                     Verdict.CRASHED})
_RANK = {v: i for i, v in enumerate(Verdict)}


def worse(a: Verdict, b: Verdict) -> Verdict:
    """The worse of two verdicts (declaration order of :class:`Verdict`)."""
    return a if _RANK[a] >= _RANK[b] else b


@dataclass(frozen=True)
class Judgement:
    """A pure check's word on one case: its verdict, why, and (for ``acceptable``) the variant."""

    verdict: Verdict
    detail: str = ""
    variant: str | None = None
    diagnosis: str | None = None

    @staticmethod
    def passed(detail: str = "") -> Judgement:
        return Judgement(Verdict.PASSED, detail)

    @staticmethod
    def failed(detail: str, diagnosis: str | None = None) -> Judgement:
        return Judgement(Verdict.FAILED, detail, diagnosis=diagnosis)


@dataclass
class CaseFailure:
    """The one case a report shows for a non-passing check: enough to understand and replay it."""

    case: str  # the --case token that replays exactly this case
    input: Any  # the request args (or the observation summary)
    expected: Any
    got: Any
    detail: str
    op: str | None = None
    diagnosis: str | None = None
    shrunk: bool = False
    replay: str = ""  # one shell command
    last_request: dict[str, Any] | None = None

    def to_json(self) -> dict[str, Any]:
        return {"case": self.case, "op": self.op, "input": self.input, "expected": self.expected,
                "got": self.got, "detail": self.detail, "diagnosis": self.diagnosis, "shrunk": self.shrunk,
                "replay": self.replay, "last_request": self.last_request}


@dataclass
class CheckResult:
    """The verdict of one check against one IUT."""

    check_id: str
    verdict: Verdict
    message: str = ""
    cases: int = 0
    failed_cases: int = 0
    failure: CaseFailure | None = None
    variant: str | None = None  # for acceptable: the declared variant that matched
    measurements: dict[str, Any] = field(default_factory=dict)
    duration_s: float = 0.0
    # structured details of a type-mismatch / protocol-error / timeout / crashed verdict, and of a
    # cause several checks share: then the same dict, whose "affects" lists those checks
    details: dict[str, Any] | None = None
    # skipped for want of the harness's own data (no golden vector file, ...): the installation is
    # incomplete, and a MUST check so skipped makes the run exit 2, never CONFORMANT
    missing: str = ""

    @property
    def failing(self) -> bool:
        return self.verdict.failing
