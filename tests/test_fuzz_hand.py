"""The stateful hand model's judge (conformance/fuzz/hand.py), with no DDS: programs are played
against the reference hand's pure model (conformance/sim/model.py) in simulated time, states
fed to the judge the way the DDS driver feeds them (commands at their send time, states at their
reception time, the driver's guard before commands that arm a due timeout). The reference hand
keeps every invariant over random programs; one-bug hands break the invariant named."""

from __future__ import annotations

import copy
import dataclasses
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conformance.fuzz.hand import NS, HandJudge
from conformance.fuzz.stateful import SILENCE_MS, hand_commands, hand_commands_invalid
from conformance.idl.jsonmap import hand_cmd_from_json
from conformance.idl.types import STATUS_LOCK, make_hand_cmd
from conformance.sim import model as M

MS = 1_000_000
STOP = make_hand_cmd(timeout=True)  # 0x90 + i, zero gains
RESET = make_hand_cmd(status=STATUS_LOCK)


class Played:
    """A hand model in simulated time: ``apply`` and ``params`` are the hand's (mutants swap them)."""

    def __init__(self, params: M.SimParams | None = None, apply=M.apply_command, rate_hz: float = 200,
                 latency_ns: int = 300_000) -> None:
        params = params or M.SimParams()
        self.params, self.apply = params, apply
        self.period = round(NS / rate_hz)
        self.lat = latency_ns
        self.now = 0
        self.hand = M.initial_state(params, 0)
        self.next_tick = self.period
        self.inbox: list[tuple[int, object]] = []
        self.judge = HandJudge("left", start_ns=0)
        self.violation = None

    def until(self, t: int) -> None:
        """Let simulated time reach ``t``: ticks whose state is received by then reach the judge."""
        while self.next_tick + self.lat <= t:
            tick = self.next_tick
            for rx, cmd in sorted((c for c in self.inbox if c[0] <= tick), key=lambda c: c[0]):
                self.hand = self.apply(self.hand, cmd, max(rx, self.hand.t_ns), self.params)
            self.inbox = [c for c in self.inbox if c[0] > tick]
            self.hand = M.advance(self.hand, tick, self.params)
            if self.violation is None:
                self.violation = self.judge.state(tick + self.lat, M.hand_state(self.hand, self.params))
            self.next_tick += self.period
        self.now = max(self.now, t)

    def send(self, cmd) -> None:
        hold = self.judge.hold_until(cmd, self.now)
        if hold is not None:
            self.until(hold)
        self.judge.command(self.now, cmd)
        self.inbox.append((self.now + self.lat, cmd))
        self.now += 1000
        self.until(self.now + round(0.12 * NS))  # settle + a few states, as the driver waits

    def wait(self, seconds: float) -> None:
        self.until(self.now + round(seconds * NS))

    def play(self, steps: list[tuple[str, object]]):
        self.send(RESET)
        for kind, arg in steps:
            if kind == "cmd":
                self.send(arg)
            else:
                self.wait(arg)  # type: ignore[arg-type]
            if self.violation is not None:
                break
        if self.violation is None:
            until = self.judge.pending_until(self.now)
            if until is not None:
                self.until(until)  # the closing silence
        return self.violation


def early(ratio: float = 0.5) -> M.SimParams:
    return dataclasses.replace(M.SimParams(), timeout_s=ratio)


def test_a_stop_then_silence_reports_the_timeout_in_the_window():
    p = Played()
    assert p.play([("cmd", STOP), ("wait", 1.3)]) is None
    assert p.judge.reports and all(1.0 <= r <= 1.25 for r in p.judge.reports)


def test_a_hand_that_times_out_at_half_a_second_is_early():
    v = Played(early(0.5)).play([("cmd", STOP), ("wait", 1.3)])
    assert v is not None and v.what == "timeout-early" and v.cls == "differential"
    assert 0.5 <= v.evidence["since_armed_s"] < 0.52


