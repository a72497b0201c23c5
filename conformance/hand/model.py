"""The hand model, read once from ``conformance/data/hand.toml``. Pure functions, no I/O."""

from __future__ import annotations

import enum
import math
import tomllib
from dataclasses import dataclass
from importlib import resources

from conformance.codec.errors import CodecError

SIDES = ("left", "right")


@dataclass(frozen=True)
class HandSide:
    side: str
    urdf: tuple[str, ...]
    q_min: tuple[float, ...]
    q_max: tuple[float, ...]

    def contains(self, index: int, q: float, tolerance: float = 0.0) -> bool:
        return self.q_min[index] - tolerance <= q <= self.q_max[index] + tolerance


@dataclass(frozen=True)
class Hand:
    motors: int
    pressure_sensors: int
    joints: tuple[str, ...]
    sides: dict[str, HandSide]
    cmd_topic: str
    state_topics: tuple[str, ...]
    pressure_valid_min: float
    pressure_no_value: float
    pressure_divisor: float


def _load() -> Hand:
    d = tomllib.loads(resources.files("conformance.data").joinpath("hand.toml").read_text("utf-8"))
    sides = {
        s: HandSide(s, tuple(d["hands"][s]["urdf"]), tuple(map(float, d["hands"][s]["min"])),
                    tuple(map(float, d["hands"][s]["max"])))
        for s in SIDES
    }
    hand = Hand(d["motors"], d["pressure_sensors"], tuple(d["joints"]), sides, d["topics"]["cmd"],
                tuple(d["topics"]["state"]), d["pressure"]["valid_min"], d["pressure"]["no_value"],
                d["pressure"]["display_divisor"])
    for s in sides.values():
        assert len(s.urdf) == len(s.q_min) == len(s.q_max) == hand.motors == len(hand.joints)
    return hand


HAND = _load()


def _side(side: str) -> HandSide:
    try:
        return HAND.sides[side]
    except KeyError:
        raise CodecError(f"side must be 'left' or 'right', not {side!r}") from None


def cmd_topic(side: str) -> str:
    _side(side)
    return HAND.cmd_topic.format(side=side)


def state_topics(side: str) -> tuple[str, ...]:
    """Both state topic names for a hand; the seed's name first."""
    _side(side)
    return tuple(t.format(side=side) for t in HAND.state_topics)


def idl_to_urdf(side: str) -> dict[int, str]:
    return dict(enumerate(_side(side).urdf))


def urdf_to_idl(side: str) -> dict[str, int]:
    return {name: i for i, name in enumerate(_side(side).urdf)}


def limits(side: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    s = _side(side)
    return s.q_min, s.q_max


def normalise(side: str, index: int, q: float) -> float:
    """q mapped to [0, 1] between the joint's min and max, clamped (the seed's printState)."""
    s = _side(side)
    lo, hi = s.q_min[index], s.q_max[index]
    if math.isnan(q):
        raise CodecError(f"q[{index}] is NaN; it has no normalised value")
    return min(1.0, max(0.0, (q - lo) / (hi - lo)))


class PressureClass(str, enum.Enum):
    VALID = "valid"
    NO_VALUE = "no-value"
    OUT_OF_SPEC = "out-of-spec"


@dataclass(frozen=True)
class PressureReading:
    raw: float
    kind: PressureClass
    value: float | None  # display value (raw / 10000) for valid readings, else None


def classify_pressure(raw: float) -> PressureReading:
    """Seed rule: >= 100000 valid (value raw/10000); exactly 30000 no value; anything else out of spec."""
    if isinstance(raw, float) and math.isnan(raw):
        return PressureReading(raw, PressureClass.OUT_OF_SPEC, None)
    if raw == HAND.pressure_no_value:
        return PressureReading(raw, PressureClass.NO_VALUE, None)
    if raw >= HAND.pressure_valid_min and math.isfinite(raw):
        return PressureReading(raw, PressureClass.VALID, raw / HAND.pressure_divisor)
    return PressureReading(raw, PressureClass.OUT_OF_SPEC, None)
