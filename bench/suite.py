"""Wall time of the full codec-role suite (every shim-op check: codec and bridge roles) at the
default Hypothesis settings, against the in-process reference, the Python shim and the C shim.

Usage: .venv/bin/python bench/suite.py [--repeat N] [--max-examples N]
Targets (issue 5): under 10 s in-process, under 30 s over a shim, on a 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from conformance.adapters.spec import open_iut  # noqa: E402 - after the sys.path line, run as a script
from conformance.checks.catalogue import select  # noqa: E402
from conformance.suite.results import RunSettings  # noqa: E402
from conformance.suite.runner import run_suite  # noqa: E402

TARGETS = {"in-process": 10.0, "python-shim": 30.0, "c-shim": 30.0}


def iuts() -> dict[str, str]:
    c_shim = ROOT / "fixtures" / "c" / "build" / "dex3_shim"
    if not c_shim.exists():
        subprocess.run(["make", "-s", "-C", str(ROOT / "fixtures" / "c")], check=True, timeout=300)
    return {"in-process": "python:conformance.shim.reference:ReferenceHandler",
            "python-shim": f"process:{sys.executable} -m conformance.shim_server",
            "c-shim": f"process:{c_shim}"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--max-examples", type=int, default=None, help="default: Hypothesis's default (100)")
    args = ap.parse_args()
    specs = [s for s in select(roles=["codec", "bridge"]) if s.kind != "observation"]
    print(f"codec-role suite: {len(specs)} checks, Hypothesis max_examples "
          f"{args.max_examples or 'default'}, {os.cpu_count()} CPUs")
    worst = 0
    for label, spec in iuts().items():
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            with open_iut(spec) as iut:
                report = run_suite(iut, specs, RunSettings(iut=spec, max_examples=args.max_examples))
            times.append(time.perf_counter() - t0)
            cases = sum(r.cases for r in report.results)
            if not report.conformant:
                print(f"  {label}: NOT CONFORMANT: {[r.check_id for r in report.results if r.failing]}")
                worst = 1
        best = min(times)
        ok = "ok" if best < TARGETS[label] else "OVER TARGET"
        print(f"  {label:<12} {best:6.2f} s  ({cases} cases, target < {TARGETS[label]:.0f} s: {ok})")
    return worst


if __name__ == "__main__":
    sys.exit(main())
