"""Which scaling profile a profile-dependent vector file was generated for (issue 19).

Every vector file whose content depends on the scaling profile (``scaling_<name>.json``,
``bridge_<name>.json``) carries a top-level ``profile`` object: the profile's ``name``, its
``source`` (``builtin:NAME`` for a shipped profile, ``file:BASENAME`` for a TOML file; the base
name only, so that regenerating from another working directory gives the same bytes) and
``sha256``, the SHA-256 of the profile's TOML text as bytes (UTF-8). The digest is the authority:
a file is used with a profile only when the digests agree (:func:`mismatch`).

Callers may rely on: :func:`info` is a pure function of the profile's name, source and TOML bytes;
:func:`profile_of` names the profile a file was generated for, loading it when it is a shipped one.
"""

from __future__ import annotations

import hashlib
from importlib import resources
from pathlib import Path
from typing import Any

from conformance.codec.scaling import ScalingProfile, load_profile
from conformance.errors import UserError
from conformance.vectors import schemas as S

#: Top-level key of the profile block in a vector file.
KEY = "profile"
SCHEMA = S.obj({"name": S.STR, "source": {"type": "string", "pattern": "^(builtin|file):.+$"},
                "sha256": {"type": "string", "pattern": "^[0-9a-f]{64}$"}})


def toml_bytes(profile: ScalingProfile) -> bytes:
    """The TOML text the profile was loaded from, as bytes."""
    src = profile.source
    if src.startswith("builtin:"):
        return resources.files("conformance.data").joinpath("profiles", f"{src[8:]}.toml").read_bytes()
    if not src:
        raise ValueError(f"profile {profile.name!r} was not loaded from a TOML file: it has no digest")
    return Path(src).read_bytes()


def info(profile: ScalingProfile) -> dict[str, str]:
    """The ``profile`` block of a file generated for ``profile``."""
    src = profile.source
    source = src if src.startswith("builtin:") else f"file:{Path(src).name}"
    return {"name": profile.name, "source": source, "sha256": hashlib.sha256(toml_bytes(profile)).hexdigest()}


def header_line(profile: ScalingProfile) -> str:
    i = info(profile)
    return (f"Generated for scaling profile {i['name']!r} ({i['source']}, TOML sha256 {i['sha256']}); 'profile' "
            "holds the same. Use this file only with that profile: a runner refuses it for any other.")


def mismatch(doc: dict[str, Any], profile: ScalingProfile, file: str) -> str | None:
    """Why ``doc`` (a profile-dependent vector file) must not be used with ``profile``, or None."""
    block = doc.get(KEY)
    if not isinstance(block, dict) or "sha256" not in block:
        return f"{file} names no profile (no 'profile' block with a sha256): regenerate it with 'vectors generate'"
    mine = info(profile)
    if block.get("sha256") == mine["sha256"]:
        return None
    return (f"{file} was generated for profile {block.get('name')!r} ({block.get('source')}, TOML sha256 "
            f"{str(block.get('sha256'))[:16]}...), not for profile {mine['name']!r} ({profile.source}, TOML sha256 "
            f"{mine['sha256'][:16]}...); generate vectors for this profile with: dex3-conformance vectors generate "
            f"--profile {profile.source if not profile.source.startswith('builtin:') else profile.name} --out DIR")


class NeedsProfile(UserError):
    """The file was generated for a profile this process cannot load by itself (a user's TOML)."""


def profile_of(doc: dict[str, Any], file: str, given: ScalingProfile | None = None) -> ScalingProfile:
    """The profile to check ``doc`` with: ``given`` (after the digest check), else the shipped
    profile the file names. :class:`NeedsProfile` (a ValueError) says what is missing or wrong."""
    if given is not None:
        why = mismatch(doc, given, file)
        if why:
            raise NeedsProfile(why)
        return given
    block = doc.get(KEY) if isinstance(doc.get(KEY), dict) else {}
    source = str(block.get("source", ""))
    if not source.startswith("builtin:"):
        raise NeedsProfile(f"{file} was generated for profile {block.get('name')!r} from {source or 'an unknown source'}: "
                           "give that profile's TOML with --profile PATH")
    p = load_profile(source[8:])
    why = mismatch(doc, p, file)
    if why:
        raise NeedsProfile(why)
    return p
