"""The pure parts of the checks: comparison rules, bug diagnoses, and the DDS-role checks over
synthetic observations (lists of timestamped samples, as a DDS adapter records them)."""

from __future__ import annotations

import dataclasses
import math
import zlib

import pytest

from conformance.checks.base import CheckContext
from conformance.checks.catalogue import PARAMS
from conformance.checks.codec.bridge import bridge_diagnosis
from conformance.checks.codec.crc import crc_diagnosis
from conformance.checks.codec.frame import frame_diagnosis
from conformance.checks.codec.mode import mode_diagnosis
from conformance.checks.codec.scale import scale_diagnosis
from conformance.checks.compare import diff
from conformance.checks.observation import (
    AnnouncedType,
    Observation,
    Sample,
    hold_command,
    plan_for,
)
from conformance.checks.registry import observation_impl
from conformance.codec.crc import crc32_bytes
from conformance.codec.scaling import load_profile
from conformance.hand.model import cmd_topic, state_topics
from conformance.idl.jsondiff import diff_values
from conformance.idl.reference_ids import load_reference_ids
from conformance.shim.outcome import Outcome

CTX = CheckContext(profile=load_profile("dex3"), params=PARAMS)


# -- comparison ------------------------------------------------------------------------------------
def test_error_kinds_compare_exactly_and_results_by_value() -> None:
    assert diff(Outcome(error_kind="crc"), Outcome(error_kind="crc")) is None
    assert "header" in diff(Outcome(error_kind="crc"), Outcome(error_kind="header"))
    assert "tor_des" in diff(Outcome(result={"tor_des": 5}), Outcome(result={"tor_des": 6}))
    assert diff(Outcome(result={"a": 1}), Outcome(result={"a": 1, "extra": 2})) is None


def test_float_rules() -> None:
    assert diff_values(0.1, 0.10000000149011612, floats="f32") is None  # 0.1f printed two ways
    assert diff_values(0.1, 0.10000000149011612, floats="exact") is not None
    assert diff_values(1.0, 1.0 + 2.2e-16, floats="ulp4") is None
    assert diff_values("nan", "f32:7fc00001", floats="f32") is None  # NaN vs NaN, any payload
    assert diff_values("f32:7fc00000", "f32:7fc00001", floats="f32") is not None  # both bit-exact
    assert diff_values(-0.0, 0.0, floats="exact") is not None


# -- diagnoses -------------------------------------------------------------------------------------
def test_crc_diagnoses() -> None:
    data = bytes(range(8))
    assert "zlib" in crc_diagnosis(data, zlib.crc32(data))
    assert crc_diagnosis(data, crc32_bytes(data)) is None


def test_crc_diagnosis_names_every_variant_an_input_cannot_tell_apart():
    # The empty input: zlib's CRC-32 and a register initialised to 0 both give 0 (a shrunk CRC-002
    # case of the init-zero mutant), so naming zlib alone would be a wrong diagnosis.
    said = crc_diagnosis(b"", 0)
    assert "zlib" in said and "initialised to 0" in said
    assert "zlib" not in crc_diagnosis(b"\0\0\0\0", 0)  # [0]: zlib gives 0x2144df1c, init 0 gives 0


FIELDS = {"motor_id": 3, "status": 1, "timeout": 1, "tor_des": 1000, "spd_des": -2, "pos_des": 70000,
          "k_pos": 300, "k_spd": 7}


def test_frame_and_mode_diagnoses() -> None:
    import struct

    from conformance.codec.frame import MotorCmdFrame

    good = MotorCmdFrame.from_dict(FIELDS).encode()
    big = struct.pack(">2sBBhhihh", b"\xfe\xee", good[2], 0, 1000, -2, 70000, 300, 7)
    assert "big-endian" in frame_diagnosis(FIELDS, big + crc32_bytes(big).to_bytes(4, "little"))
    wrong_span = good[:16] + crc32_bytes(good[4:16]).to_bytes(4, "little")
    assert "first word" in frame_diagnosis(FIELDS, wrong_span)
    assert mode_diagnosis({"motor_id": 3, "status": 1, "timeout": 1}, 0x13) == "timeout bit dropped"
    assert "nibbles" in mode_diagnosis({"motor_id": 3, "status": 1, "timeout": 0}, 0x31)


