"""DELIBERATELY WRONG declarations of the Dex3 types, for negative tests.

Each mirrors one file of ``fixtures/idl/`` and keeps the reference type names, so it looks right
by name and is wrong by layout or type kind:

- ``Uint8MotorCmd_`` / ``Uint8HandCmd_``: ``mode`` as ``types.uint8`` instead of ``types.byte``
  (IDL octet, TK_BYTE). On cyclonedds-python 0.11+ (the harness's) ``types.uint8`` is TK_UINT8
  (0x0d): same bytes on the wire, different type identifiers. (Unitree's own Python SDK writes
  ``types.uint8`` but pins cyclonedds-python 0.10.2, where it is TK_BYTE and matches.) (The IDL twin,
  ``fixtures/idl/unitree_hg_motorcmd_uint8.idl``, does NOT differ under idlc 0.10.2, which
  predates TK_UINT8 and maps IDL uint8 to TK_BYTE.)
- ``SwappedMotorCmd_`` / ``SwappedHandCmd_``: fields q and dq swapped: same size, different
  identifiers, and silent mis-decoding for a peer that matches by name only
  (``fixtures/idl/unitree_hg_motorcmd_swapped.idl``).

Never use these to talk to a real hand.
"""

from dataclasses import dataclass

from cyclonedds.idl import IdlStruct, types
from cyclonedds.idl import annotations as annotate

from conformance.idl.types import TYPENAME_PREFIX


@dataclass
@annotate.final
class Uint8MotorCmd_(IdlStruct, typename=TYPENAME_PREFIX + "MotorCmd_"):
    mode: types.uint8  # WRONG on purpose: must be types.byte
    q: types.float32
    dq: types.float32
    tau: types.float32
    kp: types.float32
    kd: types.float32
    reserve: types.uint32


@dataclass
@annotate.final
class Uint8HandCmd_(IdlStruct, typename=TYPENAME_PREFIX + "HandCmd_"):
    motor_cmd: types.sequence[Uint8MotorCmd_]
    reserve: types.array[types.uint32, 4]


@dataclass
@annotate.final
class SwappedMotorCmd_(IdlStruct, typename=TYPENAME_PREFIX + "MotorCmd_"):
    mode: types.byte
    dq: types.float32  # WRONG on purpose: q and dq swapped
    q: types.float32
    tau: types.float32
    kp: types.float32
    kd: types.float32
    reserve: types.uint32


@dataclass
@annotate.final
class SwappedHandCmd_(IdlStruct, typename=TYPENAME_PREFIX + "HandCmd_"):
    motor_cmd: types.sequence[SwappedMotorCmd_]
    reserve: types.array[types.uint32, 4]


#: The wrong (MotorCmd_, HandCmd_) pairs by name.
VARIANTS: dict[str, tuple[type[IdlStruct], type[IdlStruct]]] = {
    "uint8": (Uint8MotorCmd_, Uint8HandCmd_),
    "swapped": (SwappedMotorCmd_, SwappedHandCmd_),
}
