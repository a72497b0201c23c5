"""The terminal report: a progress bar while running (on a TTY), then failures first, a summary
grouped by area, counts, and the conformance line.

Colour is used when the stream is a terminal, ``NO_COLOR`` is not set (https://no-color.org)
and ``TERM`` is not ``dumb``; ``color="always"``/``"never"`` override that.
"""

from __future__ import annotations

import json
import os
import sys
from typing import IO, Any

from conformance.checks.catalogue import CheckSpec
from conformance.checks.verdict import CheckResult, Verdict
from conformance.suite.results import SuiteReport

_OUTPUT_LINES = 40  # of a launched IUT's output, with -v
_COLOURS = {
    Verdict.PASSED: "32", Verdict.ACCEPTABLE: "36", Verdict.SKIPPED: "33", Verdict.INCONCLUSIVE: "33;1",
    Verdict.FAILED: "31",
    Verdict.TYPE_MISMATCH: "35", Verdict.PROTOCOL_ERROR: "31", Verdict.TIMEOUT: "31", Verdict.CRASHED: "31;1",
}
_SYMBOL = {Verdict.PASSED: ".", Verdict.ACCEPTABLE: "a", Verdict.SKIPPED: "s", Verdict.INCONCLUSIVE: "?", Verdict.FAILED: "F",
           Verdict.TYPE_MISMATCH: "T", Verdict.PROTOCOL_ERROR: "P", Verdict.TIMEOUT: "W", Verdict.CRASHED: "C"}


def use_colour(stream: IO[str], mode: str = "auto") -> bool:
    if mode == "always":
        return True
    if mode == "never" or "NO_COLOR" in os.environ or os.environ.get("TERM") == "dumb":
        return False
    return bool(getattr(stream, "isatty", lambda: False)())


class Painter:
    def __init__(self, on: bool) -> None:
        self.on = on

    def __call__(self, text: str, code: str) -> str:
        return f"\033[{code}m{text}\033[0m" if self.on else text

    def verdict(self, v: Verdict, text: str | None = None) -> str:
        return self(text if text is not None else v.value, _COLOURS[v])


class ProgressBar:
    """A one-line bar on a TTY (``\\r`` redraws); does nothing on other streams."""

    def __init__(self, total: int, stream: IO[str] = sys.stderr, enabled: bool | None = None) -> None:
        self.total, self.done, self.stream = total, 0, stream
        self.enabled = bool(getattr(stream, "isatty", lambda: False)()) if enabled is None else enabled
        self.bad = 0

    def __call__(self, spec: CheckSpec, result: CheckResult | None) -> None:
        if result is not None:
            self.done += 1
            self.bad += result.failing
        if not self.enabled:
            return
        width = 30
        filled = int(width * self.done / max(1, self.total))
        label = spec.id if result is None else ""
        line = f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} failing {self.bad} {label:<12}"
        self.stream.write(line)
        if self.done == self.total and result is not None:
            self.stream.write("\r" + " " * len(line) + "\r")
        self.stream.flush()


def _clip(value: Any, limit: int = 600) -> str:
    text = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    return text if len(text) <= limit else text[:limit] + f"... ({len(text)} chars)"


def lateness_line(m: dict[str, Any]) -> str | None:
    """How late the harness was in a timed window, and the launched IUT's run-queue wait, as one
    line (None when the check measured no timing)."""
    if "harness_late_s" not in m:
        return None
    line = (f"harness late up to {m['harness_late_s']:.3f} s (loop wake-ups {m.get('harness_wake_late_s', 0):.3f} s, "
            f"reception {m.get('harness_rx_late_s', 0):.3f} s)")
    if "iut_runq_wait_s" in m:
        line += f"; IUT run-queue wait {m['iut_runq_wait_s']:.3f} s"
    return line


