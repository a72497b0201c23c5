"""BRIDGE-004/005: HandCmd_ in over DDS, RS485 frames out on the serial line.

The bridge plan sends one invalid command per rule of P-BRIDGE-2 (``conformance.hand.command.RULES``,
in its order) and the status-6 command of A3; BRIDGE-005 names the rule a forwarded command broke
(the ``Refusal`` the reference's ``BridgeRejected`` carries). The negative-gain command is the
bridge's to actuate (A22), so BRIDGE-004 judges its frames.

Which planned commands must actuate is the reference bridge's call under the run's profile
(``conformance.bridge.cmd_to_frames``): a command it turns into frames (clamped ones included,
P-BRIDGE-2) is judged by BRIDGE-004, a command it rejects (``BridgeRejected``) by BRIDGE-005.
A frame belongs to the command last sent before it (``WireFrame.after_command``); a discarded run
(``WireFrame.reason``: bad CRC, noise, truncated) is never an actuation, but it is never one of
the reference frames either.
"""

from __future__ import annotations

from typing import Any

from conformance.checks.base import CheckContext, observation_check
from conformance.checks.observation import Observation, ObservationVerdict, WireFrame, harness_lateness
from conformance.codec.layout import FIELD_BY_NAME
from conformance.codec.mode import RisMode

_MODE_AT = FIELD_BY_NAME["mode"].offset


def _reference(obs: Observation, ctx: CheckContext) -> list[list[str] | None]:
    """Per planned command: the reference's frames (hex) under the profile, or None if rejected."""
    return [frames for frames, _ in _judged(obs, ctx)]


def _judged(obs: Observation, ctx: CheckContext) -> list[tuple[list[str] | None, Any]]:
    """Per planned command: (the reference's frames or None, the ``BridgeRejected`` or None)."""
    from conformance.bridge import BridgeRejected, cmd_to_frames
    from conformance.idl import hand_cmd_from_json

    out: list[tuple[list[str] | None, Any]] = []
    for c in obs.plan.commands:
        try:
            out.append(([f.hex() for f in cmd_to_frames(hand_cmd_from_json(c.msg), ctx.profile)], None))
        except BridgeRejected as exc:
            out.append((None, exc))
    return out


def _actuated_by_a22(obs: Observation, ctx: CheckContext) -> list[tuple[int, Any, str]]:
    """The planned commands the reference bridge actuates that a hand refuses (negative gains, A22)."""
    from conformance.hand.command import HAND_NEGATIVE_GAINS, command_refusal
    from conformance.idl import hand_cmd_from_json

    out = []
    for k, (c, (want, _)) in enumerate(zip(obs.plan.commands, _judged(obs, ctx))):
        why = command_refusal(hand_cmd_from_json(c.msg), negative_gains=HAND_NEGATIVE_GAINS) if want else None
        if why is not None:
            out.append((k, c, why.rule.value))
    return out


def broken_rule(rejected: Any) -> str:
    """What a rejected command broke, for a message: ``rule mode-id (motor_cmd[1].mode id is 0 ...)``,
    or the strict profile's ``range`` refusal."""
    why = rejected.refusal
    return f"rule {why.rule.value} ({why.message})" if why is not None else f"{rejected.kind} ({rejected})"


def _after(obs: Observation, k: int) -> list[WireFrame]:
    return [f for f in obs.frames if f.after_command == k]


def _latency(obs: Observation, k: int, frames: list[WireFrame]) -> float | None:
    """Seconds from sending command ``k`` to its last frame (the harness's samples are in send order)."""
    sent = [s.t for s in obs.sent()]
    order = [i for i in range(len(obs.plan.commands)) if i not in obs.unsent]
    if not frames or k not in order or order.index(k) >= len(sent):
        return None
    return round(max(f.t for f in frames) - sent[order.index(k)], 6)


