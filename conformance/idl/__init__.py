"""The Dex3-1 DDS types: IDL, cyclonedds-python classes, strict XCDR1 codec, JSON mapping, XTypes
identifiers and the helpers to check them against Cyclone DDS 0.10.2.

Modules: ``types`` (current layout, constructors), ``legacy`` (pre-2025 layout, same names),
``variants`` (deliberately wrong declarations), ``cdr`` (encode/decode, ``CdrError``),
``jsonmap`` (shim JSON mapping, ``JsonMappingError``; the float32 bit casts are
``conformance.codec.f32``), ``compare`` (bitwise equality of messages), ``jsondiff``
(the one JSON differ), ``typeids`` / ``reference_ids`` / ``idlc`` / ``gen_reference_ids`` (type
identifiers), ``type_judge`` (the one judgement of an announced type), ``cyclone_config`` (loopback
Cyclone XML), ``discovery`` (announced types of remote endpoints). Hypothesis strategies for these
types live in ``conformance.strategies``.

Only ``idlc`` and ``discovery`` do I/O (a subprocess, DDS).
"""

from conformance.idl.cdr import (
    CdrError,
    decode_hand_cmd,
    decode_hand_state,
    encode_hand_cmd,
    encode_hand_state,
)
from conformance.idl.jsonmap import (
    JsonMappingError,
    hand_cmd_from_json,
    hand_cmd_to_json,
    hand_state_from_json,
    hand_state_to_json,
)
from conformance.idl.types import (
    HandCmd_,
    HandState_,
    IMUState_,
    MotorCmd_,
    MotorState_,
    PressSensorState_,
    make_hand_cmd,
    make_hand_state,
)

__all__ = [
    "CdrError", "JsonMappingError",
    "HandCmd_", "HandState_", "IMUState_", "MotorCmd_", "MotorState_", "PressSensorState_",
    "make_hand_cmd", "make_hand_state",
    "encode_hand_cmd", "decode_hand_cmd", "encode_hand_state", "decode_hand_state",
    "hand_cmd_to_json", "hand_cmd_from_json", "hand_state_to_json", "hand_state_from_json",
]
