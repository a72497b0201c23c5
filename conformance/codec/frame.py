"""The 20-byte RS485 motor command frame (the seed's ``MotorCmd_t``).

Layout (``conformance/data/frame.toml``), little endian, packed::

    0-1 head FE EE | 2 mode | 3 res | 4-5 tor_des i16 | 6-7 spd_des i16 | 8-11 pos_des i32
    12-13 k_pos i16 | 14-15 k_spd i16 | 16-19 CRC32 = crc32_core(bytes 0..15 as LE words)

:func:`decode_frame` checks, in this order: length, header, CRC, reserved byte. It returns a
:class:`MotorCmdFrame` or raises a :class:`~conformance.codec.errors.FrameError` subclass; it
raises nothing else, whatever the input.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from conformance.codec.crc import crc32_bytes
from conformance.codec.errors import (
    FieldRangeError,
    FrameCrcError,
    FrameError,
    FrameHeaderError,
    FrameLengthError,
    ReservedByteError,
)
from conformance.codec.layout import CRC_SPAN, FIELD_BY_NAME, FRAME_LENGTH, HEADER, RAW_FIELDS, STRUCT
from conformance.codec.mode import RisMode

_CRC_START, _CRC_END = CRC_SPAN


@dataclass(frozen=True, slots=True)
class MotorCmdFrame:
    """One motor command frame's values. Construction checks every field's raw range."""

    mode: RisMode
    tor_des: int
    spd_des: int
    pos_des: int
    k_pos: int
    k_spd: int
    res: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.mode, RisMode):
            raise FieldRangeError("mode", self.mode, 0, 0xFF)
        for name in (*RAW_FIELDS, "res"):
            value = getattr(self, name)
            lo, hi = FIELD_BY_NAME[name].range  # type: ignore[misc]
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                raise FieldRangeError(name, value, lo, hi)

    @property
    def reserved_nonzero(self) -> bool:
        return self.res != 0

    def raw(self) -> dict[str, int]:
        return {name: getattr(self, name) for name in RAW_FIELDS}

    def to_dict(self) -> dict[str, int]:
        """The shim protocol's field names: motor_id, status, timeout, the raw fields, res."""
        return {"motor_id": self.mode.motor_id, "status": self.mode.status, "timeout": self.mode.timeout,
                **self.raw(), "res": self.res}

    @classmethod
    def from_dict(cls, d: dict[str, int]) -> MotorCmdFrame:
        return cls(RisMode(d["motor_id"], d["status"], d["timeout"]),
                   *(d[name] for name in RAW_FIELDS), res=d.get("res", 0))

    def replace(self, **changes: object) -> MotorCmdFrame:
        return replace(self, **changes)  # type: ignore[arg-type]

    def encode(self) -> bytes:
        return encode_frame(self)


def encode_frame(frame: MotorCmdFrame) -> bytes:
    """The 20 bytes of ``frame``, CRC computed."""
    body = STRUCT.pack(HEADER, frame.mode.byte, frame.res, frame.tor_des, frame.spd_des, frame.pos_des,
                       frame.k_pos, frame.k_spd, 0)
    crc = crc32_bytes(body[_CRC_START:_CRC_END])
    return body[:_CRC_END] + crc.to_bytes(4, "little")


def frame_crc(data: bytes) -> int:
    """The CRC a frame with these first 16 bytes must carry."""
    return crc32_bytes(bytes(data)[_CRC_START:_CRC_END])


def decode_frame(data: bytes | bytearray | memoryview, *, reserved: str = "accept") -> MotorCmdFrame:
    """Decode 20 bytes into a :class:`MotorCmdFrame`.

    ``reserved="accept"`` returns frames whose reserved byte is non-zero (see
    :attr:`MotorCmdFrame.reserved_nonzero`); ``reserved="error"`` raises
    :class:`ReservedByteError` for them.
    """
    try:
        buf = bytes(data)
    except Exception as exc:  # a non-bytes input is still a malformed frame, not a crash
        raise FrameError(f"frame must be bytes, not {type(data).__name__}") from exc
    if reserved not in ("accept", "error"):
        raise FrameError(f"reserved must be 'accept' or 'error', not {reserved!r}")
    if len(buf) != FRAME_LENGTH:
        raise FrameLengthError(len(buf), FRAME_LENGTH)
    head, mode, res, tor, spd, pos, kp, kd, crc = STRUCT.unpack(buf)
    if head != HEADER:
        raise FrameHeaderError(head, HEADER)
    expected = crc32_bytes(buf[_CRC_START:_CRC_END])
    if crc != expected:
        raise FrameCrcError(expected, crc)
    if res and reserved == "error":
        raise ReservedByteError(res)
    return frame_from_fields(head, mode, res, tor, spd, pos, kp, kd)


_MODES = tuple(RisMode.from_byte(b) for b in range(256))  # immutable, so shared


class _FrameSlots:
    """MotorCmdFrame's slot layout without the frozen dataclass's ``__setattr__``: an instance is
    filled by plain attribute stores, then becomes a MotorCmdFrame by ``__class__`` assignment
    (CPython allows it between classes of the same slot layout). That is several times cheaper
    than the constructor's ``object.__setattr__`` per field; the values are the same."""

    __slots__ = MotorCmdFrame.__slots__  # type: ignore[attr-defined]


_new = object.__new__


def frame_from_fields(head: bytes, mode: int, res: int, tor: int, spd: int, pos: int, kp: int, kd: int,
                      crc: int = 0) -> MotorCmdFrame:
    """Build a frame from one ``STRUCT.unpack`` tuple without re-validating it.

    Every value came out of the frame's struct, so each is in range by construction; skipping
    the validating constructor makes the decode hot path several times faster.
    """
    f = _new(_FrameSlots)
    f.mode = _MODES[mode]
    f.tor_des = tor
    f.spd_des = spd
    f.pos_des = pos
    f.k_pos = kp
    f.k_spd = kd
    f.res = res
    f.__class__ = MotorCmdFrame  # type: ignore[assignment]
    return f  # type: ignore[return-value]
