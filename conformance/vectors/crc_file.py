"""``crc.json``: Unitree's crc32_core over little-endian words, with the values wrong readings give."""

from __future__ import annotations

import struct
import zlib
from typing import Any

from conformance.codec.crc import (
    INIT,
    POLY,
    XOROUT,
    CrcLengthError,
    crc32_bytes,
    crc32_core,
    crc32_mpeg2,
)
from conformance.codec.frame import MotorCmdFrame
from conformance.codec.mode import RisMode
from conformance.iut import Reply
from conformance.vectors import schemas as S
from conformance.vectors.cases import (
    IutCase,
    Mismatch,
    Problem,
    expect_error,
    expect_reference_error,
    expect_result,
    problems_per_test,
)
from conformance.vectors.fmt import u32_hex
from conformance.vectors.spec import FileSpec, GroupSpec, Note, TestSpec

NAME = "crc.json"
ALGORITHM = "unitree-crc32-core"
SCHEMA = "crc_schema.json"

NOTES = {
    "CheckValue": Note("Functionality", "A check value recomputed from Unitree's crc32_core: words [0x00000000] "
                       "give 0xc704dd7b and words [1, 2, 3, 4] give 0x955ae3fd."),
    "WordOrderBlind": Note("EdgeCase", "Every 32-bit word of this input reads the same in either byte order, so "
                           "CRC-32/MPEG-2 over the raw bytes gives the right answer here: this test alone cannot "
                           "catch the word-order bug; the others can."),
    "EmptyInput": Note("EdgeCase", "Zero words: the register's initial value 0xffffffff comes out unchanged."),
    "FrameBody": Note("Functionality", "The first 16 bytes of a 20-byte motor command frame (header included: "
                      "'0xFE 0xEE participates in CRC'); the frame carries this CRC in bytes 16..19, little endian."),
    "LengthNotWords": Note("MissingCheck", "crc32_core takes whole 32-bit words; a byte count that is not a "
                           "multiple of 4 has no defined CRC and must be refused, not padded or truncated."),
}


def _data_for_length(n: int) -> bytes:
    return bytes((37 * i + 11 * n + 1) % 256 for i in range(n))


def _words(data: bytes) -> list[int]:
    return list(struct.unpack(f"<{len(data) // 4}I", data))


def _valid(key: str, data: bytes, comment: str, flags: list[str]) -> TestSpec:
    crc, raw = crc32_bytes(data), crc32_mpeg2(data)
    if raw == crc:
        flags = [*flags, "WordOrderBlind"]
    return TestSpec(key=key, comment=comment, result="valid", flags=flags, data={
        "data": data.hex(), "words": [u32_hex(w) for w in _words(data)], "crc": u32_hex(crc),
        "wrongCrcs": {"zlibCrc32": u32_hex(zlib.crc32(data)), "mpeg2RawBytes": u32_hex(raw)}})


def _frame_bodies() -> list[tuple[str, bytes]]:
    unitree = [MotorCmdFrame(RisMode(i, 1, t), 0, 0, 0, 0, 0) for i, t in ((0, 0), (6, 1))]
    sample = MotorCmdFrame(RisMode(2, 1, 0), 1234, -77, 5215, 640, -3)
    return [(f"frame body {f.encode()[:16].hex()}", f.encode()[:16]) for f in (*unitree, sample)]


