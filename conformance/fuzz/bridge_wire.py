"""``--target bridge`` on a bridge program: what the serial line must carry after each HandCmd_. Pure.

A bridge program (``dds:role=bridge``) is fuzzed through its real interfaces: the harness writes
HandCmd_ samples on ``rt/dex3/<side>/cmd`` and reads the RS485 line through the stream reader
(``conformance.codec.reader``). This module knows no DDS, pty or clock: it says which frames one
command must produce (:func:`expected_for`) and judges what one command's *window* of the line
held (:func:`judge_window`), or what came while no command was outstanding
(:func:`judge_quiet`). ``conformance.fuzz.bridge_target`` does the I/O.

Commands are :class:`~conformance.strategies.cases.Case` objects of two ops:

- ``bridge.cmd_to_frames`` (``{"profile", "hand_cmd"}``): a HandCmd_ in the JSON mapping, the very
  requests of the shim-op bridge target (valid, boundary, invalid by count, mode, NaN/inf, out of
  range), written as the reference CDR encoding of that mapping;
- ``bridge.cdr`` (``{"cdr": HEX}``, tag ``cdr:<how>``): bytes written as they are: a sequence
  length that lies, a truncated sequence, trailing bytes, the legacy layout (by a writer of the
  legacy type), mutated bytes; what Cyclone cannot deliver is counted, not judged
  (``conformance.fuzz.bridge_target``, docs/fuzzing.md).

The reference rule (docs/protocol.md, "The bridge"): the bytes are decoded by the strict reference
codec (``conformance.idl.cdr``); a sample that does not decode, or a command the reference bridge
rejects (``conformance.bridge.cmd_to_frames``: the rules of ``conformance.hand.command``, range
under a strict profile), must produce no frame at all; any other must produce exactly the
reference's 7 frames under the run's profile, in motor order, or those of a declared ``--accept``
variant. The suite's acceptability applies as the suite applies it (``Expected.allowed``): a
status-6 command may be forwarded unchanged (A3; ``--accept status6=`` pins one reading), a
sample the reference decodes only leniently may be refused (A24), and a sample the strict codec
refuses but the DDS stack delivers (trailing bytes: :func:`stack_view`) is judged as the command
the stack delivered, which a bridge may actuate or, reading the raw bytes strictly, refuse.

Finding signatures (class ``:bridge.wire:`` what), one per oracle:

- ``differential:bridge.wire:motor-order``: the reference's frames in another order (URDF order named);
- ``differential:bridge.wire:frame-count``: not 7 frames for a valid command (6: a MOTOR_MAX 6 build);
- ``differential:bridge.wire:field-<name>``: a frame field differs (``pos_des``, ``mode``...);
- ``actuation-on-invalid:bridge.wire:accepted-<why>``: a valid frame after a command that must not
  actuate (``why``: ``count``, ``mode``, ``nan``, ``range``, ``cdr``, ``cdr-legacy``; the rule of
  ``conformance.hand.command`` it broke is in the finding's ``reason``); frames after a command
  that may be answered (``allowed``) but are not those frames are judged as a wrong answer
  (``differential``, below);
- ``unsolicited:bridge.wire:frames-while-idle``: frames while no command was outstanding;
- ``protocol-error:bridge.wire:<stale-crc|bad-crc|bad-header|partial>``: bytes the stream reader
  discards (a frame carrying the reference's fields with a wrong CRC word is ``stale-crc``);
- ``hang:bridge.wire:no-frames``: nothing at all within the deadline after a valid command;
- ``crash:bridge.wire:exited``: the bridge process died (the detail holds its output tail).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from conformance.codec.layout import CRC_SPAN, FIELDS, FRAME_LENGTH
from conformance.codec.scaling import ScalingProfile
from conformance.fuzz.oracles import FindingClass, Flag
from conformance.strategies.cases import Case

OP = "bridge.wire"  # a finding's case: a program of commands sent to a bridge program
CMD_OP = "bridge.cmd_to_frames"  # one HandCmd_ in the JSON mapping
CDR_OP = "bridge.cdr"  # raw CDR bytes written as they are
CDR_HOWS = ("length-long", "length-short", "truncated", "trailing", "legacy", "header", "bytes")


@dataclass(frozen=True)
class Expected:
    """What one command must produce: ``frames`` (the reference's, hex) or None (no frame may
    follow; ``why`` says why), the frames of each declared variant that differ, and (``allowed``)
    for a command the reference does not actuate, the frames a bridge may write instead, by the
    reason the suite accepts them too (A3's forward reading of status 6, A24, or what the DDS stack
    delivered: see :func:`expected_for`)."""

    frames: list[str] | None
    why: str = "ok"  # ok | count | mode | nan | negative-gain | range | cdr | cdr-legacy | cdr-a24
    reason: str = ""
    variants: dict[str, list[str]] = field(default_factory=dict)
    allowed: dict[str, list[str]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"frames": self.frames, "why": self.why}
        if self.reason:
            out["reason"] = self.reason
        if self.variants:
            out["variants"] = self.variants
        if self.allowed:
            out["allowed"] = self.allowed
        return out


def wire_bytes(case: Case) -> bytes:
    """The bytes a command is written as: raw for ``bridge.cdr``, else the reference encoding."""
    if case.op == CDR_OP:
        return bytes.fromhex(case.args["cdr"])
    from conformance.idl import cdr
    from conformance.idl.jsonmap import hand_cmd_from_json

    return cdr.encode(hand_cmd_from_json(case.args["hand_cmd"]))


#: Why each rule of ``conformance.hand.command`` makes a command one that must not actuate, as the
#: finding signatures (``accepted-<why>``) have always named it.
RULE_WHY = {"motor-count": "count", "mode-id": "mode", "mode-status": "mode", "non-finite": "nan",
            "negative-gain": "negative-gain"}
STACK = "delivered by the DDS stack"
A24 = "A24: a strict decoder may refuse it"
A3 = "status6=forward (A3)"


def stack_view(raw: bytes) -> Any:
    """The HandCmd_ a Cyclone reader delivers for serialized bytes the strict codec refuses, or None.
    Cyclone decodes the declared members and ignores bytes after them (a sample with trailing
    bytes, or whose sequence length is shorter than the motors it carries): a bridge on a typed
    reader never sees them. Bytes the writer refuses never reach a reader at all (counted by the
    target, not judged)."""
    from conformance.idl import cdr

    if len(raw) < 8:
        return None
    n = int.from_bytes(raw[4:8], "little" if raw[1] == 1 else "big")
    end = 8 + 28 * n + 16
    if end >= len(raw):
        return None
    try:
        return cdr.decode_hand_cmd(raw[:end])
    except cdr.CdrError:
        return None


def _expected_cmd(cmd: Any, profile: ScalingProfile, accepts: tuple[str, ...]) -> Expected:
    """The reference's answer to a decoded HandCmd_ under ``profile`` and the ``accepts``
    (``rounding=``, ``saturation=``, ``status6=`` as for ``run --accept``)."""
    from conformance.bridge import BridgeRejected, cmd_to_frames
    from conformance.checks import status6

    pin = status6.pinned(accepts)
    try:
        frames = [f.hex() for f in cmd_to_frames(cmd, profile, status6="forward" if pin == "forward" else "refuse")]
    except BridgeRejected as exc:
        why = RULE_WHY[exc.refusal.rule.value] if exc.refusal is not None else exc.kind
        allowed: dict[str, list[str]] = {}
        if pin is None:  # A3: a status-6 command may be refused or forwarded unchanged, as the suite reads it
            try:
                allowed[A3] = [f.hex() for f in cmd_to_frames(cmd, profile, status6="forward")]
            except BridgeRejected:
                pass
        return Expected(None, why, str(exc), allowed=allowed)
    variants: dict[str, list[str]] = {}
    for text in accepts:
        key, _, value = text.partition("=")
        if key not in ("rounding", "saturation"):
            continue  # reserved=reject concerns decoders, not bridges; status6 is read above
        try:
            alt = [f.hex() for f in cmd_to_frames(cmd, profile, status6=pin or "refuse", **{key: value})]
        except BridgeRejected:
            continue
        if alt != frames:
            variants[text] = alt
    return Expected(frames, variants=variants)


def expected_for(case: Case, profile: ScalingProfile, accepts: tuple[str, ...] = ()) -> Expected:
    """The reference's answer to ``case`` under ``profile`` and the declared variants ``accepts``
    (``rounding=...``, ``saturation=...``, ``status6=...`` as for ``run --accept``), with what the
    suite accepts besides: a status-6 command may be forwarded unchanged (A3, unless
    ``status6=`` pins it); raw bytes the reference decodes only leniently (A24) may be refused; raw
    bytes the strict codec refuses but the DDS stack delivers (:func:`stack_view`) may be actuated
    as the command the stack delivered, or refused (a bridge that reads them strictly)."""
    from conformance.idl import cdr
    from conformance.idl.types import HandCmd_

    raw = wire_bytes(case)
    try:
        cmd = cdr.decode_hand_cmd(raw)
    except cdr.CdrError as exc:
        why = "cdr-legacy" if case.tag("cdr") == "legacy" else "cdr"
        reason = f"the sample does not decode as a current-layout HandCmd_: {exc}"
        delivered = stack_view(raw) if why == "cdr" else None
        if delivered is None:
            return Expected(None, why, reason)
        inner = _expected_cmd(delivered, profile, accepts)
        allowed = dict(inner.allowed)
        if inner.frames is not None:
            allowed[STACK] = inner.frames
            allowed.update({f"{STACK}, {k}": v for k, v in inner.variants.items()})
        return Expected(None, why, f"{reason}; the DDS stack delivers it as the command before those bytes",
                        allowed=allowed)
    exp = _expected_cmd(cmd, profile, accepts)
    either = cdr.acceptable_either_way(HandCmd_, raw) if case.op == CDR_OP else None
    if either is not None and exp.frames is not None:
        allowed = {A24: exp.frames, **{f"{A24}, {k}": v for k, v in exp.variants.items()}}
        return Expected(None, "cdr-a24", f"{either}: the reference actuates it, a strict decoder refuses it",
                        allowed=allowed)
    return exp


# -- judging -------------------------------------------------------------------------------------
@dataclass
class Window:
    """What the serial line held in one command's window (every byte of it, in stream order)."""

    frames: list[str] = field(default_factory=list)  # valid frames (hex)
    frame_t: list[float] = field(default_factory=list)  # seconds from the send to the read that returned each
    discarded: list[tuple[str, str]] = field(default_factory=list)  # (hex, reason) runs the reader dropped
    latency_s: float | None = None  # send -> the last byte of the window
    waited_s: float = 0.0

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"frames": self.frames, "frame_t_s": self.frame_t}
        if self.discarded:
            out["discarded"] = [{"data": d, "reason": r} for d, r in self.discarded]
        if self.latency_s is not None:
            out["latency_s"] = round(self.latency_s, 6)
        out["waited_s"] = round(self.waited_s, 6)
        return out


