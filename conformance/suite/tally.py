"""Judging one case and folding a check's case judgements into one :class:`CheckResult`.

Every codec check kind (``cases``, ``property``) judges its cases through :func:`judge_case` (the
rules every check shares first, then the check's own judge) and folds them with a :class:`Tally`
(the worst verdict wins; the first case of the worst verdict is the one shown, with its replay
command).
"""

from __future__ import annotations

from typing import Any

from conformance.checks.base import CheckContext, CodecCheck
from conformance.checks.catalogue import CheckSpec
from conformance.checks.verdict import CaseFailure, CheckResult, Judgement, Verdict, worse
from conformance.iut import UNSENT
from conformance.shim.outcome import Outcome
from conformance.shim.protocol import unsupported_allowed
from conformance.suite.results import RunSettings


def judge_unsupported(op: str, args: dict[str, Any], got: Outcome) -> Judgement:
    """An ``unsupported`` answer where the reference gives another: skipped only where the protocol
    lets a shim refuse (an optional override, another profile than dex3, an over-long sequence);
    any other input of an op the shim lists in ``hello`` must be answered (no dodging)."""
    allowed = unsupported_allowed(op, args)
    if allowed is not None:
        return Judgement(Verdict.SKIPPED, f"the IUT answered 'unsupported' to {allowed}: {got.message}")
    return Judgement.failed(f"{op} is listed in hello but answered 'unsupported' to an input the protocol "
                            f"defines for it (only optional overrides, other profiles and sequences over "
                            f"the capacity may be refused so): {got.message}")


def judge_case(impl: CodecCheck, args: dict[str, Any], expected: Outcome, got: Outcome,
               variants: dict[str, Outcome], ctx: CheckContext, op: str | None = None) -> Judgement:
    """The check's judgement, with the rules every check shares applied first."""
    if got.failure:
        return Judgement(Verdict(got.failure), got.message)
    if got.error_kind == "unsupported" and expected.error_kind != "unsupported":
        return judge_unsupported(op or impl.op, args, got)
    return impl.judge(args, expected, got, variants, ctx)


class Tally:
    """Folds case judgements into one CheckResult (the worst verdict; its first case shown)."""

    def __init__(self, spec: CheckSpec, settings: RunSettings) -> None:
        self.spec, self.settings = spec, settings
        self.verdict = Verdict.PASSED
        self.cases = self.failed = 0
        self.failure: CaseFailure | None = None
        self.variant: str | None = None
        self.skip_reason = ""
        self.acceptable = 0  # cases whose answer is a declared variant's
        self.unsent = 0  # cases charged crashed without being sent: the check's restart budget ran out
        self.accept_detail = ""

    def add(self, token: str, op: str, args: dict[str, Any], expected: Outcome, got: Outcome, j: Judgement,
            shrunk: bool = False) -> None:
        self.cases += 1
        if j.verdict is Verdict.ACCEPTABLE:
            self.variant = self.variant or j.variant
            self.acceptable += 1
            self.accept_detail = self.accept_detail or j.detail
        if j.verdict is Verdict.SKIPPED:
            self.skip_reason = self.skip_reason or j.detail
        if j.verdict.failing:
            self.failed += 1
            if got.failure and UNSENT in got.message:
                self.unsent += 1
        new = worse(self.verdict, j.verdict)
        if j.verdict.failing and (self.failure is None or new is not self.verdict):
            self.failure = CaseFailure(
                case=token, op=op, input=args, expected=expected.to_json(), got=got.to_json(), detail=j.detail,
                diagnosis=j.diagnosis, shrunk=shrunk, replay=self.settings.replay_command(self.spec.id, token),
                last_request=got.last_request)
        self.verdict = new

    def result(self) -> CheckResult:
        v = self.verdict
        if v is Verdict.SKIPPED:
            msg = self.skip_reason
        elif self.failure is not None:
            msg = f"{self.failed} of {self.cases} cases: {self.failure.detail}"
            if self.unsent:
                msg = (f"{self.failed} of {self.cases} cases ({self.unsent} not sent: the IUT broke more often "
                       f"than the check's restart budget allows): {self.failure.detail}")
        elif v is Verdict.ACCEPTABLE:
            msg = (f"{self.cases} cases, {self.acceptable} acceptable: they differ from the reference as declared "
                   f"({self.variant})") + (f": {self.accept_detail}" if self.accept_detail else "")
        else:
            msg = f"{self.cases} cases"
        return CheckResult(self.spec.id, v, msg, self.cases, self.failed, self.failure, self.variant)
