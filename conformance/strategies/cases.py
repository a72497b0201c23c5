"""What the fuzzer sends: one shim request (:class:`Case`) or one byte stream (:class:`StreamCase`).

A case is plain JSON-able data, so a finding can store it exactly and replay it over any
transport. ``tags`` say how it was made (``mutation:bitflip``, ``crc:stale``, ``malformed``...);
the oracle reads two of them: ``malformed`` (wrong argument types: any error reply is right, the
kind is not compared) and ``crc:recomputed`` / ``crc:stale`` (reported as separate classes).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Case:
    """One shim request: ``op`` with ``args`` (JSON-able)."""

    op: str
    args: dict[str, Any]
    tags: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {"op": self.op, "args": self.args, "tags": list(self.tags)}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Case:
        return cls(d["op"], d["args"], tuple(d.get("tags", ())))

    def tag(self, prefix: str) -> str | None:
        """The first tag starting with ``prefix:``, without the prefix (``None`` if absent)."""
        for t in self.tags:
            if t.startswith(prefix + ":"):
                return t[len(prefix) + 1:]
        return None


@dataclass(frozen=True)
class StreamCase:
    """Bytes arriving at a stream reader in ``chunks`` (split as the reads would split them)."""

    chunks: tuple[bytes, ...]
    tags: tuple[str, ...] = field(default=())

    @property
    def data(self) -> bytes:
        return b"".join(self.chunks)

    def to_json(self) -> dict[str, Any]:
        return {"chunks": [c.hex() for c in self.chunks], "tags": list(self.tags)}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> StreamCase:
        return cls(tuple(bytes.fromhex(c) for c in d["chunks"]), tuple(d.get("tags", ())))
