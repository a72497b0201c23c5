"""The safety envelope: what a command sent towards real motors may contain. Pure.

Used by the fuzzer whenever the IUT drives hardware (``--allow-hardware``): every generated
command is made safe by :meth:`Envelope.make_safe` and proved inside by :meth:`Envelope.violations`
(``tests/test_fuzz_envelope.py`` checks that no strategy's output, once made safe, leaves it).

Values and reasons (docs/fuzzing.md):

- kp in [0, kp_max], kd in [0, kd_max], |tau| <= tau_max: from the check catalogue's
  ``[params.envelope]`` (conformance/data/checks.toml), one source for the checks and the fuzzer;
- |dq| <= dq_max (2 rad/s): slow enough to watch and stop a finger;
- q inside the hand's joint limits (conformance/hand), shrunk by ``q_margin`` (0.05 rad) so a
  joint is never driven into its end stop;
- at most ``rate_hz_max`` (100 Hz, Unitree's teleoperation rate) commands per second;
- only finite values, 7 motors, each mode byte with its own id and a named status (a hardware
  campaign never sends an invalid command: that is for the simulated hand).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from conformance.codec.layout import STATUS_NAMES
from conformance.codec.mode import RisMode
from conformance.data.checks_toml import PARAMS
from conformance.hand.model import HAND, limits

FLOAT_FIELDS = ("q", "dq", "tau", "kp", "kd")


def _catalogue_envelope() -> dict[str, float]:
    return dict(PARAMS.get("envelope", {}))


@dataclass(frozen=True)
class Envelope:
    kp_max: float = 5.0
    kd_max: float = 1.0
    tau_max: float = 2.0
    dq_max: float = 2.0
    q_margin: float = 0.05
    rate_hz_max: float = 100.0

    @classmethod
    def default(cls) -> Envelope:
        cat = _catalogue_envelope()
        return cls(**{k: float(cat[k]) for k in ("kp_max", "kd_max", "tau_max") if k in cat})

    def bounds(self, side: str, index: int) -> dict[str, tuple[float, float]]:
        lo, hi = (x[index] for x in limits(side))
        return {"q": (lo + self.q_margin, hi - self.q_margin), "dq": (-self.dq_max, self.dq_max),
                "tau": (-self.tau_max, self.tau_max), "kp": (0.0, self.kp_max), "kd": (0.0, self.kd_max)}

    def violations(self, cmd: dict[str, Any], side: str) -> list[str]:
        """Why ``cmd`` (HandCmd_ JSON mapping) is outside the envelope; empty when inside."""
        from conformance.idl.jsonmap import JsonMappingError, float_from_json

        motors = cmd.get("motor_cmd")
        if not isinstance(motors, list) or len(motors) != HAND.motors:
            return [f"motor_cmd must hold {HAND.motors} commands"]
        out = []
        for i, m in enumerate(motors):
            mode = RisMode.from_byte(m.get("mode", -1)) if isinstance(m.get("mode"), int) and 0 <= m["mode"] <= 255 else None
            if mode is None or mode.motor_id != i or mode.status not in STATUS_NAMES.values():
                out.append(f"motor_cmd[{i}].mode {m.get('mode')!r} is not id {i} with a named status")
            for k, (lo, hi) in self.bounds(side, i).items():
                try:
                    v = float_from_json(m.get(k))
                except JsonMappingError:
                    out.append(f"motor_cmd[{i}].{k} is not a float")
                    continue
                if not (math.isfinite(v) and lo <= v <= hi):
                    out.append(f"motor_cmd[{i}].{k}={v!r} outside [{lo}, {hi}]")
        return out

    def make_safe(self, cmd: dict[str, Any], side: str) -> dict[str, Any]:
        """``cmd`` pulled inside: 7 motors (missing ones hold still at mid-range with zero gains),
        mode ids fixed, statuses named, non-finite values 0 then clamped, every float as float32."""
        from conformance.codec.f32 import to_f32
        from conformance.idl.jsonmap import JsonMappingError, float_from_json

        motors = [m for m in (cmd.get("motor_cmd") or []) if isinstance(m, dict)][: HAND.motors]
        out = []
        for i in range(HAND.motors):
            m = motors[i] if i < len(motors) else {}
            b = self.bounds(side, i)
            mode = m.get("mode") if isinstance(m.get("mode"), int) and 0 <= m["mode"] <= 255 else 0
            given = RisMode.from_byte(mode)
            status = given.status if given.status in STATUS_NAMES.values() else STATUS_NAMES["LOCK"]
            safe = {"mode": RisMode(i, status, given.timeout).byte}
            for k in FLOAT_FIELDS:
                lo, hi = b[k]
                try:
                    v = float_from_json(m.get(k, (lo + hi) / 2 if k == "q" else 0.0))
                except JsonMappingError:
                    v = 0.0
                if not math.isfinite(v):
                    v = (lo + hi) / 2 if k == "q" else 0.0
                v = to_f32(min(max(v, lo), hi))
                # float32 rounding may step just outside: step back in
                safe[k] = v if lo <= v <= hi else to_f32((lo + hi) / 2)
            safe["reserve"] = 0
            out.append({"mode": safe["mode"], **{k: safe[k] for k in FLOAT_FIELDS}, "reserve": 0})
        return {"motor_cmd": out, "reserve": [0, 0, 0, 0]}

    def describe(self) -> str:
        lines = ["SAFETY ENVELOPE (hardware campaign): every command sent stays inside",
                 f"  kp in [0, {self.kp_max}] N.m/rad   kd in [0, {self.kd_max}] N.m.s/rad   |tau| <= {self.tau_max} N.m",
                 f"  |dq| <= {self.dq_max} rad/s   at most {self.rate_hz_max:g} commands/s",
                 f"  q inside the joint limits less {self.q_margin} rad; only valid, finite, 7-motor commands"]
        for side in ("left", "right"):
            qs = [f"{self.bounds(side, i)['q'][0]:+.3f}..{self.bounds(side, i)['q'][1]:+.3f}" for i in range(HAND.motors)]
            lines.append(f"  q {side:5}: " + " ".join(qs))
        return "\n".join(lines)


ENVELOPE = Envelope.default()
