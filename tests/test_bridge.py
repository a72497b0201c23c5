"""The reference bridge (docs/protocol.md P-BRIDGE-1, P-BRIDGE-2) and the reference shim handler."""

import math

import pytest

from conformance.bridge import BridgeRejected, cmd_to_frame_values, cmd_to_frames
from conformance.codec import decode_frame, load_profile
from conformance.idl import hand_cmd_to_json, make_hand_cmd
from conformance.iut import IutError
from conformance.shim.reference import ReferenceHandler, float_from_json, float_to_json

DEX3 = load_profile("dex3")


def test_seven_frames_in_motor_order_with_the_mode_byte_unchanged():
    cmd = make_hand_cmd(q=[0.1 * i for i in range(7)], kp=0.01, kd=0.0001, timeout=True)
    frames = cmd_to_frames(cmd, DEX3)
    assert len(frames) == 7
    for i, data in enumerate(frames):
        f = decode_frame(data)  # CRC valid
        assert f.mode.byte == cmd.motor_cmd[i].mode == 0x90 + i and f.res == 0
        assert f.pos_des == DEX3.field_to_raw("pos_des", cmd.motor_cmd[i].q)
        # float32(0.01) is a hair below 0.01, so truncation gives 12799 counts, not 12800
        assert f.k_pos == DEX3.field_to_raw("k_pos", cmd.motor_cmd[i].kp) == 12799


def test_out_of_range_gains_are_clamped_by_dex3_and_refused_by_a_strict_profile():
    cmd = make_hand_cmd(kp=1.5, kd=0.1)
    assert {decode_frame(f).k_pos for f in cmd_to_frames(cmd, DEX3)} == {32767}
    with pytest.raises(BridgeRejected) as e:
        cmd_to_frames(cmd, DEX3.with_options(saturation="strict"))
    assert e.value.kind == "range"


@pytest.mark.parametrize("motors", [0, 6, 8])
def test_wrong_sequence_length_actuates_nothing(motors):
    with pytest.raises(BridgeRejected, match="expected 7") as e:
        cmd_to_frames(make_hand_cmd(motors=motors), DEX3)
    assert e.value.kind == "invalid"


@pytest.mark.parametrize("field", ["q", "dq", "tau", "kp", "kd"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_values_actuate_nothing(field, bad):
    cmd = make_hand_cmd()
    setattr(cmd.motor_cmd[4], field, bad)
    with pytest.raises(BridgeRejected, match=rf"motor_cmd\[4\]\.{field}") as e:
        cmd_to_frames(cmd, DEX3)
    assert e.value.kind == "nan"


@pytest.mark.parametrize("mode, why", [(0x13, "id is 3"), (0x60, "status 6"), (0x20, "status 2"), (0x1F, "id is 15")])
def test_bad_mode_bytes_actuate_nothing(mode, why):
    cmd = make_hand_cmd()
    cmd.motor_cmd[0].mode = mode
    with pytest.raises(BridgeRejected, match=why):
        cmd_to_frame_values(cmd, DEX3)


def test_lock_status_is_actuated():
    assert len(cmd_to_frames(make_hand_cmd(status=0), DEX3)) == 7


H = ReferenceHandler()


def test_handler_hello_lists_every_op():
    hello = H.handle("hello", {})
    assert {"mode.pack", "frame.decode", "scale.to_raw", "bridge.cmd_to_frames", "hand_state.decode"} <= set(hello["ops"])


def test_handler_ops_and_error_kinds():
    assert H.handle("mode.pack", {"motor_id": 3, "status": 1, "timeout": 1}) == {"mode": 0x93}
    assert H.handle("crc32", {"data": "00000000"}) == {"crc": 0xC704DD7B}
    frame = H.handle("frame.encode", {"motor_id": 3, "status": 1, "timeout": 1, "tor_des": 1, "spd_des": -2,
                                      "pos_des": 3, "k_pos": 4, "k_spd": 5})["frame"]
    assert frame == "feee93000100feff0300000004000500a39f5bda"
    assert H.handle("frame.decode", {"frame": frame})["res"] == 0
    for args, kind in [({"frame": frame[:-2]}, "length"), ({"frame": "eefe" + frame[4:]}, "header"),
                       ({"frame": frame[:-2] + "00"}, "crc"), ({"frame": "zz"}, "invalid")]:
        with pytest.raises(IutError) as e:
            H.handle("frame.decode", args)
        assert e.value.kind == kind
    with pytest.raises(IutError) as e:
        H.handle("scale.to_raw", {"profile": "dex3", "tau": "nan", "dq": 0, "q": 0, "kp": 0, "kd": 0})
    assert e.value.kind == "nan"
    with pytest.raises(IutError) as e:
        H.handle("no.such.op", {})
    assert e.value.kind == "unsupported"
    with pytest.raises(IutError) as e:
        H.handle("mode.pack", {"motor_id": 16, "status": 1, "timeout": 1})
    assert e.value.kind == "range"


def test_handler_bridge_op():
    frames = H.handle("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": hand_cmd_to_json(make_hand_cmd(q=0.5))})["frames"]
    assert len(frames) == 7 and decode_frame(bytes.fromhex(frames[6])).pos_des == 2607
    with pytest.raises(IutError) as e:
        H.handle("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": hand_cmd_to_json(make_hand_cmd(motors=6))})
    assert e.value.kind == "invalid"


def test_json_floats():
    assert math.isnan(float_from_json("nan", "x")) and float_from_json("-inf", "x") == -math.inf
    assert float_from_json("f32:3f800000", "x") == 1.0
    assert float_to_json(math.inf) == "inf" and float_to_json(-0.0) == 0.0 and math.copysign(1, float_to_json(-0.0)) < 0
    with pytest.raises(IutError):
        float_from_json("one", "x")
    with pytest.raises(IutError):
        float_from_json(True, "x")


def test_structure_is_checked_before_values():
    cmd = make_hand_cmd()
    cmd.motor_cmd[0].q = math.nan
    cmd.motor_cmd[5].mode = 0x65  # status 6 on motor 5
    with pytest.raises(BridgeRejected, match=r"motor_cmd\[5\]") as e:
        cmd_to_frames(cmd, DEX3)
    assert e.value.kind == "invalid"


def test_handler_rounding_overrides():
    args = {"profile": "dex3", "tau": 0, "dq": 0, "q": 2.5 / DEX3.scale("pos_des") * 1.0000001, "kp": 0, "kd": 0}
    assert H.handle("scale.to_raw", args)["pos_des"] == 2
    assert H.handle("scale.to_raw", {**args, "rounding": "nearest-away"})["pos_des"] == 3
    with pytest.raises(IutError) as e:
        H.handle("scale.to_raw", {**args, "rounding": "up"})
    assert e.value.kind == "unsupported"
    with pytest.raises(IutError) as e:
        H.handle("scale.to_raw", {**args, "kp": 1.5, "saturation": "strict"})
    assert e.value.kind == "range"


def test_integral_floats_are_integers_and_fractions_are_not():
    assert H.handle("mode.pack", {"motor_id": 3.0, "status": 1, "timeout": 1}) == {"mode": 0x93}
    for bad in (3.5, True, "3"):
        with pytest.raises(IutError) as e:
            H.handle("mode.pack", {"motor_id": bad, "status": 1, "timeout": 1})
        assert e.value.kind == "invalid"
