"""FRAME-*: the 20-byte RS485 motor command frame."""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable
from typing import Any

from conformance.checks.base import Case, CheckContext, CodecCheck, codec_check
from conformance.checks.codec.crc import _init0
from conformance.checks.verdict import Judgement
from conformance.codec.crc import crc32_bytes
from conformance.codec.frame import MotorCmdFrame
from conformance.codec.layout import RAW_FIELDS, STRUCT, raw_range
from conformance.codec.mode import RisMode
from conformance.shim.outcome import Outcome
from conformance.strategies import requests

_BIG = struct.Struct(">" + STRUCT.format.lstrip("<"))


def _frame(fields: dict[str, int]) -> MotorCmdFrame:
    return MotorCmdFrame.from_dict(fields)


def _swap32(value: int) -> int:
    return int.from_bytes(value.to_bytes(4, "big"), "little")


def _words_reversed(body: bytes) -> bytes:
    return b"".join(body[k:k + 4][::-1] for k in range(0, len(body), 4))


# The wrong CRC words a frame's encoder is known to write, as functions of the frame's 16 bytes
# before the CRC word: (name, what it means, function). frame_diagnosis names the first that
# matches; conformance.capture.crc_variants runs all of them over a dump's failing frames. Each is
# affine over GF(2) in the 16 bytes (a CRC, a byte permutation of one, or one XOR a constant), so
# the dump analysis can evaluate it by tables (conformance.codec.batch.AffineCrc).
FRAME_CRC_VARIANTS: tuple[tuple[str, str, Callable[[bytes], int]], ...] = (
    ("zlib", "CRC is zlib's CRC-32, not Unitree's crc32_core", zlib.crc32),
    ("init0", "CRC register initialised to 0", lambda body: _init0(_words_reversed(body))),
    ("skip-first-word", "CRC skips the first word (header, mode, res): the seed says the header participates",
     lambda body: crc32_bytes(body[4:16])),
    ("12-bytes", "CRC covers 12 bytes, not the 16 before the CRC word", lambda body: crc32_bytes(body[:12])),
    ("words-big-endian", "CRC reads the words big-endian", lambda body: crc32_bytes(body, word_order="big")),
    ("stored-big-endian", "CRC word stored big-endian", lambda body: _swap32(crc32_bytes(body))),
    # A frame written big-endian throughout: with fields that read the same in either byte
    # order (a shrunk case: all zero) only the CRC shows it, but the bug is the byte order.
    ("big-endian-throughout", "byte order: the frame is written big-endian throughout (the CRC over big-endian "
     "words, stored big-endian); this case's fields read the same either way, so only the CRC shows it",
     lambda body: _swap32(crc32_bytes(body, word_order="big"))),
    ("final-xor", "CRC with a final XOR 0xFFFFFFFF that crc32_core does not do",
     lambda body: crc32_bytes(body) ^ 0xFFFFFFFF),
    ("reflected", "a reflected CRC-32 (zlib's register, bits reversed) without zlib's final XOR",
     lambda body: zlib.crc32(body) ^ 0xFFFFFFFF),
    ("zlib-words", "zlib's CRC-32 over the words byte-reversed (crc32_core's word order, zlib's CRC)",
     lambda body: zlib.crc32(_words_reversed(body))),
)


def frame_diagnosis(fields: dict[str, int], got: bytes) -> str | None:
    """Name the encoder bug that produces ``got`` for these fields, if it is a known one."""
    try:
        f = _frame(fields)
    except (ValueError, KeyError):
        return None
    good = f.encode()
    if len(got) != len(good):
        return f"frame is {len(got)} bytes, not {len(good)}"
    body = good[:16]
    if got[:2] == body[:2] and got[3:16] == body[3:16] and got[2] != body[2]:
        from conformance.checks.codec.mode import mode_diagnosis
        return mode_diagnosis(fields, got[2]) or f"mode byte 0x{got[2]:02x}, expected 0x{body[2]:02x}"
    if got[:16] == body:
        crc = int.from_bytes(got[16:], "little")
        return next((why for _, why, fn in FRAME_CRC_VARIANTS if fn(body) == crc),
                    "CRC differs from crc32_core over bytes 0..15")
    big = _BIG.pack(b"\xfe\xee", f.mode.byte, 0, f.tor_des, f.spd_des, f.pos_des, f.k_pos, f.k_spd, 0)
    if got[4:16] == big[4:16] != good[4:16]:
        return "multi-byte fields are big-endian (the frame is little endian)"
    if got[:2] != b"\xfe\xee":
        return f"header is {got[:2].hex()}, not feee"
    if got[2] != good[2]:
        from conformance.checks.codec.mode import mode_diagnosis
        return mode_diagnosis(fields, got[2]) or f"mode byte 0x{got[2]:02x}, expected 0x{good[2]:02x}"
    return None


class _Encode(CodecCheck):
    op = "frame.encode"

    def diagnose(self, args: dict[str, Any], expected: Outcome, got: Outcome, ctx: CheckContext) -> str | None:
        hexed = got.result.get("frame") if got.ok else None  # type: ignore[union-attr]
        try:
            return frame_diagnosis(args, bytes.fromhex(hexed)) if isinstance(hexed, str) else None
        except ValueError:
            return None