_READER_WHAT = {"noise": "bad-header", "truncated": "partial", "crc": "bad-crc"}


def _flag(cls: FindingClass, what: str, detail: str, expected: dict[str, Any], got: dict[str, Any]) -> Flag:
    return Flag(cls, f"{cls.value}:{OP}:{what}", detail, expected, got)


def stale_crc_frames(want: list[str], data: str) -> int:
    """How many 20-byte frames of the discarded run ``data`` (hex) carry one of the ``want``
    frames' fields (every byte before the CRC word) with another CRC word; 0 unless all do."""
    raw = bytes.fromhex(data)
    chunks = [raw[i:i + FRAME_LENGTH] for i in range(0, len(raw) - len(raw) % FRAME_LENGTH, FRAME_LENGTH)]
    heads = {bytes.fromhex(w)[:CRC_SPAN[1]] for w in want}
    if not chunks or len(chunks) * FRAME_LENGTH != len(raw):
        return 0
    return len(chunks) if all(c[:CRC_SPAN[1]] in heads for c in chunks) else 0


def _reader_flag(exp: Expected, w: Window) -> Flag | None:
    if not w.discarded:
        return None
    data, reason = w.discarded[0]
    what = _READER_WHAT.get(reason, "bad-" + reason)
    if reason == "crc" and exp.frames and stale_crc_frames(exp.frames, data):
        n = stale_crc_frames(exp.frames, data)
        return _flag(FindingClass.PROTOCOL, "stale-crc",
                     f"{n} frame(s) carry the reference's fields but a wrong CRC word (not recomputed for the new "
                     "fields?): the stream reader and every motor drop them", exp.to_json(), w.to_json())
    return _flag(FindingClass.PROTOCOL, what,
                 f"{len(data) // 2} byte(s) the stream reader discards ({reason}): {data[:48]}"
                 f"{'...' if len(data) > 48 else ''}", exp.to_json(), w.to_json())


