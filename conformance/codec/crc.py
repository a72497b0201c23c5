"""Unitree's CRC32 (``crc32_core``), on crcmod-plus.

RevEng-style parameters of the register as Unitree's ``crc32_core`` runs it over 32-bit words:

    width=32 poly=0x04c11db7 init=0xffffffff refin=false refout=false xorout=0x00000000

i.e. CRC-32/MPEG-2 (check=0x0376e6e7, residue=0x00000000) fed each 32-bit word most significant
bit first. In memory the words are little endian, so over a byte buffer it is CRC-32/MPEG-2 of the
buffer with the bytes of every 4-byte word reversed. It is neither zlib's CRC-32 nor MPEG-2 over
the raw byte stream; :func:`crc32_bytes` makes that word order explicit.
"""

from __future__ import annotations

import array
import struct
import sys
from collections.abc import Iterable, Sequence

import crcmod

from conformance.codec.errors import CodecError

POLY = 0x04C11DB7
INIT = 0xFFFFFFFF
XOROUT = 0x00000000
REFIN = REFOUT = False
MPEG2_CHECK = 0x0376E6E7  # RevEng check value of the parameters above over b"123456789"

# crcmod wants the polynomial with its x^32 term and an init value given before its internal
# pre-xor; with xorOut=0 and rev=False, initCrc is the register's starting value.
_mpeg2 = crcmod.mkCrcFun(POLY | (1 << 32), initCrc=INIT, rev=REFIN, xorOut=XOROUT)


class CrcLengthError(CodecError):
    kind = "length"

    def __init__(self, length: int) -> None:
        self.length = length
        super().__init__(f"CRC input is {length} bytes; crc32_core takes whole 32-bit words (a multiple of 4)")


def crc32_mpeg2(data: bytes) -> int:
    """CRC-32/MPEG-2 over ``data`` as a byte stream (not Unitree's word order)."""
    return _mpeg2(data)


def crc32_core(words: Sequence[int] | Iterable[int]) -> int:
    """Unitree's crc32_core over 32-bit words (each 0..2**32-1), fed MSB first."""
    ws = list(words)
    for i, w in enumerate(ws):
        if isinstance(w, bool) or not isinstance(w, int) or not 0 <= w <= 0xFFFFFFFF:
            raise CodecError(f"word {i} = {w!r} is not a 32-bit unsigned integer")
    return _mpeg2(struct.pack(f">{len(ws)}I", *ws))


def crc32_bytes(data: bytes, word_order: str = "little") -> int:
    """crc32_core over a byte buffer read as 32-bit words of the given byte order.

    ``word_order="little"`` is how Unitree's C code sees a struct in memory on the robot (the
    frame's CRC). Lengths that are not a multiple of 4 raise :class:`CrcLengthError`.
    """
    data = bytes(data)
    if len(data) % 4:
        raise CrcLengthError(len(data))
    if word_order == "big":
        return _mpeg2(data)
    if word_order != "little":
        raise CodecError(f"word_order must be 'little' or 'big', not {word_order!r}")
    return _mpeg2(_swap_words(data))


def _swap_words_array(data: bytes) -> bytes:
    words = array.array("I", data)  # native words; on a little-endian host these are the LE words
    words.byteswap()
    return words.tobytes()


def _swap_words_struct(data: bytes) -> bytes:
    n = len(data) // 4
    return struct.pack(f">{n}I", *struct.unpack(f"<{n}I", data))


# array's byteswap is C; it reads LE words only where the host is little endian with 4-byte "I".
_swap_words = _swap_words_array if sys.byteorder == "little" and array.array("I").itemsize == 4 else _swap_words_struct