def test_a_hand_that_never_times_out_is_late():
    v = Played(early(30.0)).play([("cmd", STOP), ("wait", 1.4)])
    assert v is not None and v.what == "timeout-late" and v.evidence["since_armed_s"] > 1.25


def test_a_hand_slightly_inside_the_window_passes_and_just_outside_fails():
    assert Played(early(1.2)).play([("cmd", STOP), ("wait", 1.4)]) is None
    assert Played(early(0.99)).play([("cmd", STOP), ("wait", 1.4)]).what == "timeout-early"
    assert Played(early(1.27)).play([("cmd", STOP), ("wait", 1.4)]).what == "timeout-late"


def test_a_report_late_by_no_more_than_the_harness_was_is_inconclusive_never_a_finding():
    """The harness stopped for 300 ms around the time the report was due (docs/fuzzing.md, "A busy
    harness"): 20 ms past the limit is inconclusive, recorded with the figure; a hand 350 ms past it
    (reporting at 1.6 s) is still timeout-late; an early one is early whatever the harness did."""
    stopped = (round(1.45 * NS), round(0.3 * NS))  # woke at 1.45 s, 300 ms late
    p = Played(early(1.27))
    p.judge.late(*stopped)
    assert p.play([("cmd", STOP), ("wait", 1.4)]) is None
    [inc] = [i for i in p.judge.inconclusive if i["motor"] == 0]
    assert inc["what"] == "timeout-late" and 1.25 < inc["since_armed_s"] < 1.3 and inc["harness_late_s"] == 0.3
    late = Played(early(1.6))
    late.judge.late(*stopped)
    v = late.play([("cmd", STOP), ("wait", 1.8)])
    assert v is not None and v.what == "timeout-late" and v.evidence["since_armed_s"] > 1.25 + 0.3
    assert Played(early(1.27)).play([("cmd", STOP), ("wait", 1.4)]).what == "timeout-late"  # an idle harness
    early_hand = Played(early(0.5))
    early_hand.judge.late(round(0.7 * NS), round(0.3 * NS))
    assert early_hand.play([("cmd", STOP), ("wait", 1.3)]).what == "timeout-early"


def test_invalid_commands_must_not_rearm_the_timer():
    def rearming(state, cmd, t, params):  # a hand that takes any command as "a command arrived"
        out = M.apply_command(state, cmd, t, params)
        if M.command_problem(cmd) is None:
            return out
        return dataclasses.replace(out, motors=tuple(m._replace(last_cmd_ns=t) if m.armed and not m.timed_out else m
                                                     for m in out.motors))

    bad = make_hand_cmd(motors=6)
    steps = [("cmd", STOP), ("wait", 0.5), ("cmd", bad), ("wait", 1.3)]
    assert Played().play(steps) is None
    v = Played(apply=rearming).play(steps)
    assert v is not None and v.what == "timeout-late-after-invalid" and v.cls == "actuation-on-invalid"


def test_an_invalid_command_that_actuates_is_caught():
    def accepting(state, cmd, t, params):  # takes the first 7 motors of a long command
        if len(cmd.motor_cmd) > 7:
            cmd = dataclasses.replace(cmd, motor_cmd=cmd.motor_cmd[:7])
        return M.apply_command(state, cmd, t, params)

    long = make_hand_cmd(q=0.3, kp=1.5, motors=7)
    long = dataclasses.replace(long, motor_cmd=[*long.motor_cmd, long.motor_cmd[0]])
    v = Played(apply=accepting).play([("cmd", long), ("wait", 0.2)])
    assert v is not None and v.cls == "actuation-on-invalid" and v.what in (
        "mode-status-after-invalid", "moved-while-held-after-invalid")


