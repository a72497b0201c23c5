"""Coverage-guided runs (atheris/libFuzzer) in a child process: short and bounded."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def fuzz(*args, timeout=60):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "conformance", "fuzz", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_the_reference_decoder_survives_a_short_coverage_guided_run(tmp_path):
    r = fuzz("--engine", "atheris", "--target", "codec", "--budget", "2s", "--findings", str(tmp_path))
    assert r.returncode == 0, r.stderr[-2000:]
    assert "cov:" in r.stderr and "stat::number_of_executed_units" in r.stderr


def test_atheris_finds_the_empty_frame_crash_and_the_finding_replays(tmp_path):
    r = fuzz("--engine", "atheris", "--target", "codec", "--budget", "3s", "--findings", str(tmp_path),
             "--iut", "python:fixtures.mutants.fuzz_empty_frame_crash:Handler")
    assert r.returncode == 1, r.stderr[-2000:]
    cmd = next(ln for ln in r.stdout.splitlines() if "replay:" in ln).split("replay:", 1)[1].split()
    again = fuzz(*cmd[2:])
    assert again.returncode == 1 and "reproduces" in again.stdout and "crash" in again.stdout
