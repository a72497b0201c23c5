"""Findings: one JSON file per finding in a findings directory, replayable from what it holds.

The directory is ``--findings DIR``, else ``$DEX3_FINDINGS``, else ``.dex3-findings/`` in the
working directory. A finding holds the IUT spec and options, the target, the profile, the
campaign seed, the finding class and signature, the exact case (request or byte chunks), what
the reference said and what the IUT said. Its id is a hash of the signature, the case and the IUT
(spec and options), so the same bug on the same input is saved once per IUT however often it is
found, and a finding on one IUT never overwrites (or replays as) the same finding on another.
"""

from __future__ import annotations

import hashlib
import json
import os
import shlex
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

DEFAULT_DIR = ".dex3-findings"
ENV_DIR = "DEX3_FINDINGS"


def findings_dir(explicit: str | os.PathLike[str] | None = None) -> Path:
    return Path(explicit or os.environ.get(ENV_DIR) or DEFAULT_DIR)


@dataclass
class Finding:
    cls: str
    signature: str
    detail: str
    target: str
    iut: str
    case: dict[str, Any]
    expected: dict[str, Any]
    got: dict[str, Any]
    profile: str = "dex3"
    iut_options: dict[str, Any] = field(default_factory=dict)
    seed: int | None = None
    mode: str = "ci"
    accepts: list[str] = field(default_factory=list)  # the campaign's declared --accept variants
    shrunk: bool = True
    created: float = field(default_factory=time.time)
    id: str = ""

    def __post_init__(self) -> None:
        if not self.id:
            blob = json.dumps([self.signature, self.target, self.case, self.iut, self.iut_options],
                              sort_keys=True).encode()
            self.id = hashlib.sha256(blob).hexdigest()[:12]

    def replay_command(self, root: Path | None = None) -> str:
        cmd = f"dex3-conformance fuzz replay {self.id}"
        if root is not None and Path(root) != Path(DEFAULT_DIR):
            cmd = f"dex3-conformance fuzz --findings {shlex.quote(str(root))} replay {self.id}"
        return cmd

    def summary(self) -> str:
        """One line: class, signature and the case in short."""
        args = self.case.get("args", self.case.get("chunks"))
        if self.case.get("op") == "bridge.wire" and isinstance(args, dict):  # a bridge program: its size, its last command
            cmds = args.get("commands") or [{}]
            args = {"commands": len(args.get("commands") or []), "last": cmds[-1].get("args", cmds[-1])}
        text = json.dumps(args, sort_keys=True)
        return f"[{self.cls}] {self.signature}: {text[:160]}{'...' if len(text) > 160 else ''}"

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Finding:
        return cls(**d)


class FindingStore:
    """The findings directory. Saving is atomic (write then rename)."""

    def __init__(self, root: str | os.PathLike[str] | None = None) -> None:
        self.root = findings_dir(root)

    def path(self, finding_id: str) -> Path:
        return self.root / f"{finding_id}.json"

    def save(self, finding: Finding) -> Path:
        self.root.mkdir(parents=True, exist_ok=True)
        p = self.path(finding.id)
        tmp = p.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(json.dumps(finding.to_json(), indent=2, sort_keys=True) + "\n", "utf-8")
        tmp.replace(p)
        return p

    def load(self, finding_id: str) -> Finding:
        """The finding with this id (a unique prefix is enough); KeyError if none or ambiguous."""
        matches = sorted(self.root.glob(f"{finding_id}*.json")) if self.root.is_dir() else []
        if len(matches) != 1:
            raise KeyError(f"{'no' if not matches else 'more than one'} finding {finding_id!r} in {self.root}")
        return Finding.from_json(json.loads(matches[0].read_text("utf-8")))

    def all(self) -> list[Finding]:
        if not self.root.is_dir():
            return []
        return [Finding.from_json(json.loads(p.read_text("utf-8"))) for p in sorted(self.root.glob("*.json"))]
