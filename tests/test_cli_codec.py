"""The codec's command-line verbs, run as a user would (a real subprocess of the console script)."""

import json
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "conformance"]


def run(*args):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=60)


def test_selfcheck_passes():
    r = run("selfcheck")
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.strip().endswith("6 passed, 0 failed")


def test_mode_explains_a_byte():
    r = run("mode", "0x93")
    assert r.returncode == 0 and "motor 3, FOC, timeout protection enabled" in r.stdout
    assert run("mode", "300").returncode == 2


def test_frame_decodes_and_reports_errors_by_kind():
    r = run("frame", "feee93000100feff0300000004000500a39f5bda")
    out = json.loads(r.stdout)
    assert r.returncode == 0 and out["motor_id"] == 3 and out["pos_des"] == 3 and out["profile"] == "dex3"
    r = run("frame", "feee93000100feff0300000004000500a39f5bdb")
    assert r.returncode == 1 and json.loads(r.stdout)["kind"] == "crc"


def test_crc_and_profile():
    assert run("crc", "00000000").stdout.strip() == "0xc704dd7b"
    assert run("crc", "000000").returncode == 2
    p = json.loads(run("profile", "dex3").stdout)
    assert p["fields"]["k_pos"]["physical_limits"][1] == pytest.approx(0.0256, rel=1e-3)


def test_no_verb_is_a_usage_error():
    assert run().returncode == 2
