"""What the network sandbox costs (conformance/adapters/sandbox.py), beside its baseline.

Prints: the time to create the sandbox (unshare in a thread, loopback up; once per process), and
the time to launch a trivial program inside it through nsenter against launching it directly
(the baseline, same run). Usage: python bench/sandbox.py [--runs N]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import time

from conformance.adapters.sandbox import NetSandbox


def _launch_ms(argv: list[str], runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(argv, check=True)
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=50)
    args = ap.parse_args()
    t0 = time.perf_counter()
    sb = NetSandbox()
    create_ms = (time.perf_counter() - t0) * 1e3
    direct = _launch_ms(["true"], args.runs)
    inside = _launch_ms(sb.wrap(["true"]), args.runs)
    print(f"sandbox create: {create_ms:.2f} ms (once per process)")
    print(f"launch `true` directly: {direct:.2f} ms median of {args.runs} (baseline)")
    print(f"launch `true` in the sandbox: {inside:.2f} ms median of {args.runs}; "
          f"launch overhead {inside - direct:+.2f} ms per launched program")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
