"""JSON mapping of HandCmd_/HandState_ for the shim protocol: exact field names, float forms,
bit-exact round trips, typed errors naming the field path."""

import json
import math

import pytest
from hypothesis import given, settings

from conformance.codec.errors import CodecError
from conformance.codec.f32 import f32_bits, f32_from_bits
from conformance.idl import jsonmap, legacy, types
from conformance.idl.compare import bitwise_equal
from conformance.idl.jsonmap import JsonMappingError
from conformance.strategies.messages import messages

SETTINGS = settings(max_examples=150, deadline=None)


def test_hand_cmd_json_shape_uses_idl_field_names():
    d = jsonmap.hand_cmd_to_json(types.make_hand_cmd(q=0.5, kp=1.5))
    assert list(d) == ["motor_cmd", "reserve"]
    assert list(d["motor_cmd"][0]) == ["mode", "q", "dq", "tau", "kp", "kd", "reserve"]
    assert d["motor_cmd"][2] == {"mode": 0x12, "q": 0.5, "dq": 0.0, "tau": 0.0, "kp": 1.5, "kd": 0.0, "reserve": 0}
    assert d["reserve"] == [0, 0, 0, 0]


def test_hand_state_json_shape():
    d = jsonmap.hand_state_to_json(types.make_hand_state(press_sensors=9))
    assert list(d) == ["motor_state", "press_sensor_state", "imu_state", "power_v", "power_a",
                       "system_v", "device_v", "error", "reserve"]
    assert len(d["press_sensor_state"]) == 9
    assert list(d["imu_state"]) == ["quaternion", "gyroscope", "accelerometer", "rpy", "temperature"]
    assert list(d["motor_state"][0])[5] == "temperature" and len(d["motor_state"][0]["reserve"]) == 4


@pytest.mark.parametrize("bits,expected", [
    (0x7FC00000, "f32:7fc00000"), (0x7F800001, "f32:7f800001"), (0xFFFFFFFF, "f32:ffffffff"),
    (0x7F800000, "inf"), (0xFF800000, "-inf"),
])
def test_special_floats_are_strings(bits, expected):
    assert jsonmap.float_to_json(f32_from_bits(bits)) == expected
    assert f32_bits(jsonmap.float_from_json(expected)) == bits


def test_ordinary_floats_are_numbers_and_negative_zero_stays():
    out = jsonmap.float_to_json(-0.0)
    assert isinstance(out, float) and math.copysign(1.0, out) == -1.0
    assert json.dumps(out) == "-0.0"
    assert jsonmap.float_to_json(1.5) == 1.5
    # a double that is not a float32 is emitted as the float32 that goes on the wire
    assert jsonmap.float_to_json(0.1) == f32_from_bits(f32_bits(0.1)) != 0.1


def test_input_forms():
    assert f32_bits(jsonmap.float_from_json("nan")) == 0x7FC00000
    assert jsonmap.float_from_json(3) == 3.0
    assert jsonmap.float_from_json("f32:3f800000") == 1.0
    assert f32_bits(jsonmap.float_from_json(-0.0)) == 0x80000000


@SETTINGS
@given(messages(types.HandCmd_, max_seq=30))
def test_hand_cmd_round_trip_through_json_text(m):
    text = json.dumps(jsonmap.hand_cmd_to_json(m), allow_nan=False)
    back = jsonmap.hand_cmd_from_json(json.loads(text))
    assert bitwise_equal(back, m)


@SETTINGS
@given(messages(types.HandState_, max_seq=10))
def test_hand_state_round_trip_through_json_text(m):
    text = json.dumps(jsonmap.hand_state_to_json(m), allow_nan=False)
    assert bitwise_equal(jsonmap.hand_state_from_json(json.loads(text)), m)


def _cmd_json():
    return jsonmap.hand_cmd_to_json(types.make_hand_cmd())


@pytest.mark.parametrize("mutate,path", [
    (lambda d: d["motor_cmd"][3].__setitem__("kp", "fast"), "motor_cmd[3].kp"),
    (lambda d: d["motor_cmd"][3].__setitem__("kp", "F32:3F800000"), "motor_cmd[3].kp"),
    (lambda d: d["motor_cmd"][3].__setitem__("kp", "f32:3f80000"), "motor_cmd[3].kp"),
    (lambda d: d["motor_cmd"][3].__setitem__("kp", 1e39), "motor_cmd[3].kp"),
    (lambda d: d["motor_cmd"][3].__setitem__("kp", float("nan")), "motor_cmd[3].kp"),
    (lambda d: d["motor_cmd"][3].__setitem__("kp", True), "motor_cmd[3].kp"),
    (lambda d: d["motor_cmd"][3].__setitem__("kp", None), "motor_cmd[3].kp"),
    (lambda d: d["motor_cmd"][0].__setitem__("mode", 256), "motor_cmd[0].mode"),
    (lambda d: d["motor_cmd"][0].__setitem__("mode", 1.0), "motor_cmd[0].mode"),
    (lambda d: d["motor_cmd"][5].pop("kd"), "motor_cmd[5].kd"),
    (lambda d: d["motor_cmd"][5].__setitem__("crc", 0), "motor_cmd[5].crc"),
    (lambda d: d["motor_cmd"].__setitem__(1, [0] * 7), "motor_cmd[1]"),
    (lambda d: d.__setitem__("reserve", [0, 0, 0]), "reserve"),
    (lambda d: d.__setitem__("reserve", [0, 0, 0, -1]), "reserve[3]"),
    (lambda d: d.__setitem__("motor_cmd", {}), "motor_cmd"),
    (lambda d: d.pop("reserve"), "reserve"),
])
def test_bad_input_names_the_field(mutate, path):
    d = _cmd_json()
    mutate(d)
    with pytest.raises(JsonMappingError) as e:
        jsonmap.hand_cmd_from_json(d)
    assert e.value.path == path
    assert str(e.value).startswith(path + ": ")
    assert isinstance(e.value, ValueError) and isinstance(e.value, CodecError)


def test_bad_state_input_names_nested_path():
    d = jsonmap.hand_state_to_json(types.make_hand_state())
    d["press_sensor_state"][4]["pressure"][11] = "x"
    with pytest.raises(JsonMappingError) as e:
        jsonmap.hand_state_from_json(d)
    assert e.value.path == "press_sensor_state[4].pressure[11]"


def test_not_an_object_at_top_level():
    with pytest.raises(JsonMappingError) as e:
        jsonmap.hand_cmd_from_json([1, 2])
    assert e.value.path == ""


def test_legacy_json_is_not_a_current_hand_cmd():
    d = jsonmap.to_json(legacy.make_legacy_hand_cmd())
    with pytest.raises(JsonMappingError) as e:
        jsonmap.hand_cmd_from_json(d)
    assert e.value.path == "reserve"
    with pytest.raises(JsonMappingError):
        jsonmap.hand_cmd_to_json(legacy.make_legacy_hand_cmd())
