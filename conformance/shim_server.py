"""The Python shim: serves a handler over stdin/stdout with the shim protocol (docs/iut-protocol.md).

Run as ``python -m conformance.shim_server [--handler MODULE:OBJECT]`` (default: the reference
handler, ``conformance.shim.reference:ReferenceHandler``). OBJECT is a class (instantiated with
no arguments) or an instance with ``handle(op, args) -> dict`` raising IutError for error replies,
exactly as for ``python:`` IUTs.

Behaviour a client may rely on:

- one reply line per request line, in request order, ``id`` copied from the request;
- blank lines are skipped; a line that is not a JSON object or has no usable ``id`` (an integer
  or a string) gets an ``invalid`` error reply with ``id: null``; a missing or non-string ``op``
  gets ``invalid`` with the request's ``id``; an absent ``args`` means ``{}``;
- replies are written once per read batch (everything readable on stdin at that moment), so a
  pipelining client gets many replies per write;
- ``shutdown`` is answered, then the server exits with status 0 without reading further; at end
  of input a last line without its ``\n`` is still answered, then the server exits with 0;
- an exception other than IutError inside the handler is not hidden: the server prints it to
  stderr and exits with status 70, which the harness reports as a crash.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
from typing import Any

from conformance.iut import IutError

DEFAULT_HANDLER = "conformance.shim.reference:ReferenceHandler"
EXIT_HANDLER_CRASHED = 70  # EX_SOFTWARE
_READ = 1 << 16


def _error(req_id: Any, kind: str, message: str) -> dict[str, Any]:
    return {"id": req_id, "ok": False, "error": {"kind": kind, "message": message}}


def answer(handler: Any, line: bytes) -> tuple[dict[str, Any], bool]:
    """The reply object for one request line, and whether the server should stop after it."""
    try:
        req = json.loads(line)
    except ValueError as exc:
        return _error(None, "invalid", f"request is not JSON: {exc}"), False
    except RecursionError:  # nested too deep for the parser: not a request this server can read
        return _error(None, "invalid", "request nests too deeply to be read"), False
    if not isinstance(req, dict):
        return _error(None, "invalid", "request is not a JSON object"), False
    req_id = req.get("id")
    if isinstance(req_id, bool) or not isinstance(req_id, (int, str)):
        return _error(None, "invalid", "request has no usable 'id' (an integer or a string)"), False
    op = req.get("op")
    if not isinstance(op, str):
        return _error(req_id, "invalid", "request has no string 'op'"), False
    try:
        result = handler.handle(op, req.get("args", {}))
    except IutError as exc:
        return _error(req_id, exc.kind, exc.message), False
    return {"id": req_id, "ok": True, "result": result}, op == "shutdown"


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def serve(handler: Any, in_fd: int = 0, out_fd: int = 1) -> int:
    """Serve until end of input or ``shutdown``; the exit status (0, or 70 if the handler crashed)."""
    pending = b""
    dumps = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode
    while True:
        chunk = os.read(in_fd, _READ)
        if chunk:
            lines = (pending + chunk).split(b"\n")
            pending = lines.pop()
        elif pending:
            lines, pending = [pending], b""  # answer a last line that lacks its newline
        else:
            return 0
        out: list[str] = []
        stop = False
        for line in lines:
            if not line.strip():
                continue  # blank lines carry no request
            try:
                reply, stop = answer(handler, line)
                out.append(dumps(reply))
            except Exception:  # noqa: BLE001 (any handler bug is a crash, reported as such)
                # Flush what was answered so the client sees exactly where the crash happened.
                if out:
                    _write_all(out_fd, ("\n".join(out) + "\n").encode())
                traceback.print_exc(file=sys.stderr)
                return EXIT_HANDLER_CRASHED
            if stop:
                break
        if out:
            _write_all(out_fd, ("\n".join(out) + "\n").encode())
        if stop:
            return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m conformance.shim_server", description=__doc__.splitlines()[0])
    parser.add_argument("--handler", default=DEFAULT_HANDLER, help=f"MODULE:OBJECT to serve (default {DEFAULT_HANDLER})")
    args = parser.parse_args(argv)
    from conformance.adapters.inprocess import load_object

    obj = load_object(args.handler)
    handler = obj() if isinstance(obj, type) else obj
    try:
        return serve(handler)
    except BrokenPipeError:
        return 0  # the harness went away; nothing left to answer


if __name__ == "__main__":
    raise SystemExit(main())
