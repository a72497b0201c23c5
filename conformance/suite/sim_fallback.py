"""The ``sim`` scheme until the DDS simulated hand lands: the simulator's codec, in-process.

The simulated hand is built on the reference codec, so its shim ops are the reference's. This
fallback serves exactly those ops (no DDS, so no hand-role observations) and is registered only
when ``conformance.sim.adapter`` does not exist; once it does, ``sim`` means the real simulator.
"""

from __future__ import annotations

import importlib.util
from typing import Any

from conformance.adapters.inprocess import InProcessIut
from conformance.adapters.spec import register_scheme, reject_unknown
from conformance.shim.reference import ReferenceHandler


class SimCodecHandler(ReferenceHandler):
    name = "dex3-conformance sim (in-process codec; DDS simulator not available)"


def open_sim_codec(body: str, **options: Any) -> InProcessIut:
    reject_unknown("sim", options, ("json_roundtrip", "max_restarts", "capture"))
    return InProcessIut(SimCodecHandler, label="sim", **options)


def real_sim_available() -> bool:
    try:
        return importlib.util.find_spec("conformance.sim.adapter") is not None
    except ModuleNotFoundError:
        return False


def ensure_sim_scheme() -> None:
    """Point ``sim`` at this fallback when the real simulator adapter is absent."""
    if not real_sim_available():
        register_scheme("sim", open_sim_codec, replace=True)
