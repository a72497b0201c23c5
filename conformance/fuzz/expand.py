"""Seeded expansion: one drawn case becomes a batch of structured variants, fast.

Hypothesis draws a *genome* (a base case and a 32-bit seed); :func:`expand` turns it into a
batch by perturbing the base with :class:`random.Random` (seed) from value pools read from the
same declarations as the strategies: mode bit-field widths, raw field ranges, each profile
field's limits +-1/2 and +-1 count, signed zeros, denormals, NaN payloads, infinities, and the
byte mutators. Drawing each case through Hypothesis costs about a millisecond; a perturbation
costs microseconds, so this is what lets an in-process campaign run thousands of cases per
second while Hypothesis still shrinks the genome and stores it in the example database.
"""

from __future__ import annotations

import math
import random
from typing import Any

from conformance.codec.f32 import F32_DENORMAL_MIN, F32_MAX, f32_from_bits, to_f32_or_inf
from conformance.codec.frame import MotorCmdFrame
from conformance.codec.layout import MODE_BITS, RAW_FIELDS, raw_range
from conformance.codec.mode import RisMode
from conformance.codec.scaling import PHYSICAL_NAMES, ScalingProfile
from conformance.strategies.cases import Case, StreamCase
from conformance.strategies.mutators import CRC_CLASSES, apply_all, mutation_case, random_mutations, split
from conformance.strategies.values import json_float

_INT_RANGES: dict[str, tuple[int, int]] = {
    "motor_id": (0, MODE_BITS["id"].max), "status": (0, MODE_BITS["status"].max),
    "timeout": (0, MODE_BITS["timeout"].max), "mode": (0, 0xFF), "res": (0, 0xFF),
    **{f: raw_range(f) for f in RAW_FIELDS},
}
_NON_FINITE = [math.inf, -math.inf, f32_from_bits(0x7FC00000), f32_from_bits(0x7F800001),
               f32_from_bits(0xFFC00001), f32_from_bits(0x7FBFFFFF)]


