"""Fuzz workers share one example database through a real redis-server: two CLI processes, and
campaign shards run as pytest items under pytest-xdist (two workers)."""

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import redis

ROOT = Path(__file__).resolve().parents[1]
MUTANT = "python:fixtures.mutants.fuzz_empty_frame_crash:Handler"


def worker(findings, *args):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "conformance", "fuzz", "--iut", MUTANT, "--mode", "nightly",
                        "--findings", str(findings), "--json", *args], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode in (0, 1), r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_finding_made_by_one_worker_is_replayed_by_the_other(redis_url, tmp_path):
    # 16 000 random cases: in 4 000 the empty frame was once never drawn (a full run, two xdist workers)
    a = worker(tmp_path / "a", "--db", redis_url + "/0", "--cases", "16000")
    assert a["findings"], "worker A found nothing to share"
    # Worker B generates nothing (--replay-db): whatever it finds came out of Redis.
    b = worker(tmp_path / "b", "--db", redis_url + "/0", "--replay-db")
    assert {f["signature"] for f in b["findings"]} >= {f["signature"] for f in a["findings"]}
    assert {f["id"] for f in b["findings"]} & {f["id"] for f in a["findings"]}  # the same exact input
    # Control: the same replay against an empty Redis database finds nothing.
    assert worker(tmp_path / "c", "--db", redis_url + "/1", "--replay-db")["findings"] == []


def _pytest_fuzz(tmp_path, name, *args):
    """``pytest --dex3-fuzz codec`` in an empty folder (only the fuzz shards exist there)."""
    junit = tmp_path / f"{name}.xml"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "--rootdir", str(tmp_path),
                        "--dex3-fuzz", "codec", "--dex3-fuzz-iut", MUTANT, "--dex3-fuzz-mode", "nightly",
                        "--dex3-findings", str(tmp_path / name), f"--junitxml={junit}", *args],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 1, r.stdout[-3000:] + r.stderr[-2000:]  # shards with findings fail
    items = []
    for case in ET.parse(junit).getroot().iter("testcase"):
        props = {p.get("name"): p.get("value") for p in case.iter("property")}
        items.append({"name": case.get("name"), **props})
    return items


@pytest.mark.slow
def test_an_xdist_campaign_shares_one_redis_database(redis_url, tmp_path):
    """Four campaign shards as pytest items under xdist (-n 2) store their examples in one Redis
    database; then two fresh workers replay only what Redis holds and reproduce the findings.

    No wall-clock bound on the whole test: it asserted < 20 s and took 51.6 s once on this 2-core
    machine while it was shared by 8 engineers' test runs (pessimistic, but a bound inside the
    spread). Every step is still bounded: each pytest run by its 60 s subprocess timeout, the
    cases by --dex3-fuzz-cases."""
    db = redis_url + "/2"
    made = _pytest_fuzz(tmp_path, "explore", "-p", "xdist", "-n", "2", "--dex3-fuzz-items", "4",
                        "--dex3-fuzz-cases", "2000", "--dex3-fuzz-db", db)
    assert len(made) == 4 and {i["worker"] for i in made} == {"gw0", "gw1"}
    for w in ("gw0", "gw1"):  # both workers ran shards and stored examples in the shared database
        mine = [i for i in made if i["worker"] == w]
        assert all(int(i["cases"]) >= 2000 for i in mine) and sum(int(i["db_saves"]) for i in mine) > 0, made
    found = {f for i in made for f in i["findings"].split()}
    assert found
    client = redis.Redis.from_url(db)
    assert client.keys(b"dex3-fuzz:*")  # the examples are in Redis, nowhere else
    replayed = _pytest_fuzz(tmp_path, "replay", "-p", "xdist", "-n", "2", "--dex3-fuzz-items", "2",
                            "--dex3-fuzz-replay-db", "--dex3-fuzz-db", db)
    assert {i["worker"] for i in replayed} == {"gw0", "gw1"}
    for i in replayed:  # generation off: each worker's findings came out of Redis, the same exact inputs
        assert set(i["findings"].split()) & found and int(i["cases"]) < 2000, replayed
