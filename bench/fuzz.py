"""Fuzz throughput per adapter and time to first finding per mutant (issue 6).

    .venv/bin/python bench/fuzz.py [--seconds 3]

Targets on this 2-core machine: >= 5 000 cases/s in-process, >= 2 000 cases/s over a pipelined
shim. DDS and pty adapters are measured once they exist (they are skipped with a note otherwise).
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from conformance.fuzz.campaign import Campaign, CampaignConfig  # noqa: E402


def rate(iut: str, target: str, seconds: float) -> float:
    r = Campaign(CampaignConfig(iut=iut, target=target, budget_s=seconds, seed=0, findings="/tmp/dex3-bench-f",
                                progress=False, save=False)).run()
    return r.cases_per_s


def first_finding(iut: str, target: str, profile: str, limit_s: float) -> tuple[float | None, int]:
    t0 = time.monotonic()
    c = Campaign(CampaignConfig(iut=iut, target=target, profile=profile, budget_s=limit_s, seed=0,
                                findings="/tmp/dex3-bench-f", progress=False, save=False))
    collect = c._collect
    hit: list[float] = []

    def timed(run: int) -> None:
        if c._pending and not hit:
            hit.append(time.monotonic() - t0)
            c._gone = True  # stop at the first finding
        collect(run)
    c._collect = timed  # type: ignore[method-assign]
    r = c.run()
    return (hit[0] if hit else None), r.cases


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=3.0)
    a = ap.parse_args()
    warnings.simplefilter("ignore")
    py = sys.executable
    adapters = {"in-process (python:)": "python:conformance.adapters.reference:ReferenceHandler",
                "Python shim (process:, pipelined)": f"process:{py} -m conformance.shim_server",
                "C shim (process:, pipelined)": f"process:{ROOT}/fixtures/c/build/dex3_shim"}
    print(f"{'adapter':36} {'codec cases/s':>14} {'bridge cases/s':>15}")
    for name, iut in adapters.items():
        print(f"{name:36} {rate(iut, 'codec', a.seconds):14,.0f} {rate(iut, 'bridge', a.seconds):15,.0f}")
    print(f"{'reader (in-process)':36} {rate('python:conformance.codec.reader:FrameReader', 'reader', a.seconds):14,.0f}")
    print("DDS and pty adapters: not measured (no fuzz transport for them yet)")
    print()
    print(f"{'mutant':34} {'target':7} {'first finding':>13} {'cases':>7}")
    muts = tomllib.loads((ROOT / "fixtures/mutants/mutants.toml").read_text())["mutant"]
    muts += [{"id": p.stem} for p in sorted((ROOT / "fixtures/mutants").glob("fuzz_*.py"))]
    for m in muts:
        args = m.get("args", [])
        profile = args[args.index("--profile") + 1] if "--profile" in args else "dex3"
        target = "reader" if "reader" in m["id"] else "bridge" if "bridge" in m["id"] else "codec"
        obj = "Reader" if target == "reader" else "Handler"
        t, n = first_finding(f"python:fixtures.mutants.{m['id']}:{obj}", target, profile, 30.0)
        print(f"{m['id']:34} {target:7} {('%.2f s' % t) if t is not None else 'not found':>13} {n:7}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