class Pools:
    """Value pools for one profile (built once; lists, so ``rng.choice`` is O(1))."""

    def __init__(self, profile: ScalingProfile) -> None:
        self.profile = profile
        self.ints = {k: self._int_pool(lo, hi) for k, (lo, hi) in _INT_RANGES.items()}
        self.floats: dict[str, list[float]] = {}
        for raw in RAW_FIELDS:
            lo, hi = profile.limits(raw)
            c = 1.0 / profile.scale(raw)
            pts = [lo, hi, 0.0, -0.0, c, -c, c / 2, -c / 2, 5e-324, -5e-324, F32_DENORMAL_MIN, F32_MAX, -F32_MAX]
            for edge in (lo, hi):
                pts += [edge + k * c for k in (-1.0, -0.5, 0.5, 1.0)]
                pts += [math.nextafter(edge, math.inf), math.nextafter(edge, -math.inf)]
            self.floats[PHYSICAL_NAMES[raw]] = pts
        self.scale = {PHYSICAL_NAMES[r]: profile.scale(r) for r in RAW_FIELDS}
        self.limits = {PHYSICAL_NAMES[r]: profile.limits(r) for r in RAW_FIELDS}

    def valid_frame(self, rng: random.Random) -> bytes:
        """A valid frame, every field from its declared range (edges favoured)."""
        mode = RisMode(*(rng.randint(0, MODE_BITS[k].max) for k in ("id", "status", "timeout")))
        raw = [self.int_value(f, 0, rng) for f in RAW_FIELDS]
        raw = [min(max(v, lo), hi) for v, (lo, hi) in zip(raw, (raw_range(f) for f in RAW_FIELDS))]
        return MotorCmdFrame(mode, *raw).encode()

    @staticmethod
    def _int_pool(lo: int, hi: int) -> list[int]:
        return sorted({lo, lo + 1, hi - 1, hi, 0, 1, -1, lo - 1, hi + 1, (lo + hi) // 2})

    def int_value(self, key: str, v: Any, rng: random.Random) -> int:
        r = rng.random()
        lo, hi = _INT_RANGES[key]
        if r < 0.4:
            return rng.choice(self.ints[key])
        if r < 0.7 or not isinstance(v, int) or isinstance(v, bool):
            return rng.randint(lo, hi)
        if r < 0.85:
            return v + rng.choice((-1, 1))
        return v ^ (1 << rng.randrange(max(hi.bit_length(), 1)))

    def float_value(self, key: str, rng: random.Random) -> float:
        r = rng.random()
        if r < 0.45:
            return rng.choice(self.floats[key])
        if r < 0.55:
            return rng.choice(_NON_FINITE)
        lo, hi = self.limits[key]
        if r < 0.8:  # a count and a fraction: rounding at every magnitude
            return (rng.randint(int(lo * self.scale[key]) - 2, int(hi * self.scale[key]) + 2)
                    + rng.choice((0.0, 0.5, -0.5, 0.25, 0.999999))) / self.scale[key]
        return rng.uniform(lo, hi)


_POOLS: dict[tuple[str, str], Pools] = {}


def pools(profile: ScalingProfile) -> Pools:
    key = (profile.name, profile.source)
    if key not in _POOLS:
        _POOLS[key] = Pools(profile)
    return _POOLS[key]


def _hex_bytes(v: Any) -> bytes | None:
    try:
        return bytes.fromhex(v) if isinstance(v, str) else None
    except ValueError:
        return None


def perturb(base: Case, rng: random.Random, p: Pools) -> Case:
    """One structured variant of ``base``."""
    args = base.args
    if base.op == "frame.decode":
        frame = _hex_bytes(args.get("frame"))
        if frame is not None:
            # Half the variants start from a fresh valid frame: a broken base (wrong length, say)
            # would otherwise keep every variant away from the CRC gate and the parser behind it.
            src = frame if rng.random() < 0.5 else p.valid_frame(rng)
            return mutation_case(src, random_mutations(rng), rng.choice(CRC_CLASSES))
    if base.op in ("crc32", "hand_cmd.decode", "hand_state.decode"):
        key = "data" if base.op == "crc32" else "cdr"
        data = _hex_bytes(args.get(key))
        if data is not None:
            out = apply_all(data, random_mutations(rng, 2), "stale")
            return Case(base.op, {**args, key: out.hex()}, base.tags)
    if "hand_cmd" in args and isinstance(args["hand_cmd"], dict):
        return Case(base.op, {**args, "hand_cmd": _perturb_cmd(args["hand_cmd"], rng, p)}, base.tags)
    keys = [k for k in args if k != "profile"]
    if not keys:
        return base
    k = rng.choice(keys)
    new = dict(args)
    if k in _INT_RANGES:
        new[k] = p.int_value(k, args[k], rng)
    elif k in p.floats:
        new[k] = json_float(p.float_value(k, rng))
    return Case(base.op, new, base.tags)


def _perturb_cmd(cmd: dict[str, Any], rng: random.Random, p: Pools) -> dict[str, Any]:
    motors = list(cmd.get("motor_cmd") or [])
    if not motors or not isinstance(motors[0], dict):
        return cmd
    r = rng.random()
    if r < 0.06:  # structural: one motor too few or too many
        if rng.random() < 0.5:
            del motors[rng.randrange(len(motors))]
        else:
            motors.insert(rng.randrange(len(motors) + 1), dict(rng.choice(motors)))
        return {**cmd, "motor_cmd": motors}
    i = rng.randrange(len(motors))
    m = dict(motors[i])
    if r < 0.25:
        old = RisMode.from_byte(m.get("mode", 0))
        m["mode"] = rng.choice((rng.randrange(256),
                                RisMode(old.motor_id, rng.randrange(MODE_BITS["status"].max + 1),
                                        rng.randrange(MODE_BITS["timeout"].max + 1)).byte,
                                RisMode(old.motor_id, old.status, 1 - old.timeout).byte))
    else:
        key = rng.choice([k for k in m if k in p.floats] or ["q"])
        m[key] = json_float(to_f32_or_inf(p.float_value(key, rng)))
    motors[i] = m
    return {**cmd, "motor_cmd": motors}


def expand(base: Case, seed: int, n: int, p: Pools) -> list[Case]:
    """``base`` and ``n - 1`` variants of it, deterministic in ``seed``."""
    rng = random.Random(seed)
    return [base] + [perturb(base, rng, p) for _ in range(n - 1)]


def expand_stream(base: StreamCase, seed: int, n: int) -> list[StreamCase]:
    """``base`` and ``n - 1`` variants: mutated bytes, re-split across reads."""
    rng = random.Random(seed)
    out = [base]
    data = base.data
    for _ in range(n - 1):
        d = apply_all(data, random_mutations(rng, 2), "stale") if data and rng.random() < 0.7 else data
        cuts = [rng.randrange(len(d) + 1) for _ in range(rng.randint(0, 6))]
        out.append(StreamCase(split(d, cuts), base.tags))
    return out
