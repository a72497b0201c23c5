"""Write ``vectors/``: every vector file, its schemas and the tcId registry, byte for byte reproducibly.

Callers may rely on: :func:`render` is a pure function of the code, the declaration data, the
previous registry and the promoted fuzz findings (``meta/promoted.json``, inputs only; see
:mod:`conformance.vectors.promoted`); the same inputs give the same texts. New tests get new ids;
existing keys keep theirs (see :mod:`conformance.vectors.registry`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from conformance.vectors import promoted as P
from conformance.vectors.errata import errata_for
from conformance.vectors.fmt import dumps
from conformance.vectors.kinds import KINDS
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
