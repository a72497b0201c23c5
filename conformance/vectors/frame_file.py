"""``frame.json``: the 20-byte RS485 motor command frame, valid, acceptable and invalid."""

from __future__ import annotations

import zlib
from typing import Any

from conformance.codec.crc import crc32_bytes, crc32_mpeg2
from conformance.codec.errors import FrameError, ReservedByteError
from conformance.codec.frame import MotorCmdFrame, decode_frame
from conformance.codec.layout import FIELDS, RAW_FIELDS, raw_range
from conformance.codec.mode import RisMode
from conformance.hand.model import HAND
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
    result_of,
)
from conformance.vectors.spec import FileSpec, GroupSpec, Note, TestSpec

NAME = "frame.json"
ALGORITHM = "dex3-motor-cmd-frame"
SCHEMA = "frame_schema.json"

#: The sample frame whose every bit is flipped; also the base of the stale-CRC cases.
SAMPLE = MotorCmdFrame(RisMode(2, 1, 0), 1234, -77, 5215, 640, -3)
#: Unitree's normal command for motor 0 with every value zero: the base of the burst traps.
BURST_BASE = bytes.fromhex("feee10" + "00" * 13 + "73d71398")
#: (wire bit offset LSB-first, error pattern) of two 31-bit bursts the CRC does not detect.
BURSTS = [(18, bytes.fromhex("0000bc5fa3160100000000000000000000000000")),
          (50, bytes.fromhex("000000000000bc5fa31601000000000000000000"))]

NOTES = {
    "Extreme": Note("EdgeCase", "A raw field at its type's minimum or maximum, or one count inside it."),
    "SignBoundary": Note("EdgeCase", "A raw field at -1, 0 or 1: two's complement sign handling."),
    "UnitreeCommand": Note("Functionality", "A frame as Unitree's examples send it: mode 0x10 + motor index "
                           "(or 0x90 + index for the timeout-protected stop), every value zero."),
    "ModeByte": Note("EdgeCase", "An unusual mode byte: the frame layer carries any byte; judging it is the "
                     "mode layer's business (see mode.json)."),
    "ReservedNonZero": Note("Ambiguous", "The reserved byte 'res' is not zero. The seed calls it reserved and says "
                            "nothing about its value; the CRC covers it, so the frame is intact.",
                            "acceptable: a decoder may return the fields (and report the byte) or reject the frame "
                            "as 'reserved'. It must not reject it as a CRC or header error."),
    "UndetectedBurst": Note("EdgeCase", "A 31-bit burst error on the wire (bits sent least significant first) that "
                            "the CRC does not detect: Unitree's little-endian words reverse the byte order inside "
                            "the CRC, so a wire burst crossing a word boundary can escape. Here it turns Unitree's "
                            "frame feee10 + 13 zero bytes + 73d71398 into this one.",
                            "The frame is CRC-valid: a decoder must accept it. Only the layer above (mode, limits) "
                            "can notice."),
    "BadHeader": Note("MissingCheck", "The first two bytes are not FE EE. The CRC is recomputed over the bad "
                      "header, so only a header check rejects the frame."),
    "HeaderByteOrder": Note("WrongPrimitive", "The header written as the 16-bit value 0xFEEE little endian (EE FE)."),
    "CheckOrder": Note("Functionality", "More than one fault: decoders report the first of length, header, CRC."),
    "CrcZero": Note("MissingCheck", "The CRC field is zero."),
    "CrcByteOrder": Note("WrongPrimitive", "The right CRC stored big endian instead of little endian."),
    "CrcZlib": Note("WrongPrimitive", "zlib's CRC-32 of the first 16 bytes instead of Unitree's crc32_core."),
    "CrcRawBytes": Note("WrongPrimitive", "CRC-32/MPEG-2 over the raw first 16 bytes (big-endian words) instead "
                        "of little-endian words."),
    "CrcFinalXor": Note("WrongPrimitive", "The right CRC with all bits inverted (a final XOR that crc32_core "
                        "does not have)."),
    "CrcSkipsHeader": Note("WrongPrimitive", "CRC over bytes 4..15 only: the header word left out, though "
                           "'0xFE 0xEE participates in CRC'."),
    "CrcSpan": Note("WrongPrimitive", "CRC over all five words with the CRC field zeroed, instead of the first four."),
    "StaleCrc": Note("MissingCheck", "One field changed after the CRC was computed; the old CRC is left in place."),
    "Truncated": Note("MissingCheck", "Fewer than 20 bytes."),
    "OverLong": Note("MissingCheck", "More than 20 bytes: a decoder of one frame must not ignore the excess."),
    "BitFlip": Note("MissingCheck", "One bit of the sample frame flipped. The CRC detects every single-bit error; "
                    "a flip in the header is a header error."),
}


