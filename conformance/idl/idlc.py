"""Run Cyclone DDS's ``idlc`` (C backend) on an IDL file in a temporary directory.

This module does I/O (a subprocess and a temp dir); the parsing is in
``conformance.idl.reference_ids``. On Debian bookworm ``apt-get install cyclonedds-tools``
provides ``idlc`` 0.10.2, the version the robot's unitree_sdk2 was generated with.

Callers may rely on: ``IdlcError`` (a ``RuntimeError``) for a missing or failing idlc, with a
message saying what to install or what idlc printed; every subprocess call has a timeout.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from conformance.idl.reference_ids import reference_ids_from_idlc_source
from conformance.idl.typeids import TypeIds

#: The version Unitree's SDK (and the robot) use; the reference identifiers come from it.
EXPECTED_IDLC_VERSION = "0.10.2"
IDLC_ENV = "DEX3_IDLC"  # optional override of the idlc executable
_TIMEOUT_S = 60.0


class IdlcError(RuntimeError):
    """idlc is missing, has the wrong version, or failed."""


def find_idlc() -> str:
    """Path of idlc (``$DEX3_IDLC`` or ``idlc`` on PATH); ``IdlcError`` if there is none."""
    exe = os.environ.get(IDLC_ENV) or shutil.which("idlc")
    if not exe:
        raise IdlcError("idlc not found: install Cyclone DDS 0.10.2's IDL compiler "
                        "(Debian bookworm: `apt-get install -y cyclonedds-tools cyclonedds-dev`) "
                        f"or point ${IDLC_ENV} at it")
    return exe


def idlc_version(idlc: str | None = None) -> str:
    """The version idlc reports (``idlc -v``), e.g. ``"0.10.2"``."""
    exe = idlc or find_idlc()
    try:
        p = subprocess.run([exe, "-v"], capture_output=True, text=True, timeout=_TIMEOUT_S)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise IdlcError(f"cannot run {exe} -v: {e}") from None
    m = re.search(r"\b(\d+\.\d+\.\d+)\b", p.stdout + p.stderr)
    if not m:
        raise IdlcError(f"cannot read a version from `{exe} -v`: {p.stdout!r} {p.stderr!r}")
    return m.group(1)


def run_idlc(idl_file: str | os.PathLike[str], idlc: str | None = None) -> str:
    """Compile ``idl_file`` with ``idlc -l c`` in a fresh temp dir; return the generated .c text."""
    exe = idlc or find_idlc()
    src = Path(idl_file).resolve()
    if not src.is_file():
        raise IdlcError(f"IDL file not found: {src}")
    with tempfile.TemporaryDirectory(prefix="dex3-idlc-") as out:
        try:
            p = subprocess.run([exe, "-l", "c", "-o", out, str(src)], capture_output=True, text=True,
                               timeout=_TIMEOUT_S, cwd=out)
        except (OSError, subprocess.TimeoutExpired) as e:
            raise IdlcError(f"cannot run {exe}: {e}") from None
        generated = Path(out) / (src.stem + ".c")
        if p.returncode != 0 or not generated.is_file():
            raise IdlcError(f"idlc failed on {src} (exit {p.returncode}): {p.stderr.strip() or p.stdout.strip()}")
        return generated.read_text()


def idlc_reference_ids(idl_file: str | os.PathLike[str], idlc: str | None = None) -> dict[str, TypeIds]:
    """``{wire type name: TypeIds}`` as idlc computes them for every struct in ``idl_file``."""
    return reference_ids_from_idlc_source(run_idlc(idl_file, idlc))
