"""The I/O-free reference codec of the Dex3-1 RS485 motor command protocol.

Everything here is a pure function of bytes and values: no sockets, files (beyond reading the
project's own declaration data at import), threads or clocks.
"""

from conformance.codec.crc import crc32_bytes, crc32_core
from conformance.codec.errors import (
    CodecError,
    FieldRangeError,
    FrameCrcError,
    FrameError,
    FrameHeaderError,
    FrameLengthError,
    NonFiniteError,
    ReservedByteError,
    ScalingError,
    ScalingRangeError,
)
from conformance.codec.frame import MotorCmdFrame, decode_frame, encode_frame
from conformance.codec.mode import Direction, RisMode, Status, pack_mode, unpack_mode
from conformance.codec.reader import Discarded, FrameEvent, FrameReader
from conformance.codec.scaling import ScalingProfile, load_profile

__all__ = [
    "CodecError", "FieldRangeError", "FrameCrcError", "FrameError", "FrameHeaderError",
    "FrameLengthError", "NonFiniteError", "ReservedByteError", "ScalingError",
    "ScalingRangeError", "crc32_bytes", "crc32_core", "MotorCmdFrame", "decode_frame",
    "encode_frame", "Direction", "RisMode", "Status", "pack_mode", "unpack_mode", "Discarded",
    "FrameEvent", "FrameReader", "ScalingProfile", "load_profile",
]