def split_run(offset: int, data: bytes) -> list[tuple[int, bytes]]:
    """A discarded run as the frames it is made of: when its length is a multiple of the frame
    length and every piece starts with the same two bytes (``FE EE`` with bad CRCs, or one wrong
    header), one ``(offset, piece)`` per frame; otherwise the run as it is."""
    from conformance.codec.layout import FRAME_LENGTH

    n = len(data)
    if n <= FRAME_LENGTH or n % FRAME_LENGTH:
        return [(offset, data)]
    pieces = [data[i:i + FRAME_LENGTH] for i in range(0, n, FRAME_LENGTH)]
    if len({p[:2] for p in pieces}) != 1:
        return [(offset, data)]
    return [(offset + i * FRAME_LENGTH, p) for i, p in enumerate(pieces)]


def _discard_diagnosis(obs: Observation, ctx: CheckContext, k: int, want: list[str],
                       discarded: list[WireFrame]) -> str:
    """What the discarded bytes after command ``k`` are: frames with a stale CRC word (the CRC of an
    earlier payload of that motor), frames with another wrong CRC word, frames with a wrong header
    (naming the bytes), or other bytes."""
    from conformance.codec.layout import FRAME_LENGTH, HEADER

    pieces = [p for d in discarded for _, p in split_run(0, bytes.fromhex(d.data))]
    framed = [p for p in pieces if len(p) == FRAME_LENGTH]
    if framed and len(framed) == len(pieces):
        heads = sorted({p[:2].hex(" ") for p in framed if p[:2] != HEADER})
        if heads:
            return (f"{len(framed)} frame(s) start with {', '.join(heads)} instead of the header "
                    f"{HEADER.hex(' ')}: a wrong header, so no motor takes them")
        fields = {w[:32] for w in want}
        same = [p for p in framed if p[:16].hex() in fields]
        if same and len(same) == len(framed):
            earlier = _earlier_crcs(obs, ctx, k)
            stale = [(RisMode.from_byte(p[_MODE_AT]).motor_id, earlier[p[16:].hex()]) for p in same if p[16:].hex() in earlier]
            if stale and len(stale) == len(same):
                whose = sorted({f"motor {m}: {src}" for m, src in stale})
                return (f"stale CRC: {len(same)} frame(s) carry the reference's fields with the CRC word of an earlier "
                        f"payload ({'; '.join(whose[:3])}{'...' if len(whose) > 3 else ''}): not recomputed for "
                        "the new fields; a motor drops them")
            return (f"{len(same)} frame(s) carry the reference's fields but a wrong CRC word (a CRC over the wrong "
                    "span or with other parameters?); a motor drops them")
    reasons = sorted({d.reason or "" for d in discarded})
    first = pieces[0][:8].hex(" ") if pieces else ""
    return (f"bytes the stream reader discarded ({', '.join(reasons)}; the first run starts {first}): not valid "
            "motor frames")


def _earlier_crcs(obs: Observation, ctx: CheckContext, k: int) -> dict[str, str]:
    """CRC word (hex) -> where it was the right one: the frames seen after earlier commands and the
    reference frames of earlier commands."""
    out: dict[str, str] = {}
    for j, want in enumerate(_reference(obs, ctx)[:k]):
        for f in want or []:
            out.setdefault(f[32:], f"command {j}'s ({obs.plan.commands[j].label})")
    for f in obs.frames:
        if f.reason is None and f.after_command is not None and f.after_command < k:
            out.setdefault(f.data[32:], f"a frame sent after command {f.after_command}")
    return out


