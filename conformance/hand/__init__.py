"""The Dex3-1 hand model: joints, URDF names, limits, topics, pressure rules (data in hand.toml),
and the one command-acceptance rule (``conformance.hand.command``)."""

from conformance.hand.model import (
    HAND,
    SIDES,
    Hand,
    PressureReading,
    classify_pressure,
    idl_to_urdf,
    normalise,
    state_topics,
    urdf_to_idl,
)

__all__ = ["HAND", "SIDES", "Hand", "PressureReading", "classify_pressure", "idl_to_urdf", "normalise",
           "state_topics", "urdf_to_idl"]
