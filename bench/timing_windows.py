"""The distribution of every timed window the tests assert on, measured under CPU load.

    .venv/bin/python bench/timing_windows.py [--runs 200] [--burners 2] [--only NAME ...]

Starts ``--burners`` busy-looping processes (the "second process" load; they are killed at the
end), then times each window the tests bound, ``--runs`` times (fewer for the windows that take a
second or more each: see RUNS_CAP; every window is also cut off after MAX_S seconds), and prints
min, median, p95, p99, max and the spread (max - min) beside the bound the test asserts and the
margin (bound minus the worst observed), as JSON lines. The figures in the tests' docstrings come
from this script. Run it inside /work/bin/isolated (DDS participants on a private loopback).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
MAX_S = 120.0  # per window
RUNS_CAP = {"fuzz-budget": 40, "sim-rate": 60, "announced-types": 60, "shim-restart-batch": 100}


def _shim_echo() -> Callable[[], float]:
    from conformance.adapters.spec import open_iut

    bad = ROOT / "tests" / "shims" / "misbehaving_shim.py"
    iut = open_iut(f"process:{shlex.quote(sys.executable)} {shlex.quote(str(bad))} crash --on 1000000000", timeout=5.0)
    k = [0]

    def once() -> float:
        k[0] += 1
        t = time.monotonic()
        iut.call("echo", {"k": k[0]})
        return time.monotonic() - t
    return once


def _shim_restart_batch(tmp: Path) -> Callable[[], float]:
    """test_adapter_process's misbehaviour test, mode crash: the slowest healthy reply of the
    6-request batch (request 3 crashes the child; the ones after it go to a restarted child)."""
    from conformance.adapters.spec import open_iut

    bad = ROOT / "tests" / "shims" / "misbehaving_shim.py"
    n = [0]

    def once() -> float:
        n[0] += 1
        marker = tmp / f"fired{n[0]}"
        with open_iut(f"process:{shlex.quote(sys.executable)} {shlex.quote(str(bad))} crash --on 3 --once "
                      f"{shlex.quote(str(marker))}", timeout=5.0) as iut:
            t = time.monotonic()
            replies = iut.call_many([("echo", {"k": k}) for k in range(6)])
            total = time.monotonic() - t
            assert [r.ok for r in replies] == [True, False, True, True, True, True]
        return total
    return once


def _fuzz_budget(tmp: Path) -> Callable[[], float]:
    from conformance.fuzz.campaign import Campaign, CampaignConfig

    n = [0]

    def once() -> float:
        n[0] += 1
        t = time.monotonic()
        Campaign(CampaignConfig(iut="python:conformance.shim.reference:ReferenceHandler", target="codec",
                                cases=None, budget_s=1.0, seed=n[0], findings=str(tmp / f"f{n[0]}"),
                                progress=False)).run()
        return time.monotonic() - t
    return once


def _hang_detection() -> Callable[[], float]:
    from test_fuzz_oracles import Loops, run

    from conformance.strategies.cases import Case

    def once() -> float:
        t = time.monotonic()
        run(Loops, [Case("mode.pack", {"motor_id": 1, "status": 1, "timeout": 0})], timeout=0.2)
        return time.monotonic() - t
    return once


def _announced_types() -> Callable[[], float]:
    from cyclonedds.domain import DomainParticipant

    from conformance.idl.discovery import announced_types

    dp = DomainParticipant(27)

    def once() -> float:
        t = time.monotonic()
        announced_types(dp, "no/such/topic", timeout=0.5)
        return time.monotonic() - t
    return once


def _sim_rate() -> Callable[[], float]:
    """The simulator's publishing rate (ticks per second of its loop) over 0.5 s windows."""
    from conformance.sim.node import SimNode

    node = SimNode(43, sides=("left",), rate_hz=500.0)

    def once() -> float:
        a, t0 = node.loop.stats["ticks"], time.monotonic()
        time.sleep(0.5)
        return (node.loop.stats["ticks"] - a) / (time.monotonic() - t0)
    return once


def window(name: str, tmp: Path) -> Callable[[], float]:
    return {"shim-echo": _shim_echo, "shim-restart-batch": lambda: _shim_restart_batch(tmp),
            "fuzz-budget": lambda: _fuzz_budget(tmp), "hang-detection": _hang_detection,
            "announced-types": _announced_types, "sim-rate": _sim_rate}[name]()


WINDOWS = ["shim-echo", "shim-restart-batch", "hang-detection", "announced-types", "sim-rate", "fuzz-budget"]


def summary(xs: list[float]) -> dict[str, float]:
    q = statistics.quantiles(xs, n=100, method="inclusive") if len(xs) >= 2 else [xs[0]] * 99
    return {"n": len(xs), "min": round(min(xs), 4), "p50": round(statistics.median(xs), 4), "p95": round(q[94], 4),
            "p99": round(q[98], 4), "max": round(max(xs), 4), "spread": round(max(xs) - min(xs), 4)}


def main() -> int:
    import tempfile

    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--burners", type=int, default=2)
    ap.add_argument("--only", nargs="+", choices=WINDOWS)
    args = ap.parse_args()
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.burners)]
    try:
        with tempfile.TemporaryDirectory() as td:
            for name in args.only or WINDOWS:
                once = window(name, Path(td))
                xs: list[float] = []
                end = time.monotonic() + MAX_S
                while len(xs) < min(args.runs, RUNS_CAP.get(name, args.runs)) and time.monotonic() < end:
                    xs.append(once())
                print(json.dumps({"window": name, "load_burners": args.burners, "cpus": os.cpu_count(),
                                  **summary(xs)}), flush=True)
    finally:
        for b in burners:
            b.kill()
            b.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
