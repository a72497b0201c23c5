"""STATE-*: what a hand or simulator (the IUT) publishes while the harness commands it.

The observation holds the states the IUT published on every state topic the adapter reads (both
hands', both names, A10), ``plan.state_topics`` being the ones this run expects. The hand's
states are those on the expected topics; when there are none but states on another state topic
fit this hand's joint limits, those are this hand's states published on the wrong topic: the
checks judge them all the same, and STATE-007 says "the left hand's states are published on
rt/dex3/right/state" (as CMD-007 does for commands)."""

from __future__ import annotations

from bisect import bisect_right
from typing import Any

from conformance.checks.base import CheckContext, observation_check
from conformance.checks.observation import (
    BulkSamples,
    Observation,
    ObservationVerdict,
    Sample,
    harness_lateness,
    missed_by_lateness,
)
from conformance.checks.roles.common import Motion, by_topic, judge_rate, no_samples, num, on_topics, times, where
from conformance.codec.mode import RisMode
from conformance.hand.model import HAND, SIDES, PressureClass, classify_pressure, limits, state_topics

# Pressure sensor counts the sources use: seed (6 fingertip arrays), Python SDK (7), C++ (9).
SENSOR_COUNTS = (6, 7, 9)


ALL_STATE_TOPICS = tuple(t for side in SIDES for t in state_topics(side))


def _fit(side: str, s: Sample, tol: float = 0.01) -> bool:
    lo, hi = limits(side)
    qs = _q(s)[:HAND.motors]
    return bool(qs) and all(lo[i] - tol <= q <= hi[i] + tol for i, q in enumerate(qs))


def _side_of(topic: str) -> str | None:
    return next((side for side in SIDES if topic in state_topics(side)), None)


def stray_states(obs: Observation) -> dict[str, list[Sample]]:
    """The IUT's states on state topics the run does not expect, by topic."""
    return {topic: got for topic, got in by_topic(obs.from_iut()).items()
            if topic in ALL_STATE_TOPICS and topic not in obs.plan.state_topics}


def _misplaced(obs: Observation) -> list[Sample]:
    """This hand's states published on a topic the run does not expect (see the module doc):
    only when none came on the expected topics, from the topic whose states fit this hand best."""
    best: list[Sample] = []
    for got in stray_states(obs).values():
        mine = _fitting(obs.plan.side, got)
        if mine * 2 > len(got) and mine > len(best):
            best = got
    return best


def _fitting(side: str, states: Any, tol: float = 0.01) -> int:
    """How many of ``states`` fit ``side``'s joint limits (:func:`_fit`; a bulk reader's common
    states from their q column, the others one by one)."""
    cols = states.q_columns if isinstance(states, BulkSamples) else None
    if cols is None:
        return sum(1 for s in states if _fit(side, s, tol))
    import numpy as np

    common, q = cols("HandState_")
    if q.shape[1] != HAND.motors:
        return sum(1 for s in states if _fit(side, s, tol))
    lo, hi = limits(side)
    low, high = np.array([x - tol for x in lo]), np.array([x + tol for x in hi])
    fits = ((low <= q[common]) & (q[common] <= high)).all(axis=1)  # NaN compares False: does not fit
    return int(fits.sum()) + sum(1 for k in np.flatnonzero(~common).tolist() if _fit(side, states[k], tol))


def _states(obs: Observation) -> list[Sample]:
    own = on_topics(obs.from_iut(), lambda topic: topic in obs.plan.state_topics)
    return own or _misplaced(obs)


