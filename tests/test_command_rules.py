"""Every check judges every rule of the clause it cites (issue 24): the rules come from the one
acceptance function (``conformance.hand.command``: ``RULES``, and the ``Refusal`` it returns names
one), and each role's plan sends one command per rule, in that order, so a new rule added there
cannot be left out of the bridge role (BRIDGE-005/004) or the hand role (STATE-008).

Pure: the plans and the checks over recorded observations; the programs are the mutants'
(fixtures/mutants, swept by tests/test_mutants.py) and tests/test_fuzz_agrees.py.
"""

from __future__ import annotations

import math

import pytest

from conformance.bridge import BridgeRejected, cmd_to_frames
from conformance.checks.base import CheckContext
from conformance.checks.catalogue import PARAMS
from conformance.checks.observation import Observation, Sample, WireFrame, plan_for
from conformance.checks.registry import observation_impl
from conformance.codec.scaling import load_profile
from conformance.hand.command import (
    BRIDGE_NEGATIVE_GAINS,
    HAND_NEGATIVE_GAINS,
    RULES,
    NegativeGains,
    Rule,
    command_refusal,
)
from conformance.hand.model import limits, state_topics
from conformance.idl import hand_cmd_from_json
from conformance.idl.types import make_hand_cmd

CTX = CheckContext(profile=load_profile("dex3"), params=PARAMS)


def _rule(msg: dict, choice: NegativeGains) -> Rule | None:
    why = command_refusal(hand_cmd_from_json(msg), negative_gains=choice)
    return None if why is None else why.rule


# --------------------------------------------------------------------------- the one rule


def test_the_refusal_names_its_rule_motor_and_field() -> None:
    ok = make_hand_cmd(q=0.1)
    assert command_refusal(ok, negative_gains=HAND_NEGATIVE_GAINS) is None
    six = command_refusal(make_hand_cmd(motors=6), negative_gains=HAND_NEGATIVE_GAINS)
    assert (six.kind, six.rule, six.motor, six.field) == ("invalid", Rule.MOTOR_COUNT, None, None)
    ok.motor_cmd[3].mode = 0x15
    ids = command_refusal(ok, negative_gains=HAND_NEGATIVE_GAINS)
    assert (ids.kind, ids.rule, ids.motor, ids.field) == ("invalid", Rule.MODE_ID, 3, "mode")
    ok.motor_cmd[3].mode = 0x33
    st = command_refusal(ok, negative_gains=HAND_NEGATIVE_GAINS)
    assert (st.rule, st.motor, str(st)) == (Rule.MODE_STATUS, 3, "motor_cmd[3].mode 0x33 has status 3, not LOCK or FOC")
    ok.motor_cmd[3].mode = 0x13
    ok.motor_cmd[5].tau = math.inf
    nan = command_refusal(ok, negative_gains=HAND_NEGATIVE_GAINS)
    assert (nan.kind, nan.rule, nan.motor, nan.field) == ("nan", Rule.NON_FINITE, 5, "tau")
    ok.motor_cmd[5].tau = 0.0
    ok.motor_cmd[2].kd = -0.1
    neg = command_refusal(ok, negative_gains=NegativeGains.REFUSE)
    assert (neg.rule, neg.motor, neg.field) == (Rule.NEGATIVE_GAIN, 2, "kd")
    assert command_refusal(ok, negative_gains=NegativeGains.ACTUATE) is None
    assert [r.value for r in RULES] == ["motor-count", "mode-id", "mode-status", "non-finite", "negative-gain"]


def test_the_reference_bridge_hands_on_the_refusal() -> None:
    try:
        cmd_to_frames(make_hand_cmd(motors=6), CTX.profile)
    except BridgeRejected as exc:
        assert exc.refusal is not None and exc.refusal.rule is Rule.MOTOR_COUNT
    else:
        raise AssertionError("the reference bridge actuated 6 motor commands")


