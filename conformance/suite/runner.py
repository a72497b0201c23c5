"""Run selected catalogue checks against one IUT and collect a :class:`SuiteReport`.

Callers may rely on:
- every selected check gets exactly one :class:`CheckResult`, in catalogue order;
- a check needing an op the IUT's hello does not list is ``skipped`` (never passed);
- an IUT failure (crash, hang, garbage) becomes that check's verdict and the run goes on; the
  adapter's restart budget begins anew with each check (``new_budget``), so a shim that crashes
  on every case of one check fails that check (its remaining cases charged ``crashed``, with the
  reason) and the other checks still run;
  :class:`~conformance.iut.IutUnreachable` (a shim that cannot be started at all)
  aborts the run (CLI exit code 3);
- each non-passing check carries one :class:`CaseFailure` whose ``replay`` command re-runs
  exactly that case.
"""

from __future__ import annotations

import shlex
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from conformance.checks.base import (
    Case,
    CheckContext,
    CodecCheck,
    codec_impl,
    observation_impl,
)
from conformance.checks.catalogue import PARAMS, CheckSpec
from conformance.checks.verdict import (
    CaseFailure,
    CheckResult,
    Judgement,
    Verdict,
    worse,
)
from conformance.codec.scaling import load_profile
from conformance.iut import UNSENT, AnswersShimOps, IutError, IutFailure, IutUnreachable, ObservableOverDds
from conformance.shim.outcome import Outcome, outcome_of
from conformance.shim.protocol import unsupported_allowed
from conformance.suite.cases import PREFIX, decode_args
from conformance.suite.oracle import Oracle

CHUNK = 256  # requests per pipelined call_many for enumerated cases


class SuiteUsageError(ValueError):
    """The run was asked for something impossible (bad --case, unknown profile...): exit 2."""


@dataclass
class RunSettings:
    """Everything that decides a run's results (and goes into every report)."""

    iut: str = "sim"
    iut_options: dict[str, Any] = field(default_factory=dict)
    profile: str = "dex3"
    side: str = "left"
    accepts: tuple[str, ...] = ()
    roles: tuple[str, ...] = ()
    max_examples: int | None = None
    seed: int | None = None
    case: str | None = None
    vectors: str | None = None  # golden vector directory (None: the ones shipped with the harness)
    shrink: bool = True  # False: report a property check's first failing case as found (quick triage)

    def context(self) -> CheckContext:
        try:
            profile = load_profile(self.profile)
        except ValueError as exc:
            raise SuiteUsageError(str(exc)) from None
        return CheckContext(profile=profile, profile_arg=self.profile, side=self.side, accepts=self.accepts,
                            params=PARAMS)

    def replay_command(self, check_id: str, token: str) -> str:
        parts = ["dex3-conformance", "run", "--iut", self.iut]
        for k, v in sorted(self.iut_options.items()):
            parts += ["--iut-opt", f"{k}={v}"]
        if self.profile != "dex3":
            parts += ["--profile", self.profile]
        if self.side != "left":
            parts += ["--side", self.side]
        for a in self.accepts:
            parts += ["--accept", a]
        if self.vectors:
            parts += ["--vectors", self.vectors]
        parts += ["--check", check_id, "--case", token]
        return shlex.join(parts)


