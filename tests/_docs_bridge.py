"""A firmware bridge's frame encoder written from docs/protocol.md only (P-FRAME-1/2, P-CRC-1/2,
P-SCALE-1..3 under the dex3 profile, P-BRIDGE-2), not from conformance.bridge or the codec: the
independent side the bridge-check tests judge."""

from __future__ import annotations

import math
import struct


def crc32_core(words: list[int]) -> int:
    # P-CRC-1: init 0xFFFFFFFF, polynomial 0x04C11DB7, MSB first, 32-bit words, no reflection
    crc = 0xFFFFFFFF
    for w in words:
        for bit in range(31, -1, -1):
            x = crc & 0x80000000
            crc = (crc << 1) & 0xFFFFFFFF
            if x ^ ((w >> bit & 1) << 31):
                crc ^= 0x04C11DB7
    return crc


def _f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]  # MotorCmd_ carries float32 (P-SCALE-1)


def _raw(v: float, per_unit: float, bits: int) -> int:
    # P-SCALE-1..3 under dex3: float32 widened, times the factor, truncated toward zero, clamped
    lim = 1 << (bits - 1)
    return max(-lim, min(lim - 1, math.trunc(_f32(v) * per_unit)))


def frame(mode: int, tau: float, dq: float, q: float, kp: float, kd: float, head: bytes = b"\xfe\xee") -> str:
    """P-FRAME-1: head, mode, res 0, tor_des i16, spd_des i16, pos_des i32, k_pos i16, k_spd i16, CRC32
    (dex3 factors, P-SCALE-1: 256 per mN.m, 256/(2 pi) per 100 rad/s, 32768/(2 pi) per rad, 1280 per
    mN.m/rad, 1280 per mN.m/(100 rad/s))."""
    body = head + struct.pack("<BBhhihh", mode, 0, _raw(tau, 256_000.0, 16), _raw(dq, 256 / (2 * math.pi) / 100, 16),
                              _raw(q, 32768 / (2 * math.pi), 32), _raw(kp, 1_280_000.0, 16),
                              _raw(kd, 128_000_000.0, 16))
    words = list(struct.unpack("<4I", body))  # P-CRC-2: little-endian words; P-FRAME-2: bytes 0-15
    return (body + struct.pack("<I", crc32_core(words))).hex()


def my_bridge(cmd: dict, *, forward_status6: bool = False, any_status: bool = False,
              head: bytes = b"\xfe\xee") -> list[str]:
    """Frames (hex) for one HandCmd_ (JSON mapping), or [] for a command it must not actuate
    (P-BRIDGE-2). ``forward_status6``: A3's other reading; ``any_status``: a wrong bridge that
    forwards every status; ``head``: a wrong header, for a wrong bridge."""
    ms = cmd["motor_cmd"]
    if len(ms) != 7:
        return []
    for i, m in enumerate(ms):
        status = (int(m["mode"]) >> 4) & 7
        allowed = range(8) if any_status else (0, 1, 6) if forward_status6 else (0, 1)
        if int(m["mode"]) & 0x0F != i or status not in allowed:
            return []
        if not all(math.isfinite(float(m[f])) for f in ("q", "dq", "tau", "kp", "kd")):
            return []
    return [frame(int(m["mode"]), float(m["tau"]), float(m["dq"]), float(m["q"]), float(m["kp"]), float(m["kd"]),
                  head) for m in ms]
