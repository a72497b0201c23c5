"""Two fuzz workers (two processes) share one example database through a real redis-server."""

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MUTANT = "python:fixtures.mutants.fuzz_empty_frame_crash:Handler"
pytestmark = pytest.mark.skipif(shutil.which("redis-server") is None,
                                reason="redis-server not installed (bootstrap.sh test installs it)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def redis_url():
    port = free_port()
    proc = subprocess.Popen(["redis-server", "--port", str(port), "--bind", "127.0.0.1", "--save", "",
                             "--appendonly", "no"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 10
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    pytest.fail("redis-server did not start")
                time.sleep(0.05)
        yield f"redis://127.0.0.1:{port}"
    finally:
        proc.kill()
        proc.wait(timeout=10)


def worker(findings, *args):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "conformance", "fuzz", "--iut", MUTANT, "--mode", "nightly",
                        "--findings", str(findings), "--json", *args], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode in (0, 1), r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_finding_made_by_one_worker_is_replayed_by_the_other(redis_url, tmp_path):
    a = worker(tmp_path / "a", "--db", redis_url + "/0", "--cases", "4000")
    assert a["findings"], "worker A found nothing to share"
    # Worker B generates nothing (--replay-db): whatever it finds came out of Redis.
    b = worker(tmp_path / "b", "--db", redis_url + "/0", "--replay-db")
    assert {f["signature"] for f in b["findings"]} >= {f["signature"] for f in a["findings"]}
    assert {f["id"] for f in b["findings"]} & {f["id"] for f in a["findings"]}  # the same exact input
    # Control: the same replay against an empty Redis database finds nothing.
    assert worker(tmp_path / "c", "--db", redis_url + "/1", "--replay-db")["findings"] == []
