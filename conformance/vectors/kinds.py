"""The vector kinds, one module each; every module offers the same five names.

``build() -> list[FileSpec]``, ``schema() -> dict`` (its JSON Schema), ``check(doc) -> list[Problem]``
(recompute every test with the reference codec), ``iut_cases(doc) -> list[IutCase]`` (the shim
requests each test makes of an implementation under test), ``ALGORITHM`` and ``SCHEMA`` (the schema's
file name).
"""

from __future__ import annotations

from types import ModuleType

from conformance.vectors import crc_file, frame_file, hand_file, mode_file, scaling_file

KINDS: list[ModuleType] = [mode_file, crc_file, frame_file, scaling_file, hand_file]


def _dds_kind() -> list[ModuleType]:
    # The DDS message vectors need conformance.idl; without it they are left out, not faked.
    try:
        from conformance.vectors import dds_file
    except ImportError:
        return []
    return [dds_file]


KINDS += _dds_kind()
BY_ALGORITHM: dict[str, ModuleType] = {k.ALGORITHM: k for k in KINDS}
