"""DDS-role verdicts against drivers and hands written elsewhere (fixtures/iuts, from the docs),
over real Cyclone participants on loopback, each on its own free domain:

- slow drivers (the seed's grip demo publishes once per second) are observed until they have
  sent ``[params.observe] min_commands``, within a cap a 0.5 Hz driver fits in; a fast one is
  observed exactly as long as before; one command and then nothing is judged on that one command
  and CMD-008 says a rate needs two; a driver that never writes ends at the cap;
- a hand on the wrong state topic (the other side's, the other name) is diagnosed as such, in
  the time a correct hand's run takes;
- hands that are not first-order (a second-order servo that overshoots, a dead band with a rate
  limit) pass every hand check and keep the hand fuzzer's invariants.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, settings
from hypothesis.stateful import run_state_machine_as_test

from conformance.adapters.dds_domain import free_domain
from conformance.checks.catalogue import PARAMS

pytestmark = pytest.mark.dds
ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
MIN_COMMANDS = PARAMS["observe"]["min_commands"]
CAP_S = PARAMS["observe"]["max_observe_s"]


@pytest.fixture(autouse=True)
def _repo_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the fixtures are launched as programs
    monkeypatch.chdir(ROOT)


def _start(role: str, launch: str, spec_extra: str, out: Path) -> subprocess.Popen[bytes]:
    argv = [PY, "-m", "conformance", "run", "--role", role, "--no-progress", "--iut",
            f"dds:role={role},side=left,domain={free_domain()}{spec_extra}", "--iut-opt", f"launch={launch}",
            "--report-json", str(out)]
    return subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _parallel(tmp_path: Path, *runs: tuple) -> list[tuple[dict, float, float]]:
    """Each run ``(role, launch[, spec_extra])`` as ``dex3-conformance run`` in its own process (on
    its own domain), all at once: (results by check id, seconds the suite run took, seconds its first
    observation window lasted, from the rate check's measurements)."""
    started = [(_start(r[0], r[1], r[2] if len(r) > 2 else "", tmp_path / f"{k}.json"), tmp_path / f"{k}.json")
               for k, r in enumerate(runs)]
    out = []
    for (proc, path), run in zip(started, runs):
        try:
            proc.wait(timeout=60)
        finally:
            proc.kill()
        assert path.exists(), (run, proc.stderr.read().decode()[-2000:] if proc.stderr else "")
        report = json.loads(path.read_text())
        took = report["duration_s"]  # the run's own time (discovery and observations), not start-up
        results = {r["id"]: r for r in report["results"]}
        rate = results["CMD-008" if run[0] == "controller" else "STATE-006"]["measurements"]
        out.append((results, took, rate["window_s"]))
    return out


def _driver(*args: str) -> str:
    return f"{PY} -m fixtures.iuts.slow_driver --domain {{domain}} --side {{side}} " + " ".join(args)


# --------------------------------------------------------------------------- slow drivers
def test_slow_drivers_are_observed_until_enough_commands_came_and_a_fast_one_no_longer(tmp_path: Path) -> None:
    one_hz, half_hz, fast = _parallel(tmp_path,
        ("controller", _driver("--period", "1.0")),  # the seed's grip demo
        ("controller", _driver("--period", "2.0")),
        ("controller", f"{PY} -m fixtures.mutants.driver_correct --domain {{domain}} --side {{side}}"))
    for results, _, _ in (one_hz, half_hz, fast):
        bad = {c: (r["verdict"], r["message"]) for c, r in results.items() if r["verdict"] != "passed"}
        assert not bad, bad
    for results, _, window in (one_hz, half_hz):
        assert results["CMD-008"]["measurements"]["samples"] >= MIN_COMMANDS  # judged on enough, not on one
        assert f"{MIN_COMMANDS} commands judged" in results["CMD-001"]["message"]
        assert window < CAP_S  # ended when enough had come (late arrival), not at the cap
    assert 0.9 <= one_hz[0]["CMD-008"]["measurements"]["rate_hz"] <= 1.1
    assert 0.45 <= half_hz[0]["CMD-008"]["measurements"]["rate_hz"] <= 0.55
    assert half_hz[2] > 2 * (MIN_COMMANDS - 2)  # it did wait for the slow commands
    assert fast[2] == pytest.approx(2.0, abs=0.2)  # early arrival: the fast driver's window is as before
    assert fast[0]["CMD-008"]["measurements"]["samples"] > 100


def test_one_command_then_nothing_and_a_driver_that_never_writes(tmp_path: Path) -> None:
    once, never = _parallel(tmp_path,("controller", _driver("--count", "1", "--delay", "1.0", "--lifetime", "30")),
                            ("controller", _driver("--delay", "100", "--lifetime", "120")))
    r = once[0]["CMD-008"]
    assert r["verdict"] == "failed" and "no rate can be computed from one sample" in r["message"]
    assert "0.0 Hz" not in r["message"]
    assert once[0]["CMD-001"]["verdict"] == "passed" and "1 command judged" in once[0]["CMD-001"]["message"]
    assert once[2] < CAP_S  # the driver exited: no more commands can come, the window closes
    assert never[2] == pytest.approx(CAP_S, abs=0.5)  # nothing at all: the cap ends the wait
    assert never[0]["CMD-008"]["verdict"] == "failed" and never[0]["CMD-001"]["verdict"] == "failed"


# --------------------------------------------------------------------------- hands on a wrong topic
SIM = f"{PY} -m conformance sim --domain {{domain}} --side {{side}}"


def _mutant(name: str) -> str:
    return f"{PY} -m fixtures.mutants.{name} --domain {{domain}} --side {{side}}"


def test_a_hand_on_a_wrong_topic_is_diagnosed_in_the_time_a_correct_run_takes(tmp_path: Path) -> None:
    correct, side, family = _parallel(tmp_path,
        ("hand", SIM),
        ("hand", _mutant("hand_state_other_side")),
        ("hand", _mutant("hand_state_lf_family"), ",state_topic=rt/dex3/left/state"))
    assert all(r["verdict"] == "passed" for r in correct[0].values())
    for (results, took, _), topic in ((side, "rt/dex3/right/state"), (family, "rt/lf/dex3/left/state")):
        r = results["STATE-007"]
        assert r["verdict"] == "failed" and r["failure"]["diagnosis"] == f"the left hand's states are published on {topic}"
        others = {c: v["verdict"] for c, v in results.items() if c != "STATE-007"}
        assert set(others.values()) == {"passed"}, others  # one cause, one failing check
        # as long as a correct run, give or take the load of three runs at once; the bug this rules
        # out waited the whole 10 s discovery bound per plan (20 s per run) and blamed the QoS
        assert took <= correct[1] + 3.0, (took, correct[1])


def test_the_seeds_name_where_the_sdk_name_is_pinned_is_diagnosed_too(tmp_path: Path) -> None:
    [(results, _, _)] = _parallel(tmp_path, ("hand", SIM, ",state_topic=rt/lf/dex3/left/state"))
    r = results["STATE-007"]
    assert r["verdict"] == "failed"
    assert r["failure"]["diagnosis"] == "the left hand's states are published on rt/dex3/left/state"


# --------------------------------------------------------------------------- hands that are not first-order
def _servo(kind: str) -> str:
    return f"{PY} -m fixtures.iuts.servo_hand --domain {{domain}} --side {{side}} --servo {kind}"


def test_second_order_and_dead_band_hands_pass_every_hand_check(tmp_path: Path) -> None:
    for results, _, _ in _parallel(tmp_path, ("hand", _servo("second-order")), ("hand", _servo("dead-band"))):
        bad = {c: (r["verdict"], r["message"]) for c, r in results.items() if r["verdict"] != "passed"}
        assert not bad, bad
        assert results["STATE-002"]["measurements"]["settled_phases"] == 3


@pytest.mark.parametrize("kind", ["second-order", "dead-band"])
def test_hands_that_are_not_first_order_keep_the_fuzzers_invariants(kind: str) -> None:
    from conformance.fuzz.hand_target import HandTarget
    from conformance.fuzz.stateful import hand_machine

    s = settings(max_examples=3, stateful_step_count=6, deadline=None, database=None, derandomize=True,
                 suppress_health_check=list(HealthCheck), phases=[Phase.generate])
    with HandTarget(f"dds:role=hand,side=left,domain={free_domain()}", {"launch": _servo(kind),
                                                                         "discovery_timeout": 10}) as target:
        run_state_machine_as_test(hand_machine(target), settings=s)
        assert target.judge.states > 50 and target.commands >= 3


def test_the_hand_fuzzer_refuses_a_hand_on_a_wrong_topic_and_says_where_its_states_are() -> None:
    from conformance.fuzz.hand_target import HandTarget
    from conformance.iut import IutUnreachable

    with pytest.raises(IutUnreachable, match="the left hand's states are published on rt/dex3/right/state"):
        HandTarget(f"dds:role=hand,side=left,domain={free_domain()}",
                   {"launch": _mutant("hand_state_other_side"), "discovery_timeout": 10})