def _fields(f: MotorCmdFrame) -> dict[str, int]:
    return f.to_dict()


def _valid(key: str, f: MotorCmdFrame, comment: str, flags: list[str]) -> TestSpec:
    result = "acceptable" if f.res else "valid"
    if f.res and "ReservedNonZero" not in flags:
        flags = [*flags, "ReservedNonZero"]
    return TestSpec(key, comment, result, {"frame": f.encode().hex(), "fields": _fields(f)}, flags)


def _invalid(key: str, data: bytes, error: str, comment: str, flags: list[str]) -> TestSpec:
    return TestSpec(key, comment, "invalid", {"frame": data.hex(), "error": error}, flags)


def _with_crc(body16: bytes, crc: int) -> bytes:
    return body16 + crc.to_bytes(4, "little")


_FIELD_AT = {i: f.name for f in FIELDS for i in range(f.offset, f.offset + f.size)}


def _valid_tests() -> list[TestSpec]:
    base = MotorCmdFrame(RisMode(2, 1, 0), 0, 0, 0, 0, 0)
    out = []
    for name in RAW_FIELDS:
        lo, hi = raw_range(name)
        for v, flag in ((lo, "Extreme"), (lo + 1, "Extreme"), (-1, "SignBoundary"), (0, "SignBoundary"),
                        (1, "SignBoundary"), (hi - 1, "Extreme"), (hi, "Extreme")):
            out.append(_valid(f"field {name}={v}", base.replace(**{name: v}), f"{name} = {v}", [flag]))
    out.append(_valid("all min", MotorCmdFrame(RisMode(0, 0, 0), -32768, -32768, -(2**31), -32768, -32768),
                      "Every raw field at its minimum", ["Extreme"]))
    out.append(_valid("all max", MotorCmdFrame(RisMode(15, 7, 1), 32767, 32767, 2**31 - 1, 32767, 32767),
                      "Every raw field at its maximum, mode 0xff", ["Extreme", "ModeByte"]))
    out.append(_valid("sample", SAMPLE, "The sample frame (see the BitFlip tests)", []))
    for timeout in (0, 1):
        for i in range(HAND.motors):
            f = MotorCmdFrame(RisMode(i, 1, timeout), 0, 0, 0, 0, 0)
            out.append(_valid(f"unitree mode {f.mode.byte:02x}", f,
                              f"Unitree {'stop' if timeout else 'command'} frame for motor {i}", ["UnitreeCommand"]))
    for byte in (0x00, 0x0F, 0x60, 0x70, 0x80):
        f = base.replace(mode=RisMode.from_byte(byte))
        out.append(_valid(f"mode byte {byte:02x}", f, f"Mode byte 0x{byte:02x}", ["ModeByte"]))
    for res in (0x01, 0x5A, 0x80, 0xFF):
        out.append(_valid(f"res {res:02x}", SAMPLE.replace(res=res), f"Reserved byte 0x{res:02x}", []))
    for offset, pattern in BURSTS:
        data = bytes(a ^ b for a, b in zip(BURST_BASE, pattern))
        f = decode_frame(data)
        width = _burst_width(pattern)
        out.append(_valid(f"burst {offset} {pattern.hex()}", f,
                          f"{BURST_BASE.hex()} with a {width}-bit wire burst at bit {offset} ({pattern.hex()}); "
                          "CRC still valid", ["UndetectedBurst"]))
    return out


