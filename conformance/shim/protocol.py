"""The shim protocol's messages (docs/iut-protocol.md), as data: no I/O here.

Shared by the ``python:`` and ``process:`` adapters so that both judge replies the same way.
A request is ``{"id": N, "op": NAME, "args": {...}}``; a reply is ``{"id": N, "ok": true,
"result": {...}}`` or ``{"id": N, "ok": false, "error": {"kind": KIND, "message": TEXT}}``.
"""

from __future__ import annotations

import json
import re
from typing import Any

from conformance.iut import Hello, IutError, IutProtocolError
from conformance.shim.values import f64_json

Request = dict[str, Any]
MAX_DEPTH = 64  # a reply nesting arrays/objects deeper than this is not a shim reply (results nest 5 deep)


def make_request(req_id: int, op: str, args: dict[str, Any] | None) -> Request:
    """The request object for ``op``; ``args`` defaults to ``{}``."""
    return {"id": req_id, "op": op, "args": {} if args is None else args}


def encode_request(req: Request) -> bytes:
    """One request line, newline-terminated, compact separators (the shim reads one per line)."""
    return (json.dumps(req, separators=(",", ":"), allow_nan=False) + "\n").encode()


def decode_reply_line(line: bytes | str, last_request: Request | None) -> dict[str, Any]:
    """Parse one reply line into a JSON object, or raise IutProtocolError naming the fault."""
    try:
        text = line.decode("utf-8") if isinstance(line, bytes) else line
        obj = _DECODE_HUGE(text) if _maybe_huge(text) else _DECODE(text)
    except (ValueError, UnicodeDecodeError) as exc:
        raise IutProtocolError(f"reply is not JSON ({exc}): {_clip(line)!r}", last_request) from None
    except RecursionError:
        raise IutProtocolError(f"reply nests deeper than {MAX_DEPTH} levels: {_clip(line)!r}", last_request) from None
    if not isinstance(obj, dict):
        raise IutProtocolError(f"reply is not a JSON object: {_clip(line)!r}", last_request)
    opens = line.count(b"[") + line.count(b"{") if isinstance(line, bytes) else line.count("[") + line.count("{")
    if opens > MAX_DEPTH and _depth(obj) > MAX_DEPTH:  # counting first keeps the common case free
        raise IutProtocolError(f"reply nests deeper than {MAX_DEPTH} levels: {_clip(line)!r}", last_request)
    return obj


def _not_json(name: str) -> Any:
    raise ValueError(f"{name} is not JSON (write \"nan\", \"inf\" or \"-inf\")")


def _double(text: str) -> Any:
    return f64_json(float(text))  # docs section 4: a number beyond the double range is +-inf


# Python's json reads NaN/Infinity literals (not JSON: refused) and numbers beyond the double range
# as float inf, which no report could write: such a number means +-infinity, kept as "inf"/"-inf".
_DECODE = json.JSONDecoder(parse_constant=_not_json).decode
_DECODE_HUGE = json.JSONDecoder(parse_constant=_not_json, parse_float=_double).decode
# Only such numbers can be beyond the double range: a 3-digit exponent, or 309 digits in a row
# (the second scan only for lines that long; the lookbehind keeps it linear).
_EXPONENT = re.compile(r"[eE]\+?\d{3}")
_DIGITS = re.compile(r"(?<!\d)\d{309}")


def _maybe_huge(text: str) -> bool:
    return _EXPONENT.search(text) is not None or (len(text) > 309 and _DIGITS.search(text) is not None)


def _depth(obj: Any) -> int:
    """How deeply ``obj`` nests arrays and objects (iterative: any depth is safe)."""
    deepest, stack = 0, [(obj, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, (dict, list)):
            deepest = max(deepest, d)
            if deepest > MAX_DEPTH:
                return deepest
            stack.extend((x, d + 1) for x in (v.values() if isinstance(v, dict) else v))
    return deepest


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


# -- where ``unsupported`` is an answer (docs/iut-protocol.md section 5) -------------------------
#: Optional arguments a shim may refuse with ``unsupported`` (it need not implement overrides).
OPTIONAL_OVERRIDES = ("rounding", "saturation")
#: The one profile every shim that lists a ``scale.*`` or ``bridge.*`` op must know.
REQUIRED_PROFILE = "dex3"
#: Every shim must hold DDS sequences of up to this many elements; longer ones may be ``unsupported``.
SEQUENCE_CAPACITY = 64
_SEQUENCES = {"hand_cmd": ("motor_cmd",), "hand_state": ("motor_state", "press_sensor_state")}


def unsupported_allowed(op: str, args: dict[str, Any]) -> str | None:
    """Why ``unsupported`` is an acceptable answer to this request of an op the shim lists in
    ``hello`` (the case is then skipped, with this reason), or None: the protocol defines the
    answer and the shim must give it (``unsupported`` fails the case)."""
    if not isinstance(args, dict):
        return None
    present = [k for k in OPTIONAL_OVERRIDES if k in args]
    if present and (op.startswith("scale.") or op.startswith("bridge.")):
        return f"the optional {' and '.join(present)} override"
    profile = args.get("profile", REQUIRED_PROFILE)
    if profile != REQUIRED_PROFILE and (op.startswith("scale.") or op.startswith("bridge.")):
        return f"profile {profile!r} (only {REQUIRED_PROFILE!r} is required)"
    longest = _longest_sequence(op, args)
    if longest > SEQUENCE_CAPACITY:
        return f"a sequence of {longest} elements (shims must hold {SEQUENCE_CAPACITY})"
    return None


def _longest_sequence(op: str, args: dict[str, Any]) -> int:
    kind, _, verb = op.partition(".")
    if op == "bridge.cmd_to_frames":
        kind, verb = "hand_cmd", "encode"
    if kind not in _SEQUENCES:
        return 0
    msg: Any = args.get(kind)
    if verb == "decode":
        from conformance.idl import hand_cmd_to_json, hand_state_to_json
        from conformance.idl.cdr import decode_hand_cmd, decode_hand_state

        try:  # only a message the reference decodes can be "too long to hold" rather than invalid
            raw = bytes.fromhex(args.get("cdr", ""))
            msg = hand_cmd_to_json(decode_hand_cmd(raw)) if kind == "hand_cmd" else \
                hand_state_to_json(decode_hand_state(raw))
        except (ValueError, TypeError):
            return 0
    if not isinstance(msg, dict):
        return 0
    return max((len(msg[k]) for k in _SEQUENCES[kind] if isinstance(msg.get(k), list)), default=0)


def dodged_unsupported(requests: list[tuple[str, dict[str, Any]]], replies: list[Any]) -> str | None:
    """Why the ``unsupported`` answers among ``replies`` fail (one was to an input the protocol
    defines for an op the shim lists), or None when each was to something a shim may refuse."""
    for (op, args), r in zip(requests, replies, strict=True):
        err = getattr(r, "error", None)
        if isinstance(err, IutError) and err.kind == "unsupported" and unsupported_allowed(op, args) is None:
            return (f"{op} is listed in hello but answered 'unsupported' to an input the protocol defines "
                    f"for it: {err.message}")
    return None
