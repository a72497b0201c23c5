"""CMD-*: what a hand driver (the IUT) publishes, over a bounded observation window.

The observation holds the driver's commands on both hands' command topics (the DDS adapter reads
both), so a left/right swap is seen and told from the joint limits: commands that fit the run's
hand's limits but not those of the hand whose topic carries them are "commands for the left hand
published on rt/dex3/right/cmd" (CMD-007, and CMD-004 for the limits themselves). A driver that
published nothing is diagnosed from what discovery saw of it (``common.silence_diagnosis``). With
``side=both`` the suite judges each hand's view of the observation (``observation.hand_view``)."""

from __future__ import annotations

from typing import Any

from conformance.checks import status6
from conformance.checks.base import CheckContext, observation_check
from conformance.checks.observation import Observation, ObservationVerdict, Sample, harness_lateness
from conformance.checks.roles.common import (
    by_topic,
    finite,
    fmt,
    judge_rate,
    no_samples,
    num,
    on_topics,
    silence_diagnosis,
    where,
)
from conformance.codec.mode import RisMode, StatusClass
from conformance.hand.model import HAND, SIDES, cmd_topic, limits

_FLOATS = ("q", "dq", "tau", "kp", "kd")


def _commands(obs: Observation) -> list[Sample]:
    return on_topics(obs.from_iut(), lambda topic: topic.endswith("/cmd"))


def _first(obs: Observation, test: Any, key: str) -> ObservationVerdict | None:
    """The first command for which ``test(sample, index)`` returns a failure text (of those the
    observation's screen for ``key`` leaves, when it has one: ``Observation.judged``)."""
    cmds = _commands(obs)
    if not cmds:
        return no_samples("HandCmd_", obs)
    for k in obs.judged(key, cmds):
        s = cmds[k]
        bad = test(s, k)
        if bad:
            text, path, diag = bad if len(bad) == 3 else (*bad, None)
            return ObservationVerdict("failed", f"command {k} on {s.topic} at t={s.t - obs.window[0]:.3f} s: {text}",
                                      diag, evidence=where(s, k, path), measurements={"commands": len(cmds)})
    return None


def _few(obs: Observation, n: int) -> str:
    """A note when the observation ended at its cap with fewer commands than it waited for."""
    want = obs.plan.min_iut_samples
    return (f" (only {n} of the {want} commands waited for came in the {obs.window[1] - obs.window[0]:.1f} s "
            "window)") if n < want else ""


def _ok(obs: Observation, what: str) -> ObservationVerdict:
    n = len(_commands(obs))
    return ObservationVerdict("passed", f"{n} command{'s' if n != 1 else ''} judged: {what}{_few(obs, n)}",
                              measurements={"commands": n})