@dataclass
class SuiteReport:
    settings: RunSettings
    iut_name: str = ""
    iut_version: str = ""
    iut_ops: list[str] = field(default_factory=list)
    results: list[CheckResult] = field(default_factory=list)
    specs: dict[str, CheckSpec] = field(default_factory=dict)
    started: str = ""
    duration_s: float = 0.0
    # the observations the checks judged, by plan name (the HTML report draws them)
    observations: dict[str, Any] = field(default_factory=dict)

    def counts(self) -> dict[str, int]:
        out = {v.value: 0 for v in Verdict}
        for r in self.results:
            out[r.verdict.value] += 1
        return out

    @property
    def must_failures(self) -> list[CheckResult]:
        return [r for r in self.results if r.failing and self.specs[r.check_id].level == "MUST"]

    @property
    def must_ran(self) -> bool:
        """Some MUST check passed or was acceptable (True when no MUST check was selected)."""
        musts = [r for r in self.results if self.specs[r.check_id].level == "MUST"]
        return not musts or any(r.verdict in (Verdict.PASSED, Verdict.ACCEPTABLE) for r in musts)

    @property
    def conformant(self) -> bool:
        """No MUST check failing, something passed, and not every MUST check skipped."""
        ran = any(r.verdict in (Verdict.PASSED, Verdict.ACCEPTABLE) for r in self.results)
        return ran and self.must_ran and not self.must_failures and not self.installation_problems

    def skipped_by_op(self) -> dict[str, int]:
        """For each op the IUT's hello does not list: how many selected checks were skipped for it."""
        if not self.iut_name:
            return {}  # no hello: a DDS-only run
        have = set(self.iut_ops)
        out: dict[str, int] = {}
        for r in self.results:
            if r.verdict is Verdict.SKIPPED:
                for op in self.specs[r.check_id].ops:
                    if op not in have:
                        out[op] = out.get(op, 0) + 1
        return out

    @property
    def installation_problems(self) -> list[CheckResult]:
        """MUST checks skipped because the harness lacks its own data (never the IUT's fault)."""
        return [r for r in self.results
                if r.verdict is Verdict.SKIPPED and r.missing and self.specs[r.check_id].level == "MUST"]

    def exit_code(self) -> int:
        """1 when a MUST check failed (whatever else happened), 2 when a MUST check could not run
        for want of the harness's own data (an incomplete installation), 0 when conformant."""
        if self.must_failures:
            return 1
        if self.installation_problems:
            return 2
        return 0 if self.conformant else 1


Progress = Callable[[CheckSpec, CheckResult | None], None]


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


class _Tally:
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


def _run_cases(spec: CheckSpec, impl: CodecCheck, cases: list[Case], iut: Any, ctx: CheckContext, oracle: Oracle,
               settings: RunSettings) -> CheckResult:
    tally = _Tally(spec, settings)
    for start in range(0, len(cases), CHUNK):
        chunk = cases[start:start + CHUNK]
        replies = iut.call_many([(c.op or impl.op, c.args) for c in chunk])
        for c, reply in zip(chunk, replies):
            op = c.op or impl.op
            got = outcome_of(reply)
            expected = oracle.expect(op, c.args)
            variants = oracle.alternatives(op, c.args, expected)
            tally.add(c.id, op, c.args, expected, got, judge_case(impl, c.args, expected, got, variants, ctx, op))
    return tally.result()


def _replay_case(spec: CheckSpec, impl: CodecCheck, token: str, ctx: CheckContext) -> Case:
    if token.startswith(PREFIX):
        return Case(token, decode_args(token))
    if spec.kind != "cases":
        raise SuiteUsageError(f"{spec.id} is a property check: --case takes the {PREFIX}... token its report printed")
    for c in impl.cases(ctx):
        if c.id == token:
            return c
    raise SuiteUsageError(f"{spec.id} has no case {token!r}")


def _run_codec(spec: CheckSpec, iut: Any, ops: frozenset[str], ctx: CheckContext, oracle: Oracle,
               settings: RunSettings) -> CheckResult:
    if spec.kind == "vectors":
        from conformance.suite.vectors_run import run_vectors

        return run_vectors(spec, iut, ops, settings)
    missing = [op for op in spec.ops if op not in ops]
    if missing:
        return CheckResult(spec.id, Verdict.SKIPPED, f"the IUT's hello does not list {', '.join(missing)}")
    impl = codec_impl(spec.id)
    if settings.case is not None:
        return _run_cases(spec, impl, [_replay_case(spec, impl, settings.case, ctx)], iut, ctx, oracle, settings)
    if spec.kind == "cases":
        return _run_cases(spec, impl, impl.cases(ctx), iut, ctx, oracle, settings)
    from conformance.suite.hypo import run_property

    return run_property(spec, impl, iut, ctx, oracle, settings)


_STRUCTURED = frozenset({Verdict.TYPE_MISMATCH, Verdict.PROTOCOL_ERROR, Verdict.TIMEOUT})


def relative_times(evidence: Any, t0: float) -> Any:
    """An observation check's evidence with its monotonic ``t`` as seconds since the window opened
    (``t_s``), the time base every message uses."""
    if not isinstance(evidence, dict) or not isinstance(evidence.get("t"), (int, float)):
        return evidence
    out = {k: v for k, v in evidence.items() if k != "t"}
    return {"t_s": round(evidence["t"] - t0, 6), **out}


