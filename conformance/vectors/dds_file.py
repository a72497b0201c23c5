"""``hand_cmd.json`` and ``hand_state.json``: the DDS messages as XCDR1 bytes (conformance.idl).

Each file pairs a message in the shim protocol's JSON mapping (docs/iut-protocol.md: floats as
numbers, NaN always as ``"f32:xxxxxxxx"``) with its complete serialized sample, encapsulation
header included. The reference is ``conformance.idl`` (encode/decode and the JSON mapping).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from conformance.codec.errors import CodecError
from conformance.codec.f32 import to_f32
from conformance.hand.model import HAND
from conformance.idl import (
    decode_hand_cmd,
    decode_hand_state,
    encode_hand_cmd,
    encode_hand_state,
    hand_cmd_from_json,
    hand_cmd_to_json,
    hand_state_from_json,
    hand_state_to_json,
)
from conformance.idl.cdr import encode
from conformance.idl.jsondiff import diff_values, same_json
from conformance.idl.layout import Array, Node, Prim, Seq, layout_of
from conformance.idl.legacy import make_legacy_hand_cmd, make_legacy_hand_state
from conformance.idl.types import DEFAULT_PRESS_SENSOR_COUNT, HandCmd_, HandState_
from conformance.iut import Reply
from conformance.vectors import schemas as S
from conformance.vectors.cases import (
    IutCase,
    Mismatch,
    Problem,
    expect_error,
    result_of,
)
from conformance.vectors.spec import FileSpec, GroupSpec, Note, TestSpec

Message = dict[str, Any]

#: float32 bit patterns at the edges of the format.
EXTREMES = ["7f7fffff", "ff7fffff", "00000001", "80000001", "00800000", "80000000", "7f800000", "ff800000",
            "3f800000", "bf800000", "007fffff", "4b7fffff"]
#: NaNs with distinct signs, quiet bits and payloads; a codec must carry each bit for bit.
NANS = ["7fc00000", "ffc00000", "7f800001", "7fbfffff", "ffffffff", "7fc00001", "ff800001"]

NOTES = {
    "UnitreeExample": Note("Functionality", "A message as Unitree's examples build it (seed: rotate, grip, stop; "
                           "HandState_ sized as the C++ example or the Python SDK)."),
    "EmptySequence": Note("EdgeCase", "A sequence with no elements: only its 4-byte length is on the wire."),
    "LongSequence": Note("EdgeCase", "64 elements, far more than the 7 motors of a hand; a codec must not assume 7. "
                         "(64 is also the capacity of the project's C shim.)"),
    "ExtremeFloat": Note("EdgeCase", "float32 extremes: largest finite, subnormals, smallest normal, -0.0, "
                         "infinities. They must come back with the same bits."),
    "NanPayload": Note("EdgeCase", "NaNs with different signs, quiet bits and payloads (signalling NaNs "
                       "included). CDR carries them as they are; a codec that converts through double or "
                       "quiets signalling NaNs changes the bits.",
                       "In the JSON mapping every NaN is written \"f32:xxxxxxxx\"."),
    "IntegerExtreme": Note("EdgeCase", "Integer fields at their limits (mode 0xff, uint32 0xffffffff, int16 "
                           "-32768 and 32767)."),
    "NonZeroPadding": Note("Ambiguous", "Padding bytes between fields are not zero. XCDR1 writers must write zero "
                           "padding (this project's encoders do); a reader may ignore padding values (CDR does "
                           "not give them a meaning) or refuse them as a sign of a layout mismatch.",
                           "acceptable: either decode to 'message' or fail with kind 'invalid'."),
    "BigEndian": Note("Ambiguous", "Encapsulation CDR_BE (00 00 00 00) with a big-endian body: legal XCDR1, "
                      "but Dex3 peers write little endian and the shim protocol asks for 00 01 00 00.",
                      "acceptable: either decode to 'message' or fail with kind 'invalid'."),
    "EncapsulationPadding": Note("Ambiguous", "Encapsulation options announce trailing padding bytes (XTypes "
                                 "7.6.3.1.2, the options' two low bits), present after the message.",
                                 "acceptable: either decode to 'message' or fail with kind 'invalid'."),
    "LegacyLayout": Note("Functionality", "The pre-2025 layout of the same type name (HandCmd_ without reserve; "
                         "HandState_ with imu_state before press_sensor_state, PressSensorState_ without "
                         "lost/reserve, no system_v/device_v/error). A current decoder must refuse it, not "
                         "mis-decode it: drivers built on the old layout cannot control a current hand."),
    "Truncated": Note("MissingCheck", "The buffer ends before the message does."),
    "TrailingBytes": Note("MissingCheck", "Bytes after a complete message: the length must be exactly what the "
                          "counts imply (a legacy reader of a current HandCmd_ leaves 16 bytes over)."),
    "SequenceLength": Note("MissingCheck", "A sequence length larger than the data that follows."),
    "Encapsulation": Note("MissingCheck", "An encapsulation header other than XCDR1 (XCDR2, parameter list) or "
                          "with reserved option bits set."),
}


def _f(bits: str) -> str:
    return f"f32:{bits}"


def _num(x: float) -> float:
    return to_f32(x)


# -- HandCmd_ -------------------------------------------------------------------------------

def _motor(i: int, mode: int, q: Any = 0.0, dq: Any = 0.0, tau: Any = 0.0, kp: Any = 0.0, kd: Any = 0.0,
           reserve: int = 0) -> Message:
    return {"mode": mode, "q": q, "dq": dq, "tau": tau, "kp": kp, "kd": kd, "reserve": reserve}


def _cmd(motors: list[Message], reserve: list[int] | None = None) -> Message:
    return {"motor_cmd": motors, "reserve": reserve or [0, 0, 0, 0]}


def _grip() -> Message:
    lo, hi = HAND.sides["left"].q_min, HAND.sides["left"].q_max
    return _cmd([_motor(i, 0x10 + i, q=_num((lo[i] + hi[i]) / 2), kp=_num(1.5), kd=_num(0.1)) for i in range(HAND.motors)])


def _specials(patterns: list[str], per_motor: int = 5, motors: int = HAND.motors) -> list[list[str]]:
    flat = [patterns[k % len(patterns)] for k in range(per_motor * motors)]
    return [flat[i * per_motor:(i + 1) * per_motor] for i in range(motors)]


def _cmd_valid() -> list[tuple[str, str, Message, list[str]]]:
    rotate = _cmd([_motor(i, 0x90 + i, q=_num(0.3), kp=_num(0.5), kd=_num(0.1)) for i in range(HAND.motors)])
    stop = _cmd([_motor(i, 0x90 + i) for i in range(HAND.motors)])
    extreme = _cmd([_motor(i, 0x10 + i, *map(_f, v)) for i, v in enumerate(_specials(EXTREMES))])
    nans = _cmd([_motor(i, 0x10 + i, *map(_f, v)) for i, v in enumerate(_specials(NANS))])
    long_seq = _cmd([_motor(i, 0x10 + i % 16, q=_num(i / 64), kp=_num(0.5), kd=_num(0.01 * i)) for i in range(64)])
    ints = _cmd([_motor(i, 0xFF, reserve=0xFFFFFFFF) for i in range(HAND.motors)], [0xFFFFFFFF, 0, 0x80000000, 1])
    return [
        ("cmd grip", "Unitree's grip example, left hand: q mid-range, kp 1.5, kd 0.1 (220 bytes)", _grip(),
         ["UnitreeExample"]),
        ("cmd rotate", "Unitree's rotate example: mode 0x90 + i, kp 0.5, kd 0.1", rotate, ["UnitreeExample"]),
        ("cmd stop", "Unitree's stop: mode 0x90 + i, every value zero", stop, ["UnitreeExample"]),
        ("cmd empty", "No motor commands", _cmd([]), ["EmptySequence"]),
        ("cmd one", "One motor command", _cmd([_motor(0, 0x10, q=_num(1.0))]), []),
        ("cmd long 64", "64 motor commands", long_seq, ["LongSequence"]),
        ("cmd extreme floats", "float32 extremes in every float field", extreme, ["ExtremeFloat"]),
        ("cmd nan payloads", "NaN payloads in every float field", nans, ["NanPayload"]),
        ("cmd integer extremes", "mode 0xff, every reserve word at its limits", ints, ["IntegerExtreme"]),
    ]


# -- HandState_ -----------------------------------------------------------------------------

def _mstate(i: int, q: Any = 0.0, **kw: Any) -> Message:
    d = {"mode": 0x10 + i % 16, "q": q, "dq": 0.0, "ddq": 0.0, "tau_est": 0.0, "temperature": [30, 31],
         "vol": _num(24.0), "sensor": [0, 0], "motorstate": 0, "reserve": [0, 0, 0, 0]}
    d.update(kw)
    return d


def _press(p: list[Any] | None = None, t: list[Any] | None = None, lost: int = 0, reserve: int = 0) -> Message:
    return {"pressure": p or [30000.0] * 12, "temperature": t or [_num(25.5)] * 12, "lost": lost,
            "reserve": reserve}


def _imu(**kw: Any) -> Message:
    d = {"quaternion": [1.0, 0.0, 0.0, 0.0], "gyroscope": [0.0] * 3, "accelerometer": [0.0, 0.0, _num(9.81)],
         "rpy": [0.0] * 3, "temperature": 35}
    d.update(kw)
    return d


def _state(motors: list[Message], press: list[Message], imu: Message | None = None, volts: Any = None,
           error: list[int] | None = None, reserve: list[int] | None = None) -> Message:
    pv, pa, sv, dv = volts or (_num(24.1), _num(0.8), _num(12.0), _num(5.0))
    return {"motor_state": motors, "press_sensor_state": press, "imu_state": imu or _imu(), "power_v": pv,
            "power_a": pa, "system_v": sv, "device_v": dv, "error": error or [0, 0], "reserve": reserve or [0, 0]}


def _state_valid() -> list[tuple[str, str, Message, list[str]]]:
    q7 = [_num(x) for x in (0.1, 0.2, 0.9, -0.5, -0.8, -0.4, -1.0)]
    readings = [100000.0, 30000.0, 123456.0, 250000.0] * 3
    motors = [_mstate(i, q7[i]) for i in range(HAND.motors)]
    typical = _state(motors, [_press(readings) for _ in range(DEFAULT_PRESS_SENSOR_COUNT)])
    cpp = _state([_mstate(i, q7[i]) for i in range(HAND.motors)], [_press(readings) for _ in range(HAND.pressure_sensors)])
    ext = [_f(b) for b in EXTREMES]
    extreme = _state([_mstate(i, _f(EXTREMES[i]), dq=_f(EXTREMES[i + 1]), ddq=_f(EXTREMES[i + 2]),
                              tau_est=_f(EXTREMES[i + 3]), vol=_f(EXTREMES[i + 4])) for i in range(HAND.motors)],
                     [_press(ext, list(reversed(ext)))],
                     _imu(quaternion=ext[:4], gyroscope=ext[4:7], accelerometer=ext[7:10], rpy=ext[9:12]),
                     volts=[_f(b) for b in EXTREMES[:4]])
    nan = [_f(b) for b in NANS]
    nans = _state([_mstate(i, _f(NANS[i]), vol=_f(NANS[-1 - i])) for i in range(HAND.motors)],
                  [_press((nan * 2)[:12], (nan * 2)[1:13])], _imu(quaternion=nan[:4], rpy=nan[4:7]),
                  volts=[_f(b) for b in NANS[:4]])
    ints = _state([_mstate(i, temperature=[-32768, 32767], sensor=[0xFFFFFFFF, 0], motorstate=0xFFFFFFFF,
                           reserve=[0xFFFFFFFF] * 4, mode=0xFF) for i in range(HAND.motors)],
                  [_press(lost=0xFFFFFFFF, reserve=0xFFFFFFFF)], _imu(temperature=-32768),
                  error=[0xFFFFFFFF, 0x80000000], reserve=[1, 0xFFFFFFFF])
    long_seq = _state([_mstate(i, _num(i / 64)) for i in range(64)], [_press(readings) for _ in range(64)])
    return [
        ("state typical 7+7", "7 motor states and 7 pressure sensor arrays (1220 bytes, the Python SDK's size)",
         typical, ["UnitreeExample"]),
        ("state cpp 7+9", "7 motor states and 9 sensor arrays (1428 bytes, the C++ example's SENSOR_MAX)", cpp,
         ["UnitreeExample"]),
        ("state empty", "No motor states, no sensor arrays", _state([], []), ["EmptySequence"]),
        ("state motors only", "7 motor states, no sensor arrays", _state([_mstate(i) for i in range(HAND.motors)], []),
         ["EmptySequence"]),
        ("state long 64+64", "64 motor states and 64 sensor arrays", long_seq, ["LongSequence"]),
        ("state extreme floats", "float32 extremes in motor, pressure, IMU and power fields", extreme,
         ["ExtremeFloat"]),
        ("state nan payloads", "NaN payloads in motor, pressure, IMU and power fields", nans, ["NanPayload"]),
        ("state integer extremes", "int16 and uint32 fields at their limits", ints, ["IntegerExtreme"]),
    ]


# -- the two kinds --------------------------------------------------------------------------

class CdrKind:
    """One DDS message type's vector file (see the module docstring)."""

    def __init__(self, msg: str, encode_fn: Callable[[Any], bytes], decode_fn: Callable[[bytes], Any],
                 to_json: Callable[[Any], Message], from_json: Callable[[Any], Any],
                 valid: Callable[[], list[tuple[str, str, Message, list[str]]]], legacy: Callable[[], bytes],
                 padding_offset: Callable[[bytes], int], header: list[str]) -> None:
        self.msg = msg  # "hand_cmd" / "hand_state": the shim ops' prefix and argument name
        self.NAME = f"{msg}.json"
        self.ALGORITHM = f"dex3-{msg.replace('_', '-')}-cdr"
        self.SCHEMA = f"{msg}_schema.json"
        self._encode, self._decode, self._to_json, self._from_json = encode_fn, decode_fn, to_json, from_json
        self._valid, self._legacy, self._padding_offset, self._header = valid, legacy, padding_offset, header

    def canonical(self, message: Message) -> Message:
        return self._to_json(self._from_json(message))

    def _bytes(self, message: Message) -> bytes:
        return self._encode(self._from_json(message))

    def build(self) -> list[FileSpec]:
        valid, acceptable, invalid = [], [], []
        for key, comment, message, flags in self._valid():
            m = self.canonical(message)
            valid.append(TestSpec(key, comment, "valid", {"message": m, "cdr": self._bytes(m).hex()}, flags))
        base = self.canonical(self._valid()[0][2])
        good = self._bytes(base)
        padded = bytearray(good)
        padded[self._padding_offset(good)] = 0xAA
        be = encode(self._from_json(base), endianness="big")
        for key, comment, data, flags in (
            ("padding aa", f"the first test's message with padding byte {self._padding_offset(good)} set to 0xaa",
             bytes(padded), ["NonZeroPadding"]),
            ("big endian", "the first test's message as CDR_BE", be, ["BigEndian"]),
            ("encapsulation padding 1", "options 0x0001 and one padding byte after the message",
             good[:3] + b"\x01" + good[4:] + b"\x00", ["EncapsulationPadding"]),
        ):
            acceptable.append(TestSpec(key, comment, "acceptable", {"message": base, "cdr": data.hex()}, flags))
        seq_len = struct.unpack_from("<I", good, 4)[0]
        for key, comment, data, flags in (
            ("legacy", f"a message in the legacy layout ({len(self._legacy())} bytes)", self._legacy(),
             ["LegacyLayout"]),
            ("truncated 1", "the first test's bytes without the last one", good[:-1], ["Truncated"]),
            ("header only", "only the encapsulation header", good[:4], ["Truncated"]),
            ("three bytes", "three bytes: not even a header", good[:3], ["Truncated"]),
            ("empty", "no bytes at all", b"", ["Truncated"]),
            ("trailing 1", "the first test's bytes and one zero byte more", good + b"\x00", ["TrailingBytes"]),
            ("trailing 16", "the first test's bytes and 16 zero bytes more", good + bytes(16), ["TrailingBytes"]),
            ("seq length +1", "the first sequence's length one larger than its elements",
             good[:4] + struct.pack("<I", seq_len + 1) + good[8:], ["SequenceLength"]),
            ("seq length max", "the first sequence's length 0xffffffff",
             good[:4] + b"\xff\xff\xff\xff" + good[8:], ["SequenceLength"]),
            ("xcdr2", "encapsulation CDR2_LE (00 07): XCDR2, not XCDR1", b"\x00\x07" + good[2:], ["Encapsulation"]),
            ("pl cdr", "encapsulation PL_CDR_LE (00 03)", b"\x00\x03" + good[2:], ["Encapsulation"]),
            ("options reserved", "encapsulation options with a reserved bit set (01 00)",
             good[:2] + b"\x01\x00" + good[4:], ["Encapsulation"]),
        ):
            invalid.append(TestSpec(key, comment, "invalid", {"cdr": data.hex(), "error": "invalid"}, flags))
        groups = [GroupSpec("CdrTest", {"encoding": "XCDR1"}, valid + acceptable),
                  GroupSpec("CdrInvalidTest", {"encoding": "XCDR1"}, invalid)]
        notes = {k: v for k, v in NOTES.items() if any(k in t.flags for g in groups for t in g.tests)}
        return [FileSpec(self.NAME, self.ALGORITHM, self.SCHEMA, self._header, notes, groups)]

    def schema(self) -> dict[str, Any]:
        message = message_schema(layout_of(HandCmd_ if self.msg == "hand_cmd" else HandState_))
        valid = S.group_schema("CdrTest", {"encoding": {"const": "XCDR1"}}, S.test_schema(
            {"message": message, "cdr": S.HEX}, results=("valid", "acceptable")))
        invalid = S.group_schema("CdrInvalidTest", {"encoding": {"const": "XCDR1"}}, S.test_schema(
            {"cdr": S.HEX, "error": S.enum("invalid")}, results=("invalid",)))
        return S.file_schema("DDS message (XCDR1) vectors", self.ALGORITHM, [valid, invalid])

    def check(self, doc: dict[str, Any]) -> list[Problem]:
        out: list[Problem] = []
        for g in doc["testGroups"]:
            for t in g["tests"]:
                data = bytes.fromhex(t["cdr"])
                try:
                    if g["type"] == "CdrInvalidTest":
                        try:
                            self._decode(data)
                        except CodecError:
                            continue
                        raise Mismatch("reference decodes it")
                    message = t["message"]
                    if not same_json(self.canonical(message), message):
                        raise Mismatch("'message' is not in the canonical JSON mapping")
                    if t["result"] == "valid" and self._bytes(message) != data:
                        raise Mismatch("reference encodes 'message' to other bytes")
                    try:
                        got = self._to_json(self._decode(data))
                    except CodecError as exc:
                        if t["result"] == "acceptable":
                            continue
                        raise Mismatch(f"reference refuses it: {exc}") from None
                    if not same_json(got, message):
                        raise Mismatch("reference decodes it to another message")
                except (Mismatch, CodecError) as exc:
                    out.append(Problem(self.NAME, t["tcId"], str(exc)))
        return out

    def iut_cases(self, doc: dict[str, Any]) -> list[IutCase]:
        cases = []
        for g in doc["testGroups"]:
            for t in g["tests"]:
                dec = (f"{self.msg}.decode", {"cdr": t["cdr"]})
                if g["type"] == "CdrInvalidTest":
                    kinds = (t["error"],)
                    cases.append(IutCase(t["tcId"], [dec], lambda r, kinds=kinds: expect_error(r[0], kinds)))
                elif t["result"] == "acceptable":
                    cases.append(IutCase(t["tcId"], [dec], self._judge_decode(t["message"], True)))
                else:
                    enc = (f"{self.msg}.encode", {self.msg: t["message"]})
                    cases.append(IutCase(t["tcId"], [dec, enc], self._judge_both(t["message"], t["cdr"])))
        return cases

    def _judge_decode(self, message: Message, acceptable: bool) -> Callable[[list[Reply]], None]:
        def judge(r: list[Reply]) -> None:
            if acceptable and r[0].error is not None:
                expect_error(r[0], ("invalid",))
                return
            got = result_of(r[0]).get(self.msg)
            if not same_json(got, message):
                raise Mismatch(f"decodes to another message: {diff_values(message, got, floats='bits', extra_keys=False)}")
        return judge

    def _judge_both(self, message: Message, cdr: str) -> Callable[[list[Reply]], None]:
        decode_judge = self._judge_decode(message, False)

        def judge(r: list[Reply]) -> None:
            decode_judge(r)
            got = result_of(r[1]).get("cdr")
            if got != cdr:
                raise Mismatch(f"encodes to other bytes (first difference at byte {_first_byte(got, cdr)})")
        return judge


