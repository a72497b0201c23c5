"""Status 6 (issue 9, item 5; docs/protocol.md A3): a bridge that refuses a status-6 command and one
that forwards it unchanged are both *acceptable* with A3 cited, a driver that sends one too;
``--accept status6=forward|refuse`` pins the behaviour; statuses 2-5 and 7 stay refused.

The bridges here are written from docs/protocol.md (P-BRIDGE-1/2, the frame layout of
docs/protocol.md), not from conformance.bridge: a small encoder of the 20-byte frame and the
seed's CRC32, judged by the pure checks over recorded frames and over the shim op.
"""

from __future__ import annotations

import pytest
from _docs_bridge import my_bridge  # tests/ is on sys.path (pytest's prepend import mode)

from conformance.checks.base import CheckContext
from conformance.checks.catalogue import PARAMS
from conformance.checks.observation import Observation, Sample, WireFrame, hold_command, plan_for
from conformance.checks.registry import codec_impl, observation_impl
from conformance.codec.scaling import load_profile
from conformance.hand.model import cmd_topic
from conformance.shim.outcome import Outcome
from conformance.shim.reference import VariantError, parse_variant
from conformance.suite.oracle import Oracle


def ctx(*accepts: str) -> CheckContext:
    return CheckContext(profile=load_profile("dex3"), params=PARAMS, accepts=accepts)


def _wire(forward_status6: bool) -> Observation:
    p = plan_for("bridge", "left")
    frames = [WireFrame(c.at_s + 0.01, f, k) for k, c in enumerate(p.commands)
              for f in my_bridge(c.msg, forward_status6=forward_status6)]
    return Observation(p, (0.0, p.duration_s), frames=frames)


def test_my_bridge_agrees_with_the_reference_on_valid_commands():
    v = observation_impl("BRIDGE-004")(_wire(False), ctx())
    assert v.verdict == "passed", v.detail  # the independent encoder is right, so the rest means something


@pytest.mark.parametrize("forward", [False, True])
def test_refusing_and_forwarding_status6_are_both_acceptable_citing_a3(forward):
    v = observation_impl("BRIDGE-005")(_wire(forward), ctx())
    assert v.verdict == "acceptable", v.detail
    assert "A3" in v.detail and ("forwarded unchanged" if forward else "refused") in v.detail
    assert "no valid frame followed any of the 4 invalid commands" in v.detail  # what was observed


@pytest.mark.parametrize("forward, pin, want", [(False, "refuse", "passed"), (True, "forward", "passed"),
                                                (False, "forward", "failed"), (True, "refuse", "failed")])
def test_accept_pins_the_status6_behaviour(forward, pin, want):
    v = observation_impl("BRIDGE-005")(_wire(forward), ctx(f"status6={pin}"))
    assert v.verdict == want, v.detail
    assert "A3" in v.detail


def test_status6_frames_that_are_not_the_command_forwarded_fail():
    obs = _wire(True)
    k = next(i for i, c in enumerate(obs.plan.commands) if c.label == "status-6")
    obs.frames = [f if f.after_command != k else WireFrame(f.t, f.data[:4] + "ff" + f.data[6:], k)
                  for f in obs.frames]
    assert observation_impl("BRIDGE-005")(obs, ctx()).verdict == "failed"


def test_accept_status6_is_a_known_variant():
    assert parse_variant("status6=forward") == ("status6", "forward")
    with pytest.raises(VariantError):
        parse_variant("status6=maybe")


@pytest.mark.parametrize("status, forward, want", [(6, False, "acceptable"), (6, True, "acceptable"),
                                                   (2, True, "failed"), (3, True, "failed"), (4, True, "failed"),
                                                   (5, True, "failed"), (7, True, "failed")])
def test_the_shim_bridge_check_reads_status6_the_same_way(status, forward, want):
    check = codec_impl("BRIDGE-002")
    c = next(c for c in check.cases(ctx()) if c.id == f"status-{status}")
    frames = my_bridge(c.args["hand_cmd"], forward_status6=forward, any_status=status != 6)
    got = Outcome(result={"frames": frames})
    expected = Oracle().expect("bridge.cmd_to_frames", c.args)
    j = check.judge(c.args, expected, got, {}, ctx())
    assert j.verdict.value == want, j.detail
    if want == "acceptable":
        assert "A3" in j.detail


def _driver_obs(cmds: list[dict]) -> Observation:
    p = plan_for("controller", "left")
    return Observation(p, (0.0, 2.0), [Sample(0.01 * k, cmd_topic("left"), c) for k, c in enumerate(cmds)])


def _with_status(status: int) -> dict:
    c = hold_command("left", 0.5)
    c["motor_cmd"] = [dict(m, mode=(m["mode"] & 0x8F) | status << 4) for m in c["motor_cmd"]]
    return c


def test_a_driver_sending_status6_is_acceptable_with_a3_and_undefined_statuses_fail():
    v = observation_impl("CMD-002")(_driver_obs([_with_status(1), _with_status(6)]), ctx())
    assert v.verdict == "acceptable" and "A3" in v.detail and "1 of 2 commands use status 6" in v.detail
    assert observation_impl("CMD-002")(_driver_obs([_with_status(6)]), ctx("status6=forward")).verdict == "passed"
    assert observation_impl("CMD-002")(_driver_obs([_with_status(6)]), ctx("status6=refuse")).verdict == "failed"
    for status in (2, 3, 4, 5, 7):
        assert observation_impl("CMD-002")(_driver_obs([_with_status(status)]), ctx()).verdict == "failed", status
