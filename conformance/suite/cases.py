"""Case tokens: what ``--case`` takes to replay exactly one case.

An enumerated case's token is its id (``id3-status1-timeout0``). Any case, in particular a
shrunk Hypothesis example, can also be given as ``j:`` + base64url(zlib(JSON of the request
args)): shell-safe, no quoting needed, exact.
"""

from __future__ import annotations

import base64
import json
import zlib
from typing import Any

from conformance.errors import UserError

PREFIX = "j:"


class CaseTokenError(UserError):
    """A --case token that cannot be decoded (a usage error)."""


def encode_args(args: dict[str, Any]) -> str:
    raw = json.dumps(args, separators=(",", ":"), sort_keys=True, allow_nan=False).encode()
    return PREFIX + base64.urlsafe_b64encode(zlib.compress(raw, 9)).decode().rstrip("=")


def decode_args(token: str) -> dict[str, Any]:
    if not token.startswith(PREFIX):
        raise CaseTokenError(f"{token!r} is not a {PREFIX} token")
    body = token[len(PREFIX):]
    try:
        raw = zlib.decompress(base64.urlsafe_b64decode(body + "=" * (-len(body) % 4)))
        args = json.loads(raw)
    except (ValueError, zlib.error) as exc:
        raise CaseTokenError(f"cannot decode case token: {exc}") from None
    if not isinstance(args, dict):
        raise CaseTokenError("a case token must hold a JSON object")
    return args
