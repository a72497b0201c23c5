"""One request for every shim operation, with valid arguments: a smoke round for any IUT.

Used by the adapter tests, the differential test between shims and ``bench/transport.py``.
The values are the op table's examples (those of docs/iut-protocol.md), so every shim must
answer them ``ok``.
"""

from __future__ import annotations

from typing import Any

from conformance.shim.ops import BY_NAME, FRAME, OPS

Request = tuple[str, dict[str, Any]]


def every_op_round() -> list[Request]:
    """(op, args) pairs covering every op but ``shutdown``; each must succeed on a full shim.

    The examples of the op table (conformance.shim.ops), encoders before decoders; the decode
    requests carry CDR made by the reference encoder from the encode requests' messages."""
    first = [(op.name, op.example) for op in OPS if op.example is not None and op.name != "shutdown"]
    return first + [(op.name, {"cdr": _reference_cdr(op.name.split(".")[0])}) for op in OPS if op.example is None]


def _reference_cdr(kind: str) -> str:
    # The decode requests need valid CDR; the reference encoder makes it (and differential
    # tests then check another shim decodes what the reference encodes).
    from conformance.shim.reference import ReferenceHandler

    encode = BY_NAME[f"{kind}.encode"]
    return ReferenceHandler().handle(encode.name, dict(encode.example or {}))["cdr"]


def error_round() -> list[Request]:
    """Requests every shim must refuse, with the error kind the protocol prescribes."""
    return [
        ("frame.decode", {"frame": "00" * 20}),           # header
        ("frame.decode", {"frame": FRAME[:-2] + "00"}),   # crc
        ("frame.decode", {"frame": FRAME[:-2]}),          # length
        ("crc32", {"data": "000000"}),                    # length
        ("no.such.op", {}),                               # unsupported
        ("mode.pack", {"motor_id": 16, "status": 1, "timeout": 0}),  # range
    ]
