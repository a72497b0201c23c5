"""The simulated hand's pure model (conformance/sim/model.py): first-order response inside the
joint limits, the 1 s timeout protection of P-MODE-4 / P-TIMEOUT-1 (A13), whole-command rejection of
invalid commands (P-BRIDGE-2), pressure readings per P-PRESS-1, and the fast state encoder
proved equal to the reference codec. No DDS, no clock: times are data."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conformance.codec.f32 import to_f32
from conformance.codec.mode import RisMode
from conformance.hand.model import PressureClass, classify_pressure, limits
from conformance.idl.cdr import encode_hand_state
from conformance.idl.types import make_hand_cmd
from conformance.sim.model import (
    NS,
    SimParams,
    advance,
    apply_command,
    hand_state,
    initial_state,
    state_values,
)
from conformance.sim.wire import StatePacker

P = SimParams("left", time_constant_s=0.05)
MS = 1_000_000


def cmd(q=0.0, *, kp=1.5, timeout=False, status=1, **kw):
    return make_hand_cmd(q=q, kp=kp, kd=0.1, timeout=timeout, status=status, **kw)


def qs(state):
    return [m.q for m in state.motors]


def timed_out(state):
    return [RisMode.from_byte(m.mode).timeout for m in hand_state(state, P).motor_state]


def test_initial_pose_is_mid_range_and_nothing_is_driven():
    s = initial_state(P, 0)
    lo, hi = limits("left")
    assert qs(s) == [to_f32((a + b) / 2) for a, b in zip(lo, hi)]
    later = advance(s, 10 * NS, P)
    assert qs(later) == qs(s) and timed_out(later) == [False] * 7
    assert [m.mode for m in hand_state(s, P).motor_state] == list(range(7))  # id i, LOCK, no timeout


def test_first_order_response_toward_the_commanded_position():
    s = initial_state(SimParams("left", initial_q=(0.0,) * 7), 0)
    p0 = SimParams("left", initial_q=(0.0,) * 7)
    s = apply_command(s, cmd(q=[0.5, 0.5, 1.0, -1.0, -1.0, -1.0, -1.0]), 0, p0)
    one_tau = advance(s, 50 * MS, p0)
    # q(T) = target (1 - e^-1): 63.2 % of the way after one time constant
    assert one_tau.motors[0].q == pytest.approx(0.5 * (1 - math.exp(-1)), abs=1e-6)
    assert one_tau.motors[0].dq == pytest.approx((0.5 - one_tau.motors[0].q) / 0.05, rel=1e-5)
    # stepping in pieces gives the same state as one step (pure, exact exponential)
    stepped = s
    for k in range(1, 11):
        stepped = advance(stepped, k * 5 * MS, p0)
    assert qs(stepped) == pytest.approx(qs(one_tau), abs=1e-6)
    assert advance(one_tau, 10 * NS, p0).motors[0].q == pytest.approx(0.5, abs=1e-6)


@settings(max_examples=60, deadline=None)
@given(side=st.sampled_from(["left", "right"]),
       targets=st.lists(st.floats(-10, 10, allow_nan=False), min_size=7, max_size=7),
       dt_ms=st.integers(1, 5000))
def test_joints_never_leave_their_limits(side, targets, dt_ms):
    p = SimParams(side)
    s = apply_command(initial_state(p, 0), cmd(q=targets), 0, p)
    lo, hi = limits(side)
    for t in (dt_ms * MS // 3, dt_ms * MS, 20 * NS):
        s = advance(s, t, p)
        assert all(lo[i] <= m.q <= hi[i] for i, m in enumerate(s.motors)), qs(s)


def test_lock_and_zero_gain_commands_hold_the_joint():
    s = advance(apply_command(initial_state(P, 0), cmd(q=0.5), 0, P), 20 * MS, P)
    held = qs(s)
    locked = advance(apply_command(s, cmd(q=-0.5, status=0), 20 * MS, P), NS, P)
    assert qs(locked) == held
    stop = advance(apply_command(s, cmd(q=0.0, kp=0.0, timeout=True), 20 * MS, P), 500 * MS, P)  # Unitree's stop
    assert qs(stop) == held and all(m.dq == 0.0 for m in stop.motors)


def test_timeout_protection_reports_exactly_one_second_after_the_last_command():
    s = initial_state(P, 0)
    for k in range(50):  # 100 Hz for 0.5 s, timeout bit set
        s = apply_command(s, cmd(q=0.3, timeout=True), k * 10 * MS, P)
    last = 490 * MS
    assert timed_out(advance(s, last + NS - 1, P)) == [False] * 7
    at = advance(s, last + NS, P)
    assert timed_out(at) == [True] * 7
    # it stopped driving: the joints hold where they were at the deadline
    assert qs(advance(at, last + 3 * NS, P)) == qs(at)
    modes = [m.mode for m in hand_state(at, P).motor_state]
    assert modes == [0x80 | 0x10 | i for i in range(7)]  # id i, FOC, bit 7 = protection triggered


def test_timeout_is_cleared_only_by_a_command_with_the_bit_clear():
    s = advance(apply_command(initial_state(P, 0), cmd(q=0.3, timeout=True), 0, P), 2 * NS, P)
    assert timed_out(s) == [True] * 7
    still = advance(apply_command(s, cmd(q=-0.3, timeout=True), 2 * NS, P), 3 * NS, P)
    assert timed_out(still) == [True] * 7 and qs(still) == qs(s)  # bit 7 = 1: ignored, not driven
    cleared = apply_command(still, cmd(q=-0.3, timeout=False), 3 * NS, P)
    assert timed_out(cleared) == [False] * 7
    moved = advance(cleared, 4 * NS, P)
    assert qs(moved) != qs(s) and timed_out(advance(moved, 100 * NS, P)) == [False] * 7  # disarmed


def test_commands_without_the_timeout_bit_never_time_out():
    s = apply_command(initial_state(P, 0), cmd(q=0.3), 0, P)
    assert timed_out(advance(s, 60 * NS, P)) == [False] * 7


@pytest.mark.parametrize("bad, why", [
    (make_hand_cmd(q=0.1, kp=1.5, motors=6), "6 motor commands"),
    (make_hand_cmd(q=float("nan"), kp=1.5), "not finite"),
    (make_hand_cmd(q=0.1, kp=1.5, status=6), "status 6"),
    (make_hand_cmd(q=0.1, kp=-1.0), "negative gain"),
])
def test_an_invalid_command_actuates_nothing_and_does_not_refresh_the_timer(bad, why):
    s = apply_command(initial_state(P, 0), cmd(q=0.3, timeout=True), 0, P)
    after = apply_command(s, bad, 900 * MS, P)
    assert after.rejected == 1 and why in after.last_rejection
    assert [m.target for m in after.motors] == [m.target for m in s.motors]
    assert timed_out(advance(after, NS, P)) == [True] * 7  # still times out 1 s after the VALID one


def test_a_wrong_motor_id_is_rejected():
    bad = make_hand_cmd(q=0.1, kp=1.5)
    bad.motor_cmd[3].mode = 0x12
    s = apply_command(initial_state(P, 0), bad, 0, P)
    assert s.rejected == 1 and "id 2" in s.last_rejection


@pytest.mark.parametrize("sensors", [6, 7, 9])
def test_pressure_readings_are_valid_or_exactly_no_value(sensors):
    p = SimParams("right", press_sensors=sensors)
    for q in (-1.0, 0.5, 2.0):
        s = advance(apply_command(initial_state(p, 0), cmd(q=q), 0, p), NS, p)
        msg = hand_state(s, p)
        assert len(msg.press_sensor_state) == sensors
        kinds = {classify_pressure(v).kind for ps in msg.press_sensor_state for v in ps.pressure}
        assert kinds == {PressureClass.VALID, PressureClass.NO_VALUE}


def test_params_are_checked():
    for bad in ({"side": "middle"}, {"time_constant_s": 0}, {"timeout_s": -1}, {"press_sensors": 65},
                {"initial_q": (0.0,)}):
        with pytest.raises(ValueError):
            SimParams(**bad)


@settings(max_examples=40, deadline=None)
@given(side=st.sampled_from(["left", "right"]), sensors=st.sampled_from([0, 6, 7, 9]),
       targets=st.lists(st.floats(-2, 2, allow_nan=False), min_size=7, max_size=7),
       t_ms=st.integers(0, 3000), timeout=st.booleans())
def test_fast_state_bytes_equal_the_reference_codec(side, sensors, targets, t_ms, timeout):
    p = SimParams(side, press_sensors=sensors)
    s = advance(apply_command(initial_state(p, 0), cmd(q=targets, timeout=timeout), 0, p), t_ms * MS, p)
    ref = encode_hand_state(hand_state(s, p))
    packer = StatePacker(7, sensors)
    assert packer.pack_values(state_values(s, p)) == ref
    assert packer.pack(hand_state(s, p)) == ref and packer.size == len(ref)


def test_packer_refuses_another_shape():
    p = SimParams("left", press_sensors=7)
    with pytest.raises(ValueError):
        StatePacker(7, 9).pack(hand_state(initial_state(p, 0), p))
