"""``vectors promote``: turn a saved fuzz finding into a golden vector with a new tcId.

:func:`status` says what promoting a finding would do: ``new`` (it becomes a test of a vector
file), ``promoted`` (already done: its tcId), ``covered`` (a test of that file already makes the
very same requests of an IUT: nothing to add) or ``unsupported`` (no vector file has a test type
for it; the reason). :func:`promote` appends the finding's entry to ``meta/promoted.json`` and
regenerates the vector directory the way ``vectors generate`` does (so the registry gives the new
test the next free tcId of its file), then verifies the file against the reference. Promoting a
finding twice changes nothing.

The directory is the user's own: :func:`promote` refuses the harness's built-in vector directory
(and anything inside the installed package), and makes a directory that does not exist yet (or
has no tcId registry) from the built-in one first: every built-in test and the harness's own
promoted findings, with their tcIds. ``run --vectors DIR`` then runs the built-in tests and the
user's promoted ones together.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from conformance.fuzz.findings import Finding
from conformance.vectors import promoted as P
from conformance.vectors.registry import FILE_NAME as REGISTRY
from conformance.vectors.registry import Registry

_SCALE_OPS = ("scale.to_raw", "scale.from_raw")


@dataclass
class Status:
    finding: Finding
    state: str  # new | promoted | covered | unsupported
    file: str | None = None
    group: str | None = None
    tc_id: int | None = None
    reason: str = ""
    written: bool = False  # set by promote() when it added the entry
    profile: Any = None  # the ScalingProfile of a profile-dependent file (bridge), else None

    def where(self) -> str:
        if self.state == "unsupported":
            return self.reason
        if self.tc_id is None:
            return f"{self.file} {self.group} (new test)"
        return f"{self.file} tcId {self.tc_id}"


def entry_for(finding: Finding) -> dict[str, Any]:
    """The ``meta/promoted.json`` entry of a finding: its exact request, a comment, where it came from."""
    case = finding.case
    if case.get("op") == "bridge.wire":  # a bridge program's finding: its single HandCmd_ as the shim request
        from conformance.fuzz.bridge_wire import vector_request

        try:
            op, args = vector_request(case)
        except ValueError as exc:
            raise P.Unsupported(f"bridge program finding: {exc}") from None
        case = {"op": op, "args": args, "tags": [t for c in case["args"]["commands"] for t in c.get("tags", [])]}
    op, args = case.get("op"), case.get("args")
    tags = list(case.get("tags", []))
    if op is None and isinstance(case.get("chunks"), list):  # a stream-reader finding
        op, args = "reader.feed", {"chunks": case["chunks"]}
    if "malformed" in tags:
        raise P.Unsupported(f"{op}: the request is malformed on purpose (wrong argument types); a golden vector "
                            "holds well-formed requests only")
    entry: dict[str, Any] = {"finding": finding.id, "op": op, "args": args}
    comment = f"fuzz finding {finding.id}: {finding.cls} ({finding.signature}) in {finding.iut}"
    if finding.seed is not None:
        comment += f", seed {finding.seed}"
    if op == "bridge.cmd_to_frames":
        frames = ((finding.expected or {}).get("result") or {}).get("frames")
        if isinstance(frames, list):
            entry["expectedFrames"] = frames  # checked against the reference when promoted, never the answer
    if op in _SCALE_OPS and isinstance(args, dict):
        field = P.scale_field(op, args, finding.expected, finding.got)
        entry["field"] = field
        if _nonzero_inputs(op, args) > 1:
            comment += f"; {field} only, the other values zero as in every scaling test"
    entry["comment"] = comment
    source: dict[str, Any] = {"class": finding.cls, "signature": finding.signature, "iut": finding.iut,
                              "target": finding.target, "profile": finding.profile, "seed": finding.seed,
                              "mode": finding.mode, "tags": tags, "detail": finding.detail[:300]}
    if finding.iut_options:
        source["iutOptions"] = finding.iut_options
    entry["source"] = source
    return entry


def _nonzero_inputs(op: str, args: dict[str, Any]) -> int:
    from conformance.codec.layout import RAW_FIELDS
    from conformance.codec.scaling import PHYSICAL_NAMES

    names = [PHYSICAL_NAMES[f] for f in RAW_FIELDS] if op == "scale.to_raw" else list(RAW_FIELDS)
    return sum(1 for n in names if json.dumps(args.get(n, 0)) not in ("0", "0.0"))


def _test_json(test: Any, tc_id: int) -> dict[str, Any]:
    return {"tcId": tc_id, "comment": test.comment, "flags": sorted(test.flags), **test.data, "result": test.result}


def _signature(requests: list[tuple[str, dict[str, Any]]]) -> str:
    return json.dumps(requests, sort_keys=True)


class _Docs:
    """The vector files of a directory, read once."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self._docs: dict[str, dict[str, Any] | None] = {}
        self.registry = Registry.load(directory / REGISTRY)
        self.entries = {e.get("finding"): e for e in P.load(directory)}

    def doc(self, name: str) -> dict[str, Any] | None:
        if name not in self._docs:
            path = self.directory / name
            self._docs[name] = json.loads(path.read_text("utf-8")) if path.is_file() else None
        return self._docs[name]


