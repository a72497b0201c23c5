"""XCDR1 codec: sizes, header, byte layout, bit-exact round trips, strictness, typed errors."""

import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conformance.codec.f32 import f32_bits, f32_from_bits
from conformance.idl import cdr, legacy, types
from conformance.idl.cdr import CdrError
from conformance.idl.compare import bitwise_equal, first_difference
from conformance.strategies.messages import messages

SNAN = 0x7F800001
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ------------------------------------------------------------------ sizes, header, golden layout

def test_hand_cmd_7_motors_is_220_bytes_with_xcdr1_le_header():
    b = cdr.encode_hand_cmd(types.make_hand_cmd())
    assert len(b) == 220
    assert b[:4] == bytes([0x00, 0x01, 0x00, 0x00])


def test_hand_state_7_and_7_is_1220_bytes_9_sensors_1428():
    assert len(cdr.encode_hand_state(types.make_hand_state())) == 1220
    assert len(cdr.encode_hand_state(types.make_hand_state(press_sensors=9))) == 1220 + 2 * 104
    assert cdr.encode_hand_state(types.make_hand_state())[:4] == b"\x00\x01\x00\x00"


def test_hand_cmd_bytes_golden_layout():
    m = types.make_hand_cmd(q=[0.5 * i for i in range(7)], kp=1.5, kd=0.25, tau=-1.0)
    m.motor_cmd[2].reserve = 0xDEADBEEF
    m.reserve = [1, 2, 3, 0xFFFFFFFF]
    expected = bytearray(b"\x00\x01\x00\x00") + struct.pack("<I", 7)
    for i in range(7):
        # mode octet, 3 padding bytes, then q dq tau kp kd reserve
        expected += struct.pack("<B3x5fI", 0x10 + i, 0.5 * i, 0.0, -1.0, 1.5, 0.25,
                                0xDEADBEEF if i == 2 else 0)
    expected += struct.pack("<4I", 1, 2, 3, 0xFFFFFFFF)
    assert cdr.encode_hand_cmd(m) == bytes(expected)


def test_hand_state_golden_offsets():
    s = types.make_hand_state(power_v=24.0)
    s.imu_state.temperature = -2
    s.press_sensor_state[6].reserve = 0x11223344
    s.reserve = [0xA, 0xB]
    b = cdr.encode_hand_state(s)
    assert struct.unpack_from("<I", b, 4)[0] == 7  # motor_state length
    assert struct.unpack_from("<I", b, 4 + 4 + 7 * 56)[0] == 7  # press_sensor_state length
    imu = 4 + 4 + 7 * 56 + 4 + 7 * 104
    assert struct.unpack_from("<4f", b, imu) == (1.0, 0.0, 0.0, 0.0)
    assert struct.unpack_from("<h", b, imu + 52)[0] == -2  # IMUState_ is 54 bytes
    assert b[imu + 54:imu + 56] == b"\0\0"  # 2 padding bytes before power_v
    assert struct.unpack_from("<f", b, imu + 56)[0] == 24.0
    assert struct.unpack_from("<I", b, imu - 4)[0] == 0x11223344
    assert struct.unpack_from("<2I", b, len(b) - 8) == (0xA, 0xB)


def test_big_endian_encoding_and_decoding():
    m = types.make_hand_cmd(q=1.0)
    b = cdr.encode(m, endianness="big")
    assert b[:4] == b"\x00\x00\x00\x00" and struct.unpack_from(">I", b, 4)[0] == 7
    assert cdr.decode_hand_cmd(b) == m


# ------------------------------------------------------------------ agreement with cyclonedds-python

def test_cyclonedds_default_for_final_types_is_xcdr1():
    # Proof that XCDR1 is what cyclonedds-python (like 0.10.2) emits for these final types,
    # and what XCDR2 would have looked like (the decoder refuses it).
    m = types.make_hand_cmd()
    types.HandCmd_.__idl__.populate()
    assert types.HandCmd_.__idl__.default_version == 1
    assert m.serialize()[:4] == b"\x00\x01\x00\x00"
    v2 = m.serialize(use_version_2=True)
    assert v2[:4] == b"\x00\x07\x00\x00"
    with pytest.raises(CdrError, match="XCDR2"):
        cdr.decode_hand_cmd(v2)


# cyclonedds-python cannot carry signalling NaNs (see below), so compare on the rest.
@SETTINGS
@given(messages(types.HandCmd_, max_seq=20, signalling_nans=False))
def test_encode_equals_cyclonedds_serialize_hand_cmd(m):
    assert cdr.encode(m) == m.serialize()
    assert bitwise_equal(types.HandCmd_.deserialize(cdr.encode(m)), m)


@SETTINGS
@given(messages(types.HandState_, max_seq=10, signalling_nans=False))
def test_encode_equals_cyclonedds_serialize_hand_state(m):
    assert cdr.encode(m) == m.serialize()
    assert bitwise_equal(types.HandState_.deserialize(cdr.encode(m)), m)


