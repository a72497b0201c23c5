"""A harness process for tests/test_timing_lateness.py: opens one hand IUT and runs the suite's
STATE-005 on it ``--runs`` times (each after the ``hand-clear`` plan, which clears the
timeout the run before left), printing one JSON line per run (verdict, message, measurements,
exit code) and ``{"sent": T}`` (monotonic s) after each command it writes, so the test can time
its pauses to the commands. The test stops this process for 300 ms every second (SIGSTOP/SIGCONT), as a loaded
runner can; the launched hand is in a process group of its own, so it runs on.

    PYTHONPATH=ROOT python tests/_paused_harness.py --launch CMD --domain N --runs 5
"""

from __future__ import annotations

import argparse
import json


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--launch", required=True)
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--check", default="STATE-005")
    args = ap.parse_args()

    from conformance.adapters.spec import open_iut
    from conformance.checks.catalogue import select
    from conformance.checks.observation import plan_for
    from conformance.suite.results import RunSettings
    from conformance.suite.runner import run_suite

    spec = f"dds:role=hand,side=left,domain={args.domain}"
    iut = open_iut(spec, launch=args.launch, discovery_timeout=20)
    publish = iut.publish

    def told(*a: object, **k: object) -> object:
        sample = publish(*a, **k)
        print(json.dumps({"sent": sample.t_ns / 1e9}), flush=True)
        return sample
    iut.publish = told
    try:
        specs = select(ids=[args.check])
        for k in range(args.runs):
            if k:
                iut.observe(plan_for("hand-clear", "left"))
            report = run_suite(iut, specs, RunSettings(iut=spec))
            r = report.results[0]
            print(json.dumps({"verdict": r.verdict.value, "message": r.message, "exit_code": report.exit_code(),
                              "measurements": r.measurements}, default=str), flush=True)
    finally:
        iut.close()


if __name__ == "__main__":
    main()
