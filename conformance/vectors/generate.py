"""Write ``vectors/``: every vector file, its schemas and the tcId registry, byte for byte reproducibly.

Callers may rely on: :func:`render` is a pure function of the code, the declaration data and the
previous registry; the same inputs give the same texts. New tests get new ids; existing keys keep
theirs (see :mod:`conformance.vectors.registry`).
"""

from __future__ import annotations

from pathlib import Path

from conformance.vectors.errata import errata_for
from conformance.vectors.fmt import dumps
from conformance.vectors.kinds import KINDS
from conformance.vectors.registry import FILE_NAME, Registry
from conformance.vectors.spec import assemble

SCHEMA_DIR = "schema"


def render(previous: Registry) -> dict[str, str]:
    """Relative path -> file text for everything ``vectors/`` holds. ``previous`` is not modified."""
    reg = Registry(previous.files)
    out: dict[str, str] = {}
    for kind in KINDS:
        out[f"{SCHEMA_DIR}/{kind.SCHEMA}"] = dumps(kind.schema())
        for spec in kind.build():
            ids = reg.assign(spec.name, spec.keys())
            out[spec.name] = dumps(assemble(spec, ids, errata_for(spec.name)))
    out[FILE_NAME] = reg.dumps()
    return dict(sorted(out.items()))


def generate(out_dir: Path, previous_dir: Path | None = None) -> list[Path]:
    """Render with the registry of ``previous_dir`` (default ``out_dir``) and write into ``out_dir``."""
    registry = Registry.load((previous_dir or out_dir) / FILE_NAME)
    written = []
    for rel, text in render(registry).items():
        path = out_dir / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, "utf-8", newline="\n")
        written.append(path)
    return written