def test_scale_diagnoses() -> None:
    p = load_profile("dex3")
    args = {"tau": 0.0, "dq": 0.0, "q": 0.0, "kp": 1.5, "kd": 0.0}
    wrapped = dict(p.to_raw(**args), k_pos=(1920000 + 32768) % 65536 - 32768)
    assert "wrap" in scale_diagnosis(args, wrapped, p)
    half = {"tau": 2.5 / 256000, "dq": 0.0, "q": 0.0, "kp": 0.0, "kd": 0.0}
    assert "nearest" in scale_diagnosis(half, dict(p.to_raw(**half), tor_des=3), p)


def test_bridge_diagnoses() -> None:
    frames = [f"frame{i}" for i in range(7)]
    assert "first 6" in bridge_diagnosis(frames, frames[:6], "left")
    urdf = [frames[i] for i in (0, 1, 2, 5, 6, 3, 4)]
    assert "URDF" in bridge_diagnosis(frames, urdf, "left")


# -- observation checks ----------------------------------------------------------------------------
def _state(q: list[float], pressure: float = 100000.0, timeout: int = 0) -> dict:
    return {"motor_state": [{"mode": (i | 0x10 | timeout << 7), "q": q[i]} for i in range(7)],
            "press_sensor_state": [{"pressure": [pressure] * 12} for _ in range(7)]}


def _hand_obs(states: list[tuple[float, dict]], plan: str = "hand") -> Observation:
    p = plan_for(plan, "left")
    sent = [Sample(c.at_s, p.cmd_topic, c.msg, "harness") for c in p.commands]
    got = [Sample(t, state_topics("left")[0], m) for t, m in states]
    return Observation(p, (0.0, p.duration_s), samples=sorted(sent + got, key=lambda s: s.t))


def _targets(fraction: float) -> list[float]:
    return [m["q"] for m in hold_command("left", fraction)["motor_cmd"]]


LO, HI = (list(x) for x in __import__("conformance.hand.model", fromlist=["limits"]).limits("left"))


def _first_order(q: float, v: float, target: float, dt: float) -> tuple[float, float]:
    return q + (target - q) * (1 - math.exp(-dt / 0.05)), 0.0


def _second_order(q: float, v: float, target: float, dt: float) -> tuple[float, float]:
    wn, zeta = 25.0, 0.35  # about 30 % overshoot, rings down within the settle time
    for _ in range(10):
        a = wn * wn * (target - q) - 2 * zeta * wn * v
        v += a * dt / 10
        q += v * dt / 10
    return q, v


def _dead_band_rate_limit(q: float, v: float, target: float, dt: float) -> tuple[float, float]:
    e = target - q
    return (q if abs(e) <= 0.03 else q + math.copysign(min(abs(e), 8.0 * dt), e)), 0.0


def _hand_following(curve, clamp: bool = True, rate: float = 100.0, offset: float = 0.0) -> list[tuple[float, dict]]:
    """States at ``rate`` of a hand whose joints follow the hand plan's commands by ``curve``,
    with the targets clamped into the limits (``clamp``) and the joints held inside them by an
    end stop (unless not ``clamp``); ``offset`` is added to every settled target (a hand that
    stops short)."""
    p = plan_for("hand", "left")
    out, q, v = [], _targets(0.5), [0.0] * 7
    cmds = list(p.commands)
    for k in range(int(p.duration_s * rate)):
        t = k / rate + 0.001
        last = [c for c in cmds if c.at_s < t][-1:] or [None]
        if last[0] is not None:
            target = [m["q"] for m in last[0].msg["motor_cmd"]]
            for i in range(7):
                tq = min(max(target[i], LO[i]), HI[i]) if clamp else target[i]
                q[i], v[i] = curve(q[i], v[i], tq + offset, 1 / rate)
                if clamp and not LO[i] <= q[i] <= HI[i]:
                    q[i], v[i] = min(max(q[i], LO[i]), HI[i]), 0.0  # the end stop
        out.append((t, _state(list(q))))
    return out


def _tracking(rate: float = 100.0) -> list[tuple[float, dict]]:
    return _hand_following(_first_order, rate=rate)


def verdict(check_id: str, obs: Observation) -> str:
    return observation_impl(check_id)(obs, CTX).verdict


@pytest.mark.parametrize("check_id", ["STATE-001", "STATE-002", "STATE-003", "STATE-004", "STATE-006"])
def test_a_conforming_hand_passes(check_id: str) -> None:
    assert verdict(check_id, _hand_obs(_tracking())) == "passed"


