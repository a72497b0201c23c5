"""What a generator produces for one vector file, before tcIds are given out.

A generator builds a :class:`FileSpec`: header, notes (one per flag), groups of tests that share
parameters. Each :class:`TestSpec` carries a ``key``: a stable text naming the case by its inputs
(never by its expected output), which the tcId registry maps to the test's permanent ``tcId``.
:func:`assemble` turns a FileSpec, ids and errata into the JSON document written to disk.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

RESULTS = ("valid", "invalid", "acceptable")


@dataclass(frozen=True)
class Note:
    """The one explanation of a flag: the kind of bug it catches and what it means."""

    bug_type: str
    description: str
    effect: str = ""

    def to_json(self) -> dict[str, str]:
        d = {"bugType": self.bug_type, "description": self.description}
        if self.effect:
            d["effect"] = self.effect
        return d


@dataclass
class TestSpec:
    key: str
    comment: str
    result: str
    data: dict[str, Any]
    flags: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.result not in RESULTS:
            raise ValueError(f"{self.key}: result {self.result!r} is not one of {RESULTS}")


@dataclass
class GroupSpec:
    type: str
    params: dict[str, Any]
    tests: list[TestSpec]


@dataclass
class FileSpec:
    name: str  # file name inside vectors/, e.g. "mode.json"
    algorithm: str
    schema: str  # file name inside vectors/schema/
    header: list[str]
    notes: dict[str, Note]
    groups: list[GroupSpec]
    #: The ``profile`` block of a profile-dependent file (conformance.vectors.profile_info), else None.
    profile: dict[str, str] | None = None

    def keys(self) -> list[str]:
        return [t.key for g in self.groups for t in g.tests]


def assemble(spec: FileSpec, ids: dict[str, int], errata: list[dict[str, Any]]) -> dict[str, Any]:
    """The JSON document of ``spec``; tests sorted by tcId inside each group.

    Raises ``ValueError`` if a key repeats, a key has no id, a flag has no note or a note is
    never used: a vector file explains every flag it uses, once, and nothing else."""
    keys = spec.keys()
    if len(set(keys)) != len(keys):
        dup = sorted({k for k in keys if keys.count(k) > 1})
        raise ValueError(f"{spec.name}: duplicate test keys {dup[:5]}")
    used = {f for g in spec.groups for t in g.tests for f in t.flags}
    if used - set(spec.notes):
        raise ValueError(f"{spec.name}: flags without a note: {sorted(used - set(spec.notes))}")
    if set(spec.notes) - used:
        raise ValueError(f"{spec.name}: notes for unused flags: {sorted(set(spec.notes) - used)}")
    groups = []
    for g in spec.groups:
        tests = sorted(g.tests, key=lambda t: ids[t.key])
        groups.append({"type": g.type, **g.params, "tests": [
            {"tcId": ids[t.key], "comment": t.comment, "flags": sorted(t.flags), **t.data, "result": t.result}
            for t in tests]})
    doc: dict[str, Any] = {
        "algorithm": spec.algorithm,
        "schema": spec.schema,
        "numberOfTests": len(keys),
        "header": spec.header,
    }
    if spec.profile is not None:
        doc["profile"] = dict(spec.profile)
    doc.update({
        "notes": {name: spec.notes[name].to_json() for name in sorted(spec.notes)},
        "errata": errata,
        "testGroups": groups,
    })
    return doc
