"""``mode.json``: all 256 RIS_Mode bytes, decoded and classified, and out-of-range packs."""

from __future__ import annotations

from typing import Any

from conformance.codec.errors import FieldRangeError
from conformance.codec.mode import RisMode, Status, StatusClass, pack_mode, status_name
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
)
from conformance.vectors.spec import FileSpec, GroupSpec, Note, TestSpec

NAME = "mode.json"
ALGORITHM = "dex3-ris-mode"
SCHEMA = "mode_schema.json"

_RESULT = {StatusClass.NAMED: "valid", StatusClass.KNOWN_UNNAMED: "acceptable", StatusClass.UNDEFINED: "invalid"}

NOTES = {
    "Broadcast": Note("EdgeCase", "id 15 addresses every motor (seed: '15 represents broadcasting to all motors')."),
    "TimeoutBit": Note("EdgeCase", "Bit 7 is set. Master->motor it enables the 1 s timeout protection; "
                       "motor->master it reports that the protection triggered. The byte decodes the same both ways."),
    "StatusSix": Note("Ambiguous", "Status 6 is listed by the seed without a name ('0.Lock 1.FOC 6'). A receiver may "
                      "accept or reject it; Unitree's bridge behaviour for it is not published.",
                      "Hence 'acceptable'."),
    "UndefinedStatus": Note("ModifiedParameter", "Status 2, 3, 4, 5 or 7: not defined by the seed. The byte still "
                            "unpacks; a receiver must not treat it as a working mode."),
    "UnitreeCommand": Note("Functionality", "0x10 + motor index (FOC, timeout off): the mode byte Unitree's "
                           "examples send for normal control of motors 0..6."),
    "UnitreeStop": Note("Functionality", "0x90 + motor index (FOC, timeout on): the byte Unitree's rotate and stop "
                        "examples send."),
    "FieldOutOfRange": Note("MissingCheck", "A field given to pack does not fit its bits (id 0..15, status 0..7, "
                            "timeout 0..1). Packing must fail rather than mask or carry into the next field."),
}


def _mode_test(byte: int) -> TestSpec:
    m = RisMode.from_byte(byte)
    flags = []
    if m.is_broadcast:
        flags.append("Broadcast")
    if m.timeout:
        flags.append("TimeoutBit")
    cls = m.status_class
    if cls is StatusClass.KNOWN_UNNAMED:
        flags.append("StatusSix")
    elif cls is StatusClass.UNDEFINED:
        flags.append("UndefinedStatus")
    if m.status == Status.FOC and m.motor_id < HAND.motors:
        flags.append("UnitreeStop" if m.timeout else "UnitreeCommand")
    return TestSpec(
        key=f"unpack {byte:02x}", comment=m.describe(), result=_RESULT[cls], flags=flags,
        data={"mode": f"{byte:02x}", "motorId": m.motor_id, "status": m.status, "timeout": m.timeout,
              "broadcast": m.is_broadcast, "statusClass": cls.value,
              "statusName": status_name(m.status) if cls is StatusClass.NAMED else None})


_BAD_PACKS = [(16, 1, 0), (255, 1, 0), (-1, 1, 0), (0, 8, 0), (0, -1, 0), (0, 1, 2), (15, 7, 2), (0x1f, 0, 0)]


def build() -> list[FileSpec]:
    unpack = GroupSpec("RisModeUnpackTest", {}, [_mode_test(b) for b in range(256)])
    pack = GroupSpec("RisModePackTest", {}, [
        TestSpec(key=f"pack {i} {s} {t}", comment=f"pack(id={i}, status={s}, timeout={t}) must fail",
                 result="invalid", flags=["FieldOutOfRange"],
                 data={"motorId": i, "status": s, "timeout": t, "error": "range"})
        for i, s, t in _BAD_PACKS])
    header = [
        "RIS_Mode, the motor control mode byte of the RS485 motor command frame (seed: RIS_Mode_t):",
        "id = bits 0-3, status = bits 4-6, timeout = bit 7. 'mode' is the byte as two lowercase hex digits.",
        "RisModeUnpackTest: every byte unpacks to the fields given, and packing those fields gives the byte back.",
        "Its 'result' classifies the status for a command receiver: valid for LOCK (0) and FOC (1), acceptable for",
        "the unnamed status 6, invalid for undefined statuses. It does not mean unpacking fails.",
        "RisModePackTest: packing these field values must fail (the fields do not fit their bits).",
    ]
    return [FileSpec(NAME, ALGORITHM, SCHEMA, header, NOTES, [unpack, pack])]


def schema() -> dict[str, Any]:
    unpack = S.group_schema("RisModeUnpackTest", {}, S.test_schema({
        "mode": {"type": "string", "pattern": "^[0-9a-f]{2}$"}, "motorId": S.int_range(0, 15),
        "status": S.int_range(0, 7), "timeout": S.int_range(0, 1), "broadcast": S.BOOL,
        "statusClass": S.enum("named", "known-unnamed", "undefined"), "statusName": S.enum("LOCK", "FOC", None)}))
    pack = S.group_schema("RisModePackTest", {}, S.test_schema(
        {"motorId": S.INT, "status": S.INT, "timeout": S.INT, "error": S.enum("range")}, results=("invalid",)))
    return S.file_schema("RIS_Mode byte vectors", ALGORITHM, [unpack, pack])


def check(doc: dict[str, Any]) -> list[Problem]:
    """Recompute every test with the reference codec."""
    return problems_per_test(doc, NAME, _check_test)


def _check_test(g: dict[str, Any], t: dict[str, Any]) -> None:
    if g["type"] == "RisModeUnpackTest":
        want = _mode_test(int(t["mode"], 16))
        got = {k: t[k] for k in want.data}
        if got != want.data or t["result"] != want.result:
            raise Mismatch(f"reference gives {want.data} ({want.result})")
        if pack_mode(t["motorId"], t["status"], t["timeout"]) != int(t["mode"], 16):
            raise Mismatch("pack does not give the byte back")
    else:
        expect_reference_error(lambda: pack_mode(t["motorId"], t["status"], t["timeout"]), FieldRangeError,
                               t["error"], "reference packs it")


def iut_cases(doc: dict[str, Any]) -> list[IutCase]:
    cases = []
    for g in doc["testGroups"]:
        for t in g["tests"]:
            fields = {"motor_id": t["motorId"], "status": t["status"], "timeout": t["timeout"]}
            if g["type"] == "RisModeUnpackTest":
                byte = int(t["mode"], 16)

                def judge(r: list[Reply], fields: dict[str, int] = fields, byte: int = byte) -> None:
                    expect_result(r[0], fields)
                    expect_result(r[1], {"mode": byte})

                cases.append(IutCase(t["tcId"], [("mode.unpack", {"mode": byte}), ("mode.pack", fields)], judge))
            else:
                kinds = (t["error"],)
                cases.append(IutCase(t["tcId"], [("mode.pack", fields)],
                                     lambda r, kinds=kinds: expect_error(r[0], kinds)))
    return cases

