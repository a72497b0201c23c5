"""Exit codes follow one rule for every role (issue 9, item 6; docs/suite.md): 2 the user's own
configuration is wrong, 3 the IUT could not be reached (a launched program that exits before any
of its endpoints appear, or nothing discovered at all), 1 the IUT was reached and did something
wrong. And a program that exits between two observations is said to have exited *after* its
endpoints were discovered (item 7).

Every run is a real ``dex3-conformance run`` process on its own free DDS domain; bounded waits.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conformance.adapters.dds_domain import free_domain
from conformance.iut import IutCrashed

pytestmark = pytest.mark.dds

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
EXITS_AT_ONCE = f"{PY} -c \"import sys; print('usage: mydriver --iface IF', file=sys.stderr); sys.exit(2)\""
NO_DDS = f"{PY} -c \"import time; time.sleep(30)\""  # runs, but never creates a participant
ROLES = {
    "controller": "dds:role=controller,side={side},domain={domain}",
    "hand": "dds:role=hand,side={side},domain={domain}",
    "bridge": "dds:role=bridge,side={side},domain={domain}",
}


def run(*argv: str, timeout: float = 90) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([PY, "-m", "conformance", "run", "--no-progress", *argv], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout, check=False)


def spec(role: str, side: str = "left") -> str:
    return ROLES[role].format(side=side, domain=free_domain())


def _launch(cmd: str) -> list[str]:
    return ["--iut-opt", f"launch={cmd}"]


@pytest.mark.parametrize("role", list(ROLES))
def test_a_launched_program_that_exits_before_any_endpoint_appears_is_unreachable(role):
    r = run("--iut", spec(role), *_launch(EXITS_AT_ONCE), "--iut-opt", "discovery_timeout=10")
    assert r.returncode == 3, (r.returncode, r.stderr[-1500:], r.stdout[-1500:])
    assert "before any of its endpoints appeared" in r.stderr and "usage: mydriver" in r.stderr


@pytest.mark.parametrize("role", list(ROLES))
def test_nothing_discovered_is_unreachable_and_names_the_likely_causes(role):
    t0 = time.monotonic()
    r = run("--iut", spec(role), *_launch(NO_DDS), "--iut-opt", "discovery_timeout=1.5")
    assert r.returncode == 3, (r.returncode, r.stderr[-1500:], r.stdout[-1500:])
    assert "silence" in r.stderr and "ignored {config}/CYCLONEDDS_URI and chose another network interface" in r.stderr
    assert time.monotonic() - t0 < 30


@pytest.mark.parametrize("role", ["controller", "hand"])
def test_a_side_contradicting_the_spec_is_the_users_mistake(role):
    r = run("--iut", spec(role, "left"), "--side", "right", "--iut-opt", "discovery_timeout=1")
    assert r.returncode == 2 and "contradicts the IUT spec's side=left" in r.stderr, r.stderr


def test_without_side_the_run_takes_the_specs(tmp_path):
    out = tmp_path / "r.json"
    launch = f"{PY} -m fixtures.mutants.driver_correct --domain {{domain}} --side {{side}}"
    r = run("--iut", spec("controller", "right"), "--iut-opt", f"launch={launch}", "--report-json", str(out))
    report = json.loads(out.read_text())
    assert report["settings"]["side"] == "right"
    assert r.returncode == 0, {x["id"]: x["message"] for x in report["results"] if x["verdict"] != "passed"}


@pytest.mark.parametrize("role, launch", [
    ("controller", "{python} -m fixtures.mutants.driver_six_motors --domain {domain} --side {side}"),
    ("hand", "{python} -m fixtures.mutants.hand_pressure_scaled --domain {domain} --side {side}"),
    ("bridge", "{python} -m fixtures.mutants.bridge_wire_six_frames --domain {domain} --side {side} --tty {tty} "
               "--profile {profile}"),
])
def test_reached_and_wrong_is_1(role, launch):
    r = run("--iut", spec(role), "--role", role, "--iut-opt", f"launch={launch.replace('{python}', PY)}")
    assert r.returncode == 1, (r.stderr[-1500:], r.stdout[-2500:])


def test_codec_role_follows_the_same_rule(tmp_path):
    assert run("--iut", "process:/nonexistent/dex3_shim").returncode == 3
    assert run("--iut", "sim", "--accept", "status6=sometimes").returncode == 2
    bad = run("--iut", "python:fixtures.mutants.codec_crc_init_zero:Handler", "--role", "codec",
              "--max-examples", "5", "--no-shrink")
    assert bad.returncode == 1


def test_a_program_that_exits_between_two_plans_exited_after_its_endpoints_were_discovered():
    from conformance.adapters.spec import open_iut
    from conformance.checks.observation import plan_for

    launch = f"{PY} -m conformance sim --domain {{domain}} --side {{side}} --rate 200"
    with open_iut(spec("hand"), launch=launch, env=dict(os.environ, PYTHONPATH=str(ROOT))) as iut:
        iut.observe(plan_for("hand", "left"))
        assert iut.peer is not None
        os.kill(iut.peer.proc.pid, signal.SIGTERM)  # a clean exit (status 0) between the plans
        iut.peer.proc.wait(timeout=10)
        with pytest.raises(IutCrashed, match="after its endpoints were discovered") as exc:
            iut.observe(plan_for("hand-timeout", "left"))
    assert "before" not in str(exc.value).split("output:")[0]