def build() -> list[FileSpec]:
    valid = [
        _valid("check words [0]", bytes(4), "Check value: words [0x00000000]", ["CheckValue"]),
        _valid("check words [1,2,3,4]", struct.pack("<4I", 1, 2, 3, 4), "Check value: words [1, 2, 3, 4]",
               ["CheckValue"]),
        _valid("empty", b"", "No words at all", ["EmptyInput"]),
        _valid("ascii 12345678", b"12345678", "ASCII '12345678' as two little-endian words", []),
        _valid("zeros 16", bytes(16), "16 zero bytes", []),
        _valid("ones 16", b"\xff" * 16, "16 bytes of 0xff", []),
        _valid("palindrome words", bytes.fromhex("12343412abcdcdab"), "Words whose bytes read the same both ways",
               []),
        *[_valid(key, body, f"Motor command frame body {body.hex()}", ["FrameBody"]) for key, body in _frame_bodies()],
        *[_valid(f"length {n}", _data_for_length(n), f"{n} bytes ({n // 4} words), pattern (37*i + 11*n + 1) mod 256",
                 []) for n in range(4, 65, 4)],
    ]
    invalid = [TestSpec(key=f"bad length {n}", comment=f"{n} bytes is not a whole number of 32-bit words",
                        result="invalid", flags=["LengthNotWords"],
                        data={"data": _data_for_length(n).hex(), "error": "length"})
               for n in range(1, 66) if n % 4]
    params = {"width": 32, "poly": u32_hex(POLY), "init": u32_hex(INIT), "refin": False, "refout": False,
              "xorout": u32_hex(XOROUT), "wordOrder": "little"}
    header = [
        "Unitree's CRC32 (crc32_core): init 0xffffffff, poly 0x04c11db7, MSB first, no reflection, no final XOR,",
        "fed 32-bit words most significant bit first. 'data' is the byte buffer; 'words' is the same buffer read",
        "as little-endian 32-bit words (how Unitree's C code sees a struct in memory); 'crc' is the 32-bit result",
        "as 8 hex digits, most significant first (in a frame it is stored little endian). Equivalently: CRC-32/MPEG-2",
        "of the buffer with the bytes of every word reversed. 'wrongCrcs' lists what two wrong readings give for",
        "the same bytes: zlib's CRC-32, and CRC-32/MPEG-2 over the raw byte stream. An implementation that",
        "produces one of them has the algorithm or the word order wrong.",
    ]
    return [FileSpec(NAME, ALGORITHM, SCHEMA, header, NOTES,
                     [GroupSpec("CrcTest", params, valid), GroupSpec("CrcInvalidLengthTest", {"wordOrder": "little"},
                                                                     invalid)])]


def schema() -> dict[str, Any]:
    params = {"width": {"const": 32}, "poly": S.U32_HEX, "init": S.U32_HEX, "refin": S.BOOL, "refout": S.BOOL,
              "xorout": S.U32_HEX, "wordOrder": {"const": "little"}}
    valid = S.group_schema("CrcTest", params, S.test_schema({
        "data": S.HEX, "words": S.array(S.U32_HEX), "crc": S.U32_HEX,
        "wrongCrcs": S.obj({"zlibCrc32": S.U32_HEX, "mpeg2RawBytes": S.U32_HEX})}, results=("valid",)))
    invalid = S.group_schema("CrcInvalidLengthTest", {"wordOrder": {"const": "little"}},
                             S.test_schema({"data": S.HEX, "error": S.enum("length")}, results=("invalid",)))
    return S.file_schema("Unitree crc32_core vectors", ALGORITHM, [valid, invalid])


def check(doc: dict[str, Any]) -> list[Problem]:
    return problems_per_test(doc, NAME, _check_test)


def _check_test(g: dict[str, Any], t: dict[str, Any]) -> None:
    data = bytes.fromhex(t["data"])
    if g["type"] == "CrcTest":
        want = _valid("", data, "", [])
        if {k: t[k] for k in want.data} != want.data:
            raise Mismatch(f"reference gives {want.data}")
        if crc32_core(int(w, 16) for w in t["words"]) != int(t["crc"], 16):
            raise Mismatch("crc32_core over 'words' disagrees with 'crc'")
        if ("WordOrderBlind" in t["flags"]) != ("WordOrderBlind" in want.flags):
            raise Mismatch("WordOrderBlind flag is wrong")
    else:
        expect_reference_error(lambda: crc32_bytes(data), CrcLengthError, t["error"],
                               "reference computes a CRC for it")


def iut_cases(doc: dict[str, Any]) -> list[IutCase]:
    cases = []
    for g in doc["testGroups"]:
        for t in g["tests"]:
            req = [("crc32", {"data": t["data"]})]
            if g["type"] == "CrcTest":
                crc, wrong = int(t["crc"], 16), {int(v, 16): k for k, v in t["wrongCrcs"].items()}

                def judge(r: list[Reply], crc: int = crc, wrong: dict[int, str] = wrong) -> None:
                    try:
                        expect_result(r[0], {"crc": crc})
                    except Mismatch as exc:
                        got = (r[0].result or {}).get("crc")
                        hint = f" (that is {wrong[got]}: wrong algorithm or word order)" if got in wrong else ""
                        raise Mismatch(f"{exc}{hint}") from None

                cases.append(IutCase(t["tcId"], req, judge))
            else:
                kinds = (t["error"],)
                cases.append(IutCase(t["tcId"], req, lambda r, kinds=kinds: expect_error(r[0], kinds)))
    return cases
