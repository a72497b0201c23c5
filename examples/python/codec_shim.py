#!/usr/bin/env python3
"""A minimal codec shim (docs/iut-protocol.md), standard library only: a starting point for
wrapping your own codec. It implements hello, shutdown, mode.pack, mode.unpack and crc32; every
other op answers `unsupported`, which the suite reports as skipped (never as passed).

    dex3-conformance run --iut 'process:examples/python/codec_shim.py'       # as a program
    dex3-conformance run --iut 'python:examples.python.codec_shim:Handler'   # in-process

Written from the docs, not from the harness's reference code: replace the bodies of the op
functions with calls into your implementation.
"""

import json
import sys

try:  # in-process (python:...) the harness takes its own IutError as an error reply
    from conformance.iut import IutError as _ErrorBase
except ImportError:  # as a program (process:...), nothing of the harness is needed
    _ErrorBase = Exception


class ShimError(_ErrorBase):
    """An error reply of the given kind (docs/iut-protocol.md section 5)."""

    def __init__(self, kind: str, message: str) -> None:
        Exception.__init__(self, f"{kind}: {message}")
        self.kind, self.message = kind, message


def _int(args: dict, name: str, lo: int, hi: int) -> int:
    if name not in args:
        raise ShimError("invalid", f"missing argument {name!r}")
    v = args[name]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ShimError("invalid", f"{name} must be an integer")
    if isinstance(v, float):
        if not v.is_integer():
            raise ShimError("invalid", f"{name} must be an integer, not {v!r}")
        v = int(v)
    if not lo <= v <= hi:
        raise ShimError("range", f"{name} {v} outside {lo}..{hi}")
    return v


def mode_pack(args: dict) -> dict:
    motor_id, status, timeout = _int(args, "motor_id", 0, 15), _int(args, "status", 0, 7), _int(args, "timeout", 0, 1)
    return {"mode": motor_id | status << 4 | timeout << 7}


def mode_unpack(args: dict) -> dict:
    mode = _int(args, "mode", 0, 255)
    return {"motor_id": mode & 0x0F, "status": (mode >> 4) & 0x07, "timeout": mode >> 7}


def crc32(args: dict) -> dict:
    data = args.get("data")
    if not isinstance(data, str):
        raise ShimError("invalid", "data must be a hex string")
    try:
        raw = bytes.fromhex(data) if len(data) % 2 == 0 and " " not in data else None
    except ValueError:
        raw = None
    if raw is None:
        raise ShimError("invalid", "data is not an even number of hex digits")
    if len(raw) % 4:
        raise ShimError("length", f"{len(raw)} bytes is not a whole number of 32-bit words")
    crc = 0xFFFFFFFF  # Unitree's crc32_core: little-endian words, polynomial 0x04C11DB7, MSB first
    for i in range(0, len(raw), 4):
        word = int.from_bytes(raw[i:i + 4], "little")
        for bit in range(31, -1, -1):
            top = crc >> 31
            crc = (crc << 1) & 0xFFFFFFFF
            if top ^ ((word >> bit) & 1):
                crc ^= 0x04C11DB7
    return {"crc": crc}


OPS = {"mode.pack": mode_pack, "mode.unpack": mode_unpack, "crc32": crc32}


class Handler:
    """The `python:MODULE:OBJECT` form: handle(op, args) returns the result or raises."""

    def handle(self, op: str, args: dict) -> dict:
        if op == "hello":
            return {"name": "example-python-shim", "version": "1", "ops": ["hello", "shutdown", *OPS]}
        if op == "shutdown":
            return {}
        if op not in OPS:
            raise ShimError("unsupported", f"op {op!r} not implemented")
        return OPS[op](args)


def reply(handler: Handler, line: str) -> dict:
    try:
        req = json.loads(line)
    except ValueError:
        return {"id": None, "ok": False, "error": {"kind": "invalid", "message": "request line is not valid JSON"}}
    if not isinstance(req, dict):
        return {"id": None, "ok": False, "error": {"kind": "invalid", "message": "request is not an object"}}
    rid, op, args = req.get("id"), req.get("op"), req.get("args", {})
    if not isinstance(op, str) or not isinstance(args, dict):
        return {"id": rid, "ok": False, "error": {"kind": "invalid", "message": "op must be a string, args an object"}}
    try:
        return {"id": rid, "ok": True, "result": handler.handle(op, args)}
    except ShimError as exc:
        return {"id": rid, "ok": False, "error": {"kind": exc.kind, "message": exc.message}}


def main() -> int:
    handler = Handler()
    for line in sys.stdin:
        if not line.strip(" \t\r\n"):
            continue
        out = reply(handler, line)
        sys.stdout.write(json.dumps(out, separators=(",", ":")) + "\n")
        sys.stdout.flush()
        if out.get("ok") and json.loads(line).get("op") == "shutdown":
            break
    return 0


if __name__ == "__main__":
    sys.exit(main())
