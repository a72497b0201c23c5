"""Kind ``cases``: the check's enumerated cases, pipelined ``CHUNK`` at a time, each judged
against the reference and the declared variants. A ``--case`` token replays one case (an
enumerated id, or the ``j:`` token of any case: :mod:`conformance.suite.cases`), for a property
check too."""

from __future__ import annotations

from conformance.checks.base import Case, CheckContext, CodecCheck
from conformance.checks.catalogue import CheckSpec
from conformance.checks.registry import codec_impl
from conformance.checks.verdict import CheckResult, Verdict
from conformance.shim.outcome import outcome_of
from conformance.suite.cases import PREFIX, decode_args
from conformance.suite.kinds import Job
from conformance.suite.results import SuiteUsageError
from conformance.suite.tally import Tally, judge_case

CHUNK = 256  # requests per pipelined call_many for enumerated cases


def run_cases(spec: CheckSpec, impl: CodecCheck, cases: list[Case], job: Job) -> CheckResult:
    tally = Tally(spec, job.settings)
    oracle = job.oracle
    for start in range(0, len(cases), CHUNK):
        chunk = cases[start:start + CHUNK]
        replies = job.iut.call_many([(c.op or impl.op, c.args) for c in chunk])
        for c, reply in zip(chunk, replies):
            op = c.op or impl.op
            got = outcome_of(reply)
            expected = oracle.expect(op, c.args)
            variants = oracle.alternatives(op, c.args, expected)
            tally.add(c.id, op, c.args, expected, got, judge_case(impl, c.args, expected, got, variants, job.ctx, op))
    return tally.result()


def replay_case(spec: CheckSpec, impl: CodecCheck, token: str, ctx: CheckContext) -> Case:
    if token.startswith(PREFIX):
        return Case(token, decode_args(token))
    if spec.kind != "cases":
        raise SuiteUsageError(f"{spec.id} is a property check: --case takes the {PREFIX}... token its report printed")
    for c in impl.cases(ctx):
        if c.id == token:
            return c
    raise SuiteUsageError(f"{spec.id} has no case {token!r}")


def unlisted_ops(spec: CheckSpec, ops: frozenset[str]) -> CheckResult | None:
    """The check ``skipped`` when it needs an op the IUT's hello does not list, else None."""
    missing = [op for op in spec.ops if op not in ops]
    if missing:
        return CheckResult(spec.id, Verdict.SKIPPED, f"the IUT's hello does not list {', '.join(missing)}")
    return None


def replayed(spec: CheckSpec, job: Job) -> CheckResult:
    """The one case ``--case`` names, run as a one-case check."""
    impl = codec_impl(spec.id)
    assert job.settings.case is not None
    return run_cases(spec, impl, [replay_case(spec, impl, job.settings.case, job.ctx)], job)


class CasesKind:
    def __init__(self, job: Job) -> None:
        self.job = job

    def result(self, spec: CheckSpec) -> CheckResult:
        skipped = unlisted_ops(spec, self.job.ops)
        if skipped is not None:
            return skipped
        if self.job.settings.case is not None:
            return replayed(spec, self.job)
        impl = codec_impl(spec.id)
        return run_cases(spec, impl, impl.cases(self.job.ctx), self.job)
