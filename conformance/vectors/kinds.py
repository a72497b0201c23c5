"""The vector kinds; every kind offers the same names.

``build() -> list[FileSpec]``, ``schema() -> dict`` (its JSON Schema), ``check(doc) -> list[Problem]``
(recompute every test with the reference codec), ``iut_cases(doc) -> list[IutCase]`` (the shim
requests each test makes of an implementation under test), ``ALGORITHM`` and ``SCHEMA`` (the schema's
file name).
"""

from __future__ import annotations

from typing import Any

from conformance.vectors import (
    crc_file,
    dds_file,
    frame_file,
    hand_file,
    mode_file,
    scaling_file,
)

#: Modules, or objects with the same names (the two DDS message kinds share one class).
KINDS: list[Any] = [mode_file, crc_file, frame_file, scaling_file, hand_file, *dds_file.KINDS]
BY_ALGORITHM: dict[str, Any] = {k.ALGORITHM: k for k in KINDS}
