"""The vector kinds; every kind offers the same names.

``build() -> list[FileSpec]``, ``schema() -> dict`` (its JSON Schema), ``check(doc) -> list[Problem]``
(recompute every test with the reference codec), ``iut_cases(doc) -> list[IutCase]`` (the shim
requests each test makes of an implementation under test), ``ALGORITHM`` and ``SCHEMA`` (the schema's
file name).

A kind whose files depend on the scaling profile (``PER_PROFILE = True``: one file per profile,
with the profile block of :mod:`conformance.vectors.profile_info`) also offers
``build_for(profile) -> list[FileSpec]``, ``file_name(profile_name)``, and takes the profile in
``check(doc, profile=None)``.
"""

from __future__ import annotations

from typing import Any

from conformance.vectors import (
    bridge_file,
    crc_file,
    dds_file,
    frame_file,
    hand_file,
    mode_file,
    scaling_file,
    stream_file,
)

#: Modules, or objects with the same names (the two DDS message kinds share one class).
KINDS: list[Any] = [mode_file, crc_file, frame_file, scaling_file, hand_file, *dds_file.KINDS, bridge_file,
                    stream_file]
BY_ALGORITHM: dict[str, Any] = {k.ALGORITHM: k for k in KINDS}


def per_profile(kind: Any) -> bool:
    return bool(getattr(kind, "PER_PROFILE", False))


#: The kinds with one file per scaling profile.
PROFILE_KINDS: list[Any] = [k for k in KINDS if per_profile(k)]
