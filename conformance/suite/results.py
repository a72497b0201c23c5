"""What a suite run is asked (:class:`RunSettings`) and what it found (:class:`SuiteReport`).

Pure data: the runner (``conformance.suite.runner``) fills a :class:`SuiteReport`, the reports
(``conformance.report``) read it. Neither class does I/O beyond reading the profile a run names.
"""

from __future__ import annotations

import shlex
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from conformance.checks.base import CheckContext
from conformance.checks.catalogue import PARAMS, CheckSpec
from conformance.checks.verdict import CheckResult, Verdict
from conformance.codec.scaling import load_profile
from conformance.errors import UserError

#: The exit code of a run whose MUST checks all passed but for some the harness was too busy to
#: judge (``inconclusive`` after the repeat); ``conformance.cli.EXIT_INCONCLUSIVE`` is this one.
EXIT_INCONCLUSIVE = 5


class SuiteUsageError(UserError):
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
        except UserError as exc:  # the profile's own ProfileError; any other error is a bug, not the user's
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
    # a launched IUT's last output (stdout and stderr as written) when a check failed: None otherwise
    iut_output: str | None = None

    def counts(self) -> dict[str, int]:
        out = {v.value: 0 for v in Verdict}
        for r in self.results:
            out[r.verdict.value] += 1
        return out

    @property
    def must_failures(self) -> list[CheckResult]:
        return [r for r in self.results if r.failing and self.specs[r.check_id].level == "MUST"]

    @property
    def must_inconclusive(self) -> list[CheckResult]:
        """MUST checks the harness was too busy to judge, even on the repeat (docs/suite.md)."""
        return [r for r in self.results if r.verdict is Verdict.INCONCLUSIVE and self.specs[r.check_id].level == "MUST"]

    @property
    def must_ran(self) -> bool:
        """Some MUST check passed or was acceptable (True when no MUST check was selected)."""
        musts = [r for r in self.results if self.specs[r.check_id].level == "MUST"]
        return not musts or any(r.verdict in (Verdict.PASSED, Verdict.ACCEPTABLE) for r in musts)

    @property
    def conformant(self) -> bool:
        """No MUST check failing or inconclusive, something passed, and not every MUST check skipped."""
        ran = any(r.verdict in (Verdict.PASSED, Verdict.ACCEPTABLE) for r in self.results)
        return (ran and self.must_ran and not self.must_failures and not self.installation_problems
                and not self.must_inconclusive)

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
        for want of the harness's own data (an incomplete installation), 5 when a MUST check stayed
        inconclusive (the harness too busy to judge it, twice; no verdict), 0 when conformant."""
        if self.must_failures:
            return 1
        if self.installation_problems:
            return 2
        if self.must_inconclusive:
            return EXIT_INCONCLUSIVE
        return 0 if self.conformant else 1


Progress = Callable[[CheckSpec, CheckResult | None], None]