class _Observations:
    """Runs each observation plan once, when its first check comes up, and judges its checks."""

    def __init__(self, iut: Any, ctx: CheckContext, settings: RunSettings) -> None:
        self.iut, self.ctx, self.settings = iut, ctx, settings
        self.cache: dict[str, Any] = {}
        self.causes: dict[tuple[str, str], dict[str, Any]] = {}

    def result(self, spec: CheckSpec) -> CheckResult:
        from conformance.checks.observation import plan_for

        plan_name = spec.observation or ""
        role = plan_name.split("-")[0]
        if not isinstance(self.iut, ObservableOverDds) or role not in self.iut.roles:
            return CheckResult(spec.id, Verdict.SKIPPED, f"the IUT adapter records no {role!r} observations "
                               "(needs a DDS adapter: --iut sim or dds:...)")
        t0 = time.perf_counter()
        if plan_name not in self.cache:
            try:
                plan = plan_for(plan_name, self.settings.side, hardware=bool(getattr(self.iut, "allow_hardware", False)))
                self.cache[plan_name] = self.iut.observe(plan)
            except IutUnreachable:
                raise
            except IutFailure as exc:
                self.cache[plan_name] = exc
        obs = self.cache[plan_name]
        if isinstance(obs, IutFailure):
            # one cause for every check it fails (across plans: the same failure seen again by a
            # later plan is the same cause): they share one details dict listing them all
            key = (obs.verdict, str(obs))
            details = self.causes.get(key)
            if details is None:
                details = self.causes[key] = {"cause": obs.verdict, "plan": plan_name, "plans": [],
                                              "message": str(obs), **(obs.details or {}), "affects": []}
            if plan_name not in details["plans"]:
                details["plans"].append(plan_name)
            details["affects"].append(spec.id)
            return CheckResult(spec.id, Verdict(obs.verdict), f"observation {plan_name!r}: {obs}", details=details)
        v = observation_impl(spec.id)(obs, self.ctx)
        verdict = Verdict(v.verdict)
        failure = None
        if verdict.failing:
            token = f"observe:{plan_name}"
            failure = CaseFailure(case=token, input={"plan": plan_name, "side": self.settings.side},
                                  expected=spec.title, got=relative_times(v.evidence, obs.window[0]), detail=v.detail,
                                  diagnosis=v.diagnosis, replay=self.settings.replay_command(spec.id, token))
        return CheckResult(spec.id, verdict, v.detail, failed_cases=int(verdict.failing), failure=failure,
                           measurements=v.measurements, duration_s=time.perf_counter() - t0,
                           details=v.evidence if verdict in _STRUCTURED else None)


def run_suite(iut: Any, specs: list[CheckSpec], settings: RunSettings, progress: Progress | None = None) -> SuiteReport:
    """Run ``specs`` against an open adapter ``iut``; the caller opens and closes it."""
    ctx = settings.context()
    oracle = Oracle(settings.accepts)
    report = SuiteReport(settings, specs={s.id: s for s in specs},
                         started=datetime.now(UTC).isoformat(timespec="seconds"))
    t_start = time.perf_counter()
    codec_specs = [s for s in specs if s.kind != "observation"]
    ops: frozenset[str] = frozenset()
    if codec_specs and isinstance(iut, AnswersShimOps):
        try:
            hello = iut.hello()
        except IutUnreachable:
            raise
        except (IutError, IutFailure) as exc:
            raise IutUnreachable(f"the IUT did not answer hello: {exc}") from exc
        report.iut_name, report.iut_version, ops = hello.name, hello.version, hello.ops
        report.iut_ops = sorted(ops)
    observations = _Observations(iut, ctx, settings)
    for spec in specs:
        if progress:
            progress(spec, None)
        new_budget = getattr(iut, "new_budget", None)
        if callable(new_budget):
            new_budget()  # restart budgets are per check: a shim crashing on one check spends only its own
        t0 = time.perf_counter()
        if spec.kind == "observation":
            result = observations.result(spec)
        else:
            result = _run_codec(spec, iut, ops, ctx, oracle, settings)
            result.duration_s = time.perf_counter() - t0
        report.results.append(result)
        if progress:
            progress(spec, result)
    report.duration_s = time.perf_counter() - t_start
    report.observations = {k: v for k, v in observations.cache.items() if not isinstance(v, IutFailure)}
    return report
