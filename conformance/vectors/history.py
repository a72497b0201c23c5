"""tcId stability: hold each vector file against its previous version in git.

The previous version of a file is the newest committed version whose text differs from the file
as it is now: in a working tree with uncommitted changes that is HEAD's version; in a fresh clone
(CI) it is the version before the last commit that changed the file. A file with no differing
version (new file, first commit, shallow clone) has nothing to be held against.

Rules (docs/vectors.md, "Versioning"): an id keeps its key in ``meta/tcids.json``; a published test
keeps its meaning (group parameters, inputs, expected values, flags, result; only ``comment`` may
change) unless the file records a new erratum for that tcId; a published test disappears only with
a ``retired`` erratum; errata are never removed.
"""

from __future__ import annotations

import json
import subprocess
from collections import Counter
from pathlib import Path
from typing import Any

from conformance.vectors.cases import Problem
from conformance.vectors.registry import FILE_NAME, FORMER_NAMES, Registry


def _git(cwd: Path, *args: str) -> str | None:
    try:
        p = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=30, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return p.stdout if p.returncode == 0 else None


def previous_text(directory: Path, name: str, former: tuple[str, ...] = ()) -> str | None:
    """The newest committed text of ``directory/name`` that differs from the current one, or None.

    ``former``: earlier names of the same file (inside ``directory``), searched after ``name``."""
    top = _git(directory, "rev-parse", "--show-toplevel")
    if top is None:
        return None
    root = Path(top.strip()).resolve()
    path = directory / name
    current = path.read_text("utf-8") if path.is_file() else None
    for candidate in (name, *former):
        rel = (directory / candidate).resolve().relative_to(root).as_posix()
        log = _git(root, "log", "--format=%H", "--", rel) or ""
        for commit in log.split():
            text = _git(root, "show", f"{commit}:{rel}")
            if text is not None and text != current:
                return text
    return None


def _by_tcid(doc: dict[str, Any]) -> dict[int, str]:
    """tcId -> the canonical text of what the test means (its group's parameters and its data)."""
    out = {}
    for g in doc.get("testGroups", []):
        params = {k: v for k, v in g.items() if k != "tests"}
        for t in g.get("tests", []):
            meaning = {k: v for k, v in t.items() if k != "comment"}
            out[t["tcId"]] = json.dumps([params, meaning], sort_keys=True)
    return out


def compare_files(name: str, old: dict[str, Any], new: dict[str, Any]) -> list[Problem]:
    """Problems of ``new`` as a successor of ``old`` (the rules in the module docstring)."""
    out = []
    old_errata, new_errata = old.get("errata", []), new.get("errata", [])
    if new_errata[:len(old_errata)] != old_errata:
        out.append(Problem(name, None, "errata were removed or rewritten; they may only be appended"))
    fresh = new_errata[len(old_errata):]
    added = Counter(i for e in fresh for i in e["tcIds"])
    retired = {i for e in fresh if e.get("kind") == "retired" for i in e["tcIds"]}
    before, after = _by_tcid(old), _by_tcid(new)
    for tc_id, meaning in sorted(before.items()):
        if tc_id not in after:
            if tc_id not in retired:
                out.append(Problem(name, tc_id, "test disappeared without a 'retired' erratum"))
        elif after[tc_id] != meaning and not added[tc_id]:
            out.append(Problem(name, tc_id, "meaning changed (parameters, inputs, expected values, flags or "
                                            "result) without a new erratum"))
    return out


def compare_registries(old: Registry, new: Registry) -> list[Problem]:
    """Every key keeps its id; ids are unique per file."""
    out = []
    for file, keys in sorted(old.files.items()):
        now = new.files.get(file, {})
        for key, tc_id in keys.items():
            if now.get(key) != tc_id:
                out.append(Problem(file, tc_id, f"renumbered: key {key!r} had tcId {tc_id}, now {now.get(key)}"))
    for file, keys in sorted(new.files.items()):
        dup = sorted(i for i, n in Counter(keys.values()).items() if n > 1)
        if dup:
            out.append(Problem(file, None, f"tcIds given to more than one key: {dup[:10]}"))
    return out


def check_history(directory: Path, names: list[str]) -> tuple[list[Problem], list[str]]:
    """(problems, notes) of the files ``names`` in ``directory`` and of its registry, against git."""
    problems, notes = [], []
    if _git(directory, "rev-parse", "--show-toplevel") is None:
        return [], [f"{directory} is not in a git work tree: nothing to compare"]
    old_reg_text = previous_text(directory, FILE_NAME, FORMER_NAMES)
    new_reg = Registry.load(directory / FILE_NAME)
    if old_reg_text is None:
        notes.append(f"{FILE_NAME}: no previous version")
    else:
        problems += compare_registries(Registry.from_json(json.loads(old_reg_text)), new_reg)
    for name in names:
        new = json.loads((directory / name).read_text("utf-8"))
        ids = set(new_reg.files.get(name, {}).values())
        missing = sorted(set(_by_tcid(new)) - ids)
        if missing:
            problems.append(Problem(name, None, f"tcIds not in {FILE_NAME}: {missing[:10]}"))
        old_text = previous_text(directory, name)
        if old_text is None:
            notes.append(f"{name}: no previous version")
            continue
        problems += compare_files(name, json.loads(old_text), new)
    return problems, notes