def test_a_hand_that_does_not_move_fails_state_002() -> None:
    frozen = [(t, _state(_targets(0.5))) for t, _ in _tracking()]
    v = observation_impl("STATE-002")(_hand_obs(frozen), CTX)
    assert v.verdict == "failed" and "approach and settle" in v.diagnosis


def test_the_hand_plan_commands_every_joint_beyond_both_limits() -> None:
    p = plan_for("hand", "left")
    targets = [[m["q"] for m in c.msg["motor_cmd"]] for c in p.commands]
    assert all(any(t[i] < LO[i] for t in targets) and any(t[i] > HI[i] for t in targets) for i in range(7))
    from conformance.safety import ENVELOPE

    safe = plan_for("hand", "left", hardware=True)  # --allow-hardware: the envelope's edges instead
    assert all(not ENVELOPE.violations(c.msg, "left") for c in safe.commands)


def test_a_hand_that_does_not_clamp_fails_state_003_with_the_diagnosis() -> None:
    obs = _hand_obs(_hand_following(_first_order, clamp=False))
    v = observation_impl("STATE-003")(obs, CTX)
    assert v.verdict == "failed" and "without clamping" in v.diagnosis
    v = observation_impl("STATE-002")(obs, CTX)  # it settles beyond the limit, not at the clamped target
    assert v.verdict == "failed" and "without clamping" in v.diagnosis
    ok = observation_impl("STATE-003")(_hand_obs(_tracking()), CTX)
    assert ok.verdict == "passed" and ok.measurements["commands_beyond_limits"] > 0


def test_a_hand_reporting_degrees_is_not_blamed_for_a_missing_clamp() -> None:
    """Its positions lie far beyond the limits and beyond every commanded target: not following
    a target past the limit, so STATE-002/003 fail without the clamp diagnosis."""
    degrees = [(t, _state([math.degrees(m["q"]) for m in s["motor_state"]])) for t, s in _tracking()]
    for check_id in ("STATE-002", "STATE-003"):
        v = observation_impl(check_id)(_hand_obs(degrees), CTX)
        assert v.verdict == "failed" and "clamp" not in (v.diagnosis or ""), (check_id, v.diagnosis)
    v = observation_impl("STATE-002")(_hand_obs(degrees), CTX)
    assert "approach and settle" in v.diagnosis


@pytest.mark.parametrize("ends_near_the_target", [True, False])
def test_the_clamp_is_blamed_by_where_the_joint_ends_its_phase(ends_near_the_target: bool) -> None:
    """A correct hand except in the first phase commanding joint 0 below its limit: joint 0 is
    first seen at the commanded target, past the limit; then it stays there (a missing clamp) or
    goes far beyond every target (degrees): only the first is blamed on the clamp."""
    p = plan_for("hand", "left")
    start = next(c.at_s for c in p.commands if c.msg["motor_cmd"][0]["q"] < LO[0])
    phase_end = next(c.at_s for c in p.commands if c.at_s > start and c.msg["motor_cmd"][0]["q"] >= LO[0])
    commanded = next(c.msg["motor_cmd"][0]["q"] for c in p.commands if c.at_s == start)
    states, first = [], True
    for t, m in _tracking():
        if start < t <= phase_end:
            q = [x["q"] for x in m["motor_state"]]
            q[0] = commanded if first or ends_near_the_target else math.degrees(LO[0])
            first, m = False, _state(q)
        states.append((t, m))
    for check_id in ("STATE-002", "STATE-003"):
        v = observation_impl(check_id)(_hand_obs(states), CTX)
        assert v.verdict == "failed", check_id
        assert ("without clamping" in (v.diagnosis or "")) is ends_near_the_target, (check_id, v.diagnosis)


@pytest.mark.parametrize("curve", [_first_order, _second_order, _dead_band_rate_limit])
@pytest.mark.parametrize("check_id", ["STATE-002", "STATE-003"])
def test_hands_that_are_not_first_order_approach_and_settle(curve, check_id: str) -> None:
    assert verdict(check_id, _hand_obs(_hand_following(curve))) == "passed"


