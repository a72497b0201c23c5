"""Each oracle fires on its own kind of bug, and on nothing when the IUT is the reference."""

import math
import time

from conformance.adapters.inprocess import InProcessIut
from conformance.codec import CodecError, MotorCmdFrame, RisMode, decode_frame
from conformance.codec.reader import FrameReader
from conformance.fuzz.oracles import FindingClass
from conformance.fuzz.targets import CodecTarget, ReaderTarget
from conformance.shim.reference import ReferenceHandler
from conformance.strategies.cases import Case, StreamCase
from conformance.strategies.mutators import Mutation, mutation_case

GOOD = MotorCmdFrame(RisMode(1, 1, 0), 10, 20, 30, 40, 50).encode()


def run(handler_cls, cases, timeout=2.0):
    iut = InProcessIut(handler_cls)
    try:
        return [o.flag for o in CodecTarget(iut, timeout=timeout).run(cases)]
    finally:
        iut.close()


class CrcBlind(ReferenceHandler):
    def _frame_decode(self, a):
        data = bytes.fromhex(a["frame"])
        if len(data) == 20 and data[:2] == b"\xfe\xee":
            data = data[:16] + decode_frame.__globals__["frame_crc"](data).to_bytes(4, "little")
        return decode_frame(data).to_dict()


class CrashOnEmpty(ReferenceHandler):
    def _frame_decode(self, a):
        if not a["frame"]:
            return {"x": 1 // 0}
        return super()._frame_decode(a)


class Loops(ReferenceHandler):
    def _mode_pack(self, a):
        while True:
            time.sleep(0.01)


class NotAnObject(ReferenceHandler):
    def handle(self, op, args):
        return ["not", "an", "object"]


class OffByOne(ReferenceHandler):
    def _mode_unpack(self, a):
        r = super()._mode_unpack(a)
        return {**r, "status": r["status"] ^ (a["mode"] == 0x10)}


def test_the_reference_agrees_with_itself():
    cases = [Case("frame.decode", {"frame": GOOD.hex()}), Case("mode.unpack", {"mode": 0x93}),
             mutation_case(GOOD, [Mutation("bitflip", 5, 2)], "stale"), Case("crc32", {"data": "abc"})]
    assert run(ReferenceHandler, cases) == [None] * 4


def test_crc_blind_decoder_is_actuation_on_invalid_input_in_the_stale_class():
    flag = run(CrcBlind, [mutation_case(GOOD, [Mutation("bitflip", 9, 0)], "stale")])[0]
    assert flag.cls is FindingClass.ACTUATION
    assert flag.signature == "actuation-on-invalid:frame.decode:accepted-crc[crc:stale]"
    # ...and the same bug is invisible in the recomputed class
    assert run(CrcBlind, [mutation_case(GOOD, [Mutation("bitflip", 9, 0)], "recomputed")]) == [None]


def test_crash_hang_protocol_and_differential_are_separate_classes():
    """Hang detection at a 0.2 s timeout ends within 2 s. Measured (bench/timing_windows.py
    hang-detection, 200 runs, 2 busy-loop processes on 2 cores, the machine shared by 8 engineers,
    so pessimistic): 0.200..0.361 s (median 0.204, p99 0.274), spread 0.16 s: margin 1.64 s, 10x."""
    assert run(CrashOnEmpty, [Case("frame.decode", {"frame": ""})])[0].cls is FindingClass.CRASH
    t0 = time.monotonic()
    assert run(Loops, [Case("mode.pack", {"motor_id": 1, "status": 1, "timeout": 0})], timeout=0.2)[0].cls \
        is FindingClass.HANG
    assert time.monotonic() - t0 < 2
    assert run(NotAnObject, [Case("mode.unpack", {"mode": 1})])[0].cls is FindingClass.PROTOCOL
    flag = run(OffByOne, [Case("mode.unpack", {"mode": 0x10})])[0]
    assert flag.cls is FindingClass.DIFFERENTIAL and "status" in flag.detail


class NanActuator(ReferenceHandler):
    def _cmd_to_frames(self, a):
        try:
            return super()._cmd_to_frames(a)
        except CodecError as exc:
            if exc.kind != "nan":
                raise
            return {"frames": [GOOD.hex()] * 7}


def test_a_bridge_that_actuates_a_nan_command_is_caught():
    from conformance.idl.jsonmap import hand_cmd_to_json
    from conformance.idl.types import make_hand_cmd

    cmd = hand_cmd_to_json(make_hand_cmd(q=[0.0, math.nan, 0, 0, 0, 0, 0]))
    flag = run(NanActuator, [Case("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": cmd})])[0]
    assert flag.cls is FindingClass.ACTUATION


class GreedyReader(FrameReader):
    """Accepts a frame whatever its CRC."""

    def feed(self, data):
        events = super().feed(data)
        from conformance.codec.reader import Discarded, FrameEvent

        return [FrameEvent(e.offset, e.data[:20], decode_frame(GOOD)) if isinstance(e, Discarded) and e.reason == "crc"
                else e for e in events]


def test_reader_oracle():
    broken = GOOD[:8] + b"\x00" + GOOD[9:]
    sc = StreamCase((b"xx" + broken[:7], broken[7:] + GOOD))
    assert ReaderTarget(FrameReader).run([sc])[0].flag is None
    assert ReaderTarget(GreedyReader).run([sc])[0].flag.cls is FindingClass.ACTUATION
