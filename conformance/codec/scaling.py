"""Scaling profiles: physical MotorCmd_ values (SI) <-> raw counts of the RS485 frame.

A profile is data (``conformance/data/profiles/*.toml``, or any TOML file a user writes). For
each raw field it declares the physical value it carries, the unit, the counts per unit, and, for
the whole profile, the side (joint or rotor, with the gear ratio), the rounding mode and the
saturation policy. The arithmetic, in IEEE-754 double precision, is::

    scale    = counts_per_unit * gear_factor
    raw_real = physical * scale
    raw      = saturate(round(raw_real))
    physical = raw / scale

Rounding modes: ``truncate`` (toward zero, a C cast), ``nearest-even``, ``nearest-away``.
Saturation: ``clamp`` to the field's [min, max] (default the raw type's range) or ``strict``
(raise :class:`ScalingRangeError`). NaN and infinities never become numbers: both policies raise
:class:`NonFiniteError` (a NaN has no safe clamp, and an infinity means the input is broken).

Quantisation bound: for a raw value inside the limits, ``|physical - to_physical(to_raw(physical))|``
is below one count (``1/|scale|``) for ``truncate`` and at most half a count for the nearest modes,
plus the double rounding of one multiply and one divide (``error_bound`` includes it).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from conformance.codec.errors import CodecError, FieldRangeError, NonFiniteError, ScalingRangeError
from conformance.codec.layout import RAW_FIELDS, raw_range
from conformance.errors import UserError

ROUNDING_MODES = ("truncate", "nearest-even", "nearest-away")
SATURATION_POLICIES = ("clamp", "strict")
SIDES = ("joint", "rotor")
PHYSICAL_NAMES = {"tor_des": "tau", "spd_des": "dq", "pos_des": "q", "k_pos": "kp", "k_spd": "kd"}
# Joint -> rotor reflection through a gear ratio R: the power of R each quantity is multiplied by.
GEAR_EXPONENT = {"tau": -1, "dq": 1, "q": 1, "kp": -2, "kd": -2}


class ProfileError(CodecError, UserError):
    """A profile file or declaration is invalid."""


def round_half(x: float, mode: str) -> int:
    """Round a finite double to an integer by the named mode."""
    if mode == "truncate":
        return math.trunc(x)
    if mode == "nearest-even":
        return round(x)
    if mode == "nearest-away":
        t = math.trunc(x)
        d = x - t  # exact: the fractional part of a double is a double (x - floor(x) is not, near -0.5)
        if d >= 0.5:
            return t + 1
        if d <= -0.5:
            return t - 1
        return t
    raise ProfileError(f"unknown rounding mode {mode!r}; expected one of {', '.join(ROUNDING_MODES)}")


@dataclass(frozen=True)
class FieldScale:
    raw: str  # tor_des, ...
    physical: str  # tau, ...
    unit: str
    counts_per_unit: float
    min: int
    max: int
    quantity: str = ""
    seed: str = ""


@dataclass(frozen=True)
class ScalingProfile:
    name: str
    fields: dict[str, FieldScale]
    side: str = "joint"
    gear_ratio: float = 1.0
    rounding: str = "truncate"
    saturation: str = "clamp"
    description: str = ""
    source: str = ""  # where it was loaded from
    _scale: dict[str, float] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.rounding not in ROUNDING_MODES:
            raise ProfileError(f"profile {self.name!r}: rounding {self.rounding!r} is not one of {ROUNDING_MODES}")
        if self.saturation not in SATURATION_POLICIES:
            raise ProfileError(f"profile {self.name!r}: saturation {self.saturation!r} is not one of {SATURATION_POLICIES}")
        if self.side not in SIDES:
            raise ProfileError(f"profile {self.name!r}: side {self.side!r} is not one of {SIDES}")
        if not (math.isfinite(self.gear_ratio) and self.gear_ratio > 0):
            raise ProfileError(f"profile {self.name!r}: gear_ratio must be a positive number")
        missing = set(RAW_FIELDS) - set(self.fields)
        if missing:
            raise ProfileError(f"profile {self.name!r}: no declaration for {sorted(missing)}")
        for f in self.fields.values():
            if not (math.isfinite(f.counts_per_unit) and f.counts_per_unit > 0):
                raise ProfileError(f"profile {self.name!r}: {f.raw}.counts_per_unit must be a positive number")
            self._scale[f.raw] = f.counts_per_unit * self.gear_factor(f.physical)

    def gear_factor(self, physical: str) -> float:
        if self.side == "joint":
            return 1.0
        e = GEAR_EXPONENT[physical]
        r = self.gear_ratio
        return {1: r, -1: 1.0 / r, -2: 1.0 / (r * r)}[e]

    def scale(self, raw_field: str) -> float:
        """Counts per physical unit (gear factor included)."""
        return self._scale[raw_field]

    # -- one field ---------------------------------------------------------------------------
    def field_to_raw(self, raw_field: str, value: float, *, rounding: str | None = None,
                     saturation: str | None = None) -> int:
        f = self.fields[raw_field]
        x = float(value) * self._scale[raw_field]
        if not math.isfinite(x):
            if math.isfinite(float(value)):  # finite input overflowing a double: out of range
                x = math.copysign(math.inf, x)
                return self._saturate(f, value, x, saturation)
            raise NonFiniteError(f.physical, float(value), self.name)
        r = round_half(x, rounding or self.rounding)
        return self._saturate(f, value, r, saturation)

    def _saturate(self, f: FieldScale, value: float, r: float, saturation: str | None) -> int:
        if f.min <= r <= f.max:
            return int(r)
        if (saturation or self.saturation) == "strict":
            raw = int(r) if math.isfinite(r) else r
            raise ScalingRangeError(f.physical, float(value), raw, f.min, f.max, self.name)  # type: ignore[arg-type]
        return f.max if r > f.max else f.min

    def field_to_physical(self, raw_field: str, raw: int) -> float:
        """The physical value of a raw count (any value of the raw type, limits or not)."""
        lo, hi = raw_range(raw_field)
        if isinstance(raw, bool) or not isinstance(raw, int) or not lo <= raw <= hi:
            raise FieldRangeError(raw_field, raw, lo, hi)
        return raw / self._scale[raw_field]

    def error_bound(self, raw_field: str, value: float = 0.0) -> float:
        """Largest |value - to_physical(to_raw(value))| for an unsaturated value."""
        count = 1.0 / self._scale[raw_field]
        quant = count if self.rounding == "truncate" else count / 2
        # one multiply and one divide, each within half an ulp
        return quant + 4 * math.ulp(abs(value) + count)

    def limits(self, raw_field: str) -> tuple[float, float]:
        """raw min / scale and raw max / scale: the physical range a profile can express.

        Under nearest rounding these map back onto the raw limits; under truncation the division
        may land a hair inside, one count short (docs/protocol.md, A9)."""
        f = self.fields[raw_field]
        return f.min / self._scale[raw_field], f.max / self._scale[raw_field]

    # -- a whole MotorCmd_ -------------------------------------------------------------------
    def to_raw(self, tau: float, dq: float, q: float, kp: float, kd: float, **kw: Any) -> dict[str, int]:
        """Raw frame fields for one motor command; raises on the first bad field (frame order)."""
        phys = {"tau": tau, "dq": dq, "q": q, "kp": kp, "kd": kd}
        return {raw: self.field_to_raw(raw, phys[PHYSICAL_NAMES[raw]], **kw) for raw in RAW_FIELDS}

    def to_physical(self, tor_des: int, spd_des: int, pos_des: int, k_pos: int, k_spd: int) -> dict[str, float]:
        raws = {"tor_des": tor_des, "spd_des": spd_des, "pos_des": pos_des, "k_pos": k_pos, "k_spd": k_spd}
        return {PHYSICAL_NAMES[r]: self.field_to_physical(r, raws[r]) for r in RAW_FIELDS}

    def describe(self) -> dict[str, Any]:
        """A JSON-able summary, attached to every result that used this profile."""
        return {"name": self.name, "source": self.source, "side": self.side, "gear_ratio": self.gear_ratio,
                "rounding": self.rounding, "saturation": self.saturation,
                "fields": {r: {"physical": f.physical, "unit": f.unit, "counts_per_unit": f.counts_per_unit,
                               "min": f.min, "max": f.max} for r, f in self.fields.items()}}

    def with_options(self, **changes: Any) -> ScalingProfile:
        """A copy with other rounding/saturation/side/gear_ratio, renamed to say so."""
        d = {k: getattr(self, k) for k in ("name", "fields", "side", "gear_ratio", "rounding", "saturation",
                                           "description", "source")}
        d.update(changes)
        if "name" not in changes:
            d["name"] = self.name + "".join(f"+{k}={v}" for k, v in sorted(changes.items()))
        return ScalingProfile(**d)


def profile_from_dict(data: dict[str, Any], source: str = "") -> ScalingProfile:
    try:
        name = data["name"]
        fields_in = data["fields"]
    except KeyError as exc:
        raise ProfileError(f"profile {source or '?'}: missing key {exc.args[0]!r}") from None
    unknown = set(fields_in) - set(RAW_FIELDS)
    if unknown:
        raise ProfileError(f"profile {name!r}: unknown raw fields {sorted(unknown)}; expected {RAW_FIELDS}")
    fs: dict[str, FieldScale] = {}
    for raw, spec in fields_in.items():
        lo, hi = raw_range(raw)
        mn, mx = int(spec.get("min", lo)), int(spec.get("max", hi))
        if not lo <= mn <= mx <= hi:
            raise ProfileError(f"profile {name!r}: {raw} limits {mn}..{mx} must lie within {lo}..{hi}")
        expected_phys = PHYSICAL_NAMES[raw]
        if spec.get("physical", expected_phys) != expected_phys:
            raise ProfileError(f"profile {name!r}: {raw} carries {expected_phys}, not {spec['physical']!r}")
        try:
            cpu = float(spec["counts_per_unit"])
        except (KeyError, TypeError, ValueError):
            raise ProfileError(f"profile {name!r}: {raw}.counts_per_unit missing or not a number") from None
        fs[raw] = FieldScale(raw, expected_phys, str(spec.get("unit", "")), cpu, mn, mx,
                             str(spec.get("quantity", "")), str(spec.get("seed", "")))
    return ScalingProfile(
        name=str(name), fields=fs, side=data.get("side", "joint"), gear_ratio=float(data.get("gear_ratio", 1.0)),
        rounding=data.get("rounding", "truncate"), saturation=data.get("saturation", "clamp"),
        description=str(data.get("description", "")), source=source,
    )


def builtin_profiles() -> list[str]:
    folder = resources.files("conformance.data").joinpath("profiles")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_profile(name_or_path: str | Path = "dex3") -> ScalingProfile:
    """A shipped profile by name (``dex3``) or a profile TOML file by path."""
    s = str(name_or_path)
    if s.endswith(".toml") or "/" in s or Path(s).is_file():
        p = Path(s)
        try:
            text = p.read_text("utf-8")
        except OSError as exc:
            raise ProfileError(f"cannot read profile file {p}: {exc.strerror}") from None
        source = str(p)
    else:
        res = resources.files("conformance.data").joinpath("profiles", f"{s}.toml")
        if not res.is_file():
            raise ProfileError(f"no built-in profile {s!r}; built-in: {', '.join(builtin_profiles())}")
        text, source = res.read_text("utf-8"), f"builtin:{s}"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProfileError(f"profile {source}: {exc}") from None
    return profile_from_dict(data, source)