@observation_check("STATE-001")
def lengths(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    states = _states(obs)
    if not states:
        return no_samples("HandState_")
    for k in obs.judged("STATE-001", states):  # every state, or those a bulk reader's screen left
        s = states[k]
        n, p = len(s.msg.get("motor_state", [])), len(s.msg.get("press_sensor_state", []))
        if n != HAND.motors or p not in SENSOR_COUNTS:
            return ObservationVerdict("failed", f"state {k}: {n} motor states and {p} pressure sensors "
                                      f"(expected {HAND.motors} and one of {SENSOR_COUNTS})",
                                      evidence=where(s, k))
    return ObservationVerdict("passed", f"{len(states)} states with the right lengths",
                              measurements={"states": len(states)})


def _q(s: Sample) -> list[float]:
    return [num(m.get("q")) for m in s.msg.get("motor_state", [])]


def _clamped(side: str, target: list[float]) -> list[float]:
    lo, hi = limits(side)
    return [min(max(q, lo[i]), hi[i]) for i, q in enumerate(target[:HAND.motors])]


def _unclamped(q: float, commanded: float, limit: float) -> bool:
    """q lies past the limit a commanded target beyond it was clamped to, on the target's side, and
    near that target: no farther from it than the limit is (an overshoot of up to 100 %)."""
    past = commanded < limit and q < limit or commanded > limit and q > limit
    return commanded != limit and past and abs(q - commanded) <= abs(commanded - limit)


def _refusal_of(msg: dict[str, Any]) -> Any:
    """The hand's refusal of a sent command (JSON mapping; ``conformance.hand.command``, a hand's
    A22 choice: refuse), or None when the hand must follow it (also when it is no HandCmd_ at all)."""
    from conformance.hand.command import HAND_NEGATIVE_GAINS, command_refusal
    from conformance.idl import hand_cmd_from_json

    try:
        cmd = hand_cmd_from_json(msg)
    except (KeyError, IndexError, TypeError, ValueError, AttributeError):
        return None
    return command_refusal(cmd, negative_gains=HAND_NEGATIVE_GAINS)


def refused(s: Sample) -> bool:
    """Whether the hand must refuse command ``s`` (:func:`_refusal_of`, as the simulated hand and
    the hand fuzzer apply it): a refused command moves no joint (P-BRIDGE-2), so it sets no target.
    A message that does not map to a HandCmd_ at all is judged as before, by the q it holds."""
    return _refusal_of(s.msg) is not None


def _refused_indices(obs: Observation, sent: Any) -> set[int]:
    """The indices of the commands in ``sent`` the hand must refuse (:func:`refused`): of a bulk
    reader's, only those its screen flags (``STATE-002:refused``) are asked, the others are accepted."""
    return {int(k) for k in obs.judged("STATE-002:refused", sent) if refused(sent[int(k)])}


def _phases(sent: list[Sample], end: float, skip: set[int]) -> list[tuple[float, float, list[float]]]:
    """(start, end, commanded q) for each run of identical commanded targets; the commands of
    ``skip`` (refused, :func:`_refused_indices`) set none: a phase goes on through them."""
    phases: list[tuple[float, float, list[float]]] = []
    accepted = [k for k in range(len(sent)) if k not in skip]
    for n, k in enumerate(accepted):
        s = sent[k]
        target = [num(m.get("q")) for m in s.msg.get("motor_cmd", [])]
        until = sent[accepted[n + 1]].t if n + 1 < len(accepted) else end
        if phases and phases[-1][2] == target:
            phases[-1] = (phases[-1][0], until, target)
        else:
            phases.append((s.t, until, target))
    return phases


def _follows_past_limit(inside: list[Sample], i: int, commanded: float, limit: float) -> bool:
    """Joint i ends its phase (the last state of ``inside``) past the limit, near the commanded
    target beyond it (:func:`_unclamped`): a hand that does not clamp. Judged at the phase's end,
    not at the first bad state: a hand reporting degrees passes near such a target on its way
    (and is not following it), but ends far from it."""
    q = _q(inside[-1])
    return i < len(q) and _unclamped(q[i], commanded, limit)


@observation_check("STATE-002")
def tracks_commands(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    """For each run of identical commanded targets (clamped into the joint limits, P-HAND-3), every
    joint approaches and settles (``Motion``, [params.motion]): from ``settle_s`` after the target
    was set it stays within ``settle_tolerance`` of it; before, it gets no farther from it than it
    was at the first state of the run, plus ``approach_tolerance``. The curve is not judged. A
    command the hand must refuse (:func:`refused`, P-BRIDGE-2: a NaN target, say) moves no joint:
    it sets no target, and the run of the target before it goes on through it."""
    states, sent = _states(obs), obs.sent()
    if not states:
        return no_samples("HandState_")
    if not sent:
        return ObservationVerdict("skipped", "the harness sent no commands in this observation")
    motion = Motion.from_params(ctx.params)
    skip = _refused_indices(obs, sent)
    screened = _phase_screen(obs.plan.side, states, sent, obs.window[1], motion, skip)
    if screened is not None:  # a bulk reader's columns: only the phases the screen flags are judged here
        flagged, judged, settled = screened
        for _p, (start, _end, commanded, inside, judged_p, settled_p) in flagged:
            bad = _phase_failure(obs, motion, start, commanded, inside, judged_p, settled_p)
            if bad is not None:
                return bad
    else:
        judged = settled = 0
        ts = [s.t for s in states]
        ordered = all(a <= b for a, b in zip(ts, ts[1:]))  # states in time order: each phase by bisection
        for start, end, commanded in _phases(sent, obs.window[1], skip):
            inside = (states[bisect_right(ts, start):bisect_right(ts, end)] if ordered
                      else [s for s in states if start < s.t <= end])
            if not inside:
                continue
            judged += 1
            settled += end - start >= motion.settle_s
            bad = _phase_failure(obs, motion, start, commanded, inside, judged, settled)
            if bad is not None:
                return bad
    return ObservationVerdict("passed", f"every joint approached its target in {judged} phases and settled within "
                              f"{motion.settle_tolerance} rad in {settled} ({len(states)} states)",
                              measurements={"phases": judged, "settled_phases": settled, "states": len(states)})


def _phase_failure(obs: Observation, motion: Motion, start: float, commanded: list[float], inside: Any, judged: int,
                   settled: int) -> ObservationVerdict | None:
    """STATE-002 on one phase (its states ``inside``, not empty): the first state and joint that
    does not approach or settle, or None."""
    target = _clamped(obs.plan.side, commanded)
    # each joint's distance at the first state that reports it (a malformed or shorter first
    # state, STATE-001's to report, must not leave later joints without a starting distance)
    d0: list[float] = []
    for first in inside:
        d0 += [abs(q - target[i]) for i, q in enumerate(_q(first)[:len(target)]) if i >= len(d0)]
        if len(d0) >= len(target):
            break
    for k, s in enumerate(inside):
        since = s.t - start
        for i, q in enumerate(_q(s)[:len(target)]):
            d, bound = abs(q - target[i]), motion.bound(since, d0[i])
            if not d <= bound:
                clamp = f" (commanded {commanded[i]:.3f}, clamped)" if commanded[i] != target[i] else ""
                what = (f"{d:.3f} rad from it {since:.2f} s after it was set (must settle within "
                        f"{motion.settle_tolerance} rad by {motion.settle_s} s)") if motion.settled(since) else (
                        f"{d:.3f} rad from it {since:.2f} s after it was set, farther than the {d0[i]:.3f} rad "
                        f"it started from plus {motion.approach_tolerance} rad")
                diag = "the joint does not approach and settle at the commanded position"
                if _follows_past_limit(inside, i, commanded[i], target[i]):
                    diag = (f"the hand follows a target beyond the joint limit ({commanded[i]:.3f}) without "
                            f"clamping it to {target[i]} (P-HAND-3)")
                return ObservationVerdict("failed", f"joint {i} ({HAND.joints[i]}): target {target[i]:.3f}"
                                          f"{clamp}, {what}", diag, evidence=where(s, k, f"motor_state[{i}].q"),
                                          measurements={"phases": judged, "settled_phases": settled})
    return None


# A margin for the STATE-002 screen (rad and s): a state within it of its bound, or a phase within
# it of the settle time, is flagged and judged by the check itself.
_SCREEN_MARGIN = 1e-9


def _phase_screen(side: str, states: Any, sent: Any, end: float, motion: Motion, skip: set[int]) -> Any:
    """STATE-002's phases from a bulk reader's columns (numpy): ``(flagged, judged, settled)`` where
    ``flagged`` yields, in order, the phases a state of which could fail the rule, each as ``(index,
    (start, end, commanded, inside, judged so far, settled so far))`` for :func:`_phase_failure`,
    and ``judged``/``settled`` count every phase as the check's loop does. None (the check's loop
    judges every phase) unless every state and command has the common layout and the states are in
    time order with the phases' states one after another (what a capture gives)."""
    import numpy as np

    state_cols = states.q_columns if isinstance(states, BulkSamples) else None
    runs = _phase_runs(sent, end, skip)
    if state_cols is None or runs is None:
        return None
    s_ok, q = state_cols("HandState_")
    first, last, starts, ends, cq = runs
    if not s_ok.all() or q.shape[1] != cq.shape[1]:
        return None
    ts = states.times()
    if np.any(np.diff(ts) < 0):
        return None
    lo_i, hi_i = np.searchsorted(ts, starts, "right"), np.searchsorted(ts, ends, "right")
    full = hi_i > lo_i
    if np.any(lo_i[full][1:] < hi_i[full][:-1]):  # phases' states overlap: the loop judges them
        return None
    judged_upto = np.cumsum(full)
    settled_upto = np.cumsum(full & (ends - starts >= motion.settle_s))
    lo, hi = (np.array(x, dtype=np.float64) for x in limits(side))
    target = np.minimum(np.maximum(cq[last], lo), hi)
    phase_of = np.full(len(ts), -1, dtype=np.int64)  # each state's phase (-1: in none, not judged)
    which = np.flatnonzero(full)
    counts = hi_i[which] - lo_i[which]
    phase_of[_ranges(lo_i[which], counts)] = np.repeat(which, counts)
    judged_states = np.flatnonzero(phase_of >= 0)
    ph = phase_of[judged_states]
    with np.errstate(invalid="ignore"):
        d = np.abs(q[judged_states] - target[ph])
        d0 = np.abs(q[lo_i[ph]] - target[ph])
        since = ts[judged_states] - starts[ph]
        approach = np.maximum(d0, motion.settle_tolerance) + motion.approach_tolerance
        near_settled = (since >= motion.settle_s - _SCREEN_MARGIN)[:, None]
        bound = np.where(near_settled, np.minimum(approach, motion.settle_tolerance), approach)
        bad = ~(d <= bound - _SCREEN_MARGIN)
    bad_phases = np.unique(ph[bad.any(axis=1)]).tolist()

    def flagged() -> Any:  # made one by one: the check stops at the first that fails
        for p in bad_phases:
            commanded = [num(m.get("q")) for m in sent[int(last[p])].msg.get("motor_cmd", [])]
            start = sent[int(first[p])].t
            stop = sent[int(first[p + 1])].t if p + 1 < len(first) else end
            yield p, (start, stop, commanded, states[int(lo_i[p]):int(hi_i[p])], int(judged_upto[p]),
                      int(settled_upto[p]))
    total = int(judged_upto[-1]) if len(judged_upto) else 0
    return flagged(), total, int(settled_upto[-1]) if len(settled_upto) else 0


def _phase_runs(sent: Any, end: float, skip: set[int]) -> Any:
    """:func:`_phases` from a bulk reader's columns: ``(first, last, starts, ends, q)``, the index of
    each phase's first and last command (of those not in ``skip``), its start and end, and every
    command's q (float64), or None unless every command has the common layout."""
    import numpy as np

    cmd_cols = sent.q_columns if isinstance(sent, BulkSamples) else None
    if cmd_cols is None:
        return None
    c_ok, cq = cmd_cols("HandCmd_")
    if not c_ok.all() or not len(cq) or cq.shape[1] != HAND.motors:
        return None
    tc = sent.times()
    acc = np.setdiff1d(np.arange(len(cq)), np.fromiter(skip, dtype=np.int64, count=len(skip)))
    aq = cq[acc]  # the accepted commands' targets: all finite (a refused command sets none)
    new = np.ones(len(aq), dtype=bool)  # a run of identical targets
    new[1:] = np.any(aq[1:] != aq[:-1], axis=1)
    first_a = np.flatnonzero(new)
    last_a = np.append(first_a[1:] - 1, len(aq) - 1) if len(aq) else first_a
    first, last = acc[first_a], acc[last_a]
    return first, last, tc[first], np.append(tc[first[1:]], end), cq


def _phase_at(sent: Any, end: float, t: float, skip: set[int]) -> tuple[float, float] | None:
    """(start, end) of the first phase (:func:`_phases`) holding ``t`` (start < t <= end), or None."""
    import numpy as np

    runs = _phase_runs(sent, end, skip)
    if runs is None:
        return next(((a, b) for a, b, _ in _phases(sent, end, skip) if a < t <= b), None)
    _first, _last, starts, ends, _q = runs
    hit = np.flatnonzero((starts < t) & (t <= ends))
    return (float(starts[hit[0]]), float(ends[hit[0]])) if len(hit) else None


def _between(states: Any, a: float, b: float) -> list[Sample]:
    """The states with a < t <= b, in order."""
    if not isinstance(states, BulkSamples):
        return [x for x in states if a < x.t <= b]
    import numpy as np

    ts = states.times()
    return [states[int(k)] for k in np.flatnonzero((ts > a) & (ts <= b))]


def _ranges(starts: Any, counts: Any) -> Any:
    """The concatenation of ``arange(s, s + c)`` for each start and count (numpy, no loop)."""
    import numpy as np

    total = int(counts.sum())
    if not total:
        return np.zeros(0, dtype=np.int64)
    offsets = np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(starts, counts) + (np.arange(total) - offsets)


def _beyond(sent: Any, lo: list[float], hi: list[float]) -> int:
    """How many commands have a target beyond the joint limits ``lo``..``hi`` (a NaN included)."""
    def one(c: Sample) -> bool:
        return any(not lo[i] <= num(m.get("q")) <= hi[i] for i, m in enumerate(c.msg.get("motor_cmd", [])[:HAND.motors]))
    cols = sent.q_columns if isinstance(sent, BulkSamples) else None
    if cols is None:
        return sum(one(c) for c in sent)
    import numpy as np

    common, q = cols("HandCmd_")  # a bulk reader's: q of the common layout in bulk, the others one by one
    if q.shape[1] != HAND.motors:
        return sum(one(c) for c in sent)
    inside = (np.array(lo) <= q[common]) & (q[common] <= np.array(hi))  # NaN compares False: beyond
    return int((~inside.all(axis=1)).sum()) + sum(one(sent[int(k)]) for k in np.flatnonzero(~common))


def _commanded_before(sent: list[Sample], t: float) -> Sample | None:
    ts = sent.times() if isinstance(sent, BulkSamples) else None
    if ts is not None:  # a bulk reader's commands: by bisection when in time order, as the loop finds
        import numpy as np

        if not np.any(np.diff(ts) < 0):
            k = int(np.searchsorted(ts, t, "left"))
            return sent[k - 1] if k else None
    last = None
    for c in sent:
        if c.t >= t:
            break
        last = c
    return last


@observation_check("STATE-003")
def q_in_limits(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    """Every reported q inside the joint limits, also while the plan commands targets beyond them
    (a hand that follows such a target instead of clamping it is diagnosed as such)."""
    states = _states(obs)
    if not states:
        return no_samples("HandState_")
    tol = float(ctx.params.get("envelope", {}).get("q_tolerance", 0.01))
    lo, hi = limits(obs.plan.side)
    sent = obs.sent()
    beyond = _beyond(sent, lo, hi)
    for k in obs.judged(f"STATE-003:{obs.plan.side}", states):  # see Observation.judged
        s = states[k]
        for i, q in enumerate(_q(s)[:HAND.motors]):
            if not lo[i] - tol <= q <= hi[i] + tol:
                diag = None
                c = _commanded_before(sent, s.t)
                phase = _phase_at(sent, obs.window[1], s.t, _refused_indices(obs, sent))
                if c is not None and phase is not None and i < len(c.msg.get("motor_cmd", [])):
                    tq = num(c.msg["motor_cmd"][i].get("q"))
                    inside = _between(states, phase[0], phase[1])
                    if _follows_past_limit(inside, i, tq, lo[i] if q < lo[i] else hi[i]):
                        diag = (f"the hand follows a target beyond the joint limit ({tq:.3f}) without clamping it "
                                f"into [{lo[i]}, {hi[i]}] (P-HAND-3)")
                return ObservationVerdict("failed", f"state {k}: motor_state[{i}].q = {q:.4f} outside "
                                          f"[{lo[i]}, {hi[i]}]", diag, evidence=where(s, k, f"motor_state[{i}].q"),
                                          measurements={"states": len(states), "commands_beyond_limits": beyond})
    return ObservationVerdict("passed", f"{len(states)} states inside the {obs.plan.side} limits ({beyond} of "
                              f"{len(sent)} commands had targets beyond them)",
                              measurements={"states": len(states), "commands_beyond_limits": beyond})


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
    done = 0
    for k in [*obs.judged("STATE-004", states), len(states)]:
        # the states a bulk reader's screen passed over (Observation.judged): every reading valid
        valid, no_value = _unflagged_readings(states, done, k)
        counts[PressureClass.VALID.value] += valid
        counts[PressureClass.NO_VALUE.value] += no_value
        done = k + 1
        if k == len(states):
            break
        s = states[k]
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


def first_timed_out(obs: Observation, states: Any, when: Any) -> Sample | None:
    """The first of the states whose time ``when`` accepts that reports a timeout (of those a bulk
    reader's screen leaves: the others report none)."""
    for k in obs.judged("STATE-005", states):
        s = states[k]
        if when(s.t) and _timed_out(s):
            return s
    return None


def seen_after(states: Any, t_last: float) -> float:
    """How long after ``t_last`` the last of the states later than it came (0: none came)."""
    ts = times(states)
    if isinstance(states, BulkSamples):
        import numpy as np

        later = np.flatnonzero(ts > t_last)
        return float(ts[later[-1]]) - t_last if len(later) else 0.0
    after = [t for t in ts if t > t_last]
    return after[-1] - t_last if after else 0.0


def _latest(samples: Any) -> float:
    return float(samples.times().max()) if isinstance(samples, BulkSamples) else max(s.t for s in samples)


def _unflagged_readings(states: Any, a: int, b: int) -> tuple[int, int]:
    """(valid, no-value): the pressure readings of the states ``a:b``, which a bulk reader's screen
    passed over (every reading valid or the no-value marker; its columns count them)."""
    got = states.readings(a, b) if isinstance(states, BulkSamples) else None
    if got is not None:
        return got[0] - got[1], got[1]
    kinds = [classify_pressure(num(v)).kind for x in states[a:b] for p in x.msg.get("press_sensor_state", [])
             for v in p.get("pressure", [])]
    if PressureClass.OUT_OF_SPEC in kinds:  # a screen that is not conservative: a harness bug, said so
        raise AssertionError("STATE-004: a state its screen passed over has an out-of-spec reading")
    return kinds.count(PressureClass.VALID), kinds.count(PressureClass.NO_VALUE)


def _timed_out(s: Sample) -> bool:
    ms = s.msg.get("motor_state", [])
    return bool(ms) and all(RisMode.from_byte(int(m.get("mode", 0)) & 0xFF).timeout for m in ms)


@observation_check("STATE-005")
def timeout_reported(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    """The timeout is reported between ``timeout_s`` - and + ``timeout_tolerance_s`` after the last
    command, both times the samples' source times; a report later than that by no more than the
    harness itself was late in the window (``harness_lateness``) is inconclusive, not failed."""
    timing: dict[str, Any] = ctx.params.get("timing", {})
    limit, tol = float(timing.get("timeout_s", 1.0)), float(timing.get("timeout_tolerance_s", 0.25))
    sent, states = obs.sent(), _states(obs)
    if not sent:
        return ObservationVerdict("skipped", "the harness sent no commands in this observation")
    if not states:
        return no_samples("HandState_")
    t_last = _latest(sent)
    early = first_timed_out(obs, states, lambda t: t <= t_last)
    if early is not None:
        return ObservationVerdict("failed", "timeout reported while commands were still arriving",
                                  evidence=where(early, 0))
    hit = first_timed_out(obs, states, lambda t: t > t_last)
    if hit is None:
        seen = seen_after(states, t_last)
        late = harness_lateness(obs, t_last, t_last + seen)
        m = {"seen_s": round(seen, 4), "limit_s": limit, "tolerance_s": tol, **late}
        if missed_by_lateness(seen - limit - tol, late):
            return ObservationVerdict("inconclusive", f"no timeout reported within {seen:.2f} s after the last "
                                      f"command (limit {limit} s + {tol} s), but the harness itself was up to "
                                      f"{late['harness_late_s']:.3f} s late then: too busy to judge", measurements=m)
        return ObservationVerdict("failed", f"no timeout reported within {seen:.2f} s after the last command "
                                  f"(limit {limit} s + {tol} s)", "timeout protection not implemented or not reported",
                                  measurements=m)
    latency = hit.t - t_last
    late = harness_lateness(obs, t_last, hit.t)
    m = {"latency_s": round(latency, 4), "limit_s": limit, "tolerance_s": tol, **late}
    if not limit - tol <= latency <= limit + tol:
        if missed_by_lateness(latency - limit - tol, late):
            return ObservationVerdict("inconclusive", f"timeout reported {latency:.3f} s after the last command "
                                      f"(expected {limit} s +- {tol} s), but the harness itself was up to "
                                      f"{late['harness_late_s']:.3f} s late then: too busy to judge", measurements=m,
                                      evidence=where(hit, 0))
        return ObservationVerdict("failed", f"timeout reported {latency:.3f} s after the last command "
                                  f"(expected {limit} s +- {tol} s)", measurements=m, evidence=where(hit, 0))
    return ObservationVerdict("passed", f"timeout reported after {latency:.3f} s", measurements=m)


@observation_check("STATE-006")
def state_rate(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    timing = ctx.params.get("timing", {})
    return judge_rate(_states(obs), "state", float(timing.get("min_rate_hz", 1.0)),
                      float(timing.get("rate_tolerance", 0.1)), obs.window[1] - obs.window[0],
                      late=harness_lateness(obs, *obs.window))


@observation_check("STATE-007")
def right_topic(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    """The hand's states come on a state topic the run expects (its own side's, the selected
    name or either, A10); states on the other hand's topic are fine when its own come too (a
    process serving both hands)."""
    side, own = obs.plan.side, on_topics(obs.from_iut(), lambda topic: topic in obs.plan.state_topics)
    stray = stray_states(obs)
    groups = by_topic(obs.from_iut())
    counts = {t: len(groups[t]) for t in ALL_STATE_TOPICS if t in groups}
    expected = " or ".join(obs.plan.state_topics)
    if own:
        return ObservationVerdict("passed", f"{len(own)} states on {', '.join(sorted(by_topic(own)))}",
                                  measurements={"states_by_topic": counts})
    if not stray:
        return no_samples("HandState_")
    mine = _misplaced(obs)
    if mine:
        topic = mine[0].topic
        if _side_of(topic) == side:
            why = f"{topic} is the other name of the {side} hand's state topic (A10), but the run expects {expected}"
        else:
            why = f"{topic} is the {_side_of(topic)} hand's state topic"
        return ObservationVerdict("failed", f"no state on {expected}; {len(mine)} states that fit the {side} hand's "
                                  f"joint limits on {topic}: {why}",
                                  f"the {side} hand's states are published on {topic}",
                                  evidence=where(mine[0], 0), measurements={"states_by_topic": counts})
    topics = ", ".join(sorted(stray))
    return ObservationVerdict("failed", f"no state on {expected}; states on {topics} only, and they do not fit the "
                              f"{side} hand's joint limits", "the IUT publishes another hand's states only: if that "
                              "is the hand under test, run with its --side", measurements={"states_by_topic": counts})


@observation_check("STATE-008")
def invalid_commands_move_nothing(obs: Observation, ctx: CheckContext) -> ObservationVerdict:
    """An invalid command moves no joint (P-STATE-4): for each run of sent commands the hand must
    refuse (``conformance.hand.command.command_refusal``: one per rule in the hand-timeout plan),
    after a valid target held for ``settle_s`` or more (so a conforming hand is settled within
    ``settle_tolerance`` of it), no joint moves more than twice ``settle_tolerance`` from where it
    was when the run began, until the next valid command. Movement, not the distance to the target,
    is judged, so a hand that reports other units or never drives (STATE-002/003's to report) is
    not blamed here. A joint that moves is blamed on the refused command last sent before that
    state, and the rule it broke is named."""
    states, sent = _states(obs), list(obs.sent())
    if not sent:
        return ObservationVerdict("skipped", "the harness sent no commands in this observation")
    if not states:
        return no_samples("HandState_")
    motion = Motion.from_params(ctx.params)
    bound = 2 * motion.settle_tolerance
    # only the commands a bulk reader's screen flags can be refused (STATE-002's screen, the same rule)
    refusals: list[Any] = [None] * len(sent)
    for k in obs.judged("STATE-002:refused", sent):
        refusals[int(k)] = _refusal_of(sent[int(k)].msg)
    ts = [s.t for s in states] if any(r is not None for r in refusals) else []
    judged: list[str] = []
    k = 0
    while k < len(sent):
        if refusals[k] is None:
            k += 1
            continue
        j = k
        while j + 1 < len(sent) and refusals[j + 1] is not None:
            j += 1
        until = sent[j + 1].t if j + 1 < len(sent) else obs.window[1]
        first, held = k - 1, [num(m.get("q")) for m in sent[k - 1].msg.get("motor_cmd", [])] if k else None
        while first > 0 and refusals[first - 1] is None and \
                [num(m.get("q")) for m in sent[first - 1].msg.get("motor_cmd", [])] == held:
            first -= 1
        lo = bisect_right(ts, sent[k].t)
        if held is None or sent[k].t - sent[first].t < motion.settle_s or lo == 0:
            k = j + 1  # no settled valid target before the run (or no state yet): not judged here
            continue
        q0 = _q(states[lo - 1])
        run = sent[k:j + 1]
        judged += [r.rule.value for r in refusals[k:j + 1]]
        for n, s in enumerate(states[lo:bisect_right(ts, until)], lo):
            for i, q in enumerate(_q(s)[:len(q0)]):
                if abs(q - q0[i]) <= bound:
                    continue
                blamed = max((c for c in run if c.t < s.t), key=lambda c: c.t, default=run[0])
                why = refusals[k + run.index(blamed)]
                return ObservationVerdict(
                    "failed", f"joint {i} ({HAND.joints[i]}) moved {abs(q - q0[i]):.3f} rad (from {q0[i]:.3f} to "
                    f"{q:.3f}; at most {bound:g}) {s.t - blamed.t:.3f} s after an invalid command the hand must "
                    f"refuse: rule {why.rule.value} ({why.message})",
                    "the hand follows an invalid command", evidence=where(s, n, f"motor_state[{i}].q"),
                    measurements={"rule": why.rule.value})
        k = j + 1
    if not judged:
        return ObservationVerdict("skipped", "no command the hand must refuse was sent after a settled valid target"
                                  + (" (--allow-hardware: only commands inside the safety envelope are sent)"
                                     if not any(r is not None for r in refusals) else ""))
    rules = list(dict.fromkeys(judged))
    return ObservationVerdict("passed", f"no joint moved for the invalid commands (rules {', '.join(rules)}): each "
                              f"stayed within {bound:g} rad of where it was", measurements={"rules": rules})