def test_cyclonedds_quietens_signalling_nan_our_codec_does_not():
    # Why the project has its own codec: pinned so a fixed cyclonedds release is noticed.
    m = types.make_hand_cmd()
    m.motor_cmd[0].q = f32_from_bits(SNAN)
    ours = cdr.encode(m)
    theirs = m.serialize()
    assert struct.unpack_from("<I", ours, 12)[0] == SNAN
    assert struct.unpack_from("<I", theirs, 12)[0] == SNAN | 0x00400000


# ------------------------------------------------------------------ round trips

@SETTINGS
@given(messages(types.HandCmd_, max_seq=40))
def test_round_trip_hand_cmd_bitwise(m):
    b = cdr.encode_hand_cmd(m)
    back = cdr.decode_hand_cmd(b)
    assert first_difference(back, m) is None
    assert cdr.encode_hand_cmd(back) == b


@SETTINGS
@given(messages(types.HandState_, max_seq=12))
def test_round_trip_hand_state_bitwise(m):
    b = cdr.encode_hand_state(m)
    back = cdr.decode_hand_state(b)
    assert first_difference(back, m) is None
    assert cdr.encode_hand_state(back) == b


@SETTINGS
@given(messages(legacy.LegacyHandState_, max_seq=9))
def test_round_trip_legacy_bitwise(m):
    assert bitwise_equal(legacy.decode_legacy_hand_state(legacy.encode_legacy_hand_state(m)), m)


def test_empty_and_long_sequences():
    empty = types.HandCmd_(motor_cmd=[], reserve=[0, 0, 0, 0])
    assert len(cdr.encode_hand_cmd(empty)) == 4 + 4 + 16
    assert cdr.decode_hand_cmd(cdr.encode_hand_cmd(empty)) == empty
    one = types.make_hand_cmd(q=0.5).motor_cmd[3]
    long = types.HandCmd_(motor_cmd=[one] * 2000, reserve=[9, 8, 7, 6])
    b = cdr.encode_hand_cmd(long)
    assert len(b) == 4 + 4 + 2000 * 28 + 16
    assert cdr.decode_hand_cmd(b) == long
    st0 = types.make_hand_state(motors=0, press_sensors=0)
    assert cdr.decode_hand_state(cdr.encode_hand_state(st0)) == st0


@pytest.mark.parametrize("bits", [SNAN, 0x7FBFFFFF, 0xFF800001, 0x7FC00000, 0x7FC12345, 0xFFFFFFFF,
                                  0x80000000, 0x00000001, 0x7F800000])
def test_float_bit_patterns_survive_exactly(bits):
    m = types.make_hand_state()
    m.motor_state[4].tau_est = f32_from_bits(bits)
    m.press_sensor_state[2].pressure[11] = f32_from_bits(bits)
    m.device_v = f32_from_bits(bits)
    b = cdr.encode_hand_state(m)
    assert struct.unpack_from("<I", b, 8 + 4 * 56 + 16)[0] == bits  # motor_state[4].tau_est
    back = cdr.decode_hand_state(b)
    assert f32_bits(back.motor_state[4].tau_est) == bits
    assert f32_bits(back.press_sensor_state[2].pressure[11]) == bits
    assert f32_bits(back.device_v) == bits
    assert cdr.encode_hand_state(back) == b


# ------------------------------------------------------------------ strictness: legacy vs current

@SETTINGS
@given(messages(legacy.LegacyHandCmd_, max_seq=40))
def test_legacy_hand_cmd_bytes_rejected_by_current_decoder(m):
    with pytest.raises(CdrError):
        cdr.decode_hand_cmd(legacy.encode_legacy_hand_cmd(m))


@SETTINGS
@given(messages(types.HandCmd_, max_seq=40))
def test_current_hand_cmd_bytes_rejected_by_legacy_decoder(m):
    with pytest.raises(CdrError, match="trailing"):
        legacy.decode_legacy_hand_cmd(cdr.encode_hand_cmd(m))


# Up to 9 pressure sensors (the C++ example's SENSOR_MAX): the two HandState_ layouts can only
# produce the same total length from 10 sensors up (104p + 16 = 96p' has no solution below), so
# for every realistic message the strict length check alone separates them.
@SETTINGS
@given(messages(legacy.LegacyHandState_, max_seq=9))
def test_legacy_hand_state_bytes_rejected_by_current_decoder(m):
    with pytest.raises(CdrError):
        cdr.decode_hand_state(legacy.encode_legacy_hand_state(m))


@SETTINGS
@given(messages(types.HandState_, max_seq=9))
def test_current_hand_state_bytes_rejected_by_legacy_decoder(m):
    with pytest.raises(CdrError):
        legacy.decode_legacy_hand_state(cdr.encode_hand_state(m))


def test_cyclonedds_alone_would_decode_current_bytes_as_legacy():
    # The silent mis-decode the strict decoder exists to prevent.
    b = cdr.encode_hand_cmd(types.make_hand_cmd(q=0.5))
    assert len(legacy.LegacyHandCmd_.deserialize(b).motor_cmd) == 7


