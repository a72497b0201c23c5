"""``conformance/data/checks.toml``, read once: the one reader of the check catalogue's file.

``CHECKS_TOML`` is the parsed file; ``PARAMS`` its ``[params]`` table (timing, envelope, motion
...), which the checks (``conformance.checks.catalogue``), the safety envelope
(``conformance.safety``) and the fuzzer's hand model (``conformance.fuzz.hand``) all read from
here. A missing or broken file is a packaging bug and raises; there is no fallback.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from typing import Any

CHECKS_TOML: dict[str, Any] = tomllib.loads(
    resources.files("conformance.data").joinpath("checks.toml").read_text("utf-8"))
PARAMS: dict[str, Any] = CHECKS_TOML.get("params", {})
