"""The 20-byte motor command frame (seed: MotorCmd_t)."""

import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from conformance.codec import (
    FrameCrcError,
    FrameError,
    FrameHeaderError,
    FrameLengthError,
    MotorCmdFrame,
    ReservedByteError,
    RisMode,
    decode_frame,
    encode_frame,
)
from conformance.codec.crc import crc32_bytes
from conformance.codec.errors import FieldRangeError

I16 = st.integers(-(2**15), 2**15 - 1)
frames = st.builds(
    MotorCmdFrame,
    st.builds(RisMode, st.integers(0, 15), st.integers(0, 7), st.integers(0, 1)),
    I16, I16, st.integers(-(2**31), 2**31 - 1), I16, I16, st.integers(0, 255),
)


@given(frames)
def test_round_trip_over_the_whole_raw_ranges(frame):
    data = encode_frame(frame)
    assert len(data) == 20
    assert decode_frame(data) == frame


@given(frames)
def test_layout_is_little_endian_packed_with_crc_over_first_16_bytes(frame):
    data = frame.encode()
    head, mode, res, tor, spd, pos, kp, kd, crc = struct.unpack("<2sBBhhihhI", data)
    assert head == b"\xfe\xee" and mode == frame.mode.byte and res == frame.res
    assert (tor, spd, pos, kp, kd) == (frame.tor_des, frame.spd_des, frame.pos_des, frame.k_pos, frame.k_spd)
    assert crc == crc32_bytes(data[:16])


def test_a_known_frame():
    f = MotorCmdFrame(RisMode(3, 1, 1), 1, -2, 3, 4, 5)
    assert f.encode().hex() == "feee93000100feff0300000004000500a39f5bda"


SAMPLE = MotorCmdFrame(RisMode(2, 1, 0), 1234, -77, 5215, 640, -3).encode()


def _flip(data: bytes, bit: int) -> bytes:
    b = bytearray(data)
    b[bit // 8] ^= 1 << (bit % 8)
    return bytes(b)


@pytest.mark.parametrize("bit", range(160))
def test_every_single_bit_error_is_rejected(bit):
    with pytest.raises((FrameHeaderError, FrameCrcError)):
        decode_frame(_flip(SAMPLE, bit))


def _syndrome(i: int, bit: int) -> int:
    # CRC is affine: the syndrome of an error pattern is the XOR of its bits' syndromes.
    e = bytearray(20)
    e[i] ^= 1 << bit
    return crc32_bytes(bytes(e[:16])) ^ crc32_bytes(bytes(16)) ^ int.from_bytes(e[16:], "little")


def _rank(vectors):
    basis = []
    for v in vectors:
        for b in basis:
            v = min(v, v ^ b)
        if v:
            basis.append(v)
    return len(basis)


def _order(name):
    if name == "register":  # the order crc32_core shifts bits in: words' bytes reversed, MSB first
        return [(w * 4 + 3 - j, 7 - k) for w in range(5) for j in range(4) for k in range(8)]
    if name == "wire-lsb":  # UART order: bytes in sequence, least significant bit first
        return [(i, k) for i in range(20) for k in range(8)]
    return [(i, 7 - k) for i in range(20) for k in range(8)]  # bytes in sequence, MSB first


def _longest_always_detected_burst(order):
    syn = [_syndrome(i, k) for i, k in _order(order)]
    for width in range(32, 0, -1):
        if all(_rank(syn[s:s + width]) == width for s in range(160 - width + 1)):
            return width
    return 0


def test_every_burst_up_to_32_bits_is_detected_in_the_registers_bit_order():
    # Exhaustive: every 32-bit window's bit syndromes are linearly independent, so no non-zero
    # error pattern inside any window (i.e. no burst of <= 32 bits) leaves the CRC unchanged.
    assert _longest_always_detected_burst("register") == 32


def test_on_the_wire_the_word_byte_order_weakens_burst_detection():
    # docs/protocol.md, ambiguity A7: Unitree's little-endian words reverse byte order inside the
    # CRC, so a burst crossing a word boundary on the wire can escape. Found exhaustively here.
    assert _longest_always_detected_burst("wire-lsb") == 30
    assert _longest_always_detected_burst("wire-msb") == 28
    escaped = bytes(a ^ b for a, b in zip(bytes.fromhex("feee10" + "00" * 13 + "73d71398"),
                                          bytes.fromhex("0000bc5fa3160100000000000000000000000000")))
    assert decode_frame(bytes.fromhex("feee10" + "00" * 13 + "73d71398")).mode.byte == 0x10
    assert decode_frame(escaped).mode.byte == 0xAC  # a 31-bit wire burst, undetected


@pytest.mark.parametrize("n", [0, 1, 19, 21, 40])
def test_wrong_length(n):
    with pytest.raises(FrameLengthError) as e:
        decode_frame((SAMPLE * 3)[:n])
    assert e.value.found == n and e.value.kind == "length"


def test_wrong_header_reports_the_bytes_found():
    bad = b"\xee\xfe" + SAMPLE[2:]
    with pytest.raises(FrameHeaderError) as e:
        decode_frame(bad)
    assert e.value.found == b"\xee\xfe" and "eefe" in str(e.value)


def test_crc_mismatch_reports_expected_and_found():
    stale = SAMPLE[:4] + b"\x00\x00" + SAMPLE[6:]  # a field changed, CRC left alone
    with pytest.raises(FrameCrcError) as e:
        decode_frame(stale)
    assert e.value.expected == crc32_bytes(stale[:16])
    assert e.value.found == int.from_bytes(SAMPLE[16:], "little")


def test_reserved_byte_is_a_flag_or_an_error_at_the_callers_choice():
    f = MotorCmdFrame(RisMode(1, 1, 0), 0, 0, 0, 0, 0, res=0x5A).encode()
    assert decode_frame(f).reserved_nonzero
    assert not decode_frame(SAMPLE).reserved_nonzero
    with pytest.raises(ReservedByteError) as e:
        decode_frame(f, reserved="error")
    assert e.value.found == 0x5A


@given(st.binary(max_size=48) | st.binary(min_size=20, max_size=20)
       | st.binary(min_size=18, max_size=18).map(lambda b: b"\xfe\xee" + b))
def test_arbitrary_bytes_raise_only_documented_errors(data):
    try:
        decode_frame(data)
    except FrameError as exc:
        assert exc.kind in {"length", "header", "crc"}


@pytest.mark.parametrize("junk", [None, 12, "feee", object()])
def test_non_bytes_input_is_a_frame_error(junk):
    with pytest.raises(FrameError):
        decode_frame(junk)


@pytest.mark.parametrize("field, value", [("tor_des", 2**15), ("pos_des", 2**31), ("k_spd", -(2**15) - 1), ("res", 256)])
def test_encoder_refuses_out_of_range_fields(field, value):
    kw = dict(tor_des=0, spd_des=0, pos_des=0, k_pos=0, k_spd=0, res=0) | {field: value}
    with pytest.raises(FieldRangeError) as e:
        MotorCmdFrame(RisMode(0, 1, 0), **kw)
    assert e.value.field == field
