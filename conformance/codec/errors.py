"""Typed errors of the codec.

Every error has a ``kind``: the short name the shim protocol (docs/iut-protocol.md) uses for it,
so an implementation under test and the reference can be compared on the kind alone.
All derive from :class:`CodecError`, itself a :class:`ValueError`.
"""

from __future__ import annotations


class CodecError(ValueError):
    kind = "invalid"


class FieldRangeError(CodecError):
    """A value given to an encoder lies outside its field's range."""

    kind = "range"

    def __init__(self, field: str, value: object, lo: int | float, hi: int | float) -> None:
        self.field, self.value, self.lo, self.hi = field, value, lo, hi
        super().__init__(f"{field}={value!r} is outside {lo}..{hi}")


class FrameError(CodecError):
    """A byte string is not a valid motor command frame."""


class FrameLengthError(FrameError):
    kind = "length"

    def __init__(self, found: int, expected: int = 20) -> None:
        self.found, self.expected = found, expected
        super().__init__(f"frame is {found} bytes, expected {expected}")


class FrameHeaderError(FrameError):
    kind = "header"

    def __init__(self, found: bytes, expected: bytes = b"\xfe\xee") -> None:
        self.found, self.expected = bytes(found), bytes(expected)
        super().__init__(f"frame header is {self.found.hex()}, expected {self.expected.hex()}")


class FrameCrcError(FrameError):
    kind = "crc"

    def __init__(self, expected: int, found: int) -> None:
        self.expected, self.found = expected, found
        super().__init__(f"CRC32 mismatch: computed 0x{expected:08x}, frame carries 0x{found:08x}")


class ReservedByteError(FrameError):
    """The reserved byte is non-zero (raised only when the caller asks for strictness)."""

    kind = "reserved"

    def __init__(self, found: int) -> None:
        self.found = found
        super().__init__(f"reserved byte is 0x{found:02x}, expected 0x00")


class ScalingError(CodecError):
    """A physical value cannot be turned into a raw count."""


class NonFiniteError(ScalingError):
    kind = "nan"

    def __init__(self, field: str, value: float, profile: str) -> None:
        self.field, self.value, self.profile = field, value, profile
        super().__init__(f"{field}={value!r} is not finite; profile {profile!r} has no raw value for it")


class ScalingRangeError(ScalingError):
    kind = "range"

    def __init__(self, field: str, value: float, raw: int, lo: int, hi: int, profile: str) -> None:
        self.field, self.value, self.raw, self.lo, self.hi, self.profile = field, value, raw, lo, hi, profile
        super().__init__(
            f"{field}={value!r} rounds to {raw} counts, outside {lo}..{hi} (profile {profile!r}, strict)"
        )
