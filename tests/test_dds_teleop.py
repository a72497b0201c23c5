"""The controller role plays the robot's whole hand service (issue 24), against a driver written to
behave like Unitree's teleoperation controller (fixtures/iuts/teleop_driver.py, from dex3-facts.md):
it reads both hands' states with blocking reads and commands nothing until both have a non-zero q.

- it passes with ``side=left``, ``side=right`` and ``side=both`` (each check reported once, per
  hand inside), on the seed's state names and on the SDK's ``rt/lf/dex3/...`` names;
- a driver that waits on a state topic nobody publishes is diagnosed from what discovery saw (its
  readers and writers, the reader without a writer, the likely cause), the report carries the
  launched program's output (JSON always, the terminal with ``-v``), and TYPE-001 lists every
  endpoint it announced on any Dex3 topic.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conformance.adapters.dds_domain import free_domain

pytestmark = pytest.mark.dds
ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
CMD_CHECKS = [f"CMD-00{k}" for k in range(1, 9)]


@pytest.fixture(autouse=True)
def _repo_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the fixtures are launched as programs
    monkeypatch.chdir(ROOT)


def _driver(*args: str) -> str:
    return f"{PY} -m fixtures.iuts.teleop_driver --domain {{domain}} --lifetime 60 " + " ".join(args)


def _runs(tmp_path: Path, *runs: tuple[str, str, tuple[str, ...]]) -> list[tuple[dict, str]]:
    """Each run ``(side, launch, extra CLI args)`` as ``dex3-conformance run`` in its own process on
    its own domain, all at once: (the JSON report, the terminal output)."""
    started = []
    for k, (side, launch, extra) in enumerate(runs):
        out = tmp_path / f"{k}.json"
        argv = [PY, "-m", "conformance", "run", "--role", "controller", "--no-progress", "--iut",
                f"dds:role=controller,side={side},domain={free_domain()},launch={launch}", "--report-json", str(out),
                *extra]
        started.append((subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT), out))
    got = []
    for proc, out in started:
        try:
            text = proc.communicate(timeout=90)[0].decode()
        finally:
            proc.kill()
        assert out.exists(), text[-3000:]
        got.append((json.loads(out.read_text()), text))
    return got


def _by_id(report: dict) -> dict[str, dict]:
    return {r["id"]: r for r in report["results"]}


def test_a_teleoperation_style_driver_passes_and_a_waiting_one_is_diagnosed(tmp_path: Path) -> None:
    """One test, five runs at once (the silent drivers mostly wait: their windows overlap the others')."""
    waiting, late, left, right, both = _runs(
        tmp_path,
        ("left", _driver("--right-state", "rt/dex3/rigth/state"), ("-v", "--check", "CMD-001", "--check", "TYPE-001")),
        # a driver that creates its writers only after its gate: silence at discovery, not "incompatible QoS?"
        ("left", _driver("--right-state", "rt/dex3/rigth/state", "--late-writers"),
         ("--check", "CMD-001", "--iut-opt", "discovery_timeout=3")),
        ("left", _driver(), ()), ("right", _driver("--state-names", "sdk"), ()), ("both", _driver(), ()))
    _passes(left, right, both)
    _diagnosed(waiting, late)


def _passes(left: tuple[dict, str], right: tuple[dict, str], both: tuple[dict, str]) -> None:
    for report, text in (left, right, both):
        bad = {c: (r["verdict"], r["message"]) for c, r in _by_id(report).items() if r["verdict"] != "passed"}
        assert not bad, (bad, text[-2000:])
        assert report["conformant"] and "output" not in report["iut"]  # no failure: no output carried
    assert "rt/dex3/right/cmd" in _by_id(right[0])["CMD-008"]["measurements"]["topic"]
    # side=both: one result per check, each hand judged on its own commands
    results = _by_id(both[0])
    assert both[0]["settings"]["side"] == "both" and len(results) == 9
    for check in CMD_CHECKS:
        r = results[check]
        assert r["message"].startswith("left: ") and "; right: " in r["message"], r["message"]
        assert set(r["measurements"]["hands"]) == {"left", "right"}
    rates = {h: m["topic"] for h, m in results["CMD-008"]["measurements"]["hands"].items()}
    assert rates == {"left": "rt/dex3/left/cmd", "right": "rt/dex3/right/cmd"}
    assert results["CMD-008"]["measurements"]["hands"]["right"]["rate_hz"] > 50
    # TYPE-001: every endpoint the driver announced on a Dex3 topic, both hands', reported once
    seen = {(e["endpoint"], e["topic"]) for e in results["TYPE-001"]["measurements"]["endpoints"]}
    assert {("reader", "rt/dex3/left/state"), ("reader", "rt/dex3/right/state"), ("writer", "rt/dex3/left/cmd"),
            ("writer", "rt/dex3/right/cmd")} <= seen
    assert not results["TYPE-001"]["message"].startswith("left: ")
    # the SDK's names: the harness publishes both hands' states there too
    seen = {(e["endpoint"], e["topic"]) for e in _by_id(right[0])["TYPE-001"]["measurements"]["endpoints"]}
    assert {("reader", "rt/lf/dex3/left/state"), ("reader", "rt/lf/dex3/right/state")} <= seen


def _diagnosed(waiting: tuple[dict, str], late_run: tuple[dict, str]) -> None:
    """A driver waiting on a state topic nobody publishes: the diagnosis, its output, TYPE-001's list."""
    (report, text), late = waiting, late_run[0]
    results = _by_id(report)
    r = results["CMD-001"]
    assert r["verdict"] == "failed" and r["message"] == "no HandCmd_ observed in the window"
    why = r["failure"]["diagnosis"]
    assert why.startswith("the IUT published nothing; discovery saw its writer(s) on rt/dex3/left/cmd, "
                          "rt/dex3/right/cmd and its reader(s) on rt/dex3/left/state, rt/dex3/rigth/state"), why
    assert "its reader on rt/dex3/rigth/state had no matching writer" in why
    assert ("Likely cause: the driver created a reader on rt/dex3/rigth/state; it is probably waiting for that "
            "hand's state") in why
    assert "rt/dex3/left/state had no" not in why and "rt/dex3/left/state matched" not in why  # that one is fed
    # the launched program's own output: in the JSON always, on the terminal with -v
    assert "teleop_driver: reading rt/dex3/left/state then rt/dex3/rigth/state" in report["iut"]["output"]
    assert "IUT OUTPUT" in text and "| teleop_driver: reading rt/dex3/left/state" in text
    # TYPE-001 lists the driver's endpoints on both hands' topics, not only side's
    seen = {(e["endpoint"], e["topic"]) for e in results["TYPE-001"]["measurements"]["endpoints"]}
    assert {("writer", "rt/dex3/right/cmd"), ("writer", "rt/dex3/left/cmd"), ("reader", "rt/dex3/left/state")} <= seen
    r = _by_id(late)["CMD-001"]
    assert r["verdict"] == "timeout" and "incompatible QoS" not in r["message"], r["message"]
    assert "the driver created no HandCmd_ writer within 3 s" in r["message"]
    assert "discovery saw its writer(s) on no topic and its reader(s) on rt/dex3/left/state, rt/dex3/rigth/state" in r["message"]
    assert "it is probably waiting for that hand's state" in r["message"]
    assert "teleop_driver: reading rt/dex3/left/state then rt/dex3/rigth/state" in r["message"]  # its output