# ------------------------------------------------------------------ errors: typed, never anything else

@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=400))
def test_arbitrary_bytes_raise_only_cdr_error(data):
    for decoder in (cdr.decode_hand_cmd, cdr.decode_hand_state,
                    legacy.decode_legacy_hand_cmd, legacy.decode_legacy_hand_state):
        try:
            decoder(data)
        except CdrError:
            pass


@settings(max_examples=200, deadline=None)
@given(messages(types.HandState_, max_seq=8), st.data())
def test_mutated_valid_bytes_raise_only_cdr_error(m, data):
    b = bytearray(cdr.encode_hand_state(m))
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(b) - 1))
        b[i] = data.draw(st.integers(0, 255))
    try:
        cdr.decode_hand_state(bytes(b))
    except CdrError:
        pass


def test_every_truncation_is_a_cdr_error():
    for b, dec in ((cdr.encode_hand_cmd(types.make_hand_cmd()), cdr.decode_hand_cmd),
                   (cdr.encode_hand_state(types.make_hand_state()), cdr.decode_hand_state)):
        for n in range(len(b)):
            with pytest.raises(CdrError):
                dec(b[:n])


def test_huge_sequence_length_is_refused_before_allocating():
    b = bytearray(cdr.encode_hand_cmd(types.make_hand_cmd()))
    b[4:8] = struct.pack("<I", 0xFFFFFFFF)
    with pytest.raises(CdrError, match="cannot fit") as e:
        cdr.decode_hand_cmd(bytes(b))
    assert e.value.path == "motor_cmd" and e.value.offset == 4


@pytest.mark.parametrize("header,match", [
    (b"\x00\x07\x00\x00", "XCDR2"), (b"\x00\x03\x00\x00", "PL_CDR_LE"), (b"\x12\x34\x00\x00", "unknown"),
    (b"\x00\x01\x01\x00", "reserved bits"), (b"\x00\x01\x80\x00", "reserved bits"),
])
def test_bad_headers(header, match):
    b = cdr.encode_hand_cmd(types.make_hand_cmd())
    with pytest.raises(CdrError, match=match):
        cdr.decode_hand_cmd(header + b[4:])


def test_padding_count_in_options_is_honoured():
    b = cdr.encode_hand_cmd(types.make_hand_cmd())
    padded = b[:2] + b"\x00\x02" + b[4:] + b"\0\0"
    assert cdr.decode_hand_cmd(padded) == cdr.decode_hand_cmd(b)
    with pytest.raises(CdrError, match="trailing"):
        cdr.decode_hand_cmd(b + b"\0\0")


def test_decode_error_names_the_field():
    b = cdr.encode_hand_state(types.make_hand_state())
    with pytest.raises(CdrError) as e:
        cdr.decode_hand_state(b[:8 + 3 * 56 + 10])
    assert e.value.path.startswith("motor_state")
    assert isinstance(e.value, ValueError)


@pytest.mark.parametrize("mutate,path", [
    (lambda m: setattr(m.motor_cmd[3], "kp", 1e39), "motor_cmd[3].kp"),
    (lambda m: setattr(m.motor_cmd[0], "mode", 256), "motor_cmd[0].mode"),
    (lambda m: setattr(m.motor_cmd[6], "reserve", -1), "motor_cmd[6].reserve"),
    (lambda m: setattr(m.motor_cmd[1], "q", "1.0"), "motor_cmd[1].q"),
    (lambda m: setattr(m.motor_cmd[1], "mode", True), "motor_cmd[1].mode"),
    (lambda m: setattr(m, "reserve", [0, 0, 0]), "reserve"),
    (lambda m: setattr(m, "motor_cmd", None), "motor_cmd"),
    (lambda m: m.motor_cmd.__setitem__(2, legacy.LegacyHandCmd_(motor_cmd=[])), "motor_cmd[2]"),
])
def test_encode_errors_are_typed_with_path(mutate, path):
    m = types.make_hand_cmd()
    mutate(m)
    with pytest.raises(CdrError) as e:
        cdr.encode_hand_cmd(m)
    assert e.value.path == path


def test_encode_rejects_a_legacy_nested_type_in_a_current_message():
    s = types.make_hand_state()
    s.press_sensor_state[1] = legacy.LegacyPressSensorState_(pressure=[0.0] * 12, temperature=[0.0] * 12)
    with pytest.raises(CdrError) as e:
        cdr.encode_hand_state(s)
    assert e.value.path == "press_sensor_state[1]"


def test_typed_entry_points_check_the_class():
    with pytest.raises(CdrError):
        cdr.encode_hand_cmd(legacy.make_legacy_hand_cmd())
    with pytest.raises(CdrError):
        cdr.encode_hand_state(types.make_hand_cmd())
    with pytest.raises(CdrError):
        cdr.decode_hand_cmd("not bytes")  # type: ignore[arg-type]