def render(report: SuiteReport, colour: bool = False, verbose: bool = False) -> str:
    paint = Painter(colour)
    s = report.settings
    lines = [paint("dex3-conformance", "1") + f": {s.iut}" + (f"  ({report.iut_name} {report.iut_version})"
                                                             if report.iut_name else ""),
             f"profile {s.profile}, side {s.side}" + (f", accepting {', '.join(s.accepts)}" if s.accepts else "")]
    failing = [r for r in report.results if r.failing]
    if failing:
        causes = len({id(r.details) for r in failing if r.details is not None and len(r.details.get("affects", ())) > 1})
        lines += ["", paint(f"FAILURES ({len(failing)}" + (f"; {causes} shared cause(s)" if causes else "") + ")", "1")]
    told: set[int] = set()
    for r in failing:
        spec = report.specs[r.check_id]
        shared = r.details if r.details is not None and len(r.details.get("affects", ())) > 1 else None
        if shared is not None:  # one cause, told once, listing the checks it affects
            if id(shared) in told:
                continue
            told.add(id(shared))
            affects = shared["affects"]
            plans = ", ".join(map(repr, shared.get("plans") or [shared.get("plan")]))
            lines.append("")
            lines.append(f"{paint.verdict(r.verdict, r.verdict.value.upper())} {paint(', '.join(affects), '1')} "
                         f"({len(affects)} checks, one cause: observation {plans})")
            lines.append(f"  {shared.get('message', r.message)}")
            continue
        lines.append("")
        lines.append(f"{paint.verdict(r.verdict, r.verdict.value.upper())} {paint(r.check_id, '1')} [{spec.level}, "
                     f"{spec.clause}] {spec.title}")
        lines.append(f"  {r.message}")
        f = r.failure
        if f is not None:
            lines.append(f"  case:      {f.case if len(f.case) < 60 else f.case[:57] + '...'}")
            if f.op:
                lines.append(f"  op:        {f.op}")
            lines.append(f"  input:     {_clip(f.input)}")
            lines.append(f"  expected:  {_clip(f.expected)}")
            lines.append(f"  got:       {_clip(f.got)}")
            if f.diagnosis:
                lines.append(f"  diagnosis: {paint(f.diagnosis, '1')}")
            if f.last_request:
                lines.append(f"  last request: {_clip(f.last_request, 300)}")
            lines.append(f"  replay:    {f.replay}")
    if verbose and report.iut_output is not None:
        lines += ["", paint("IUT OUTPUT", "1") + " (the launched program's stdout and stderr, last lines):"]
        lines += [f"  | {line}" for line in (report.iut_output or "(none)").splitlines()[-_OUTPUT_LINES:]]
    unsure = [r for r in report.results if r.verdict is Verdict.INCONCLUSIVE]
    if unsure:
        lines += ["", paint(f"INCONCLUSIVE ({len(unsure)}: the harness was too busy to judge; no failure)", "1")]
        for r in unsure:
            spec = report.specs[r.check_id]
            lines.append("")
            lines.append(f"{paint.verdict(r.verdict, 'INCONCLUSIVE')} {paint(r.check_id, '1')} [{spec.level}, "
                         f"{spec.clause}] {spec.title}")
            lines.append(f"  {r.message}")
            late = lateness_line(r.measurements)
            if late:
                lines.append(f"  {late}")
    lines += ["", paint("SUMMARY", "1")]
    by_area: dict[str, list[CheckResult]] = {}
    for r in report.results:
        by_area.setdefault(report.specs[r.check_id].area, []).append(r)
    for area, results in by_area.items():
        marks = "".join(paint.verdict(r.verdict, _SYMBOL[r.verdict]) for r in results)
        counts: dict[Verdict, int] = {}
        for r in results:
            counts[r.verdict] = counts.get(r.verdict, 0) + 1
        text = ", ".join(paint.verdict(v, f"{n} {v.value}") for v, n in counts.items())
        lines.append(f"  {area:<7} {marks:<{8 + (len(marks) - len(results))}} {text}")
        if verbose:
            for r in results:
                lines.append(f"      {r.check_id:<11} {paint.verdict(r.verdict):<12} {r.message[:100]}")
                late = lateness_line(r.measurements)
                if late:
                    lines.append(f"      {'':<11} {'':<12} {late}")
    measured = [r for r in report.results if r.measurements and not r.failing
                and r.verdict not in (Verdict.ACCEPTABLE, Verdict.INCONCLUSIVE)]
    if measured and not verbose:
        lines.append("  measured:")
        for r in measured:
            lines.append(f"    {r.check_id:<11} {r.message[:100]}")
    acceptable = [r for r in report.results if r.verdict is Verdict.ACCEPTABLE]
    if acceptable and not verbose:
        lines.append("  acceptable (conformant: a reading the spec leaves open, or a declared variant):")
        for r in acceptable:
            lines.append(f"    {r.check_id:<11} {r.message}")
    skipped = [r for r in report.results if r.verdict is Verdict.SKIPPED]
    if skipped:
        reasons: dict[str, list[str]] = {}
        for r in skipped:
            reasons.setdefault(r.message, []).append(r.check_id)
        lines.append("  skipped (never counted as passed):")
        for op, n in sorted(report.skipped_by_op().items()):
            lines.append(f"    {op} not implemented: {n} check{'s' if n != 1 else ''} skipped")
        for why, ids in reasons.items():
            lines.append(f"    {', '.join(ids)}: {why}")
    counts_all = report.counts()
    total = ", ".join(paint.verdict(Verdict(k), f"{n} {k}") for k, n in counts_all.items() if n)
    lines += ["", f"{len(report.results)} checks: {total} in {report.duration_s:.2f} s"]
    missing = report.installation_problems
    if report.conformant:
        lines.append(paint("CONFORMANT", "32;1") + (" (SHOULD failures reported above)" if failing else ""))
    elif report.must_inconclusive and not report.must_failures and not missing:
        unsure_ids = ", ".join(r.check_id for r in report.must_inconclusive)
        lines.append(paint(f"INCONCLUSIVE: the harness was too busy to judge {len(report.must_inconclusive)} MUST "
                           f"check(s) ({unsure_ids}), twice; no verdict (exit 5): run again on a quieter machine",
                           "33;1"))
    elif missing and not report.must_failures:
        lines.append(paint(f"INCOMPLETE INSTALLATION: {len(missing)} MUST check(s) could not run for want of the "
                           f"harness's own data ({', '.join(r.check_id for r in missing)}); no verdict", "33;1"))
    else:
        why = ("a MUST check failed" if report.must_failures else
               "every MUST check was skipped" if not report.must_ran else "no check could run")
        lines.append(paint(f"NOT CONFORMANT ({why})", "31;1"))
    return "\n".join(lines) + "\n"