def field_difference(want: str, got: str) -> str:
    """The first frame field (``frame.toml`` name) in which frame ``got`` differs from ``want``."""
    a, b = bytes.fromhex(want), bytes.fromhex(got)
    for f in sorted(FIELDS, key=lambda f: f.offset):
        if a[f.offset:f.offset + f.size] != b[f.offset:f.offset + f.size]:
            return f.name
    return "crc32"


def order_diagnosis(want: list[str], got: list[str], side: str) -> str:
    from conformance.checks.codec.bridge import bridge_diagnosis

    return bridge_diagnosis(want, got, side) or "frames in another order than motor_cmd"


def split_answer(exp: Expected, frames: list[str], before: int) -> tuple[list[str], list[str]]:
    """(frames that came before this command's answer, its answer). The bridge handles commands in
    order, so frames ahead of a valid command's reference frames answer the commands before it
    that must not actuate (``before`` of them): with none, all frames are the answer; a window
    holding more frames than the answer needs after such commands has the surplus ahead."""
    if exp.frames is None:
        return frames, []
    n = len(exp.frames)
    ok = [exp.frames, *exp.variants.values()]
    if len(frames) > n and frames[-n:] in ok:
        return frames[:-n], frames[-n:]
    if before and len(frames) > n:
        return frames[:-n], frames[-n:]
    return [], frames


