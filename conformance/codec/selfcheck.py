"""The codec's self-check: the seed's and Unitree's own numbers, recomputed. Pure; returns results."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from conformance.codec.crc import crc32_core, crc32_mpeg2
from conformance.codec.frame import MotorCmdFrame, decode_frame
from conformance.codec.mode import RisMode, pack_mode
from conformance.codec.reader import FrameEvent, FrameReader
from conformance.codec.scaling import load_profile


@dataclass(frozen=True)
class SelfCheckResult:
    name: str
    ok: bool
    detail: str


def _crc_check_values() -> str:
    got = (crc32_core([0]), crc32_core([1, 2, 3, 4]), crc32_mpeg2(b"123456789"))
    want = (0xC704DD7B, 0x955AE3FD, 0x0376E6E7)
    assert got == want, f"got {[hex(g) for g in got]}"
    return "crc32_core([0])=0xc704dd7b, ([1,2,3,4])=0x955ae3fd, MPEG-2 check=0x0376e6e7"


def _demo_modes() -> str:
    for i in range(7):
        assert pack_mode(i, 1, 0) == 0x10 + i and pack_mode(i, 1, 1) == 0x90 + i
    return "demo mode bytes 0x10+i (FOC) and 0x90+i (FOC, timeout) for i in 0..6"


def _mode_bijection() -> str:
    assert sorted(RisMode.from_byte(b).byte for b in range(256)) == list(range(256))
    return "all 256 mode bytes unpack and repack to themselves"


def _frame_round_trip() -> str:
    f = MotorCmdFrame(RisMode(3, 1, 1), -32768, 32767, -(2**31), 32767, -1)
    data = f.encode()
    assert decode_frame(data) == f and len(data) == 20 and data[:2] == b"\xfe\xee"
    for bit in range(160):
        flipped = bytearray(data)
        flipped[bit // 8] ^= 1 << (bit % 8)
        try:
            decode_frame(bytes(flipped))
        except ValueError:
            continue
        raise AssertionError(f"bit flip {bit} not detected")
    return "extreme frame round-trips; all 160 single-bit flips rejected"


def _reader() -> str:
    frames = [MotorCmdFrame(RisMode(i, 1, 0), i, -i, i * 1000, 0, 0).encode() for i in range(7)]
    stream = b"\x00\xfe" + b"noise\xfe\xee".join(frames) + b"\xfe\xee\x10"
    r = FrameReader()
    events = [e for k in range(0, len(stream), 3) for e in r.feed(stream[k:k + 3])] + r.close()
    got = [e.raw for e in events if isinstance(e, FrameEvent)]
    assert got == frames, "reader lost or duplicated a frame"
    return "stream reader recovers 7 frames from a noisy stream fed 3 bytes at a time"


def _profile() -> str:
    p = load_profile("dex3")
    raw = p.to_raw(tau=0.0, dq=0.0, q=1.0, kp=1.5, kd=0.1)
    assert raw["pos_des"] == 5215 and raw["k_pos"] == 32767 and raw["k_spd"] == 32767
    return f"profile dex3 ({p.source}): q=1 rad -> 5215 counts; kp=1.5 and kd=0.1 saturate at 32767"


CHECKS: dict[str, Callable[[], str]] = {
    "crc-check-values": _crc_check_values,
    "seed-demo-mode-bytes": _demo_modes,
    "mode-bijection": _mode_bijection,
    "frame-round-trip-and-bit-flips": _frame_round_trip,
    "stream-reader": _reader,
    "dex3-profile": _profile,
}


def run_selfcheck() -> list[SelfCheckResult]:
    out = []
    for name, fn in CHECKS.items():
        try:
            out.append(SelfCheckResult(name, True, fn()))
        except Exception as exc:  # a self-check reports, it does not crash
            out.append(SelfCheckResult(name, False, f"{type(exc).__name__}: {exc}"))
    return out