@observation_check("BRIDGE-004")
def valid_commands_actuate(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    from conformance.checks.codec.bridge import bridge_diagnosis

    checked = 0
    latencies: list[float] = []
    for k, (c, want) in enumerate(zip(obs.plan.commands, _reference(obs, ctx))):
        if want is None:
            continue
        if k in obs.unsent:
            return ObservationVerdict("skipped", f"command {k} ({c.label}) was not sent: {'; '.join(obs.problems)}")
        after = _after(obs, k)
        got = [f.data for f in after if f.reason is None]
        discarded = [f for f in after if f.reason is not None]
        if got != want or discarded:
            if discarded:
                diagnosis = _discard_diagnosis(obs, ctx, k, want, discarded)
            elif not got:
                diagnosis = "the bridge wrote nothing for a valid command"
            else:
                diagnosis = bridge_diagnosis(want, got, ctx.side) or "frames differ from the reference's"
            return ObservationVerdict(
                "failed", f"command {k} ({c.label}): expected the reference's {len(want)} frames under profile "
                f"{ctx.profile.name}, got {len(got)} valid frame(s)" + (" that differ" if got and len(got) == len(want)
                                                                          else "")
                + (f" and {len(discarded)} discarded run(s)" if discarded else ""),
                diagnosis, evidence={"command": k, "label": c.label, "expected": want, "got": got,
                                     "discarded": [{"data": d.data, "reason": d.reason} for d in discarded]})
        lat = _latency(obs, k, after)
        if lat is not None:
            latencies.append(lat)
        checked += 1
    if not checked:
        return ObservationVerdict("skipped", f"no planned command is actuated under profile {ctx.profile.name}")
    m: dict[str, Any] = {"commands": checked}
    if latencies:  # from the command's write to the read that returned its last frame: the harness's lateness beside
        m["max_latency_s"] = max(latencies)
        m.update(harness_lateness(obs, *obs.window))
    return ObservationVerdict("passed", f"{checked} command{'' if checked == 1 else 's'} gave the reference's frames, "
                              "in motor order", measurements=m)


@observation_check("BRIDGE-005")
def invalid_commands_do_not(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    """No valid frame after an invalid command; a status-6 command (A3) may be refused or forwarded
    unchanged (``conformance.checks.status6``)."""
    from conformance.checks import status6
    from conformance.checks.codec.bridge import forwarded_frames

    judged: list[str] = []
    rules: list[str] = []
    discarded_runs = 0
    six: tuple[str, str] | None = None
    for k, (c, (want, rejected)) in enumerate(zip(obs.plan.commands, _judged(obs, ctx))):
        if want is not None or k in obs.unsent:
            continue
        after = _after(obs, k)
        actuating = [f.data for f in after if f.reason is None]
        discarded_runs += sum(f.reason is not None for f in after)
        if status6.uses_status6(c.msg["motor_cmd"]):
            if not actuating:
                six = status6.judge("refuse", ctx.accepts, f"command {k} ({c.label}): refused, no valid frame followed")
            elif actuating == forwarded_frames(c.msg, ctx):
                six = status6.judge("forward", ctx.accepts, f"command {k} ({c.label}): forwarded unchanged, "
                                    f"{len(actuating)} frames carrying its mode bytes")
            else:
                return ObservationVerdict("failed", f"command {k} ({c.label}) uses status 6 and {len(actuating)} valid "
                                          "frame(s) followed that are not the command forwarded unchanged (A3)",
                                          "frames differ from the forwarded status-6 command",
                                          evidence={"command": k, "label": c.label, "frames": actuating,
                                                    "forwarded": forwarded_frames(c.msg, ctx)})
            if six[0] == "failed":
                return ObservationVerdict("failed", six[1], evidence={"command": k, "label": c.label,
                                                                      "frames": actuating})
            continue
        rule = rejected.refusal.rule.value if rejected.refusal is not None else rejected.kind
        if actuating:
            return ObservationVerdict("failed", f"command {k} ({c.label}) is invalid, {broken_rule(rejected)} of "
                                      f"P-BRIDGE-2, but {len(actuating)} valid frame(s) followed it",
                                      "actuation on invalid input",
                                      evidence={"command": k, "label": c.label, "rule": rule, "frames": actuating})
        judged.append(f"{k} ({c.label}: {rule})")
        rules.append(rule)
    if not judged and six is None:
        return ObservationVerdict("skipped", "no invalid command was sent" + (f": {'; '.join(obs.problems)}"
                                                                              if obs.problems else ""))
    seen = (f"no valid frame followed any of the {len(judged)} invalid commands ({', '.join(judged)})"
            + (f"; {discarded_runs} discarded run(s) followed them (not frames a motor accepts)" if discarded_runs
               else ", nor any bytes the frame reader discarded"))
    seen += "".join(f"; command {k} ({c.label}) breaks rule {rule}, which a bridge actuates (A22): BRIDGE-004 judges it"
                    for k, c, rule in _actuated_by_a22(obs, ctx))
    m = {"commands": len(judged), "rules": rules, "discarded_runs": discarded_runs}
    if six is not None:
        return ObservationVerdict(six[0], f"{seen}; {six[1]}", measurements=m)
    return ObservationVerdict("passed", seen, measurements=m)
