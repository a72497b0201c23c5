"""Run settings from ``[tool.dex3-conformance]`` in the user's pyproject.toml.

The nearest pyproject.toml from the working directory upward that has a
``[tool.dex3-conformance]`` table is used (others are skipped). Keys (all optional) mirror the
``run`` options: ``iut``, ``iut-options`` (table), ``role`` (list), ``side``, ``profile``,
``accept`` (list), ``k``, ``check`` (list), ``max-examples``, ``seed``, ``report-json``,
``report-junit``, ``report-html``, ``color``, ``vectors``. Relative paths (reports, a profile file,
the program of a ``process:`` IUT or of a ``dds:`` spec's ``launch=``) are taken relative to the
pyproject.toml's folder, so a run from a subdirectory finds them. Command-line options override the file.
"""

from __future__ import annotations

import shlex
import tomllib
from pathlib import Path
from typing import Any

from conformance.errors import UserError

TABLE = "dex3-conformance"
_TYPES: dict[str, type | tuple[type, ...]] = {
    "iut": str, "iut-options": dict, "role": list, "side": str, "profile": str, "accept": list, "k": str,
    "check": list, "max-examples": int, "seed": int, "report-json": str, "report-junit": str,
    "report-html": str, "color": str, "vectors": str,
}
_PATHS = ("report-json", "report-junit", "report-html", "vectors")


def _anchor_command(cmd: str, folder: Path) -> str:
    try:
        words = shlex.split(cmd)
    except ValueError:
        return cmd  # the adapter reports the bad command
    if not words or "/" not in words[0] or Path(words[0]).is_absolute():
        return cmd  # a bare name is looked up on PATH, as on the command line
    return shlex.join([str((folder / words[0]).resolve()), *words[1:]])


def anchor_iut(spec: str, folder: Path) -> str:
    """``spec`` with the relative program path of a ``process:CMD`` or of a ``dds:...,launch=CMD``
    taken relative to ``folder``."""
    if spec.startswith("process:"):
        return "process:" + _anchor_command(spec[len("process:"):], folder)
    if spec.startswith("dds:") and "launch=" in spec:
        head, cmd = spec.split("launch=", 1)
        return head + "launch=" + _anchor_command(cmd, folder)
    return spec


class ConfigError(UserError):
    """The configuration table is wrong (CLI exit code 2)."""


def find_config(start: Path | None = None) -> Path | None:
    """The nearest pyproject.toml at or above ``start`` with a [tool.dex3-conformance] table."""
    here = (start or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        candidate = folder / "pyproject.toml"
        if candidate.is_file():
            try:
                data = tomllib.loads(candidate.read_text("utf-8"))
            except (OSError, tomllib.TOMLDecodeError) as exc:
                raise ConfigError(f"{candidate}: {exc}") from None
            if TABLE in data.get("tool", {}):
                return candidate
    return None


def load_config(start: Path | None = None) -> tuple[dict[str, Any], Path | None]:
    """The validated table (keys as written) and the file it came from, or ({}, None)."""
    path = find_config(start)
    if path is None:
        return {}, None
    table = tomllib.loads(path.read_text("utf-8"))["tool"][TABLE]
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [tool.{TABLE}] must be a table")
    out: dict[str, Any] = {}
    for key, value in table.items():
        want = _TYPES.get(key)
        if want is None:
            raise ConfigError(f"{path}: unknown key {key!r} in [tool.{TABLE}]; known: {', '.join(_TYPES)}")
        if isinstance(value, bool) or not isinstance(value, want):
            raise ConfigError(f"{path}: [tool.{TABLE}] {key} must be a {getattr(want, '__name__', want)}")
        if key == "iut-options" and any(str(k).replace("-", "_") == "allow_hardware" for k in value):
            raise ConfigError(f"{path}: [tool.{TABLE}] iut-options may not set allow_hardware: a file in a repository "
                              "must not be able to aim the harness at a robot; pass --allow-hardware on the command line")
        if key in _PATHS:
            value = str((path.parent / value).resolve())
        if key == "profile" and (value.endswith(".toml") or "/" in value):
            value = str((path.parent / value).resolve())
        if key == "iut":
            value = anchor_iut(value, path.parent)
        out[key] = value
    return out, path