class _Decode(CodecCheck):
    op = "frame.decode"

    def diagnose(self, args: dict[str, Any], expected: Outcome, got: Outcome, ctx: CheckContext) -> str | None:
        if expected.ok and not got.ok and got.error_kind == "crc":
            return "rejects frames with a correct CRC: its CRC differs from crc32_core over bytes 0..15"
        if expected.ok and got.ok:
            e, g = expected.result, got.result
            raw = bytes.fromhex(args["frame"])
            big = dict(zip(("head", "mode", "res", *RAW_FIELDS, "crc"), _BIG.unpack(raw)))
            if all(g.get(n) == big[n] for n in RAW_FIELDS) and any(e[n] != big[n] for n in RAW_FIELDS):  # type: ignore[index]
                return "multi-byte fields read big-endian"
        if not expected.ok and got.ok:
            return f"accepts a frame the reference rejects as {expected.error_kind!r}"
        return None


@codec_check("FRAME-001")
class EncodeDifferential(_Encode):
    def strategy(self, ctx: CheckContext) -> Any:
        return requests.frame_fields()


def _extremes() -> list[Case]:
    base = {"motor_id": 3, "status": 1, "timeout": 1, **{n: 0 for n in RAW_FIELDS}}
    out = [Case("zero", dict(base))]
    for n in RAW_FIELDS:
        lo, hi = raw_range(n)
        for tag, v in (("min", lo), ("max", hi), ("minus1", -1), ("plus1", 1)):
            out.append(Case(f"{n}-{tag}", {**base, n: v}))
    for b in (0x00, 0x0F, 0x70, 0x80, 0xFF, 0x96):
        m = RisMode.from_byte(b)
        out.append(Case(f"mode-0x{b:02x}", {**base, "motor_id": m.motor_id, "status": m.status, "timeout": m.timeout}))
    return out


@codec_check("FRAME-002")
class EncodeExtremes(_Encode):
    def cases(self, ctx: CheckContext) -> list[Case]:
        return _extremes()


@codec_check("FRAME-003")
class DecodeDifferential(_Decode):
    def strategy(self, ctx: CheckContext) -> Any:
        return requests.valid_frames()


def _sample_frames() -> list[bytes]:
    return [MotorCmdFrame(RisMode(3, 1, 1), -12345, 321, 5215, 32767, 1).encode(),
            MotorCmdFrame(RisMode(0, 0, 0), 0, 0, 0, 0, 0).encode()]


@codec_check("FRAME-004")
class DecodeLength(_Decode):
    def cases(self, ctx: CheckContext) -> list[Case]:
        f = _sample_frames()[0]
        data = f + f + f
        return [Case(f"len{n}", {"frame": data[:n].hex()}) for n in (*range(20), 21, 22, 24, 39, 40, 41)]


@codec_check("FRAME-005")
class DecodeHeader(_Decode):
    def cases(self, ctx: CheckContext) -> list[Case]:
        f = _sample_frames()[0]
        out = []
        for head in ("0000", "eefe", "feef", "ffee", "feed", "efee"):
            bad = bytes.fromhex(head) + f[2:16]
            out.append(Case(f"{head}-crc-ok", {"frame": (bad + crc32_bytes(bad).to_bytes(4, "little")).hex()}))
            out.append(Case(f"{head}-crc-stale", {"frame": (bad + f[16:]).hex()}))
        return out


@codec_check("FRAME-006")
class DecodeBitFlips(_Decode):
    def cases(self, ctx: CheckContext) -> list[Case]:
        out = []
        for k, f in enumerate(_sample_frames()):
            for bit in range(160):
                flipped = bytearray(f)
                flipped[bit // 8] ^= 1 << (bit % 8)
                out.append(Case(f"frame{k}-bit{bit}", {"frame": bytes(flipped).hex()}))
        return out


@codec_check("FRAME-007")
class DecodeReserved(_Decode):
    def cases(self, ctx: CheckContext) -> list[Case]:
        return [Case(f"res-0x{r:02x}", {"frame": MotorCmdFrame(RisMode(2, 1, 0), 1, 2, 3, 4, 5, res=r).encode().hex()})
                for r in (0x01, 0x80, 0xFF)]


@codec_check("FRAME-008")
class EncodeRange(_Encode):
    def cases(self, ctx: CheckContext) -> list[Case]:
        base = {"motor_id": 1, "status": 1, "timeout": 0, **{n: 0 for n in RAW_FIELDS}}
        out = []
        for n in RAW_FIELDS:
            lo, hi = raw_range(n)
            out += [Case(f"{n}-above", {**base, n: hi + 1}), Case(f"{n}-below", {**base, n: lo - 1})]
        out.append(Case("motor_id-16", {**base, "motor_id": 16}))
        return out

    def judge(self, args: dict[str, Any], expected: Outcome, got: Outcome,
              variants: dict[str, Outcome], ctx: CheckContext) -> Judgement:
        if not got.ok and got.error_kind in ("range", "invalid"):
            return Judgement.passed()
        if got.ok:
            return Judgement.failed(f"expected an error of kind 'range', got result {got.result}",
                                    "out-of-range values are truncated to the field's width")
        return Judgement.failed(f"expected error kind 'range' (or 'invalid'), got {got.error_kind!r}")