def test_a_timed_out_motor_is_cleared_by_bit_zero_only():
    def bit_one_clears(state, cmd, t, params):  # a hand that lets any command clear the timeout
        state = M.advance(state, t, params)
        fresh = tuple(m._replace(timed_out=False, armed=False) for m in state.motors)
        return M.apply_command(dataclasses.replace(state, motors=fresh), cmd, t, params)

    steps = [("cmd", STOP), ("wait", 1.4), ("cmd", STOP), ("wait", 0.3)]
    assert Played().play(steps) is None
    assert Played(apply=bit_one_clears).play(steps).what == "timeout-cleared"
    resume = make_hand_cmd(q=0.2, kp=1.5)
    assert Played().play([("cmd", STOP), ("wait", 1.4), ("cmd", resume), ("wait", 0.3)]) is None


def test_the_guard_holds_an_arming_command_back_past_a_due_timeout():
    j = HandJudge("left", start_ns=0)
    j.command(0, STOP)
    assert j.hold_until(STOP, round(0.5 * NS)) is None  # far from due: send now
    assert j.hold_until(STOP, round(0.95 * NS)) == round(1.3 * NS)  # around due: after the limit
    assert j.hold_until(RESET, round(0.95 * NS)) is None  # bit 0: the same effect either way
    assert j.hold_until(STOP, round(1.35 * NS)) is None


def test_states_out_of_order_are_skipped_and_silence_is_a_hang():
    j = HandJudge("left", start_ns=0)
    j.command(10 * MS, RESET)
    hand = M.hand_state(M.initial_state(M.SimParams()), M.SimParams())
    assert j.state(5 * MS, hand) is None and j.skipped_late == 1
    assert j.silent(round(1.1 * NS)).what == "silent"
    assert j.state(round(1.1 * NS), hand) is None and j.silent(round(1.2 * NS)) is None


def test_q_outside_the_limits_and_broken_states():
    j = HandJudge("left", start_ns=0)
    hand = M.hand_state(M.initial_state(M.SimParams()), M.SimParams())
    hand.motor_state[2].q = math.nan
    assert j.state(MS, hand).what == "q-outside-limits"
    assert j.state(2 * MS, ValueError("truncated")).cls == "protocol-error"


def test_a_pressure_value_out_of_spec_is_caught():
    j = HandJudge("left", start_ns=0)
    hand = M.hand_state(M.initial_state(M.SimParams()), M.SimParams())
    assert j.state(MS, hand) is None  # readings >= 100000 and exact 30000 markers
    hand = copy.deepcopy(hand)  # a new state (identical states share one decoded object, checked once)
    hand.press_sensor_state[1].pressure[4] = 3.0  # the marker scaled like a reading
    v = j.state(2 * MS, hand)
    assert v.what == "pressure-out-of-spec" and v.evidence["sensor"] == 1 and v.evidence["cell"] == 4


def _program():
    step = st.one_of(hand_commands().map(lambda c: ("cmd", hand_cmd_from_json(c))),
                     hand_commands_invalid().map(lambda c: ("cmd", hand_cmd_from_json(c))),
                     st.just(("cmd", STOP)), hand_commands(timeout=False).map(lambda c: ("cmd", hand_cmd_from_json(c))),
                     SILENCE_MS.map(lambda ms: ("wait", ms / 1000)))
    return st.lists(step, min_size=1, max_size=8)


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(_program())
def test_the_reference_hand_keeps_every_invariant_over_random_programs(steps):
    v = Played().play(steps)
    assert v is None, v


@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(_program())
def test_any_program_with_a_stop_finds_the_early_timeout(steps):
    v = Played(early(0.5)).play([*steps, ("cmd", STOP)])
    assert v is not None and v.what.startswith("timeout-early"), v


@pytest.mark.parametrize("tc", [0.01, 0.05, 0.5])
def test_motion_invariants_hold_for_any_time_constant(tc):
    p = Played(dataclasses.replace(M.SimParams(), time_constant_s=tc))
    drive = make_hand_cmd(q=[0.9, -0.5, 1.5, -1.4, -1.5, -1.4, -1.5], kp=1.5, kd=0.1)
    assert p.play([("cmd", drive), ("wait", 0.3), ("cmd", make_hand_cmd(q=-0.2, kp=0.5)), ("wait", 0.2)]) is None