def test_a_second_order_hand_does_overshoot_so_the_test_means_something() -> None:
    states = _hand_following(_second_order, clamp=False)
    q2 = [m["motor_state"][0]["q"] for _, m in states if 0.7 < _ < 1.4]  # phase 0.5: thumb_0 to 0.0
    assert max(q2) > 0.1  # past the target, and back


@pytest.mark.parametrize(("offset", "curve", "expected"), [
    (0.04, _first_order, "passed"), (0.1, _first_order, "failed"),
    (0.0, lambda q, v, t, dt: (q + (t - q) * (1 - math.exp(-dt / 0.3)), 0.0), "failed"),  # too slow to settle
])
def test_a_hand_that_stops_short_or_settles_late_fails(offset: float, curve, expected: str) -> None:
    assert verdict("STATE-002", _hand_obs(_hand_following(curve, offset=offset))) == expected


def _on(states: list[tuple[float, dict]], topic: str, plan_topics: tuple[str, ...] | None = None) -> Observation:
    obs = _hand_obs(states)
    obs.samples = [Sample(s.t, topic, s.msg) if s.writer == "iut" else s for s in obs.samples]
    if plan_topics is not None:
        obs.plan = dataclasses.replace(obs.plan, state_topics=plan_topics)
    return obs


def test_a_hand_on_the_wrong_topic_is_diagnosed_and_still_judged() -> None:
    other_side = _on(_tracking(), "rt/dex3/right/state")
    v = observation_impl("STATE-007")(other_side, CTX)
    assert v.verdict == "failed" and v.diagnosis == "the left hand's states are published on rt/dex3/right/state"
    for check in ("STATE-001", "STATE-002", "STATE-003", "STATE-004", "STATE-006"):  # one cause, one failure
        assert verdict(check, other_side) == "passed", check
    family = _on(_tracking(), "rt/lf/dex3/left/state", ("rt/dex3/left/state",))  # state_topic= pins the seed's
    v = observation_impl("STATE-007")(family, CTX)
    assert v.verdict == "failed" and v.diagnosis == "the left hand's states are published on rt/lf/dex3/left/state"
    reverse = _on(_tracking(), "rt/dex3/left/state", ("rt/lf/dex3/left/state",))
    assert "published on rt/dex3/left/state" in observation_impl("STATE-007")(reverse, CTX).diagnosis
    assert verdict("STATE-007", _hand_obs(_tracking())) == "passed"


def test_the_other_hand_on_its_own_topic_is_not_this_hand() -> None:
    right = [(t, _state([m["q"] for m in hold_command("right", 0.5)["motor_cmd"]])) for t, _ in _tracking()]
    both = _hand_obs(_tracking())
    both.samples += [Sample(t, "rt/dex3/right/state", m) for t, m in right]  # a process serving both hands
    assert verdict("STATE-007", both) == "passed" and verdict("STATE-003", both) == "passed"
    only_right = _on(right, "rt/dex3/right/state")  # this hand silent, the other one publishing
    v = observation_impl("STATE-007")(only_right, CTX)
    assert v.verdict == "failed" and "another hand's states" in v.diagnosis
    assert verdict("STATE-003", only_right) == "failed"  # nothing of this hand's to judge


def test_pressure_30000_scaled_like_a_reading_is_diagnosed() -> None:
    states = [(t, _state([ms["q"] for ms in m["motor_state"]], pressure=3.0)) for t, m in _tracking()]
    v = observation_impl("STATE-004")(_hand_obs(states), CTX)
    assert v.verdict == "failed" and "30000" in v.diagnosis
    ok = [(t, _state([ms["q"] for ms in m["motor_state"]], pressure=30000.0)) for t, m in _tracking()]
    assert verdict("STATE-004", _hand_obs(ok)) == "passed"


@pytest.mark.parametrize(("latency", "expected"), [(1.0, "passed"), (1.2, "passed"), (0.5, "failed"),
                                                   (1.5, "failed"), (None, "failed")])
def test_timeout_reported_within_one_second(latency: float | None, expected: str) -> None:
    p = plan_for("hand-timeout", "left")
    t_last = max(c.at_s for c in p.commands)
    states = []
    for k in range(250):
        t = k / 100 + 0.005
        fired = latency is not None and t > t_last + latency
        states.append((t, _state(_targets(0.5), timeout=int(fired))))
    assert verdict("STATE-005", _hand_obs(states, "hand-timeout")) == expected


