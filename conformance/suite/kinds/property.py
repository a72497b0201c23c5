"""Kind ``property``: Hypothesis draws inputs, the reference is the oracle, failures are shrunk.

Each Hypothesis example is a *batch* of inputs sent through one pipelined ``call_many``; a
failing batch shrinks like any list (toward one element) and that element toward the minimal
input, so the case reported is minimal and still a single request. Settings are Hypothesis's
current defaults (so ``max_examples`` is 100 unless a profile or ``--max-examples`` says
otherwise) with no deadline (an IUT's latency is not a bug), no example database written into
the user's directory, and quiet output. A transport failure (crash, hang, garbage) is reported
at once, unshrunk: every retry would restart the IUT.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import hypothesis
from hypothesis import HealthCheck, Phase, Verbosity, given
from hypothesis import strategies as st

from conformance.checks.base import CheckContext, CodecCheck
from conformance.checks.catalogue import CheckSpec
from conformance.checks.registry import codec_impl
from conformance.checks.verdict import CheckResult, Judgement, Verdict
from conformance.iut import IutUnreachable
from conformance.shim.outcome import Outcome, outcome_of
from conformance.suite.cases import encode_args
from conformance.suite.kinds import Job
from conformance.suite.kinds.cases import replayed, unlisted_ops
from conformance.suite.oracle import Oracle
from conformance.suite.results import RunSettings
from conformance.suite.tally import Tally, judge_case


class _CaseFailed(Exception):
    """Raised inside the Hypothesis test so it shrinks; carries nothing (state is outside)."""


@dataclass
class _Seen:
    args: dict[str, Any]
    expected: Outcome
    got: Outcome
    judgement: Judgement


class _State:
    def __init__(self) -> None:
        self.cases = 0
        self.fail: _Seen | None = None  # the last failing case: after shrinking, the minimal one
        self.first_fail_at: int | None = None
        self.infra: _Seen | None = None
        self.acceptable: _Seen | None = None
        self.acceptable_cases = 0  # every generated case whose answer was a declared variant's
        self.skipped: _Seen | None = None
        self.unreachable: BaseException | None = None


def hypothesis_settings(max_examples: int | None, shrink: bool = True) -> hypothesis.settings:
    kw: dict[str, Any] = {}
    skip = {Phase.explain} if shrink else {Phase.explain, Phase.shrink}
    if max_examples is not None:
        kw["max_examples"] = max_examples
    return hypothesis.settings(
        hypothesis.settings.default,
        deadline=None,
        database=None,
        verbosity=Verbosity.quiet,
        report_multiple_bugs=False,
        suppress_health_check=list(HealthCheck),
        phases=[p for p in hypothesis.settings.default.phases if p not in skip],
        **kw,
    )


class PropertyKind:
    def __init__(self, job: Job) -> None:
        self.job = job

    def result(self, spec: CheckSpec) -> CheckResult:
        skipped = unlisted_ops(spec, self.job.ops)
        if skipped is not None:
            return skipped
        if self.job.settings.case is not None:
            return replayed(spec, self.job)  # a shrunk case's j: token
        j = self.job
        return run_property(spec, codec_impl(spec.id), j.iut, j.ctx, j.oracle, j.settings)


def run_property(spec: CheckSpec, impl: CodecCheck, iut: Any, ctx: CheckContext, oracle: Oracle,
                 settings: RunSettings) -> CheckResult:
    state = _State()
    op = impl.op

    def body(batch: list[dict[str, Any]]) -> None:
        if state.infra or state.unreachable or state.skipped:
            return
        replies = iut.call_many([(op, a) for a in batch])
        for args, reply in zip(batch, replies):
            try:
                got = outcome_of(reply)
            except IutUnreachable as exc:
                state.unreachable = exc
                return
            expected = oracle.expect(op, args)
            j = judge_case(impl, args, expected, got, oracle.alternatives(op, args, expected), ctx)
            state.cases += 1
            seen = _Seen(args, expected, got, j)
            if got.failure:
                state.infra = seen
                return
            if j.verdict is Verdict.SKIPPED:
                state.skipped = seen
                return
            if j.verdict.failing:
                state.fail = seen
                if state.first_fail_at is None:
                    state.first_fail_at = state.cases
                raise _CaseFailed()
            if j.verdict is Verdict.ACCEPTABLE:
                state.acceptable_cases += 1
                if state.acceptable is None:
                    state.acceptable = seen

    test = given(st.lists(impl.strategy(ctx), min_size=1, max_size=impl.batch))(body)
    test = hypothesis_settings(settings.max_examples, settings.shrink)(test)
    if settings.seed is not None:
        test = hypothesis.seed(settings.seed)(test)
    try:
        test()
    except _CaseFailed:
        pass
    except Exception:  # Flaky and friends: an IUT that answers one input two ways still failed
        if state.fail is None:
            raise
    if state.unreachable is not None:
        raise state.unreachable
    tally = Tally(spec, settings)
    for seen, shrunk in ((state.acceptable, False), (state.skipped, False), (state.infra, False),
                         (state.fail, settings.shrink)):
        if seen is not None:
            tally.add(encode_args(seen.args), op, seen.args, seen.expected, seen.got, seen.judgement, shrunk)
    result = tally.result()
    result.cases = state.cases
    result.failed_cases = int(state.fail is not None or state.infra is not None)
    if result.failure is not None:
        tested = state.first_fail_at or state.cases
        how = "shrunk to the case shown" if result.failure.shrunk else "the first failing case, unshrunk"
        result.message = f"failed after {tested} cases ({how}): {result.failure.detail}" \
            if state.fail is not None else f"{result.failure.detail}"
    elif result.verdict is Verdict.PASSED:
        result.message = f"{state.cases} generated cases"
    elif result.verdict is Verdict.ACCEPTABLE:
        result.message = (f"{state.cases} generated cases, {state.acceptable_cases} acceptable: they differ from "
                          f"the reference as declared ({result.variant})")
    return result
