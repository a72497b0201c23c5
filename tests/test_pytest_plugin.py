"""The pytest11 plugin: `pytest --dex3-iut SPEC` makes one test item per catalogue check, so
--junitxml, -k, -x and xdist behave as pytest users expect. Run as real pytest subprocesses
in an empty folder (only the catalogue's items exist there)."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
REF = "python:conformance.shim.reference:ReferenceHandler"
ZLIB = "python:fixtures.mutants.codec_zlib_crc:Handler"


def pytest_run(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "--rootdir", str(tmp_path),
                           "--dex3-max-examples", "5", *args], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120, check=False)


def test_items_junit_and_keyword_selection(tmp_path: Path) -> None:
    done = pytest_run(tmp_path, "--dex3-iut", REF, "-k", "MODE or CRC-001", f"--junitxml={tmp_path}/j.xml")
    assert done.returncode == 0, done.stdout[-3000:]
    cases = ET.parse(tmp_path / "j.xml").getroot().iter("testcase")
    names = sorted(c.get("name") for c in cases)
    assert names == ["CRC-001", "MODE-001", "MODE-002", "MODE-003", "MODE-004"]


def test_failures_report_the_check_and_x_stops_at_the_first(tmp_path: Path) -> None:
    done = pytest_run(tmp_path, "--dex3-iut", ZLIB, "-k", "CRC", "-x")
    assert done.returncode == 1
    assert "CRC-001" in done.stdout and "zlib" in done.stdout and "--check CRC-001 --case" in done.stdout
    assert "1 failed" in done.stdout and "CRC-002" not in done.stdout.split("short test summary")[-1]


@pytest.mark.slow
def test_xdist_and_skips(tmp_path: Path) -> None:
    # an explicit role selects every check of it: the hand role's are skipped (python: has no DDS)
    done = pytest_run(tmp_path, "--dex3-iut", REF, "-n", "2", "-k", "MODE or STATE",
                      "--dex3-role", "codec", "--dex3-role", "hand")
    assert done.returncode == 0, done.stdout[-3000:]
    from conformance.checks.catalogue import CATALOGUE

    states = sum(s.area == "STATE" for s in CATALOGUE)
    assert "4 passed" in done.stdout and f"{states} skipped" in done.stdout


def test_items_are_the_checks_run_selects(tmp_path: Path) -> None:
    """Without --dex3-role the items are what `run` selects for the IUT: a shim gets no hand-role
    item (instead of one skipped item per check it cannot reach)."""
    done = pytest_run(tmp_path, "--dex3-iut", REF, "-k", "MODE or STATE", "--collect-only", "-q")
    assert done.returncode == 0, done.stdout[-3000:]
    assert "MODE-001" in done.stdout and "STATE-001" not in done.stdout


def test_without_the_option_the_plugin_adds_nothing(tmp_path: Path) -> None:
    done = pytest_run(tmp_path)
    assert done.returncode == 5 and "no tests ran" in done.stdout  # pytest's "nothing collected"


@pytest.mark.dds
def test_a_launched_bridge_gets_the_runs_profile_as_under_run(tmp_path: Path) -> None:
    """The plugin takes run's path from options to settings (conformance.suite.inputs): the bridge
    program sim:bridge launches gets --dex3-profile as its {profile}. Under dex3-nearest the plan's
    frames differ from dex3's, so BRIDGE-004 passes only if the profile reached the bridge (before,
    the plugin launched it with dex3 and judged it under dex3-nearest: a false fail)."""
    nearest = str(ROOT / "fixtures" / "mutants" / "profiles" / "dex3-nearest.toml")
    done = pytest_run(tmp_path, "--dex3-iut", "sim:bridge", "--dex3-profile", nearest, "-k", "BRIDGE-004",
                      f"--junitxml={tmp_path}/j.xml")
    cases = {c.get("name"): c for c in ET.parse(tmp_path / "j.xml").getroot().iter("testcase")}
    assert list(cases) == ["BRIDGE-004"], done.stdout[-3000:]
    assert done.returncode == 0, done.stdout[-3000:]
    props = {p.get("name"): p.get("value") for p in cases["BRIDGE-004"].iter("property")}
    assert props["verdict"] == "passed"


def test_the_plugin_and_run_share_one_path_from_options_to_settings() -> None:
    """The rules run applies (conformance.suite.inputs.run_settings), as the plugin calls it."""
    from conformance.suite.inputs import RunInputs, run_settings
    from conformance.suite.results import SuiteUsageError

    bridge = "dds:role=bridge,side=right,domain=42,launch=./my_bridge --profile {profile} --tty {tty}"
    settings, _ = run_settings(RunInputs(iut=bridge, profile="dex3-nearest.toml"))
    assert settings.iut_options == {"profile": "dex3-nearest.toml"} and settings.side == "right"
    shim, _ = run_settings(RunInputs(iut=REF, profile="dex3-nearest.toml"))
    assert shim.iut_options == {} and shim.side == "left"  # a shim takes the profile per request
    with pytest.raises(SuiteUsageError, match="contradicts the IUT spec's side=right"):
        run_settings(RunInputs(iut=bridge, side="left"))


def test_a_users_mistake_is_a_usage_error(tmp_path: Path) -> None:
    """As under `run` (exit 2 there): pytest's usage error with the reason, not a traceback."""
    done = pytest_run(tmp_path, "--dex3-iut", REF, "--dex3-accept", "status6=sometimes")
    assert done.returncode == pytest.ExitCode.USAGE_ERROR, done.stdout[-2000:] + done.stderr[-2000:]
    assert "dex3-conformance: " in done.stderr and "status6" in done.stderr and "Traceback" not in done.stderr
    done = pytest_run(tmp_path, "--dex3-iut", "dds:role=hand,side=left,domain=0")
    assert done.returncode == pytest.ExitCode.USAGE_ERROR and "outside the network safety envelope" in done.stderr
