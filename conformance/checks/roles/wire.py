"""BRIDGE-004/005: HandCmd_ in over DDS, RS485 frames out on the serial line.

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
from conformance.checks.observation import Observation, ObservationVerdict, WireFrame


def _reference(obs: Observation, ctx: CheckContext) -> list[list[str] | None]:
    """Per planned command: the reference's frames (hex) under the profile, or None if rejected."""
    from conformance.bridge import BridgeRejected, cmd_to_frames
    from conformance.idl import hand_cmd_from_json

    out: list[list[str] | None] = []
    for c in obs.plan.commands:
        try:
            out.append([f.hex() for f in cmd_to_frames(hand_cmd_from_json(c.msg), ctx.profile)])
        except BridgeRejected:
            out.append(None)
    return out


def _after(obs: Observation, k: int) -> list[WireFrame]:
    return [f for f in obs.frames if f.after_command == k]


def _latency(obs: Observation, k: int, frames: list[WireFrame]) -> float | None:
    """Seconds from sending command ``k`` to its last frame (the harness's samples are in send order)."""
    sent = [s.t for s in obs.sent()]
    order = [i for i in range(len(obs.plan.commands)) if i not in obs.unsent]
    if not frames or k not in order or order.index(k) >= len(sent):
        return None
    return round(max(f.t for f in frames) - sent[order.index(k)], 6)


def _crc_diagnosis(want: list[str], discarded: list[WireFrame]) -> str:
    raw = bytes.fromhex("".join(d.data for d in discarded if d.reason == "crc"))
    chunks = [raw[i:i + 20].hex() for i in range(0, len(raw) - len(raw) % 20, 20)]
    same_fields = [c for c in chunks if any(c[:32] == w[:32] for w in want)]
    if chunks and len(same_fields) == len(chunks):
        return (f"{len(chunks)} frame(s) carry the reference's fields but a wrong CRC word (stale: not "
                "recomputed for the new fields?); a motor drops them")
    reasons = sorted({d.reason or "" for d in discarded})
    return f"frames the stream reader discarded ({', '.join(reasons)}): not valid motor frames"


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
                diagnosis = _crc_diagnosis(want, discarded)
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
    if latencies:
        m["max_latency_s"] = max(latencies)
    return ObservationVerdict("passed", f"{checked} command{'' if checked == 1 else 's'} gave the reference's frames, "
                              "in motor order", measurements=m)


@observation_check("BRIDGE-005")
def invalid_commands_do_not(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    judged = 0
    for k, (c, want) in enumerate(zip(obs.plan.commands, _reference(obs, ctx))):
        if want is not None or k in obs.unsent:
            continue
        actuating = [f.data for f in _after(obs, k) if f.reason is None]
        if actuating:
            return ObservationVerdict("failed", f"command {k} ({c.label}) is invalid but {len(actuating)} valid "
                                      "frame(s) followed it", "actuation on invalid input",
                                      evidence={"command": k, "label": c.label, "frames": actuating})
        judged += 1
    if not judged:
        return ObservationVerdict("skipped", "no invalid command was sent" + (f": {'; '.join(obs.problems)}"
                                                                              if obs.problems else ""))
    return ObservationVerdict("passed", f"no frame after any of {judged} invalid commands",
                              measurements={"commands": judged})
