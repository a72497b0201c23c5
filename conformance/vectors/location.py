"""Where the golden vectors are: the one answer every verb and the suite use.

The vector files have one canonical home in the repository, the top-level ``vectors/`` folder.
The package reaches it as its resource folder ``conformance/golden`` (in a checkout a symbolic
link to ``../vectors``; in a built wheel or sdist the files themselves, copied there by the
build), so a source checkout, an editable install and an installed wheel all find the same files
through :mod:`importlib.resources`, and nothing resolves a path relative to the source tree.

Callers may rely on: :func:`builtin_vector_dir` is a real directory holding the shipped vector
files, their ``schema/`` folder and ``meta/`` registry, or it raises :class:`VectorsMissing` (the
installation is broken: a harness-side problem, never the IUT's); :func:`vector_dir` never falls
back silently: an explicit directory that does not exist is the user's error.
"""

from __future__ import annotations

import hashlib
import json
from importlib import resources
from pathlib import Path
from typing import Any

from conformance.errors import UserError

#: The package's resource folder holding the shipped vectors (a link to ``vectors/`` in a checkout).
RESOURCE = "golden"


class VectorsMissing(RuntimeError):
    """The installed harness has no golden vectors (a broken installation, not a user mistake)."""


class VectorDirError(UserError):
    """An explicitly named vector directory does not exist (the user's mistake: exit 2)."""


def builtin_vector_dir() -> Path:
    """The directory of the golden vectors shipped with this harness."""
    res = resources.files("conformance").joinpath(RESOURCE)
    path = Path(str(res))
    if not path.is_dir() or not (path / "mode.json").is_file():
        raise VectorsMissing(f"this installation of dex3-conformance has no golden vectors ({path} is missing or "
                             "empty): reinstall the package, or give --vectors DIR")
    return path


def vector_dir(explicit: str | Path | None) -> Path:
    """``explicit`` (``--vectors DIR``) when given, else the shipped vectors."""
    if explicit is None or str(explicit) == "":
        return builtin_vector_dir()
    path = Path(explicit)
    if not path.is_dir():
        raise VectorDirError(f"no vector directory {path}")
    return path


def file_versions(directory: Path | None = None) -> list[dict[str, Any]]:
    """Name, algorithm, number of tests and content digest (sha256, first 12 hex digits) of each
    vector file: what ``--version`` prints, so two installations can tell whether they judge by
    the same vectors."""
    from conformance.vectors.verify import vector_files

    folder = directory if directory is not None else builtin_vector_dir()
    out = []
    for path in vector_files(folder):
        data = path.read_bytes()
        try:
            doc = json.loads(data)
        except ValueError:
            doc = {}
        out.append({"file": path.name, "algorithm": doc.get("algorithm", "?"),
                    "tests": doc.get("numberOfTests", "?"), "sha256": hashlib.sha256(data).hexdigest()[:12]})
    return out
