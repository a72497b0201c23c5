"""BRIDGE-004/005: HandCmd_ in over DDS, RS485 frames out on the serial line."""

from __future__ import annotations

from conformance.checks.base import CheckContext, observation_check
from conformance.checks.observation import Observation, ObservationVerdict
from conformance.codec.errors import CodecError


def _by_command(obs: Observation) -> dict[int, list[str]]:
    out: dict[int, list[str]] = {}
    for f in obs.frames:
        if f.after_command is not None:
            out.setdefault(f.after_command, []).append(f.data)
    return out


@observation_check("BRIDGE-004")
def valid_commands_actuate(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    from conformance.bridge import cmd_to_frames
    from conformance.idl import hand_cmd_from_json

    got = _by_command(obs)
    checked = 0
    for k, c in enumerate(obs.plan.commands):
        if not c.valid:
            continue
        want = [f.hex() for f in cmd_to_frames(hand_cmd_from_json(c.msg), ctx.profile)]
        frames = got.get(k, [])
        if frames[:len(want)] != want:
            return ObservationVerdict("failed", f"command {k} ({c.label}): expected the reference's {len(want)} "
                                      f"frames, got {len(frames)} differing", evidence={"command": k, "frames": frames})
        checked += 1
    return ObservationVerdict("passed", f"{checked} commands gave the reference frames")


@observation_check("BRIDGE-005")
def invalid_commands_do_not(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    from conformance.codec.frame import decode_frame

    got = _by_command(obs)
    for k, c in enumerate(obs.plan.commands):
        if c.valid:
            continue
        actuating = []
        for data in got.get(k, []):
            try:
                decode_frame(bytes.fromhex(data))
                actuating.append(data)
            except (CodecError, ValueError):
                continue
        if actuating:
            return ObservationVerdict("failed", f"command {k} ({c.label}) is invalid but {len(actuating)} frames "
                                      "followed it", "actuation on invalid input", evidence={"command": k})
    return ObservationVerdict("passed", "no frame after any invalid command")