# -- hands that are not first-order: fixtures/iuts/servo_hand.py's joints in simulated time --------
class ServoPlayed(Played):
    """The independent servo hands of fixtures/iuts/servo_hand.py (their pure joints, no DDS),
    played like the reference model: commands applied at the first tick after they arrive."""

    def __init__(self, servo: str) -> None:
        import sys
        from pathlib import Path

        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        from fixtures.iuts import servo_hand as S

        super().__init__()
        self.S, self.servo = S, servo
        lo, hi = S.LIMITS["left"]
        self.joints = [S.Joint(i, lo[i], hi[i]) for i in range(7)]
        self.qs: list[float] = []

    def until(self, t: int) -> None:
        S = self.S
        while self.next_tick + self.lat <= t:
            tick = self.next_tick
            now = tick / NS
            for _, cmd in sorted((c for c in self.inbox if c[0] <= tick), key=lambda c: c[0]):
                if S.acceptable(cmd):
                    for j, c in zip(self.joints, cmd.motor_cmd):
                        j.command(c, now)
            self.inbox = [c for c in self.inbox if c[0] > tick]
            for j in self.joints:
                j.step(self.period / NS, now, self.servo)
            self.qs.append(self.joints[0].q)
            state = S.HandState_(motor_state=[j.state() for j in self.joints], press_sensor_state=S.pressure(self.joints),
                                 imu_state=None, power_v=24.0, power_a=0.5, system_v=24.0, device_v=5.0,
                                 error=[0, 0], reserve=[0, 0])
            if self.violation is None:
                self.violation = self.judge.state(tick + self.lat, state)
            self.next_tick += self.period
        self.now = max(self.now, t)


FULL = make_hand_cmd(q=[1.05, 1.05, 1.75, 0.0, 0.0, 0.0, 0.0], kp=1.5, kd=0.1)  # every joint to its max
BACK = make_hand_cmd(q=[-1.05, -0.724, 0.0, -1.57, -1.75, -1.57, -1.75], kp=1.5, kd=0.1)  # and to its min


@pytest.mark.parametrize("servo", ["second-order", "dead-band"])
def test_servo_hands_keep_the_motion_invariant_over_full_range_steps(servo: str) -> None:
    p = ServoPlayed(servo)
    assert p.play([("cmd", FULL), ("wait", 0.8), ("cmd", BACK), ("wait", 0.8), ("cmd", STOP), ("wait", 1.3)]) is None
    if servo == "second-order":  # thumb_0 from +1.05 to -1.05 overshoots into the end stop and stays
        assert min(p.qs) == pytest.approx(-1.05)


def test_a_second_order_hand_overshoots_inside_the_range_and_passes() -> None:
    p = ServoPlayed("second-order")
    assert p.play([("cmd", make_hand_cmd(q=-0.8, kp=1.5)), ("wait", 0.8), ("cmd", make_hand_cmd(q=0.6, kp=1.5)),
                   ("wait", 0.8)]) is None
    assert max(p.qs) > 0.6 + 0.2  # past its target by more than the old "never moves away" allowed


def test_a_hand_that_stops_short_of_the_tolerance_is_not_settled(monkeypatch: pytest.MonkeyPatch) -> None:
    p = ServoPlayed("dead-band")
    monkeypatch.setattr(p.S, "DEAD_BAND", 0.1)  # a dead band wider than the settle tolerance
    v = p.play([("cmd", make_hand_cmd(q=0.5, kp=1.5)), ("wait", 0.8)])
    assert v is not None and v.what == "not-settled" and v.evidence["since_set_s"] >= 0.5


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(_program(), st.sampled_from(["second-order", "dead-band"]))
def test_servo_hands_keep_every_invariant_over_random_programs(steps, servo):
    v = ServoPlayed(servo).play(steps)
    assert v is None, v
