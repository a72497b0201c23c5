"""Check vector files: against their JSON Schemas and the reference codec, or against an IUT.

Callers may rely on: every function here reads files but writes nothing; a report's ``ok`` is
False exactly when some test or the file itself failed; IUT runs need only the
:class:`~conformance.iut.AnswersShimOps` interface (``hello``, ``call_many``).
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator
from jsonschema.exceptions import SchemaError

from conformance.codec.scaling import ScalingProfile
from conformance.errors import UserError
from conformance.iut import AnswersShimOps
from conformance.vectors import profile_info
from conformance.vectors.cases import PASSED, SKIPPED, IutCase, Problem, judge_vectors, with_profile_arg
from conformance.vectors.generate import SCHEMA_DIR
from conformance.vectors.kinds import BY_ALGORITHM, per_profile

#: Vectors per call_many batch: bounds what is in flight on a pipe at once.
CHUNK = 256


@dataclass
class FileReport:
    file: str
    algorithm: str = "?"
    tests: int = 0
    failed: int = 0
    skipped: int = 0
    problems: list[Problem] = field(default_factory=list)
    note: str = ""

    @property
    def passed(self) -> int:
        return self.tests - self.failed - self.skipped

    @property
    def ok(self) -> bool:
        return not self.problems


def vector_files(directory: Path) -> list[Path]:
    """The vector files of a directory (every ``*.json`` that names an algorithm), sorted."""
    out = []
    for p in sorted(directory.glob("*.json")):
        try:
            doc = json.loads(p.read_text("utf-8"))
        except (OSError, ValueError):
            out.append(p)  # unreadable: let the verifier report it
            continue
        if isinstance(doc, dict) and "algorithm" in doc:
            out.append(p)
    return out


def _load(path: Path, report: FileReport) -> dict[str, Any] | None:
    try:
        doc = json.loads(path.read_text("utf-8"))
    except (OSError, ValueError) as exc:
        report.problems.append(Problem(path.name, None, f"cannot read: {exc}"))
        return None
    if not isinstance(doc, dict):
        report.problems.append(Problem(path.name, None, "not a JSON object"))
        return None
    report.algorithm = str(doc.get("algorithm", "?"))
    return doc


def _tests(doc: dict[str, Any]) -> list[dict[str, Any]]:
    return [t for g in doc.get("testGroups", []) if isinstance(g, dict) for t in g.get("tests", [])
            if isinstance(t, dict)]


def schema_problems(path: Path, doc: dict[str, Any]) -> list[Problem]:
    """Problems validating ``doc`` against the schema it names (looked up in ``<dir>/schema/``)."""
    name = path.name
    schema_path = path.parent / SCHEMA_DIR / str(doc.get("schema", ""))
    try:
        schema = json.loads(schema_path.read_text("utf-8"))
        Draft202012Validator.check_schema(schema)
    except (OSError, ValueError, SchemaError) as exc:
        return [Problem(name, None, f"schema {schema_path.name}: {exc}")]
    errors = sorted(Draft202012Validator(schema).iter_errors(doc), key=lambda e: list(e.absolute_path))
    return [Problem(name, None, f"schema: at /{'/'.join(map(str, e.absolute_path))}: {e.message[:200]}")
            for e in errors[:20]]


def structure_problems(path: Path, doc: dict[str, Any]) -> list[Problem]:
    """What a schema cannot say: counts, unique tcIds, every flag explained once and used."""
    name, tests = path.name, _tests(doc)
    out = []
    if doc.get("numberOfTests") != len(tests):
        out.append(Problem(name, None, f"numberOfTests is {doc.get('numberOfTests')}, the file holds {len(tests)}"))
    dup = sorted(i for i, n in Counter(t.get("tcId") for t in tests).items() if n > 1)
    if dup:
        out.append(Problem(name, None, f"repeated tcIds {dup[:10]}"))
    used = {f for t in tests for f in t.get("flags", [])}
    notes = set(doc.get("notes", {}))
    if used - notes:
        out.append(Problem(name, None, f"flags without a note: {sorted(used - notes)}"))
    if notes - used:
        out.append(Problem(name, None, f"notes for flags no test uses: {sorted(notes - used)}"))
    kind = BY_ALGORITHM.get(str(doc.get("algorithm")))
    if kind is None:
        out.append(Problem(name, None, f"unknown algorithm {doc.get('algorithm')!r}"))
    elif doc.get("schema") != kind.SCHEMA:
        out.append(Problem(name, None, f"schema is {doc.get('schema')!r}, expected {kind.SCHEMA!r}"))
    return out


def _count(report: FileReport, doc: dict[str, Any]) -> None:
    report.tests = len(_tests(doc))
    report.failed = len({p.tc_id for p in report.problems if p.tc_id is not None})
    if any(p.tc_id is None for p in report.problems):
        report.failed = report.tests


class ProfileRefused(UserError):
    """A profile-dependent vector file was generated for another profile than the one given."""


def refuse_other_profiles(files: list[Path], profile: ScalingProfile) -> None:
    """:class:`ProfileRefused` naming every profile-dependent file among ``files`` that was not
    generated for ``profile`` (by the digest of its TOML); unreadable files are left to the verifier."""
    why = []
    for path in files:
        try:
            doc = json.loads(path.read_text("utf-8"))
        except (OSError, ValueError):
            continue
        kind = BY_ALGORITHM.get(doc.get("algorithm")) if isinstance(doc, dict) else None
        if kind is not None and per_profile(kind):
            reason = profile_info.mismatch(doc, profile, path.name)
            if reason:
                why.append(reason)
    if why:
        raise ProfileRefused("refused: " + "; ".join(why))


def user_profile_files(files: list[Path]) -> list[str]:
    """The profile-dependent files among ``files`` generated for a profile that is not shipped (a
    user's TOML): they can be checked only with ``--profile PATH``."""
    out = []
    for path in files:
        try:
            doc = json.loads(path.read_text("utf-8"))
        except (OSError, ValueError):
            continue
        kind = BY_ALGORITHM.get(doc.get("algorithm")) if isinstance(doc, dict) else None
        block = doc.get(profile_info.KEY) if kind is not None and per_profile(kind) else None
        if isinstance(block, dict) and not str(block.get("source", "")).startswith("builtin:"):
            out.append(f"{path.name} (profile {block.get('name')!r}, {block.get('source')})")
    return out


def verify_reference(path: Path, profile: ScalingProfile | None = None) -> FileReport:
    """Schema, structure, then every test recomputed with the reference codec (``profile``: the one
    a profile-dependent file must have been generated for; default the shipped profile it names)."""
    report = FileReport(path.name)
    doc = _load(path, report)
    if doc is None:
        return report
    report.problems += schema_problems(path, doc)
    report.problems += structure_problems(path, doc)
    if not report.problems:
        kind = BY_ALGORITHM[doc["algorithm"]]
        try:
            report.problems += kind.check(doc, profile) if per_profile(kind) else kind.check(doc)
        except Exception as exc:  # noqa: BLE001 - a malformed file must give a report, not a traceback
            report.problems.append(Problem(path.name, None, f"check failed: {type(exc).__name__}: {exc}"))
    _count(report, doc)
    return report


def verify_iut(path: Path, iut: AnswersShimOps, ops: frozenset[str] | None = None, profile: ScalingProfile | None = None,
               profile_arg: str | None = None) -> FileReport:
    """Run every test of a (schema-valid) file against ``iut``. ``ops``: the IUT's announced ops.
    ``profile``: a profile-dependent file must have been generated for it (else a file-level
    problem); ``profile_arg``: what the requests name as ``profile`` (the ``--profile`` text, as the
    suite sends it), instead of the profile name the file holds. The vectors are judged by the
    loop the suite's VEC checks use (:func:`~conformance.vectors.cases.judge_vectors`): a reply
    that is a transport failure (crash, hang, garbage) fails its vector with that failure's verdict."""
    report = FileReport(path.name)
    doc = _load(path, report)
    if doc is None:
        return report
    kind = BY_ALGORITHM.get(report.algorithm)
    if kind is None:
        report.problems.append(Problem(path.name, None, f"unknown algorithm {report.algorithm!r}"))
        return report
    if per_profile(kind) and profile is not None:
        reason = profile_info.mismatch(doc, profile, path.name)
        if reason:
            report.problems.append(Problem(path.name, None, reason))
            report.tests = report.failed = len(_tests(doc))
            return report
    cases: list[IutCase] = kind.iut_cases(doc)
    if profile_arg is not None and per_profile(kind):
        cases = with_profile_arg(cases, profile_arg)
    report.tests = len(cases)
    if not cases:
        report.tests = report.skipped = len(_tests(doc))
        report.note = "n/a: no shim operation"
        return report
    runnable = [c for c in cases if ops is None or all(op in ops for op, _ in c.requests)]
    report.skipped = len(cases) - len(runnable)
    for j in judge_vectors(iut, runnable, CHUNK):
        if j.status == SKIPPED:
            report.skipped += 1
        elif j.status != PASSED:  # a mismatch, a dodged 'unsupported' or a broken reply
            report.failed += 1
            report.problems.append(Problem(path.name, j.case.tc_id, j.detail))
    if report.skipped:
        report.note = f"{report.skipped} skipped (op not listed, or 'unsupported' where a shim may refuse)"
    return report


def verify_reader(path: Path, factory: Any) -> FileReport:
    """Run a stream-vector file against a stream reader class (``factory()`` makes a fresh reader);
    any other file is ``n/a``."""
    report = FileReport(path.name)
    doc = _load(path, report)
    if doc is None:
        return report
    kind = BY_ALGORITHM.get(report.algorithm)
    report.tests = len(_tests(doc))
    if kind is None or not hasattr(kind, "reader_problems"):
        report.skipped = report.tests
        report.note = "n/a: not a stream file"
        return report
    report.problems += kind.reader_problems(doc, factory)
    report.failed = len({p.tc_id for p in report.problems})
    return report


def format_table(reports: list[FileReport], max_problems: int = 5) -> str:
    """A fixed-width pass/fail table, then up to ``max_problems`` problems per failing file."""
    w = max([len(r.file) for r in reports] + [4])
    lines = [f"{'file':<{w}}  {'algorithm':<22} {'tests':>6} {'passed':>6} {'failed':>6}  result",
             f"{'-' * w}  {'-' * 22} {'-' * 6} {'-' * 6} {'-' * 6}  ------"]
    for r in reports:
        verdict = "PASS" if r.ok else "FAIL"
        note = r.note
        if r.ok and note.startswith("n/a: "):
            verdict, note = "n/a", note[5:]
        extra = f"  ({note})" if note else ""
        lines.append(f"{r.file:<{w}}  {r.algorithm:<22} {r.tests:>6} {r.passed:>6} {r.failed:>6}  {verdict}{extra}")
    for r in reports:
        for p in r.problems[:max_problems]:
            lines.append(f"  {p}")
        if len(r.problems) > max_problems:
            lines.append(f"  {r.file}: ... and {len(r.problems) - max_problems} more")
    return "\n".join(lines)
