"""Explore the project's own property tests with fresh randomness for a set time (issue 25).

    .venv/bin/python bench/explore.py [--minutes 30] [PYTEST ARGS...]

The project's tests draw the same examples on every run (tests/conftest.py loads the derandomised
``dex3-tests`` profile), so CI fails only on a regression. New examples come from here: rounds of
``pytest --hypothesis-profile explore`` (fresh randomness every round, 1000 examples where a test
names no count, failures kept in ``.hypothesis/`` and replayed first by the next round), one after
another until the time is up; it stops at the first round that fails, and exits with its code.
Hypothesis prints the falsifying example (and a ``@reproduce_failure`` blob): make it an
``@example`` of the test (or a vector), then fix what it found (docs/TEAM-NOTES.md).

PYTEST ARGS default to every test file with a ``@given``, two workers (``-n 2``, each in its own
network namespace, as ``./bootstrap.sh test`` runs them). ``--minutes 0``: one round. A round still
running when the time is up is stopped (its process group), and counts as passed so far.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def property_test_files() -> list[str]:
    return sorted(str(p.relative_to(ROOT)) for p in (ROOT / "tests").glob("test_*.py") if "@given" in p.read_text())


def one_round(args: list[str], timeout: float) -> int | None:
    """pytest's exit code, or None when the round ran out of time (stopped)."""
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--hypothesis-profile", "explore", *args]
    proc = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
        return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=30.0, help="explore this long (0: one round)")
    opts, rest = ap.parse_known_args(argv)
    args = rest or property_test_files()
    if not any(a == "-n" or a.startswith(("-n", "--numprocesses")) or a == "no:xdist" for a in args):
        args = ["-n", "2", *args]
    deadline = time.monotonic() + opts.minutes * 60
    rounds = 0
    while True:
        rounds += 1
        started = time.monotonic()
        left = max(deadline - started, 0.0)
        rc = one_round(args, timeout=left if opts.minutes > 0 else 24 * 3600)
        took = time.monotonic() - started
        if rc is None:
            print(f"explore: round {rounds} stopped at the time limit after {took:.0f} s; nothing failed",
                  file=sys.stderr)
            return 0
        if rc != 0:
            print(f"explore: round {rounds} failed (pytest exit {rc}): make the falsifying example above an "
                  "@example of its test (or a vector), then fix it", file=sys.stderr)
            return rc
        print(f"explore: round {rounds} passed in {took:.0f} s", file=sys.stderr)
        if time.monotonic() >= deadline:
            return 0


if __name__ == "__main__":
    sys.exit(main())
