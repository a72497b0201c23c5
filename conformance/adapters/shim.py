"""The shim protocol's messages (docs/iut-protocol.md), as data: no I/O here.

Shared by the ``python:`` and ``process:`` adapters so that both judge replies the same way.
A request is ``{"id": N, "op": NAME, "args": {...}}``; a reply is ``{"id": N, "ok": true,
"result": {...}}`` or ``{"id": N, "ok": false, "error": {"kind": KIND, "message": TEXT}}``.
"""

from __future__ import annotations

import json
from typing import Any

from conformance.adapters.base import Hello, IutError, IutProtocolError

Request = dict[str, Any]


def make_request(req_id: int, op: str, args: dict[str, Any] | None) -> Request:
    """The request object for ``op``; ``args`` defaults to ``{}``."""
    return {"id": req_id, "op": op, "args": {} if args is None else args}


def encode_request(req: Request) -> bytes:
    """One request line, newline-terminated, compact separators (the shim reads one per line)."""
    return (json.dumps(req, separators=(",", ":"), allow_nan=False) + "\n").encode()


def decode_reply_line(line: bytes | str, last_request: Request | None) -> dict[str, Any]:
    """Parse one reply line into a JSON object, or raise IutProtocolError naming the fault."""
    try:
        obj = json.loads(line)
    except (ValueError, UnicodeDecodeError) as exc:
        raise IutProtocolError(f"reply is not JSON ({exc}): {_clip(line)!r}", last_request) from None
    if not isinstance(obj, dict):
        raise IutProtocolError(f"reply is not a JSON object: {_clip(line)!r}", last_request)
    return obj


def reply_outcome(obj: dict[str, Any], expected_id: int | None, last_request: Request | None) -> dict[str, Any] | IutError:
    """The result dict of a well-formed ok reply, or the IutError of a well-formed error reply.

    Raises IutProtocolError for a wrong ``id`` (when ``expected_id`` is given), a missing or
    non-boolean ``ok``, a missing/non-object ``result``, or a malformed ``error``."""
    if expected_id is not None:
        rid = obj.get("id")
        if isinstance(rid, bool) or rid != expected_id:
            raise IutProtocolError(f"reply id {rid!r} where {expected_id} was expected", last_request)
    ok = obj.get("ok")
    if ("result" in obj) == ("error" in obj):
        raise IutProtocolError(f"reply must hold exactly one of 'result' and 'error': {_clip(obj)!r}", last_request)
    if ok is True:
        result = obj.get("result")
        if not isinstance(result, dict):
            raise IutProtocolError(f"ok reply without an object 'result': {_clip(obj)!r}", last_request)
        return result
    if ok is False:
        err = obj.get("error")
        if not isinstance(err, dict) or not isinstance(err.get("kind"), str) or not err["kind"]:
            raise IutProtocolError(f"error reply without error.kind: {_clip(obj)!r}", last_request)
        message = err.get("message", "")
        if not isinstance(message, str):
            raise IutProtocolError(f"error.message is not a string: {_clip(obj)!r}", last_request)
        return IutError(err["kind"], message)
    raise IutProtocolError(f"reply without a boolean 'ok': {_clip(obj)!r}", last_request)


def hello_from_result(result: dict[str, Any], last_request: Request | None) -> Hello:
    """The :class:`Hello` a ``hello`` result describes, or IutProtocolError if it is malformed."""
    name, version, ops = result.get("name"), result.get("version"), result.get("ops")
    if not isinstance(name, str) or not isinstance(version, str):
        raise IutProtocolError(f"hello result needs string 'name' and 'version': {_clip(result)!r}", last_request)
    if not isinstance(ops, list) or not all(isinstance(o, str) for o in ops):
        raise IutProtocolError(f"hello result needs 'ops', a list of strings: {_clip(result)!r}", last_request)
    return Hello(name, version, frozenset(ops))


def _clip(value: Any, limit: int = 200) -> str:
    text = value if isinstance(value, str) else value.decode(errors="replace") if isinstance(value, bytes) else repr(value)
    return text if len(text) <= limit else text[:limit] + "..."
