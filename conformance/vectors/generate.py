"""Write ``vectors/``: every vector file, its schemas and the tcId registry, byte for byte reproducibly.

Callers may rely on: :func:`render` is a pure function of the code, the declaration data, the
previous registry and the promoted fuzz findings (``meta/promoted.json``, inputs only; see
:mod:`conformance.vectors.promoted`); the same inputs give the same texts. New tests get new ids;
existing keys keep theirs (see :mod:`conformance.vectors.registry`).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from conformance.codec.scaling import ScalingProfile
from conformance.vectors import promoted as P
from conformance.vectors.errata import errata_for
from conformance.vectors.fmt import dumps
from conformance.vectors.kinds import KINDS, PROFILE_KINDS, per_profile
from conformance.vectors.registry import FILE_NAME, Registry
from conformance.vectors.spec import assemble

SCHEMA_DIR = "schema"


def render(previous: Registry, promoted: list[dict[str, Any]] | None = None) -> dict[str, str]:
    """Relative path -> file text for everything ``vectors/`` holds. ``previous`` is not modified.

    ``promoted``: the entries of ``meta/promoted.json``; each becomes one more test of its file."""
    reg = Registry(previous.files)
    entries = list(promoted or [])
    out: dict[str, str] = {}
    specs = []
    for kind in KINDS:
        out[f"{SCHEMA_DIR}/{kind.SCHEMA}"] = dumps(kind.schema())
        specs += kind.build()
    P.merge(specs, entries)
    for spec in specs:
        ids = reg.assign(spec.name, spec.keys())
        out[spec.name] = dumps(assemble(spec, ids, errata_for(spec.name)))
    out[FILE_NAME] = reg.dumps()
    out[P.FILE_NAME] = P.dumps_entries(entries)
    return dict(sorted(out.items()))


def generate(out_dir: Path, previous_dir: Path | None = None,
             promoted: list[dict[str, Any]] | None = None) -> list[Path]:
    """Render with the registry and promoted findings of ``previous_dir`` (default ``out_dir``) and
    write into ``out_dir``. ``promoted`` replaces the promoted findings read from there. Nothing is
    written if rendering fails."""
    source = previous_dir or out_dir
    registry = Registry.load(source / FILE_NAME)
    texts = render(registry, P.load(source) if promoted is None else promoted)
    written = []
    for rel, text in texts.items():
        path = out_dir / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, "utf-8", newline="\n")
        written.append(path)
    return written


def render_profile(profile: ScalingProfile, previous: Registry,
                   promoted: list[dict[str, Any]] | None = None) -> dict[str, str]:
    """Relative path -> text of every profile-dependent vector file for ``profile`` (issue 19), every
    schema, and the registry (``previous`` with ids for the new keys). Promoted findings that belong
    in one of these files are merged; the others are left out (their files are not generated here)."""
    reg = Registry(previous.files)
    out: dict[str, str] = {}
    for kind in KINDS:
        out[f"{SCHEMA_DIR}/{kind.SCHEMA}"] = dumps(kind.schema())
    specs = [spec for kind in PROFILE_KINDS for spec in kind.build_for(profile)]
    names = {s.name for s in specs}
    P.merge(specs, [e for e in promoted or [] if _file_of(e) in names])
    for spec in specs:
        ids = reg.assign(spec.name, spec.keys())
        out[spec.name] = dumps(assemble(spec, ids, errata_for(spec.name)))
    out[FILE_NAME] = reg.dumps()
    return dict(sorted(out.items()))


def _file_of(entry: dict[str, Any]) -> str | None:
    try:
        return P.vector_for(entry).file
    except P.Unsupported:
        return None


def profile_independent(source_dir: Path) -> list[Path]:
    """The vector files of ``source_dir`` whose content does not depend on the profile."""
    from conformance.vectors.kinds import BY_ALGORITHM

    out = []
    for path in sorted(source_dir.glob("*.json")):
        try:
            kind = BY_ALGORITHM.get(json.loads(path.read_text("utf-8")).get("algorithm"))
        except (OSError, ValueError, AttributeError):
            continue
        if kind is not None and not per_profile(kind):
            out.append(path)
    return out


def generate_profile(profile: ScalingProfile, out_dir: Path, source_dir: Path,
                     extra: list[dict[str, Any]] | None = None) -> list[Path]:
    """Vectors for ``profile`` in ``out_dir``: the profile-dependent files generated, the others
    copied byte for byte from ``source_dir`` (the project's vector directory), with one registry and
    one promoted-findings list for the directory.

    tcIds: a key keeps the id ``out_dir``'s registry gave it (a rerun), else the id of
    ``source_dir``'s registry (the shipped profiles' files), else the next free id of its file; so
    a rerun is byte-identical and ``--profile dex3`` reproduces the project's own files.
    ``extra``: promoted-finding entries to add (``vectors promote``). Nothing is written if
    rendering fails."""
    theirs, mine = Registry.load(source_dir / FILE_NAME), Registry.load(out_dir / FILE_NAME)
    files = {f: {**theirs.files.get(f, {}), **m} for f, m in mine.files.items()}
    for f, m in theirs.files.items():
        files.setdefault(f, dict(m))
    entries = P.load(source_dir)
    known = {e.get("finding") for e in entries}
    for e in [*P.load(out_dir), *(extra or [])]:
        if e.get("finding") not in known:
            entries.append(e)
            known.add(e.get("finding"))
    texts = render_profile(profile, Registry(files), entries)
    texts[P.FILE_NAME] = P.dumps_entries(entries)
    copies = profile_independent(source_dir)
    written = []
    for rel, text in texts.items():
        path = out_dir / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, "utf-8", newline="\n")
        written.append(path)
    for src in copies:
        dst = out_dir / src.name
        if dst.resolve() != src.resolve():
            shutil.copyfile(src, dst)
        written.append(dst)
    return sorted(written)
