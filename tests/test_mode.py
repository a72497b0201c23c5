"""RIS_Mode, the mode byte (seed: RIS_Mode_t)."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from conformance.codec import FieldRangeError, RisMode, pack_mode, unpack_mode
from conformance.codec.mode import Direction, StatusClass, status_class, status_name


@given(st.integers(0, 15), st.integers(0, 7), st.integers(0, 1))
def test_pack_unpack_is_a_bijection_over_all_fields(motor_id, status, timeout):
    byte = pack_mode(motor_id, status, timeout)
    assert 0 <= byte <= 255
    assert unpack_mode(byte) == RisMode(motor_id, status, timeout)


def test_all_256_bytes_unpack_and_repack():
    seen = {unpack_mode(b) for b in range(256)}
    assert len(seen) == 256
    assert all(unpack_mode(b).byte == b for b in range(256))


def test_bit_positions():
    assert pack_mode(0xF, 0, 0) == 0x0F
    assert pack_mode(0, 7, 0) == 0x70
    assert pack_mode(0, 0, 1) == 0x80
    assert unpack_mode(0xA5) == RisMode(5, 2, 1)


@pytest.mark.parametrize("i", range(7))
def test_seed_demo_mode_bytes(i):
    # rotate/grip demos: status 1, timeout 0 -> 0x10 + i; stopMotors: status 1, timeout 1 -> 0x90 + i
    assert pack_mode(i, 1, 0) == 0x10 + i
    assert pack_mode(i, 1, 1) == 0x90 + i


@pytest.mark.parametrize(
    "args, field, hi",
    [((16, 0, 0), "motor_id", 15), ((-1, 0, 0), "motor_id", 15), ((0, 8, 0), "status", 7),
     ((0, 0, 2), "timeout", 1), ((0, 0, True), "timeout", 1), ((1.0, 0, 0), "motor_id", 15)],
)
def test_out_of_range_names_field_and_range(args, field, hi):
    with pytest.raises(FieldRangeError) as e:
        pack_mode(*args)
    assert e.value.field == field and e.value.hi == hi
    assert field in str(e.value) and f"0..{hi}" in str(e.value)


@pytest.mark.parametrize("bad", [256, -1, 3.0])
def test_unpack_rejects_non_bytes(bad):
    with pytest.raises(FieldRangeError):
        unpack_mode(bad)


def test_status_classes():
    assert status_class(0) is StatusClass.NAMED and status_name(0) == "LOCK"
    assert status_class(1) is StatusClass.NAMED and status_name(1) == "FOC"
    assert status_class(6) is StatusClass.KNOWN_UNNAMED and "unnamed" in status_name(6)
    assert [s for s in range(8) if status_class(s) is StatusClass.UNDEFINED] == [2, 3, 4, 5, 7]


def test_broadcast_and_timeout_meaning_by_direction():
    assert unpack_mode(0x1F).is_broadcast and not unpack_mode(0x1E).is_broadcast
    m = unpack_mode(0x90)
    assert "enabled" in m.timeout_meaning(Direction.MASTER_TO_MOTOR)
    assert "triggered" in m.timeout_meaning(Direction.MOTOR_TO_MASTER)
    assert "disabled" in unpack_mode(0x10).timeout_meaning(Direction.MASTER_TO_MOTOR)
    assert "no timeout" in unpack_mode(0x10).timeout_meaning(Direction.MOTOR_TO_MASTER)