def judge_window(case: Case, exp: Expected, w: Window, side: str = "left",
                 before: list[Expected] | None = None) -> Flag | None:
    """The finding one command's window makes (None: the bridge did what the reference does).

    ``before``: what the commands sent since the last judged window expected (each one that must
    not actuate; they are judged here, by order: see :func:`split_answer`). Precedence: bytes the
    reader discards, actuation on a command that must not actuate, frames nobody asked for,
    nothing at all for a valid command (hang), then wrong frames (order, count, field)."""
    before = before or []
    flag = _reader_flag(exp, w)
    if flag is not None:
        return flag
    extra, own = split_answer(exp, w.frames, len(before))
    if extra and before and extra in before[0].allowed.values():
        extra = []  # what the suite accepts for that command (A3, A24, what the stack delivered)
    elif extra and before and before[0].allowed:
        return _allowed_flag(before[0], extra, w, side)
    if extra and before:
        b = before[0]
        return _flag(FindingClass.ACTUATION, f"accepted-{b.why}",
                     f"the reference does not actuate a command ({b.reason}); {len(extra)} valid frame(s) more than "
                     f"the next answer needs followed it", b.to_json(), w.to_json())
    if extra and exp.frames is None and extra in exp.allowed.values():
        return None
    if extra and exp.frames is None and exp.allowed:
        return _allowed_flag(exp, extra, w, side)
    if extra and exp.frames is None:
        return _flag(FindingClass.ACTUATION, f"accepted-{exp.why}",
                     f"the reference does not actuate this command ({exp.reason}); the bridge wrote "
                     f"{len(extra)} valid frame(s)", exp.to_json(), w.to_json())
    if extra:
        return _flag(FindingClass.UNSOLICITED, "frames-while-idle",
                     f"{len(extra)} valid frame(s) ahead of this command's answer that no command asked for",
                     exp.to_json(), w.to_json())
    if exp.frames is None:
        return None
    if not own:
        return _flag(FindingClass.HANG, "no-frames",
                     f"no byte on the serial line within {w.waited_s:.3f} s of a valid command (the deadline)",
                     exp.to_json(), w.to_json())
    if own == exp.frames or own in exp.variants.values():
        return None
    return _differential(exp, exp.frames, own, w, side)


def _allowed_flag(exp: Expected, got: list[str], w: Window, side: str) -> Flag:
    """Frames after a command that may be refused or answered with ``exp.allowed``'s frames, but
    are neither: judged as a wrong answer to what it may be answered with (the first allowed)."""
    return _differential(exp, next(iter(exp.allowed.values())), got, w, side)


