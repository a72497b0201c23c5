"""Both hands in one controller run (issue 24), without DDS: the spec's ``side=both``, each hand's
view of one observation, one result per check with the worse hand's verdict, and the silence
diagnosis from the driver's endpoints (the DDS runs are tests/test_dds_teleop.py's)."""

from __future__ import annotations

import pytest

from conformance.adapters.dds_config import target_from_body
from conformance.adapters.spec import IutSpecError
from conformance.checks.catalogue import get
from conformance.checks.observation import IutEndpoint, Observation, Sample, hand_view, hold_command, plan_for
from conformance.checks.roles.common import silence_diagnosis
from conformance.suite.inputs import RunInputs, run_settings
from conformance.suite.results import RunSettings, SuiteUsageError
from conformance.suite.runner import run_suite


def test_side_both_is_a_controller_spec_and_a_pinned_state_name_pins_its_family() -> None:
    t = target_from_body("role=controller,side=both,domain=5,state_topic=rt/lf/dex3/right/state")
    assert t.hands == ("left", "right") and t.hands_played == ("left", "right")
    assert t.state_topics_of("left") == ("rt/lf/dex3/left/state",)
    one = target_from_body("role=controller,side=right,domain=5")
    assert one.hands == ("right",) and one.hands_played == ("left", "right")  # the robot's whole hand service
    assert one.state_topics_of("left") == ("rt/dex3/left/state", "rt/lf/dex3/left/state")
    assert target_from_body("role=hand,side=left,domain=5").hands_played == ("left",)
    with pytest.raises(IutSpecError, match="side=both judges a driver's commands"):
        target_from_body("role=hand,side=both,domain=5")
    with pytest.raises(SuiteUsageError, match="--side both"):
        run_settings(RunInputs(iut="sim", side="both"))


def _obs(left_q: float, right_q: float, endpoints: list[IutEndpoint] | None = None) -> Observation:
    plan = plan_for("controller", "both")
    cmds = []
    for k in range(6):
        for side, q in (("left", left_q), ("right", right_q)):
            msg = hold_command(side, 0.5)
            msg["motor_cmd"][3]["q"] = q
            cmds.append(Sample(1.0 + 0.01 * k, f"rt/dex3/{side}/cmd", msg))
    return Observation(plan, (1.0, 3.0), cmds, endpoints=endpoints or [])


class _Recorded:
    """An adapter that hands back one recorded observation (a dual-hand driver's)."""

    roles = frozenset({"controller"})

    def __init__(self, obs: Observation) -> None:
        self.obs = obs

    def observe(self, plan: object) -> Observation:
        return self.obs


def test_each_hand_is_judged_on_its_own_commands_and_the_worse_one_is_the_result() -> None:
    obs = _obs(-0.5, 3.0)  # middle_0 = -0.5 fits the left hand; 3.0 is beyond the right hand's 1.57
    left = hand_view(obs, "left")
    assert left.plan.side == "left" and left.plan.cmd_topic == "rt/dex3/left/cmd"
    assert {s.topic for s in left.samples} == {"rt/dex3/left/cmd"}
    settings = RunSettings(iut="dds:role=controller,side=both,domain=5", side="both")
    report = run_suite(_Recorded(obs), [get("CMD-004"), get("CMD-007"), get("TYPE-001")], settings)
    r4, r7, rt = report.results
    assert r4.verdict.value == "failed" and r4.message.startswith("left: 6 commands judged: every q inside")
    assert "; right: command " in r4.message and "outside the right hand's limits" in r4.message
    assert r4.failure is not None and r4.failure.input == {"plan": "controller", "side": "right"}
    assert set(r4.measurements["hands"]) == {"left", "right"}
    assert r7.verdict.value == "passed" and r7.message.count("6 commands judged") == 2
    assert not rt.message.startswith("left: ")  # the endpoints are judged once, not per hand
    assert len(report.results) == 3 and report.exit_code() == 1
    from conformance.report import html

    page = html.render(run_suite(_Recorded(obs), [get("CMD-004")], settings))
    assert "no picture" not in page and "<h4>left hand</h4>" in page and "<h4>right hand</h4>" in page


def test_silence_names_the_readers_that_got_nothing_and_the_likely_cause() -> None:
    eps = [IutEndpoint("rt/dex3/left/cmd", "writer", "HandCmd_", True),
           IutEndpoint("rt/dex3/left/state", "reader", "HandState_", True),
           IutEndpoint("rt/dex3/right/state", "reader", "HandState_", True),
           IutEndpoint("rt/dex3/rigth/state", "reader", "HandState_", False)]
    sent = [Sample(1.1, "rt/dex3/left/state", {}, "harness")]
    obs = Observation(plan_for("controller", "left"), (1.0, 3.0), sent, endpoints=eps)
    why = silence_diagnosis(obs)
    assert why.startswith("the IUT published nothing; discovery saw its writer(s) on rt/dex3/left/cmd and its "
                          "reader(s) on rt/dex3/left/state, rt/dex3/right/state, rt/dex3/rigth/state")
    assert "its reader on rt/dex3/right/state matched the harness's writer but got no sample in the window" in why
    assert "its reader on rt/dex3/rigth/state had no matching writer" in why
    assert "rt/dex3/left/state had" not in why and "rt/dex3/left/state matched" not in why
    assert why.endswith("the driver created a reader on rt/dex3/rigth/state; it is probably waiting for that "
                        "hand's state")
    fed = Observation(obs.plan, obs.window, [*sent, Sample(1.2, "rt/dex3/right/state", {}, "harness")],
                      endpoints=eps[:3])
    assert "the cause is inside the driver" in silence_diagnosis(fed)
    assert silence_diagnosis(Observation(obs.plan, obs.window)) == "the IUT published nothing"  # offline
