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
  exactly that case;
- when a check failed and the adapter launched the IUT (its ``peer``), ``iut_output`` holds
  the tail of what the program wrote on stdout and stderr (the reports show it).
"""

from __future__ import annotations

import time
from datetime import UTC, datetime
from typing import Any

from conformance.checks.catalogue import CheckSpec
from conformance.checks.verdict import CheckResult
from conformance.iut import AnswersShimOps, IutError, IutFailure, IutUnreachable
from conformance.suite.kinds import Job
from conformance.suite.kinds.cases import CasesKind
from conformance.suite.kinds.observation import ObservationKind
from conformance.suite.kinds.property import PropertyKind
from conformance.suite.kinds.vectors import VectorsKind
from conformance.suite.oracle import Oracle
from conformance.suite.results import Progress, RunSettings, SuiteReport

#: How the suite runs a check of each catalogue kind (``conformance.suite.kinds``).
KINDS = {"cases": CasesKind, "property": PropertyKind, "vectors": VectorsKind, "observation": ObservationKind}


def run_suite(iut: Any, specs: list[CheckSpec], settings: RunSettings, progress: Progress | None = None) -> SuiteReport:
    """Run ``specs`` against an open adapter ``iut``; the caller opens and closes it."""
    ctx = settings.context()
    oracle = Oracle(settings.accepts)
    report = SuiteReport(settings, specs={s.id: s for s in specs},
                         started=datetime.now(UTC).isoformat(timespec="seconds"))
    t_start = time.perf_counter()
    ops: frozenset[str] = frozenset()
    if any(s.kind != "observation" for s in specs) and isinstance(iut, AnswersShimOps):
        try:
            hello = iut.hello()
        except IutUnreachable:
            raise
        except (IutError, IutFailure) as exc:
            raise IutUnreachable(f"the IUT did not answer hello: {exc}") from exc
        report.iut_name, report.iut_version, ops = hello.name, hello.version, hello.ops
        report.iut_ops = sorted(ops)
    job = Job(iut, ops, ctx, oracle, settings)
    kinds = {name: kind(job) for name, kind in KINDS.items()}
    for spec in specs:
        if progress:
            progress(spec, None)
        new_budget = getattr(iut, "new_budget", None)
        if callable(new_budget):
            new_budget()  # restart budgets are per check: a shim crashing on one check spends only its own
        t0 = time.perf_counter()
        result: CheckResult = kinds[spec.kind].result(spec)
        if spec.kind != "observation":  # an observation check times its own judging (the plan ran once)
            result.duration_s = time.perf_counter() - t0
        report.results.append(result)
        if progress:
            progress(spec, result)
    report.duration_s = time.perf_counter() - t_start
    observed = kinds["observation"]
    assert isinstance(observed, ObservationKind)
    report.observations = {k: v for k, v in observed.cache.items() if not isinstance(v, IutFailure)}
    peer = getattr(iut, "peer", None)
    if peer is not None and any(r.failing for r in report.results):
        report.iut_output = peer.output_tail()
    return report