def status(finding: Finding, directory: Path, docs: _Docs | None = None) -> Status:
    """What promoting ``finding`` into the vector directory ``directory`` would do (nothing is written)."""
    from conformance.vectors.kinds import BY_ALGORITHM, per_profile

    docs = docs or _Docs(directory)
    known = docs.entries.get(finding.id)
    try:
        entry = known or entry_for(finding)
        pv = P.vector_for(entry)
    except P.Unsupported as exc:
        return Status(finding, "unsupported", reason=str(exc))
    if known is not None:
        return Status(finding, "promoted", pv.file, pv.group, docs.registry.files.get(pv.file, {}).get(pv.test.key),
                      profile=pv.profile)
    doc = docs.doc(pv.file)
    if doc is None:
        return Status(finding, "unsupported", reason=f"no vector file {pv.file} in {directory}")
    kind = BY_ALGORITHM[doc["algorithm"]]
    group = next((g for g in doc["testGroups"] if pv.fits(g["type"], g)), None)
    if group is None:
        return Status(finding, "unsupported", reason=f"{pv.file} has no {pv.group} group for {pv.match}")
    tiny = {**doc, "testGroups": [{**group, "tests": [_test_json(pv.test, 0)]}]}
    problems = kind.check(tiny, pv.profile) if per_profile(kind) else kind.check(tiny)
    if problems:
        return Status(finding, "unsupported", reason=f"the reference does not confirm the vector: {problems[0]}")
    mine_cases = kind.iut_cases(tiny)
    if not mine_cases:  # no shim op (stream.json): covered when a test has the same inputs
        inputs = {k: v for k, v in _test_json(pv.test, 0).items() if k not in ("tcId", "comment", "flags")}
        for g in doc["testGroups"]:
            for t in g["tests"]:
                if g["type"] == pv.group and _covers(t, inputs):
                    return Status(finding, "covered", pv.file, pv.group, t["tcId"])
        return Status(finding, "new", pv.file, pv.group)
    mine = _signature(mine_cases[0].requests)
    for case in kind.iut_cases(doc):
        if _signature(case.requests) == mine:
            return Status(finding, "covered", pv.file, pv.group, case.tc_id)
    return Status(finding, "new", pv.file, pv.group)


def _covers(test: dict[str, Any], inputs: dict[str, Any]) -> bool:
    """An existing stream test reads the same stream with every chunking the new one would."""
    if "stream" in inputs:
        return test.get("stream") == inputs["stream"] and all(c in test.get("chunkings", [])
                                                              for c in inputs["chunkings"])
    return all(test.get(k) == v for k, v in inputs.items())


def statuses(findings: list[Finding], directory: Path) -> list[Status]:
    docs = _Docs(directory)
    return [status(f, directory, docs) for f in findings]


def harness_owned(directory: Path) -> str | None:
    """Why ``directory`` is the harness's own and must not be written by a promotion (else None)."""
    import conformance
    from conformance.vectors.location import builtin_vector_dir

    here = directory.resolve()
    if here == builtin_vector_dir().resolve():
        return f"{directory} is the harness's built-in vector directory"
    package = Path(conformance.__file__).resolve().parent
    if here == package or package in here.parents:
        return f"{directory} is inside the installed harness ({package})"
    return None


def source_dir(directory: Path) -> Path:
    """The directory to read statuses from: ``directory`` once it is a vector directory, else the
    built-in one it would be made from."""
    from conformance.vectors.location import builtin_vector_dir

    return directory if (directory / REGISTRY).is_file() else builtin_vector_dir()


def promote(finding: Finding, directory: Path) -> Status:
    """Promote ``finding`` into ``directory``, the user's own vector directory (vector files,
    schema/, meta/), made from the built-in one if it has no tcId registry yet.

    Returns the status after the fact: ``promoted`` with the new (or earlier) tcId, or ``covered``
    / ``unsupported`` with nothing written. ``VectorDirError`` (a usage error) for a directory of the harness's own."""
    from conformance.vectors.generate import generate

    why = harness_owned(directory)
    if why:
        from conformance.vectors.location import VectorDirError

        raise VectorDirError(f"{why}; promote into a vector directory of your own (--vectors DIR, made if needed), "
                         "then run the suite with --vectors DIR")
    source = source_dir(directory)
    before = status(finding, source)
    if before.state != "new":
        if before.state == "covered" and not (directory / REGISTRY).is_file():
            # the user named their own directory: make it (the built-in vectors already cover the finding)
            generate(directory, source, promoted=[*P.load(source)])
        return before
    entry = entry_for(finding)
    pv = P.vector_for(entry)
    if pv.profile is not None and not str(pv.profile.source).startswith("builtin:"):
        # a directory generated for a user's profile (vectors generate --profile): regenerate it that way
        from conformance.vectors.generate import generate_profile

        generate_profile(pv.profile, directory, source, extra=[entry])
    else:
        entries = [*P.load(source), entry]
        generate(directory, source, promoted=entries)
    after = status(finding, directory)
    after.written = True
    after.profile = pv.profile
    if after.tc_id is None:  # pragma: no cover - the generator dropped it: a bug, say so
        from conformance.errors import HarnessBug

        raise HarnessBug(f"finding {finding.id} was written to {P.FILE_NAME} but got no tcId in {after.file}")
    return after

