"""STATE-*: what a hand or simulator (the IUT) publishes while the harness commands it."""

from __future__ import annotations

from typing import Any

from conformance.checks.base import CheckContext, observation_check
from conformance.checks.observation import Observation, ObservationVerdict, Sample
from conformance.checks.roles.common import no_samples, num, rate, where
from conformance.codec.mode import RisMode
from conformance.hand.model import HAND, PressureClass, classify_pressure, limits

# Pressure sensor counts the sources use: seed (6 fingertip arrays), Python SDK (7), C++ (9).
SENSOR_COUNTS = (6, 7, 9)


def _states(obs: Observation) -> list[Sample]:
    return [s for s in obs.from_iut() if s.topic in obs.plan.state_topics]


@observation_check("STATE-001")
def lengths(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    states = _states(obs)
    if not states:
        return no_samples("HandState_")
    for k, s in enumerate(states):
        n, p = len(s.msg.get("motor_state", [])), len(s.msg.get("press_sensor_state", []))
        if n != HAND.motors or p not in SENSOR_COUNTS:
            return ObservationVerdict("failed", f"state {k}: {n} motor states and {p} pressure sensors "
                                      f"(expected {HAND.motors} and one of {SENSOR_COUNTS})",
                                      evidence=where(s, k))
    return ObservationVerdict("passed", f"{len(states)} states with the right lengths",
                              measurements={"states": len(states)})


def _q(s: Sample) -> list[float]:
    return [num(m.get("q")) for m in s.msg.get("motor_state", [])]


@observation_check("STATE-002")
def tracks_commands(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    """For each run of identical commanded targets, the distance to the target shrinks (or is
    already within 0.02 rad) between the first and the last state of the run."""
    states, sent = _states(obs), obs.sent()
    if not states:
        return no_samples("HandState_")
    if not sent:
        return ObservationVerdict("skipped", "the harness sent no commands in this observation")
    phases: list[tuple[float, float, list[float]]] = []
    for k, s in enumerate(sent):
        target = [num(m.get("q")) for m in s.msg.get("motor_cmd", [])]
        end = sent[k + 1].t if k + 1 < len(sent) else obs.window[1]
        if phases and phases[-1][2] == target:
            phases[-1] = (phases[-1][0], end, target)
        else:
            phases.append((s.t, end, target))
    for start, end, target in phases:
        inside = [s for s in states if start < s.t <= end]
        if len(inside) < 2:
            continue
        first, last = _q(inside[0]), _q(inside[-1])
        for i, tq in enumerate(target[:len(first)]):
            d0, d1 = abs(first[i] - tq), abs(last[i] - tq)
            if d1 > 0.02 and d1 >= d0:
                return ObservationVerdict("failed", f"joint {i} ({HAND.joints[i]}): target {tq:.3f}, distance "
                                          f"{d0:.3f} -> {d1:.3f} over {end - start:.2f} s", "the joint does not "
                                          "move toward the commanded position",
                                          evidence=where(inside[-1], 0, f"motor_state[{i}].q"))
    return ObservationVerdict("passed", f"every joint approached its target in {len(phases)} phases",
                              measurements={"phases": len(phases)})


@observation_check("STATE-003")
def q_in_limits(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    states = _states(obs)
    if not states:
        return no_samples("HandState_")
    tol = float(ctx.params.get("envelope", {}).get("q_tolerance", 0.01))
    lo, hi = limits(obs.plan.side)
    for k, s in enumerate(states):
        for i, q in enumerate(_q(s)[:HAND.motors]):
            if not lo[i] - tol <= q <= hi[i] + tol:
                return ObservationVerdict("failed", f"state {k}: motor_state[{i}].q = {q:.4f} outside "
                                          f"[{lo[i]}, {hi[i]}]", evidence=where(s, k, f"motor_state[{i}].q"))
    return ObservationVerdict("passed", f"{len(states)} states inside the {obs.plan.side} limits")


def pressure_diagnosis(raw: float) -> str | None:
    if raw == HAND.pressure_no_value / HAND.pressure_divisor:
        return "the no-value marker 30000 was scaled like a reading (30000 / 10000 = 3.0)"
    if 0 < raw < HAND.pressure_valid_min / HAND.pressure_divisor * 100:
        return "display values (raw / 10000) published instead of raw readings"
    return None


@observation_check("STATE-004")
def pressure(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    states = _states(obs)
    if not states:
        return no_samples("HandState_")
    counts = {c.value: 0 for c in PressureClass}
    for k, s in enumerate(states):
        for j, p in enumerate(s.msg.get("press_sensor_state", [])):
            for n, v in enumerate(p.get("pressure", [])):
                r = classify_pressure(num(v))
                counts[r.kind.value] += 1
                if r.kind is PressureClass.OUT_OF_SPEC:
                    return ObservationVerdict("failed", f"state {k}: press_sensor_state[{j}].pressure[{n}] = {v!r} "
                                              "is neither a valid reading (>= 100000) nor 30000",
                                              pressure_diagnosis(num(v)),
                                              evidence=where(s, k, f"press_sensor_state[{j}].pressure[{n}]"),
                                              measurements=counts)
    return ObservationVerdict("passed", f"{counts['valid']} valid readings, {counts['no-value']} no-value",
                              measurements=counts)


def _timed_out(s: Sample) -> bool:
    ms = s.msg.get("motor_state", [])
    return bool(ms) and all(RisMode.from_byte(int(m.get("mode", 0)) & 0xFF).timeout for m in ms)


@observation_check("STATE-005")
def timeout_reported(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    timing: dict[str, Any] = ctx.params.get("timing", {})
    limit, tol = float(timing.get("timeout_s", 1.0)), float(timing.get("timeout_tolerance_s", 0.25))
    sent, states = obs.sent(), _states(obs)
    if not sent:
        return ObservationVerdict("skipped", "the harness sent no commands in this observation")
    if not states:
        return no_samples("HandState_")
    t_last = max(s.t for s in sent)
    early = [s for s in states if s.t <= t_last and _timed_out(s)]
    if early:
        return ObservationVerdict("failed", "timeout reported while commands were still arriving",
                                  evidence=where(early[0], 0))
    after = [s for s in states if s.t > t_last]
    hit = next((s for s in after if _timed_out(s)), None)
    if hit is None:
        seen = (after[-1].t - t_last) if after else 0.0
        return ObservationVerdict("failed", f"no timeout reported within {seen:.2f} s after the last command "
                                  f"(limit {limit} s + {tol} s)", "timeout protection not implemented or not reported")
    latency = hit.t - t_last
    m = {"latency_s": round(latency, 4), "limit_s": limit, "tolerance_s": tol}
    if not limit - tol <= latency <= limit + tol:
        return ObservationVerdict("failed", f"timeout reported {latency:.3f} s after the last command "
                                  f"(expected {limit} s +- {tol} s)", measurements=m, evidence=where(hit, 0))
    return ObservationVerdict("passed", f"timeout reported after {latency:.3f} s", measurements=m)


@observation_check("STATE-006")
def state_rate(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    r = rate(_states(obs))
    floor = float(ctx.params.get("timing", {}).get("min_rate_hz", 1.0))
    if r["rate_hz"] < floor:
        return ObservationVerdict("failed", f"{r['samples']} states, {r['rate_hz']} Hz (below {floor} Hz)",
                                  measurements=r)
    return ObservationVerdict("passed", f"{r['rate_hz']} Hz over {r['samples']} states", measurements=r)
