#!/usr/bin/env python3
"""Writes the example RS485 dumps docs/capture.md validates, from the frame layout in
docs/protocol.md (standard library only; no harness code):

- ``bus.bin``: 20 rounds of a bridge's motor frames (ids 0..6, FOC, 1 kHz-like values) as a
  sniffer saw them: it started mid-frame (7 bytes of the frame before), lost motor 4's frame in
  round 7, and caught one bit flipped on the wire in round 12 (motor 2).
- ``zlib_bridge.bin``: 10 rounds from a bridge that seals its frames with zlib's CRC-32 instead of
  Unitree's crc32_core.

    python3 examples/serial/make_dumps.py        # rewrites both files beside this script
"""

import struct
import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _table() -> list[int]:
    out = []
    for b in range(256):
        r = b << 24
        for _ in range(8):
            r = ((r << 1) ^ 0x04C11DB7) if r & 0x80000000 else (r << 1)
            r &= 0xFFFFFFFF
        out.append(r)
    return out


TABLE = _table()


def crc32_core(data: bytes) -> int:
    """CRC-32/MPEG-2 (init 0xFFFFFFFF, no reflection, no final XOR) over little-endian 32-bit words,
    each word fed most significant byte first."""
    crc = 0xFFFFFFFF
    for w in range(0, len(data), 4):
        for b in data[w:w + 4][::-1]:
            crc = ((crc << 8) & 0xFFFFFFFF) ^ TABLE[(crc >> 24) ^ b]
    return crc


def frame(motor: int, step: int, crc=crc32_core) -> bytes:
    mode = 0x10 | motor  # status FOC, timeout off
    body = struct.pack("<2sBBhhihh", b"\xfe\xee", mode, 0, 10 * motor - step, step % 50, 1000 * step + motor, 400, 20)
    return body + struct.pack("<I", crc(body))


def bus() -> bytes:
    frames = []
    for step in range(20):
        for motor in range(7):
            if (step, motor) == (7, 4):
                continue  # lost
            f = bytearray(frame(motor, step))
            if (step, motor) == (12, 2):
                f[9] ^= 0x08  # a bit flipped on the wire
            frames.append(bytes(f))
    return frame(6, 99)[-7:] + b"".join(frames)


def zlib_bridge() -> bytes:
    return b"".join(frame(m, s, zlib.crc32) for s in range(10) for m in range(7))


if __name__ == "__main__":
    (HERE / "bus.bin").write_bytes(bus())
    (HERE / "zlib_bridge.bin").write_bytes(zlib_bridge())
