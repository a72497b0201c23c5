"""One rule decides whether a HandCmd_ may actuate: the reference bridge, the simulated hand and
the fuzzer's hand model all ask conformance.hand.command, and differ only in the A22 choice
(negative gains), which each names (docs/protocol.md A22, docs/dds.md "The simulated hand")."""

import math

import pytest

from conformance.bridge import BridgeRejected, cmd_to_frames
from conformance.codec.scaling import load_profile
from conformance.fuzz.hand import command_problem as judge_problem
from conformance.hand.command import (
    BRIDGE_NEGATIVE_GAINS,
    HAND_NEGATIVE_GAINS,
    NegativeGains,
    command_refusal,
)
from conformance.idl.types import make_hand_cmd
from conformance.sim.model import command_problem as sim_problem

DEX3 = load_profile("dex3")


def _bridge_accepts(cmd) -> bool:
    try:
        cmd_to_frames(cmd, DEX3)
    except BridgeRejected:
        return False
    return True


def _cmd(**kw):
    c = make_hand_cmd(q=0.1, kp=1.5, kd=0.1)
    for name, (i, value) in kw.items():
        setattr(c.motor_cmd[i], name, value)
    return c


CASES = [
    ("valid", make_hand_cmd(q=0.1, kp=1.5, kd=0.1), True),
    ("six motors", make_hand_cmd(q=0.1, kp=1.5, motors=6), False),
    ("eight motors", make_hand_cmd(q=0.1, kp=1.5, motors=8), False),
    ("id 2 at 3", _cmd(mode=(3, 0x12)), False),
    ("status 6", _cmd(mode=(1, 0x61)), False),
    ("status 2", _cmd(mode=(0, 0x20)), False),
    ("nan q", _cmd(q=(4, math.nan)), False),
    ("inf kd", _cmd(kd=(6, math.inf)), False),
    ("lock with timeout", make_hand_cmd(q=0.1, kp=1.5, status=0, timeout=True), True),
]


@pytest.mark.parametrize("name, cmd, ok", CASES, ids=[c[0] for c in CASES])
def test_bridge_simulator_and_judge_agree(name, cmd, ok):
    assert _bridge_accepts(cmd) is ok
    assert (sim_problem(cmd) is None) is ok
    assert (judge_problem(cmd) is None) is ok


@pytest.mark.parametrize("field", ["kp", "kd"])
def test_negative_gains_are_the_one_visible_difference(field):
    cmd = _cmd(**{field: (2, -0.5)})
    # A22: the codec and the reference bridge encode a negative gain, a hand refuses the command.
    assert BRIDGE_NEGATIVE_GAINS is NegativeGains.ACTUATE and HAND_NEGATIVE_GAINS is NegativeGains.REFUSE
    assert _bridge_accepts(cmd)
    assert "negative gain" in sim_problem(cmd) and "negative gain" in judge_problem(cmd)
    assert command_refusal(cmd, negative_gains=NegativeGains.ACTUATE) is None
    refusal = command_refusal(cmd, negative_gains=NegativeGains.REFUSE)
    assert refusal is not None and refusal.kind == "invalid" and "motor_cmd[2]" in refusal.message


def test_the_choice_has_no_default():
    with pytest.raises(TypeError):
        command_refusal(make_hand_cmd())  # type: ignore[call-arg]


def test_structure_is_judged_before_values_for_every_caller():
    cmd = _cmd(q=(0, math.nan), mode=(5, 0x16))  # a NaN at motor 0, a wrong id at motor 5
    with pytest.raises(BridgeRejected, match=r"motor_cmd\[5\]") as e:
        cmd_to_frames(cmd, DEX3)
    assert e.value.kind == "invalid"
    assert "motor_cmd[5]" in sim_problem(cmd) and "motor_cmd[5]" in judge_problem(cmd)


def test_status6_forward_is_the_bridge_variant_only_when_asked():
    cmd = _cmd(mode=(1, 0x61))
    assert command_refusal(cmd, negative_gains=NegativeGains.ACTUATE) is not None
    assert command_refusal(cmd, negative_gains=NegativeGains.ACTUATE, status6="forward") is None
    with pytest.raises(ValueError, match="status6"):
        command_refusal(cmd, negative_gains=NegativeGains.ACTUATE, status6="maybe")