def _differential(exp: Expected, want: list[str], own: list[str], w: Window, side: str) -> Flag:
    """The finding for ``own``, a wrong answer where ``want`` is right (count, order, a field)."""
    if len(own) != len(want):
        head = "the first" if own == want[:len(own)] else "other"
        return _flag(FindingClass.DIFFERENTIAL, "frame-count",
                     f"{len(own)} valid frame(s) for a valid command, not {len(want)} ({head} frames)",
                     exp.to_json(), w.to_json())
    if sorted(own) == sorted(want):
        return _flag(FindingClass.DIFFERENTIAL, "motor-order", order_diagnosis(want, own, side),
                     exp.to_json(), w.to_json())
    k = next(i for i, (a, b) in enumerate(zip(want, own)) if a != b)
    name = field_difference(want[k], own[k])
    return _flag(FindingClass.DIFFERENTIAL, f"field-{name}",
                 f"frame {k} differs from the reference's in {name} under the run's profile: expected {want[k]}, "
                 f"got {own[k]}", exp.to_json(), w.to_json())


def judge_quiet(w: Window, when: str, before: list[Expected] | None = None) -> Flag | None:
    """A window with no command of its own (``when``: before the first command, or after the last
    one's answer): frames answer the commands ``before`` that must not actuate (actuation), or
    nobody (unsolicited)."""
    before = before or []
    idle = Expected(None, "idle")
    flag = _reader_flag(before[0] if before else idle, w)
    if flag is not None:
        return flag
    if w.frames and before:
        return judge_window(Case(CMD_OP, {}), idle, w, before=before)
    if w.frames:
        return _flag(FindingClass.UNSOLICITED, "frames-while-idle",
                     f"{len(w.frames)} valid frame(s) {when}, with no command outstanding",
                     {"frames": None, "why": "idle"}, w.to_json())
    return None


# -- programs (what a finding stores) -------------------------------------------------------------
def program_case(commands: list[Case], *, side: str, profile: str, accepts: tuple[str, ...] = (),
                 probe: bool = False, timing: dict[str, float] | None = None) -> Case:
    """A finding's case: the commands sent in order (``probe``: then a quiet window in which no
    frame may come), with the side, profile, variants and timing they were judged under."""
    args: dict[str, Any] = {"side": side, "profile": profile, "accepts": list(accepts),
                            "commands": [c.to_json() for c in commands], "probe": probe}
    if timing:
        args["timing"] = timing
    return Case(OP, args, ("wire",))


def program_commands(case: dict[str, Any]) -> list[Case]:
    return [Case.from_json(c) for c in case["args"]["commands"]]


def vector_request(case: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """The shim request a single-command program is a bridge golden vector of: HandCmd_ in, the
    reference's frames (or none) out: ``("bridge.cmd_to_frames", {"profile", "hand_cmd"})``.
    ValueError (with the reason) for programs that are no single JSON command."""
    args = case.get("args") or {}
    cmds = args.get("commands") or []
    if args.get("probe"):
        raise ValueError("frames nobody asked for (an idle window after the commands) are no HandCmd_ -> frames "
                         "vector; the finding stays replayable with 'fuzz replay'")
    if len(cmds) != 1:
        raise ValueError(f"a sequence of {len(cmds)} commands (the bridge's state matters); only a single-command "
                         "finding is a bridge vector: replay it with 'fuzz replay'")
    c = Case.from_json(cmds[0])
    if c.op == CDR_OP:
        raise ValueError(f"raw CDR written as is ({c.tag('cdr') or 'malformed'}): a bridge vector holds a HandCmd_ "
                         "in the JSON mapping; replay the finding with 'fuzz replay'")
    return CMD_OP, {"profile": c.args.get("profile", args.get("profile", "dex3")), "hand_cmd": c.args["hand_cmd"]}


def describe(case: Case) -> str:
    """One short line for a command (progress, summaries)."""
    if case.op == CDR_OP:
        return f"raw CDR ({case.tag('cdr')}, {len(case.args['cdr']) // 2} bytes)"
    return json.dumps(case.args.get("hand_cmd"), sort_keys=True)[:80]
