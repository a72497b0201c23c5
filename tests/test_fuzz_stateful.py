"""The stateful hand+bridge model passes on the reference bridge and catches a NaN-actuating one."""

from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, settings
from hypothesis.stateful import run_state_machine_as_test

from conformance.adapters.spec import open_iut
from conformance.fuzz.stateful import bridge_machine

ROOT = Path(__file__).resolve().parents[1]
S = settings(max_examples=15, stateful_step_count=12, deadline=None, database=None, derandomize=True,
             suppress_health_check=list(HealthCheck))


def test_reference_bridge_keeps_every_invariant():
    run_state_machine_as_test(bridge_machine(lambda: open_iut("python:conformance.adapters.reference:ReferenceHandler")),
                              settings=S)


def test_nan_actuating_bridge_breaks_an_invariant(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))
    with pytest.raises(AssertionError, match="actuation|changed"):
        run_state_machine_as_test(bridge_machine(lambda: open_iut("python:fixtures.mutants.fuzz_nan_bridge:Handler")),
                                  settings=settings(S, max_examples=60, phases=[Phase.generate]))
