"""The stateful models: the bridge model passes on the reference bridge and catches a
NaN-actuating one; the hand model, over real DDS participants, passes on the simulated hand and
catches a hand whose timeout fires early, as a shrunk, saved and replayable finding."""

import os
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, settings
from hypothesis.stateful import run_state_machine_as_test

from conformance.adapters.dds_domain import free_domain
from conformance.adapters.spec import open_iut
from conformance.fuzz.campaign import Campaign, CampaignConfig, replay
from conformance.fuzz.findings import FindingStore
from conformance.fuzz.hand_target import HandTarget
from conformance.fuzz.stateful import bridge_machine, hand_machine

ROOT = Path(__file__).resolve().parents[1]
S = settings(max_examples=15, stateful_step_count=12, deadline=None, database=None, derandomize=True,
             suppress_health_check=list(HealthCheck))


def test_reference_bridge_keeps_every_invariant():
    run_state_machine_as_test(bridge_machine(lambda: open_iut("python:conformance.shim.reference:ReferenceHandler")),
                              settings=S)


def test_nan_actuating_bridge_breaks_an_invariant(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))
    with pytest.raises(AssertionError, match="actuation|changed"):
        run_state_machine_as_test(bridge_machine(lambda: open_iut("python:fixtures.mutants.fuzz_nan_bridge:Handler")),
                                  settings=settings(S, max_examples=60, phases=[Phase.generate]))


# -- the hand over DDS: real participants on a free domain, the judge reads received states -------
HAND_SETTINGS = settings(max_examples=3, stateful_step_count=5, deadline=None, database=None, derandomize=True,
                         suppress_health_check=list(HealthCheck), phases=[Phase.generate])


def _early_mutant() -> tuple[str, dict]:
    launch = f"{sys.executable} -m fixtures.mutants.hand_timeout_early --domain {{domain}} --side {{side}}"
    return f"dds:role=hand,side=left,domain={free_domain()}", {"launch": launch, "discovery_timeout": 5}


@pytest.mark.dds
def test_the_simulated_hand_keeps_every_invariant_over_dds():
    """The < 20 s bound is a hang guard. Measured (6 runs, each ~10 s, so not 200; 2 busy-loop
    processes on 2 cores, the machine shared by 8 engineers, so pessimistic): 9.30..11.16 s,
    spread 1.86 s: margin 8.8 s, 4.7x the spread; kept."""
    t0 = time.monotonic()
    with HandTarget("sim") as target:
        run_state_machine_as_test(hand_machine(target), settings=HAND_SETTINGS)
        assert target.judge.states > 50 and target.commands >= 3  # it was judged on real samples
        if target.inconclusive:  # a busy machine: the harness too late to judge a timeout, said so, not a finding
            warnings.warn(f"{len(target.inconclusive)} timeout(s) inconclusive, the harness itself was late: "
                          f"{target.inconclusive[:3]}", stacklevel=1)
    assert time.monotonic() - t0 < 20


@pytest.mark.dds
def test_the_hand_machine_catches_a_hand_that_times_out_early(monkeypatch):
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the mutant is launched as a program
    spec, opts = _early_mutant()
    with HandTarget(spec, opts) as target, pytest.raises(AssertionError, match="timeout-early"):
        run_state_machine_as_test(hand_machine(target), settings=HAND_SETTINGS)


@pytest.mark.dds
def test_a_hand_campaign_finding_is_shrunk_saved_and_replayed(tmp_path, monkeypatch):
    """The early-timeout mutant (fixtures/mutants/hand_timeout_early.py, launched next to dds:):
    found, shrunk to the stop command and the silence after it, replayed by the one-line command
    over the same transport (exit 1, reproduces), and not reproduced by the correct simulator.

    The wall-clock bound is a hang guard (the shrink budget is 8 s). Measured (6 runs, ~10 s each,
    so not 200; 2 busy-loop processes on 2 cores, the machine shared by 8 engineers, so
    pessimistic): 8.44..13.69 s, spread 5.25 s; the former 20 s left 6.3 s, under 3x the spread,
    so it is now 30 s (worst + 3x spread). since_armed_s is the mutant's 0.5 s timeout judged from
    the samples' timestamps, so it stays strict."""
    monkeypatch.setenv("PYTHONPATH", str(ROOT))
    t0 = time.monotonic()
    spec, opts = _early_mutant()
    r = Campaign(CampaignConfig(iut=spec, iut_options=opts, target="hand", cases=3, steps=5, seed=0, shrink_s=8,
                                findings=str(tmp_path), progress=False)).run()
    assert [f.signature for f in r.findings] == ["differential:hand:timeout-early"]
    f = r.findings[0]
    steps = f.case["args"]["steps"]
    assert f.shrunk and [s.get("why") for s in steps] == ["stop", "closing"]
    assert 0.5 <= f.got["evidence"]["since_armed_s"] < 0.6
    assert FindingStore(tmp_path).load(f.id).case == f.case
    done = subprocess.run([sys.executable, "-m", "conformance", "fuzz", "--findings", str(tmp_path), "replay", f.id],
                          cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True,
                          timeout=30, check=False)
    assert done.returncode == 1 and "reproduces: [differential] differential:hand:timeout-early" in done.stdout, done
    assert replay(f, "sim").flag is None  # the correct simulator: does not reproduce
    assert time.monotonic() - t0 < 30


def test_the_hand_target_needs_a_hand_over_dds():
    from conformance.cli import main

    assert main(["fuzz", "--target", "hand", "--iut", "python:conformance.shim.reference:ReferenceHandler",
                 "--cases", "2"]) == 2
    assert main(["fuzz", "--target", "hand", "--allow-hardware", "--cases", "2"]) == 2  # hardware: bridge only


@pytest.mark.dds
def test_a_silent_hand_is_unreachable(capsys):
    from conformance.cli import main

    code = main(["fuzz", "--target", "hand", "--iut", f"dds:role=hand,side=left,domain={free_domain()}",
                 "--iut-opt", "discovery_timeout=1", "--cases", "2"])
    assert code == 3 and "silence" in capsys.readouterr().err
