"""The tcId registry (``vectors/meta/tcids.json``): test key -> tcId, per file, append-only.

Callers may rely on: an id once given to a key is never given to another key, even after the
key's test is retired; a new key gets one more than the largest id the file ever used; the
registry's text is deterministic (keys in id order).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from conformance.vectors.fmt import dumps

#: Path inside the vector directory. Kept out of the top level so that ``vectors/*.json`` is
#: exactly the vector files.
FILE_NAME = "meta/tcids.json"
#: Where earlier versions kept it (the history check follows the move).
FORMER_NAMES = ("tcids.json",)
_COMMENT = ("Generated. Maps each test's stable key (its inputs, never its expected output) to its tcId, "
            "per vector file. Append-only: ids of retired tests are not reused. See docs/vectors.md.")


class Registry:
    def __init__(self, files: dict[str, dict[str, int]] | None = None) -> None:
        self.files: dict[str, dict[str, int]] = {f: dict(m) for f, m in (files or {}).items()}

    @classmethod
    def load(cls, path: Path) -> Registry:
        """The registry at ``path``, or an empty one if the file does not exist."""
        if not path.is_file():
            return cls()
        return cls.from_json(json.loads(path.read_text("utf-8")))

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> Registry:
        return cls({f: {k: int(v) for k, v in m.items()} for f, m in doc.get("files", {}).items()})

    def assign(self, file: str, keys: list[str]) -> dict[str, int]:
        """Ids for ``keys`` (in the order given, new keys numbered in that order)."""
        known = self.files.setdefault(file, {})
        next_id = max(known.values(), default=0) + 1
        for k in keys:
            if k not in known:
                known[k] = next_id
                next_id += 1
        return {k: known[k] for k in keys}

    def to_json(self) -> dict[str, Any]:
        return {"comment": _COMMENT, "files": {
            f: dict(sorted(m.items(), key=lambda kv: kv[1])) for f, m in sorted(self.files.items())}}

    def dumps(self) -> str:
        return dumps(self.to_json())