def _ctrl_obs(msgs: list[dict], topic: str | None = None) -> Observation:
    p = plan_for("controller", "left")
    samples = [Sample(k * 0.01, topic or cmd_topic("left"), m) for k, m in enumerate(msgs)]
    return Observation(p, (0.0, 2.0), samples=samples)


@pytest.mark.parametrize("check_id", [f"CMD-00{i}" for i in range(1, 9)])
def test_a_conforming_driver_passes(check_id: str) -> None:
    assert verdict(check_id, _ctrl_obs([hold_command("left", f / 10) for f in range(10)])) == "passed"


def test_driver_faults_are_caught() -> None:
    six = dict(hold_command("left", 0.5), motor_cmd=hold_command("left", 0.5)["motor_cmd"][:6])
    assert verdict("CMD-001", _ctrl_obs([six])) == "failed"
    nan = hold_command("left", 0.5)
    nan["motor_cmd"][2]["kp"] = "nan"
    assert verdict("CMD-003", _ctrl_obs([nan])) == "failed"
    stiff = hold_command("left", 0.5, kp=50.0)
    assert verdict("CMD-005", _ctrl_obs([stiff])) == "failed"
    bad_id = hold_command("left", 0.5)
    bad_id["motor_cmd"][4]["mode"] = 0x15
    assert verdict("CMD-002", _ctrl_obs([bad_id])) == "failed"


def test_left_right_swap_is_diagnosed_from_the_limits() -> None:
    right = hold_command("right", 0.9)
    v = observation_impl("CMD-007")(_ctrl_obs([right], cmd_topic("left")), CTX)
    assert v.verdict == "failed" and "swapped" in v.diagnosis
    v = observation_impl("CMD-004")(_ctrl_obs([right], cmd_topic("left")), CTX)
    assert v.verdict == "failed" and "left/right swapped" in v.diagnosis
    # the left hand's commands on the right hand's topic (the adapter records both topics)
    left = [hold_command("left", f / 10) for f in range(1, 10)]
    for check in ("CMD-007", "CMD-004"):
        v = observation_impl(check)(_ctrl_obs(left, cmd_topic("right")), CTX)
        assert v.verdict == "failed", check
        assert "commands for the left hand published on rt/dex3/right/cmd" in v.diagnosis, check


def test_a_two_hand_driver_is_no_swap_but_the_run_hand_needs_its_own_commands() -> None:
    both = _ctrl_obs([hold_command("left", 0.5), hold_command("right", 0.5)] * 5)
    both.samples = [Sample(s.t, cmd_topic("left" if k % 2 == 0 else "right"), s.msg) for k, s in enumerate(both.samples)]
    for check in ("CMD-004", "CMD-007"):
        assert observation_impl(check)(both, CTX).verdict == "passed", check
    rate = observation_impl("CMD-008")(both, CTX).measurements
    assert rate["topic"] == cmd_topic("left") and rate["samples"] == 5  # the run's hand's topic only
    mid = [hold_command("right", 0.5)] * 3  # q = 0 everywhere fits both hands: not told from the limits
    for m in mid:
        m["motor_cmd"] = [dict(c, q=0.0) for c in m["motor_cmd"]]
    v = observation_impl("CMD-007")(_ctrl_obs(mid, cmd_topic("right")), CTX)
    assert v.verdict == "failed" and "no command on the left hand's topic" in v.detail and "--side right" in v.diagnosis


def _typed(minimal: str | None, complete: str | None, name: str = "unitree_hg::msg::dds_::HandCmd_") -> Observation:
    o = _ctrl_obs([hold_command("left", 0.5)])
    o.announced = [AnnouncedType(cmd_topic("left"), name, minimal, complete)]
    return o


def test_announced_types_against_the_reference() -> None:
    ref = load_reference_ids("current")["unitree_hg::msg::dds_::HandCmd_"]
    legacy = load_reference_ids("legacy")["unitree_hg::msg::dds_::HandCmd_"]
    assert verdict("TYPE-001", _typed(ref.minimal, ref.complete)) == "passed"
    v = observation_impl("TYPE-001")(_typed(legacy.minimal, legacy.complete), CTX)
    assert v.verdict == "type-mismatch" and "legacy" in v.diagnosis
    assert verdict("TYPE-001", _typed(ref.minimal, ref.complete, "HandCmd_")) == "type-mismatch"
    silent = _ctrl_obs([])
    assert verdict("TYPE-001", silent) == "failed"  # silence is not a type mismatch


