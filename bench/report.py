"""What the HTML report's pictures cost: one hand-role run against the simulator, then the report
rendered with its pictures (matplotlib SVG) and without them (the baseline), in the same run.

    .venv/bin/python bench/report.py
"""

from __future__ import annotations

import sys
import time

from conformance.adapters.spec import open_iut
from conformance.checks.catalogue import select
from conformance.report import html
from conformance.suite.results import RunSettings
from conformance.suite.runner import run_suite


def main() -> int:
    t0 = time.perf_counter()
    import matplotlib.pyplot  # noqa: F401

    import_s = time.perf_counter() - t0
    settings = RunSettings(iut="sim", roles=("hand",))
    with open_iut("sim") as iut:
        report = run_suite(iut, select(roles=("hand",)), settings)
    t0 = time.perf_counter()
    with_plots = html.render(report)
    plots_s = time.perf_counter() - t0
    observations, report.observations = report.observations, {}
    t0 = time.perf_counter()
    without = html.render(report)
    base_s = time.perf_counter() - t0
    report.observations = observations
    print(f"import matplotlib: {import_s * 1e3:.0f} ms (once, only when a report is written)")
    print(f"hand-role report without pictures: {base_s * 1e3:.1f} ms, {len(without) / 1e3:.0f} kB (baseline)")
    print(f"hand-role report with {with_plots.count('<svg')} pictures: {plots_s * 1e3:.0f} ms, "
          f"{len(with_plots) / 1e3:.0f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
