"""Status 6 (docs/protocol.md A3): the one home of how the checks read it. Pure.

The seed lists status 6 as a mode without a name ("0.Lock 1.FOC 6") and its stopMotors comment
says "Set status to 0x06": a status-6 command may be a stop. So a bridge that forwards a status-6
command (its frames carry the mode byte unchanged, as for LOCK/FOC) and one that refuses it are
both *acceptable*, and so is a driver that sends it; ``--accept status6=forward`` or
``--accept status6=refuse`` pins what the user's firmware does, and then the other behaviour
fails (a driver's status-6 commands then pass, or fail, with the firmware's behaviour). Statuses 2-5
and 7 stay undefined and are refused.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from conformance.codec.layout import STATUS_KNOWN_UNNAMED
from conformance.codec.mode import RisMode

READINGS = ("forward", "refuse")
KEY = "status6"
A3 = ("A3: the seed lists status 6 without a name ('0.Lock 1.FOC 6') and its stopMotors comment says 'Set status "
      "to 0x06', so a status-6 command may be a stop")


def pinned(accepts: Iterable[str]) -> str | None:
    """The behaviour ``--accept status6=...`` pins, or None (both acceptable)."""
    for a in accepts:
        key, _, value = a.partition("=")
        if key.strip() == KEY and value.strip() in READINGS:
            return value.strip()
    return None


def uses_status6(motor_cmds: list[dict[str, Any]]) -> bool:
    """True when the only unnamed status in a command (JSON mapping) is a known-unnamed one (6) and
    every mode id equals its index: the command is valid but for A3."""
    modes = [RisMode.from_byte(int(m.get("mode", 0)) & 0xFF) for m in motor_cmds]
    return (any(m.status in STATUS_KNOWN_UNNAMED for m in modes)
            and all(m.motor_id == i and m.status in (0, 1, *STATUS_KNOWN_UNNAMED) for i, m in enumerate(modes)))


def judge(observed: str, accepts: Iterable[str], what: str) -> tuple[str, str]:
    """(verdict, detail) for ``observed`` (``forward`` or ``refuse``) of a status-6 command;
    ``what`` says what was seen, for the message."""
    pin = pinned(accepts)
    if pin is None:
        return "acceptable", f"{what}: acceptable ({A3}; pin it with --accept status6=forward|refuse)"
    if pin == observed:
        return "passed", f"{what}, as --accept status6={pin} declares ({A3})"
    return "failed", f"{what}, but --accept status6={pin} declares the firmware must {pin} it ({A3})"