# --------------------------------------------------------------------------- every plan, every rule


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_bridge_plan_sends_one_command_per_rule_in_the_order_they_apply(side: str) -> None:
    """Judged with a hand's choice for A22 (refuse) so the negative-gain command counts: the
    bridge's own choice (actuate) makes it a valid command, which BRIDGE-004 judges."""
    plan = plan_for("bridge", side)
    broken = [_rule(c.msg, NegativeGains.REFUSE) for c in plan.commands]
    rules = [r for r in broken if r is not None]
    assert list(dict.fromkeys(rules)) == list(RULES), rules  # every rule, in RULES order
    for c, r in zip(plan.commands, broken):
        if r is Rule.NEGATIVE_GAIN:
            assert _rule(c.msg, BRIDGE_NEGATIVE_GAINS) is None and c.valid  # A22: the bridge actuates it
        elif r is not None and c.label != "status-6":
            assert not c.valid


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_hand_plan_sends_one_command_per_rule_in_the_order_they_apply(side: str) -> None:
    plan = plan_for("hand-timeout", side)
    rules = [_rule(c.msg, HAND_NEGATIVE_GAINS) for c in plan.commands]
    assert list(dict.fromkeys(r for r in rules if r is not None)) == list(RULES)
    assert rules[0] is None and rules[-1] is None  # a valid hold before them and after them (STATE-005)
    assert all(_rule(c.msg, HAND_NEGATIVE_GAINS) is None for c in plan_for("hand-timeout", side, hardware=True).commands)


# --------------------------------------------------------------------------- the checks name the rule


def _bridge_obs(forward: set[str]) -> Observation:
    """A bridge that answers like the reference and also actuates the commands whose rule is in ``forward``."""
    from conformance.codec.frame import MotorCmdFrame
    from conformance.codec.mode import RisMode

    p = plan_for("bridge", "left")
    frames = []
    for k, c in enumerate(p.commands):
        cmd = hand_cmd_from_json(c.msg)
        rule = _rule(c.msg, BRIDGE_NEGATIVE_GAINS)
        if rule is None:
            frames += [WireFrame(c.at_s + 0.01, f.hex(), k) for f in cmd_to_frames(cmd, CTX.profile)]
        elif rule.value in forward:
            frames += [WireFrame(c.at_s + 0.01, MotorCmdFrame(RisMode.from_byte(m.mode), **CTX.profile.to_raw(
                tau=m.tau, dq=m.dq, q=m.q, kp=m.kp, kd=m.kd)).encode().hex(), k) for m in cmd.motor_cmd]
    return Observation(p, (0.0, p.duration_s), frames=frames)


@pytest.mark.parametrize("rule", ["mode-id", "mode-status"])
def test_bridge_005_fails_a_forwarded_rule_and_names_it(rule: str) -> None:
    v = observation_impl("BRIDGE-005")(_bridge_obs({rule}), CTX)
    assert v.verdict == "failed" and f"rule {rule} " in v.detail and v.evidence["rule"] == rule, v
    assert v.diagnosis == "actuation on invalid input"
    good = observation_impl("BRIDGE-005")(_bridge_obs(set()), CTX)
    assert good.verdict == "acceptable"  # status 6 refused (A3)
    assert good.measurements["rules"] == ["motor-count", "mode-id", "mode-status", "non-finite"]  # status 6: A3


def _hand_obs(follow: set[Rule]) -> Observation:
    """A first-order hand (time constant 20 ms, states at 200 Hz) that follows the hand-timeout
    plan's commands, refusing every invalid one except those whose rule is in ``follow``."""
    p = plan_for("hand-timeout", "left")
    lo, hi = limits("left")
    q = [(a + b) / 2 for a, b in zip(lo, hi)]
    target = list(q)
    samples = [Sample(c.at_s, p.cmd_topic, c.msg, "harness") for c in p.commands]
    cmds = list(p.commands)
    t, dt = 0.0, 0.005
    while t < 1.4:
        while cmds and cmds[0].at_s <= t:
            c = cmds.pop(0)
            rule = _rule(c.msg, HAND_NEGATIVE_GAINS)
            if rule is None or rule in follow:
                target = [min(max(float(m["q"]), lo[i]), hi[i]) for i, m in enumerate(c.msg["motor_cmd"])]
        q = [x + (g - x) * (1 - math.exp(-dt / 0.02)) for x, g in zip(q, target)]
        t = round(t + dt, 6)
        samples.append(Sample(t, state_topics("left")[0], {"motor_state": [{"q": x, "mode": 1} for x in q]}))
    return Observation(p, (0.0, 1.4), sorted(samples, key=lambda s: s.t))


@pytest.mark.parametrize("rule", [r for r in RULES if r is not Rule.MOTOR_COUNT])
def test_state_008_fails_a_hand_that_follows_one_rule_and_names_it(rule: Rule) -> None:
    v = observation_impl("STATE-008")(_hand_obs({rule}), CTX)
    assert v.verdict == "failed" and f"rule {rule.value} " in v.detail, v
    good = observation_impl("STATE-008")(_hand_obs(set()), CTX)
    assert good.verdict == "passed" and good.measurements["rules"] == [r.value for r in RULES], good
