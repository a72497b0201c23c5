"""RIS_Mode: the motor control mode byte (id bits 0-3, status bits 4-6, timeout bit 7).

Every one of the 256 byte values unpacks; packing checks each field against its width and raises
:class:`~conformance.codec.errors.FieldRangeError` naming the field and its range.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from conformance.codec.errors import FieldRangeError
from conformance.codec.layout import BROADCAST_ID, MODE_BITS, STATUS_KNOWN_UNNAMED, STATUS_NAMES

_ID, _STATUS, _TIMEOUT = MODE_BITS["id"], MODE_BITS["status"], MODE_BITS["timeout"]


class Status(enum.IntEnum):
    """The working modes the seed names. 6 is listed by the seed without a name."""

    LOCK = STATUS_NAMES["LOCK"]
    FOC = STATUS_NAMES["FOC"]


class StatusClass(str, enum.Enum):
    NAMED = "named"
    KNOWN_UNNAMED = "known-unnamed"
    UNDEFINED = "undefined"


class Direction(str, enum.Enum):
    """Which way a mode byte travels; it decides what the timeout bit means."""

    MASTER_TO_MOTOR = "master->motor"
    MOTOR_TO_MASTER = "motor->master"


_TIMEOUT_MEANING = {
    (Direction.MASTER_TO_MOTOR, 0): "timeout protection disabled",
    (Direction.MASTER_TO_MOTOR, 1): "timeout protection enabled (1 s)",
    (Direction.MOTOR_TO_MASTER, 0): "no timeout",
    (Direction.MOTOR_TO_MASTER, 1): "timeout protection triggered (send timeout 0 to clear)",
}


def status_class(status: int) -> StatusClass:
    if status in STATUS_NAMES.values():
        return StatusClass.NAMED
    if status in STATUS_KNOWN_UNNAMED:
        return StatusClass.KNOWN_UNNAMED
    return StatusClass.UNDEFINED


def status_name(status: int) -> str:
    """``LOCK``/``FOC`` for named statuses, ``status-6 (unnamed)`` or ``status-N (undefined)``."""
    cls = status_class(status)
    if cls is StatusClass.NAMED:
        return Status(status).name
    return f"status-{status} ({'unnamed' if cls is StatusClass.KNOWN_UNNAMED else 'undefined'})"


def _check(field: str, value: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise FieldRangeError(field, value, 0, hi)
    if not 0 <= value <= hi:
        raise FieldRangeError(field, value, 0, hi)
    return value


@dataclass(frozen=True, slots=True)
class RisMode:
    """The three fields of a mode byte. Construction validates the ranges."""

    motor_id: int
    status: int
    timeout: int

    def __post_init__(self) -> None:
        _check("motor_id", self.motor_id, _ID.max)
        _check("status", self.status, _STATUS.max)
        _check("timeout", self.timeout, _TIMEOUT.max)

    @property
    def byte(self) -> int:
        return (self.motor_id << _ID.lsb) | (self.status << _STATUS.lsb) | (self.timeout << _TIMEOUT.lsb)

    @classmethod
    def from_byte(cls, mode: int) -> RisMode:
        _check("mode", mode, 0xFF)
        if cls is RisMode and _BY_BYTE:
            return _BY_BYTE[mode]  # immutable: one instance per byte (hot in the 1 kHz loops)
        return cls(
            (mode & _ID.mask) >> _ID.lsb,
            (mode & _STATUS.mask) >> _STATUS.lsb,
            (mode & _TIMEOUT.mask) >> _TIMEOUT.lsb,
        )

    @property
    def is_broadcast(self) -> bool:
        return self.motor_id == BROADCAST_ID

    @property
    def status_class(self) -> StatusClass:
        return status_class(self.status)

    def timeout_meaning(self, direction: Direction) -> str:
        return _TIMEOUT_MEANING[(Direction(direction), self.timeout)]

    def describe(self, direction: Direction = Direction.MASTER_TO_MOTOR) -> str:
        target = "broadcast" if self.is_broadcast else f"motor {self.motor_id}"
        return f"0x{self.byte:02x}: {target}, {status_name(self.status)}, {self.timeout_meaning(direction)}"


_BY_BYTE: tuple[RisMode, ...] = ()
_BY_BYTE = tuple(RisMode.from_byte(b) for b in range(0x100))


def pack_mode(motor_id: int, status: int, timeout: int) -> int:
    return RisMode(motor_id, status, timeout).byte


def unpack_mode(mode: int) -> RisMode:
    return RisMode.from_byte(mode)