@observation_check("CMD-001")
def seven_motors(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    def test(s: Sample, k: int) -> Any:
        n = len(s.msg.get("motor_cmd", []))
        return None if n == HAND.motors else (f"{n} motor commands, expected {HAND.motors}", "motor_cmd")
    return _first(obs, test, "CMD-001") or _ok(obs, "7 motor commands each")


@observation_check("CMD-002")
def mode_bytes(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    def test(s: Sample, k: int) -> Any:
        modes = [RisMode.from_byte(int(m["mode"]) & 0xFF) for m in s.msg.get("motor_cmd", [])]
        for i, mode in enumerate(modes):
            if mode.motor_id != i:
                return (f"motor_cmd[{i}].mode 0x{mode.byte:02x} has id {mode.motor_id}", f"motor_cmd[{i}].mode",
                        _id_diagnosis([m.motor_id for m in modes]))
            if mode.status_class is StatusClass.UNDEFINED:
                return (f"motor_cmd[{i}].mode 0x{mode.byte:02x} has status {mode.status} (not LOCK, FOC or 6)",
                        f"motor_cmd[{i}].mode", "uninitialised RIS_Mode bits (the C++ demos' trap)")
        return None
    bad = _first(obs, test, "CMD-002")
    if bad is not None:
        return bad
    cmds = _commands(obs)
    six = [k for k in obs.judged("CMD-002:status6", cmds) if status6.uses_status6(cmds[k].msg.get("motor_cmd", []))]
    if six:  # A3: status 6 may be a stop; what the firmware does with it decides
        v, detail = status6.judge("forward", ctx.accepts, f"{len(six)} of {len(cmds)} commands use status 6 (first: "
                                  f"command {six[0]})")
        return ObservationVerdict(v, detail, evidence=where(cmds[six[0]], six[0], "motor_cmd"),
                                  measurements={"commands": len(cmds), "status6_commands": len(six)})
    return _ok(obs, "every mode id equals its index, status LOCK or FOC")


def _id_diagnosis(ids: list[int]) -> str | None:
    """Name a systematic id error: every id off from its index by the same amount."""
    offsets = {mid - i for i, mid in enumerate(ids)}
    if len(offsets) == 1 and len(ids) > 1:
        d = offsets.pop()
        n = abs(d)
        return (f"ids shifted by {'one' if n == 1 else n} (motor i carries id i{d:+d}"
                + (": 1-based motor numbering?" if d == 1 else "") + ")")
    if sorted(ids) == list(range(len(ids))):
        return "ids are a permutation of the indices: motors in another order (URDF order?)"
    return None


@observation_check("CMD-003")
def finite_values(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    def test(s: Sample, k: int) -> Any:
        for i, m in enumerate(s.msg.get("motor_cmd", [])):
            for f in _FLOATS:
                if not finite(m.get(f)):
                    return (f"motor_cmd[{i}].{f} = {fmt(m.get(f))} is not finite", f"motor_cmd[{i}].{f}")
        return None
    return _first(obs, test, "CMD-003") or _ok(obs, "all values finite")


def _fits(side: str, qs: list[float], tol: float) -> bool:
    lo, hi = limits(side)
    return all(lo[i] - tol <= q <= hi[i] + tol for i, q in enumerate(qs[:HAND.motors]))


def _side_of(topic: str) -> str | None:
    return next((side for side in SIDES if topic == cmd_topic(side)), None)


def _other(side: str) -> str:
    return next(s for s in SIDES if s != side)


def _swapped(hand: str, topic: str) -> str:
    return f"commands for the {hand} hand published on {topic}: left/right swapped"


@observation_check("CMD-004")
def q_in_limits(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    tol = float(ctx.params.get("envelope", {}).get("q_tolerance", 0.01))

    def test(s: Sample, k: int) -> Any:
        side = _side_of(s.topic) or ctx.side
        qs = [num(m.get("q")) for m in s.msg.get("motor_cmd", [])]
        lo, hi = limits(side)
        for i, q in enumerate(qs[:HAND.motors]):
            if finite(q) and not lo[i] - tol <= q <= hi[i] + tol:  # a NaN is CMD-003's to report
                other = _other(side)
                diag = _swapped(other, s.topic) if _fits(other, qs, tol) else None
                return (f"motor_cmd[{i}].q = {fmt(q)} outside the {side} hand's limits [{fmt(lo[i])}, {fmt(hi[i])}]",
                        f"motor_cmd[{i}].q", diag)
        return None
    return _first(obs, test, "CMD-004") or _ok(obs, "every q inside the joint limits")


@observation_check("CMD-005")
def gains_in_envelope(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    env = ctx.params.get("envelope", {})
    kp_max, kd_max, tau_max = float(env.get("kp_max", 5)), float(env.get("kd_max", 1)), float(env.get("tau_max", 2))

    def test(s: Sample, k: int) -> Any:
        for i, m in enumerate(s.msg.get("motor_cmd", [])):
            kp, kd, tau = num(m.get("kp")), num(m.get("kd")), num(m.get("tau"))
            # a NaN or infinity is CMD-003's to report, once
            if finite(kp) and not 0 <= kp <= kp_max:
                return (f"motor_cmd[{i}].kp = {fmt(kp)} outside [0, {fmt(kp_max)}]", f"motor_cmd[{i}].kp")
            if finite(kd) and not 0 <= kd <= kd_max:
                return (f"motor_cmd[{i}].kd = {fmt(kd)} outside [0, {fmt(kd_max)}]", f"motor_cmd[{i}].kd")
            if finite(tau) and not abs(tau) <= tau_max:
                return (f"motor_cmd[{i}].tau = {fmt(tau)} outside [{fmt(-tau_max)}, {fmt(tau_max)}]",
                        f"motor_cmd[{i}].tau")
        return None
    return _first(obs, test, "CMD-005") or _ok(obs, f"kp in [0, {kp_max}], kd in [0, {kd_max}], |tau| <= {tau_max}")


@observation_check("CMD-006")
def reserve_zero(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    def test(s: Sample, k: int) -> Any:
        if any(s.msg.get("reserve", [])):
            return (f"reserve = {s.msg['reserve']}", "reserve")
        for i, m in enumerate(s.msg.get("motor_cmd", [])):
            if m.get("reserve"):
                return (f"motor_cmd[{i}].reserve = {m['reserve']}", f"motor_cmd[{i}].reserve")
        return None
    return _first(obs, test, "CMD-006") or _ok(obs, "reserve words zero")


@observation_check("CMD-007")
def right_topic(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    """Each command on a hand's topic fits that hand's limits; one that fits only the other hand's
    is a swap. Commands for the other hand on its own topic (a two-hand driver) are fine; but the
    run's hand must get commands on its own topic."""
    tol = float(ctx.params.get("envelope", {}).get("q_tolerance", 0.01))
    cmds = _commands(obs)
    if not cmds:
        return no_samples("HandCmd_", obs)
    groups = by_topic(cmds)
    topics = sorted(groups)
    counts = {t: len(groups[t]) for t in topics}
    for k in obs.judged("CMD-007", cmds):
        s = cmds[k]
        side = _side_of(s.topic)
        if side is None:
            return ObservationVerdict("failed", f"command {k} on unknown topic {s.topic!r}",
                                      evidence=where(s, k), measurements={"commands_by_topic": counts})
        qs = [num(m.get("q")) for m in s.msg.get("motor_cmd", [])]
        other = _other(side)
        if not _fits(side, qs, tol) and _fits(other, qs, tol):
            return ObservationVerdict(
                "failed", f"command {k}: commands for the {other} hand published on {s.topic} (its q fits the "
                f"{other} hand's joint limits, not the {side} hand's)", _swapped(other, s.topic),
                evidence=where(s, k), measurements={"commands_by_topic": counts})
    own = obs.plan.cmd_topic
    if own not in counts:
        return ObservationVerdict(
            "failed", f"no command on the {obs.plan.side} hand's topic {own}; {len(cmds)} on {', '.join(topics)}",
            f"the driver publishes on the {_other(obs.plan.side)} hand's topic only: if that is the hand it "
            f"drives, run with --side {_other(obs.plan.side)}",
            evidence=where(cmds[0], 0), measurements={"commands_by_topic": counts})
    return ObservationVerdict("passed", f"{len(cmds)} commands judged: on the topics of the hands they fit"
                              f"{_few(obs, len(cmds))}", measurements={"topics": topics, "commands_by_topic": counts})


@observation_check("CMD-008")
def cmd_rate(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    """The rate on the run's hand's topic (on the other hand's when the driver uses only that one:
    a swap is CMD-007's to report), from the commands' timestamps over the whole observation (a
    slow driver is observed until it has sent ``[params.observe] min_commands``)."""
    cmds = _commands(obs)
    mine = on_topics(cmds, lambda topic: topic == obs.plan.cmd_topic)
    topic = obs.plan.cmd_topic if mine or not cmds else cmds[0].topic
    timing = ctx.params.get("timing", {})
    return judge_rate(mine or cmds, "command", float(timing.get("min_cmd_rate_hz", 0.5)),
                      float(timing.get("rate_tolerance", 0.1)), obs.window[1] - obs.window[0], {"topic": topic},
                      silence_diagnosis(obs), late=harness_lateness(obs, *obs.window))
