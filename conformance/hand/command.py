"""Command acceptance: whether one HandCmd_ may actuate anything. Pure; the one home of the rule.

The reference bridge (``conformance.bridge``), the simulated hand (``conformance.sim.model``) and
the fuzzer's model of a hand (``conformance.fuzz.hand``) all ask :func:`command_refusal`. A
command is accepted as a whole or not at all (P-BRIDGE-2); the rules, checked in this order over
the whole command (structure before values, docs/iut-protocol.md ``bridge.cmd_to_frames``):

1. exactly ``HAND.motors`` motor commands (``invalid``, rule ``motor-count``);
2. every mode byte's id is its index (``invalid``, ``mode-id``), and its status is LOCK or FOC
   (``invalid``, ``mode-status``; with ``status6="forward"`` a status-6 byte passes too, the other
   reading of A3); both over one motor before the next;
3. q, dq, tau, kp and kd are finite (``nan``, ``non-finite``);
4. with ``negative_gains=NegativeGains.REFUSE``, kp >= 0 and kd >= 0 (``invalid``, ``negative-gain``).

:data:`RULES` lists the rules in that order: what every caller may enumerate (a role's plan sends
one command per rule, ``tests/test_command_rules.py`` holds each plan to the list), and what a
:class:`Refusal` names. Rule 4 is A22 (docs/protocol.md): k_pos and k_spd are signed, so the codec and the reference
bridge encode a negative gain (``ACTUATE``), while a hand refuses it (``REFUSE``, docs/dds.md "The
simulated hand"). Every caller names its choice; there is no default.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

from conformance.codec.mode import RisMode, StatusClass
from conformance.hand.model import HAND

VALUE_FIELDS = ("q", "dq", "tau", "kp", "kd")


class NegativeGains(str, enum.Enum):
    """What a negative kp or kd does to a command (A22)."""

    REFUSE = "refuse"  # the hand: the whole command is refused
    ACTUATE = "actuate"  # the codec and the reference bridge: encoded like any other value


#: The choices the reference implementations make (A22).
BRIDGE_NEGATIVE_GAINS = NegativeGains.ACTUATE
HAND_NEGATIVE_GAINS = NegativeGains.REFUSE


class Rule(str, enum.Enum):
    """One rule of P-BRIDGE-2 (and P-CMD-1/2/3/5 for a hand), by the name golden vectors give it."""

    MOTOR_COUNT = "motor-count"
    MODE_ID = "mode-id"
    MODE_STATUS = "mode-status"
    NON_FINITE = "non-finite"
    NEGATIVE_GAIN = "negative-gain"


#: Every rule, in the order :func:`command_refusal` applies them.
RULES: tuple[Rule, ...] = tuple(Rule)


@dataclass(frozen=True)
class Refusal:
    """Why a command must not actuate: ``kind`` (``invalid`` or ``nan``, the shim protocol's error
    kind), the :class:`Rule` it broke, the first motor that broke it (None for ``motor-count``), the
    field (``mode``, a value field, or None for ``motor-count``) and the message."""

    kind: str
    rule: Rule
    motor: int | None
    field: str | None
    message: str

    def __str__(self) -> str:
        return self.message


def mode_byte(value: Any) -> int:
    """A mode field as an int (a one-byte ``bytes`` value is read as its byte)."""
    return value[0] if isinstance(value, (bytes, bytearray)) else int(value)


def command_refusal(cmd: Any, *, negative_gains: NegativeGains, status6: str = "refuse") -> Refusal | None:
    """Why HandCmd_ ``cmd`` (the reference dataclass, or anything with ``motor_cmd``) must
    actuate nothing, or None if it may. See the module doc for the rules and their order."""
    negative_gains = NegativeGains(negative_gains)
    if status6 not in ("refuse", "forward"):
        raise ValueError(f"status6 must be 'refuse' or 'forward', not {status6!r}")
    motors = getattr(cmd, "motor_cmd", None)
    n = 0 if motors is None else len(motors)
    if motors is None or n != HAND.motors:
        return Refusal("invalid", Rule.MOTOR_COUNT, None, None, f"{n} motor commands, expected {HAND.motors}")
    for i, m in enumerate(motors):
        mode = RisMode.from_byte(mode_byte(m.mode))
        if mode.motor_id != i:
            return Refusal("invalid", Rule.MODE_ID, i, "mode",
                           f"motor_cmd[{i}].mode id is {mode.motor_id}, expected {i} "
                           f"(mode 0x{mode.byte:02x} has id {mode.motor_id})")
        forwarded = status6 == "forward" and mode.status_class is StatusClass.KNOWN_UNNAMED
        if mode.status_class is not StatusClass.NAMED and not forwarded:
            return Refusal("invalid", Rule.MODE_STATUS, i, "mode",
                           f"motor_cmd[{i}].mode 0x{mode.byte:02x} has status {mode.status}, not LOCK or FOC")
    for i, m in enumerate(motors):
        for name in VALUE_FIELDS:
            if not math.isfinite(getattr(m, name)):
                return Refusal("nan", Rule.NON_FINITE, i, name, f"motor_cmd[{i}].{name} is not finite")
    if negative_gains is NegativeGains.REFUSE:
        for i, m in enumerate(motors):
            if m.kp < 0 or m.kd < 0:
                return Refusal("invalid", Rule.NEGATIVE_GAIN, i, "kp" if m.kp < 0 else "kd",
                               f"motor_cmd[{i}] has a negative gain (kp {m.kp!r}, kd {m.kd!r})")
    return None
