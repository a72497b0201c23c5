"""Unitree crc32_core (dex3-facts.md: CRC32)."""

import struct
import zlib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from conformance.codec.crc import CrcLengthError, crc32_bytes, crc32_core, crc32_mpeg2


def _bitwise_reference(words):
    # The register as Unitree's routine runs it, one bit at a time: an oracle independent of crcmod.
    crc = 0xFFFFFFFF
    for w in words:
        for bit in range(31, -1, -1):
            top = crc >> 31
            crc = (crc << 1) & 0xFFFFFFFF
            if top ^ ((w >> bit) & 1):
                crc ^= 0x04C11DB7
    return crc


def test_check_values_from_unitree_code():
    assert crc32_core([0x00000000]) == 0xC704DD7B
    assert crc32_core([1, 2, 3, 4]) == 0x955AE3FD


def test_mpeg2_parameters_check_value():
    assert crc32_mpeg2(b"123456789") == 0x0376E6E7


@given(st.lists(st.integers(0, 2**32 - 1), max_size=16))
def test_crcmod_matches_a_bitwise_register(words):
    assert crc32_core(words) == _bitwise_reference(words)


@given(st.binary(max_size=64).filter(lambda b: len(b) % 4 == 0))
def test_byte_helper_reads_little_endian_words(data):
    words = struct.unpack(f"<{len(data) // 4}I", data)
    assert crc32_bytes(data) == crc32_core(words)
    assert crc32_bytes(data, word_order="big") == crc32_core(struct.unpack(f">{len(data) // 4}I", data))


def test_word_order_traps_differ():
    data = bytes(range(16))
    unitree = crc32_bytes(data)
    assert unitree != crc32_mpeg2(data)  # MPEG-2 over the raw byte stream
    assert unitree != zlib.crc32(data)
    assert unitree == crc32_mpeg2(b"".join(data[i:i + 4][::-1] for i in range(0, 16, 4)))


@pytest.mark.parametrize("n", [1, 2, 3, 5, 17])
def test_refuses_partial_words(n):
    with pytest.raises(CrcLengthError, match="multiple of 4") as e:
        crc32_bytes(bytes(n))
    assert e.value.kind == "length"


@pytest.mark.parametrize("bad", [[-1], [2**32], [1.0], [True]])
def test_refuses_non_words(bad):
    with pytest.raises(ValueError):
        crc32_core(bad)