F32_JSON = {"oneOf": [{"type": "number"}, {"enum": ["inf", "-inf"]},
                      {"type": "string", "pattern": "^f32:[0-9a-f]{8}$"}]}


def message_schema(node: Node) -> dict[str, Any]:
    """The closed JSON Schema of a message's JSON mapping, derived from its IDL layout."""
    if isinstance(node, Prim):
        return F32_JSON if node.is_float else S.int_range(node.lo or 0, node.hi or 0)
    if isinstance(node, Array):
        return S.array(message_schema(node.elem), node.length, node.length)
    if isinstance(node, Seq):
        return S.array(message_schema(node.elem), 0, node.max_length)
    return S.obj({name: message_schema(sub) for name, sub in node.fields})


def _first_byte(a: Any, b: str) -> int:
    a = a if isinstance(a, str) else ""
    for i in range(0, max(len(a), len(b)), 2):
        if a[i:i + 2] != b[i:i + 2]:
            return i // 2
    return -1


_CMD_HEADER = [
    "HandCmd_ (unitree_hg::msg::dds_, @final) as XCDR1 little endian: 'cdr' is the complete serialized sample,",
    "encapsulation header 00 01 00 00 included, alignment counted from the byte after it, padding zero.",
    "'message' is the same sample in the shim protocol's JSON mapping (docs/iut-protocol.md): IDL field names,",
    "mode as a number, float32 values as JSON numbers (the binary32 value widened to double), and every NaN",
    "as \"f32:xxxxxxxx\" (its exact bits, most significant first); compare floats by their bits.",
    "CdrTest, valid: decoding 'cdr' gives 'message' and encoding 'message' gives 'cdr'. CdrTest, acceptable:",
    "decoding gives 'message' or fails with kind 'invalid' (see the flags). CdrInvalidTest: decoding must fail.",
]
_STATE_HEADER = [_CMD_HEADER[0].replace("HandCmd_", "HandState_"), *_CMD_HEADER[1:]]


def _cmd_padding(good: bytes) -> int:
    return 4 + 4 + 1  # the first padding byte after motor_cmd[0].mode


def _state_padding(good: bytes) -> int:
    return len(good) - 4 * 4 - 8 - 8 - 2  # the two bytes between imu_state and power_v


HAND_CMD = CdrKind("hand_cmd", encode_hand_cmd, decode_hand_cmd, hand_cmd_to_json, hand_cmd_from_json, _cmd_valid,
                   lambda: encode(make_legacy_hand_cmd(q=[_grip()["motor_cmd"][i]["q"] for i in range(HAND.motors)],
                                                       kp=1.5, kd=0.1)),
                   _cmd_padding, _CMD_HEADER)
HAND_STATE = CdrKind("hand_state", encode_hand_state, decode_hand_state, hand_state_to_json, hand_state_from_json,
                     _state_valid, lambda: encode(make_legacy_hand_state()), _state_padding, _STATE_HEADER)
KINDS = [HAND_CMD, HAND_STATE]
