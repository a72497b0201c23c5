"""CRC-*: Unitree's crc32_core over little-endian 32-bit words."""

from __future__ import annotations

import zlib
from typing import Any

import crcmod

from conformance.checks.base import Case, CheckContext, CodecCheck, codec_check
from conformance.checks.verdict import Judgement
from conformance.codec.crc import POLY, crc32_bytes, crc32_mpeg2
from conformance.shim.outcome import Outcome
from conformance.strategies import requests

_init0 = crcmod.mkCrcFun(POLY | (1 << 32), initCrc=0, rev=False, xorOut=0)


def crc_diagnosis(data: bytes, got: int) -> str | None:
    """Name the CRC variant ``got`` is, if it is a known wrong one."""
    if len(data) % 4:
        return None
    swapped = b"".join(data[k:k + 4][::-1] for k in range(0, len(data), 4))
    known = [
        (zlib.crc32(data), "zlib's CRC-32 (reflected, final XOR) instead of Unitree's crc32_core"),
        (_init0(swapped), "register initialised to 0 instead of 0xFFFFFFFF"),
        (crc32_mpeg2(data), "CRC-32/MPEG-2 over the raw byte stream: words not read little-endian"),
        (crc32_bytes(data) ^ 0xFFFFFFFF, "a final XOR with 0xFFFFFFFF that crc32_core does not do"),
    ]
    if got == crc32_bytes(data):
        return None
    hits = [why for value, why in known if value == got]
    if len(hits) > 1:  # e.g. the empty input, where zlib's CRC and a zero-initialised register both give 0
        return "one of: " + "; ".join(hits) + " (this input does not tell them apart)"
    return hits[0] if hits else None


class _Crc(CodecCheck):
    op = "crc32"

    def diagnose(self, args: dict[str, Any], expected: Outcome, got: Outcome, ctx: CheckContext) -> str | None:
        crc = got.result.get("crc") if got.ok else None  # type: ignore[union-attr]
        return crc_diagnosis(bytes.fromhex(args["data"]), crc) if isinstance(crc, int) else None


@codec_check("CRC-001")
class CheckValues(_Crc):
    def cases(self, ctx: CheckContext) -> list[Case]:
        def words(*ws: int) -> str:
            return b"".join(w.to_bytes(4, "little") for w in ws).hex()
        return [Case("zero-word", {"data": words(0)}), Case("words-1-2-3-4", {"data": words(1, 2, 3, 4)}),
                Case("empty", {"data": ""})]


@codec_check("CRC-002")
class Differential(_Crc):
    batch = 16

    def strategy(self, ctx: CheckContext) -> Any:
        return requests.crc_data()


@codec_check("CRC-003")
class WholeWords(_Crc):
    def cases(self, ctx: CheckContext) -> list[Case]:
        return [Case(f"len{n}", {"data": bytes(range(n)).hex()}) for n in (1, 2, 3, 5, 17)]

    def judge(self, args: dict[str, Any], expected: Outcome, got: Outcome,
              variants: dict[str, Outcome], ctx: CheckContext) -> Judgement:
        if not got.ok and got.error_kind in ("length", "invalid"):
            return Judgement.passed()
        if got.ok:
            return Judgement.failed(f"expected an error of kind 'invalid', got result {got.result}",
                                    "partial words are padded or dropped silently")
        return Judgement.failed(f"expected error kind 'length' (or 'invalid'), got {got.error_kind!r}")