def _burst_width(pattern: bytes) -> int:
    bits = [i * 8 + k for i, b in enumerate(pattern) for k in range(8) if b >> k & 1]
    return bits[-1] - bits[0] + 1


def _invalid_tests() -> list[TestSpec]:
    good = SAMPLE.encode()
    body, crc = good[:16], crc32_bytes(good[:16])
    out = []
    for head in ("eefe", "0000", "ffff", "feef", "ffee", "fe00", "00ee"):
        b16 = bytes.fromhex(head) + body[2:]
        flags = ["BadHeader"] + (["HeaderByteOrder"] if head == "eefe" else [])
        out.append(_invalid(f"header {head}", _with_crc(b16, crc32_bytes(b16)), "header",
                            f"Header {head}, CRC recomputed over it", flags))
    out.append(_invalid("header eefe stale crc", bytes.fromhex("eefe") + good[2:], "header",
                        "Header eefe and the CRC of the original frame: header is reported first",
                        ["BadHeader", "HeaderByteOrder", "CheckOrder"]))
    out.append(_invalid("short bad header", bytes.fromhex("eefe") + good[2:19], "length",
                        "19 bytes with a bad header: length is reported first", ["Truncated", "CheckOrder"]))
    wrong = [
        ("crc zero", 0, ["CrcZero"], "CRC field zero"),
        ("crc big endian", int.from_bytes(crc.to_bytes(4, "big"), "little"), ["CrcByteOrder"], "CRC stored big endian"),
        ("crc zlib", zlib.crc32(body), ["CrcZlib"], "zlib CRC-32 of bytes 0..15"),
        ("crc raw bytes", crc32_mpeg2(body), ["CrcRawBytes"], "CRC-32/MPEG-2 over raw bytes 0..15"),
        ("crc inverted", crc ^ 0xFFFFFFFF, ["CrcFinalXor"], "CRC inverted"),
        ("crc skips header", crc32_bytes(body[4:]), ["CrcSkipsHeader"], "CRC over bytes 4..15"),
        ("crc span 20", crc32_bytes(body + bytes(4)), ["CrcSpan"], "CRC over 20 bytes with the CRC field zero"),
    ]
    for key, value, flags, comment in wrong:
        assert value != crc, key
        out.append(_invalid(key, _with_crc(body, value), "crc", comment, flags))
    changes: list[tuple[str, Any]] = [("mode", RisMode(2, 1, 1)), ("res", 1), ("tor_des", 0), ("spd_des", 77),
                                      ("pos_des", 5216), ("k_pos", -640), ("k_spd", 3)]
    for name, value in changes:
        stale = SAMPLE.replace(**{name: value}).encode()[:16] + good[16:]
        out.append(_invalid(f"stale {name}", stale, "crc", f"{name} changed after the CRC was computed", ["StaleCrc"]))
    for n in (0, 1, 2, 4, 16, 19):
        out.append(_invalid(f"truncated {n}", good[:n], "length", f"First {n} bytes of the sample", ["Truncated"]))
    for key, data, comment in (("overlong 21", good + b"\x00", "Sample + one zero byte"),
                               ("overlong 22 header", good + b"\xfe\xee", "Sample + the start of another header"),
                               ("overlong 24", good + bytes(4), "Sample + four zero bytes"),
                               ("overlong 40", good * 2, "Two sample frames back to back")):
        out.append(_invalid(key, data, "length", comment, ["OverLong"]))
    for bit in range(160):
        flipped = bytearray(good)
        flipped[bit // 8] ^= 1 << (bit % 8)
        field = _FIELD_AT[bit // 8]
        out.append(_invalid(f"bitflip {bit}", bytes(flipped), "header" if field == "head" else "crc",
                            f"Bit {bit % 8} of byte {bit // 8} ({field}) flipped", ["BitFlip"]))
    return out


def build() -> list[FileSpec]:
    header = [
        "The 20-byte RS485 motor command frame (seed: MotorCmd_t), little endian, packed: head FE EE, mode, res,",
        "tor_des i16, spd_des i16, pos_des i32, k_pos i16, k_spd i16, CRC32 u32 = crc32_core over bytes 0..15 read",
        "as little-endian words. 'frame' is the whole frame as lowercase hex. 'fields' uses the shim protocol's",
        "names: the mode byte split into motor_id, status, timeout, then the raw fields and res.",
        "FrameTest: decoding 'frame' gives 'fields', and encoding 'fields' gives 'frame' (valid and acceptable).",
        "FrameInvalidTest: decoding must fail with error kind 'error' (length, header or crc; checked in that order).",
    ]
    return [FileSpec(NAME, ALGORITHM, SCHEMA, header, NOTES, [
        GroupSpec("FrameTest", {"frameLength": 20, "header": "feee"}, _valid_tests()),
        GroupSpec("FrameInvalidTest", {"frameLength": 20, "header": "feee"}, _invalid_tests()),
    ])]


def schema() -> dict[str, Any]:
    i16 = S.int_range(-(2**15), 2**15 - 1)
    fields = S.obj({"motor_id": S.int_range(0, 15), "status": S.int_range(0, 7), "timeout": S.int_range(0, 1),
                    "tor_des": i16, "spd_des": i16, "pos_des": S.int_range(-(2**31), 2**31 - 1), "k_pos": i16,
                    "k_spd": i16, "res": S.int_range(0, 255)})
    params = {"frameLength": {"const": 20}, "header": {"const": "feee"}}
    valid = S.group_schema("FrameTest", params, S.test_schema(
        {"frame": {"type": "string", "pattern": "^feee[0-9a-f]{36}$"}, "fields": fields},
        results=("valid", "acceptable")))
    invalid = S.group_schema("FrameInvalidTest", params, S.test_schema(
        {"frame": S.HEX, "error": S.enum("length", "header", "crc")}, results=("invalid",)))
    return S.file_schema("Motor command frame vectors", ALGORITHM, [valid, invalid])


def check(doc: dict[str, Any]) -> list[Problem]:
    return problems_per_test(doc, NAME, _check_test, (Mismatch, FrameError))


def _check_test(g: dict[str, Any], t: dict[str, Any]) -> None:
    data = bytes.fromhex(t["frame"])
    if g["type"] == "FrameTest":
        f = decode_frame(data)
        if f.to_dict() != t["fields"]:
            raise Mismatch(f"decodes to {f.to_dict()}")
        if MotorCmdFrame.from_dict(t["fields"]).encode() != data:
            raise Mismatch("encoding 'fields' does not give 'frame'")
        if t["result"] != ("acceptable" if f.res else "valid"):
            raise Mismatch("result must be acceptable exactly when res != 0")
        if f.res:
            try:
                decode_frame(data, reserved="error")
                raise Mismatch("strict reserved-byte decoding accepts it")
            except ReservedByteError:
                pass
    else:
        expect_reference_error(lambda: decode_frame(data), FrameError, t["error"], "reference decodes it")


def iut_cases(doc: dict[str, Any]) -> list[IutCase]:
    cases = []
    for g in doc["testGroups"]:
        for t in g["tests"]:
            dec = ("frame.decode", {"frame": t["frame"]})
            if g["type"] == "FrameInvalidTest":
                kinds = (t["error"],)
                cases.append(IutCase(t["tcId"], [dec], lambda r, kinds=kinds: expect_error(r[0], kinds)))
                continue
            fields, frame, acceptable = t["fields"], t["frame"], t["result"] == "acceptable"

            def judge(r: list[Reply], fields: dict[str, int] = fields, frame: str = frame,
                      acceptable: bool = acceptable) -> None:
                if acceptable and r[0].error is not None:
                    expect_error(r[0], ("reserved",))
                else:
                    expect_result(r[0], fields)
                if acceptable and r[1].error is not None:
                    expect_error(r[1], None)
                elif result_of(r[1]).get("frame") != frame:
                    raise Mismatch(f"encode gives {result_of(r[1]).get('frame')!r}, expected {frame}")

            cases.append(IutCase(t["tcId"], [dec, ("frame.encode", dict(fields))], judge))
    return cases