def test_bridge_wire_checks_over_recorded_frames() -> None:
    from conformance.bridge import cmd_to_frames
    from conformance.checks.observation import WireFrame
    from conformance.idl import hand_cmd_from_json

    p = plan_for("bridge", "left")
    frames = []
    for k, c in enumerate(p.commands):
        if c.valid:
            frames += [WireFrame(c.at_s + 0.01, f.hex(), k) for f in cmd_to_frames(hand_cmd_from_json(c.msg), CTX.profile)]
    good = Observation(p, (0.0, p.duration_s), frames=frames)
    assert verdict("BRIDGE-004", good) == "passed"
    v5 = observation_impl("BRIDGE-005")(good, CTX)  # it refused status 6: acceptable by A3 (test_status6.py)
    assert v5.verdict == "acceptable" and "A3" in v5.detail
    invalid = next(k for k, c in enumerate(p.commands) if not c.valid)
    actuated = Observation(p, (0.0, p.duration_s), frames=[*frames, WireFrame(0.5, frames[0].data, invalid)])
    v = observation_impl("BRIDGE-005")(actuated, CTX)
    assert v.verdict == "failed" and v.diagnosis == "actuation on invalid input"
    assert verdict("BRIDGE-004", Observation(p, (0.0, p.duration_s), frames=frames[1:])) == "failed"


# -- slow drivers: observed until enough commands came, rates never from one sample ----------------
def _paced(period: float, n: int, window: float, late: float = 0.0) -> Observation:
    p = plan_for("controller", "left")
    samples = [Sample(0.3 + k * (period + late), cmd_topic("left"), hold_command("left", 0.5)) for k in range(n)]
    return Observation(p, (0.0, window), samples=samples)


def test_the_controller_plan_waits_for_enough_commands_within_a_cap_a_half_hertz_driver_fits() -> None:
    from conformance.checks.observation import observation_done

    p = plan_for("controller", "left")
    want, cap = PARAMS["observe"]["min_commands"], PARAMS["observe"]["max_observe_s"]
    assert p.min_iut_samples == want >= 3 and p.max_duration_s == cap
    assert 1.9 + (want - 1) * 2.0 < cap  # a 0.5 Hz driver's first command may come 2 s in
    # early: a fast driver is done at duration_s, not a moment later
    assert not observation_done(p, p.duration_s - 0.01, 500) and observation_done(p, p.duration_s, 500)
    # late: a slow driver keeps the window open until its commands came
    assert not observation_done(p, 5.0, want - 1) and observation_done(p, 5.0, want)
    # not at all: the cap ends it
    assert not observation_done(p, cap - 0.01, 0) and observation_done(p, cap, 0)
    hand = plan_for("hand", "left")
    assert observation_done(hand, hand.duration_s, 0)  # the hand plan's window is fixed


@pytest.mark.parametrize(("period", "late"), [(1.0, 0.0), (1.0, 0.02), (2.0, 0.0), (2.0, 0.05), (0.01, 0.0)])
def test_slow_correct_drivers_pass_every_command_check_and_say_how_many_were_judged(period: float, late: float) -> None:
    n = PARAMS["observe"]["min_commands"]
    obs = _paced(period, n, 0.3 + (n - 1) * (period + late) + 0.05)
    for check in [f"CMD-00{i}" for i in range(1, 9)]:
        v = observation_impl(check)(obs, CTX)
        assert v.verdict == "passed", (check, v.detail)
        assert f"{n} command" in v.detail, (check, v.detail)


def test_a_rate_is_never_computed_from_one_sample() -> None:
    one = _paced(1.0, 1, PARAMS["observe"]["max_observe_s"])
    v = observation_impl("CMD-008")(one, CTX)
    assert v.verdict == "failed" and "no rate can be computed from one sample" in v.detail
    assert "0.0 Hz" not in v.detail and "rate_hz" in v.measurements
    assert "only 1 of the 4 commands" in observation_impl("CMD-001")(one, CTX).detail
    too_slow = _paced(5.0, 3, 10.5)  # 0.2 Hz: judged from 3 samples, below the floor
    v = observation_impl("CMD-008")(too_slow, CTX)
    assert v.verdict == "failed" and "0.2 Hz" in v.detail
