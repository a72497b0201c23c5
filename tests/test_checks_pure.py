"""The pure parts of the checks: comparison rules, bug diagnoses, and the DDS-role checks over
synthetic observations (lists of timestamped samples, as a DDS adapter records them)."""

from __future__ import annotations

import zlib

import pytest

from conformance.checks.base import CheckContext, observation_impl
from conformance.checks.catalogue import PARAMS
from conformance.checks.codec.bridge import bridge_diagnosis
from conformance.checks.codec.crc import crc_diagnosis
from conformance.checks.codec.frame import frame_diagnosis
from conformance.checks.codec.mode import mode_diagnosis
from conformance.checks.codec.scale import scale_diagnosis
from conformance.checks.compare import diff, diff_values
from conformance.checks.observation import (
    AnnouncedType,
    Observation,
    Sample,
    hold_command,
    plan_for,
)
from conformance.checks.verdict import Outcome
from conformance.codec.crc import crc32_bytes
from conformance.codec.scaling import load_profile
from conformance.hand.model import cmd_topic, state_topics
from conformance.idl.reference_ids import load_reference_ids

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


def _tracking(rate: float = 100.0) -> list[tuple[float, dict]]:
    out, q = [], _targets(0.5)
    for k in range(int(2.5 * rate)):
        t = k / rate
        target = _targets(0.25 if t < 1.0 else 0.75)
        q = [a + 0.2 * (b - a) for a, b in zip(q, target)]
        out.append((t + 0.001, _state(q)))
    return out


def verdict(check_id: str, obs: Observation) -> str:
    return observation_impl(check_id)(obs, CTX).verdict


@pytest.mark.parametrize("check_id", ["STATE-001", "STATE-002", "STATE-003", "STATE-004", "STATE-006"])
def test_a_conforming_hand_passes(check_id: str) -> None:
    assert verdict(check_id, _hand_obs(_tracking())) == "passed"


def test_a_hand_that_does_not_move_fails_state_002() -> None:
    frozen = [(t, _state(_targets(0.5))) for t, _ in _tracking()]
    v = observation_impl("STATE-002")(_hand_obs(frozen), CTX)
    assert v.verdict == "failed" and "toward" in v.diagnosis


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
