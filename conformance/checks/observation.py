"""What DDS-role checks read: an :class:`Observation` recorded by an adapter, as plain data.

The contract with the DDS / simulator adapters (they do the I/O; the checks stay pure):

- An adapter that can play a role exposes ``roles: frozenset[str]`` (``"controller"``: the IUT
  is a driver and the harness plays the hand; ``"hand"``: the IUT is a hand or simulator and the
  harness plays the controller; ``"bridge"``: DDS in, RS485 frames out) and
  ``observe(plan: ObservationPlan) -> Observation``.
- ``observe`` runs the plan's stimulus (``plan.commands``, each at its offset from the start of
  the window, on ``plan.cmd_topic``), records for ``plan.duration_s`` and then, while fewer than
  ``plan.min_iut_samples`` samples have come from the IUT, on until ``plan.max_duration_s``
  (:func:`observation_done`: a bounded wait, so a slow driver is judged on enough commands and
  a fast one is not kept longer than ``duration_s``), and returns
  every sample it saw with its monotonic timestamp, the samples it sent, the RS485 frames it read,
  and the type name and XTypes identifiers each remote endpoint announced in discovery.
- It raises the adapter failures of ``conformance.iut`` (``IutUnreachable`` when
  nothing could be started or nothing was ever discovered within its bound, ``IutTimeout`` when a
  peer discovered before is gone); a failure's ``details`` go into the report.

:func:`plan_for` builds the plans the catalogue's observation checks name (``observe:PLAN``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

from conformance.codec.mode import RisMode
from conformance.hand.model import HAND, cmd_topic, limits, state_topics
from conformance.hand.model import SIDES as HAND_SIDES


@dataclass(frozen=True)
class Sample:
    """One DDS sample: monotonic time ``t`` (s), topic, the JSON mapping of the message
    (``conformance.idl.jsonmap``), and who wrote it (``iut`` or ``harness``). ``t`` is the
    sample's source time (when its writer wrote it, on the harness's monotonic clock) where the
    adapter knows it, so a timing is measured between writes, not between the harness's wake-ups;
    ``t_rx`` is when the harness took it (None: not known, or the same as ``t``)."""

    t: float
    topic: str
    msg: dict[str, Any]
    writer: str = "iut"
    t_rx: float | None = None


@dataclass(frozen=True)
class WireFrame:
    """Bytes the IUT wrote on the serial line at monotonic time ``t`` (one 20-byte frame when the
    adapter's stream reader framed them, else the raw run the reader discarded, with its
    ``reason``: ``noise``, ``crc`` or ``truncated``), and the index of the harness command
    (``ObservationPlan.commands``) last sent before them."""

    t: float
    data: str  # hex
    after_command: int | None = None
    reason: str | None = None  # None: a frame with a valid header and CRC


@dataclass(frozen=True)
class AnnouncedType:
    """What one remote endpoint announced in discovery (None: no type information sent)."""

    topic: str
    type_name: str
    minimal: str | None = None
    complete: str | None = None
    kind: str = "writer"  # writer | reader
    names: tuple[str, ...] | None = None  # only the complete identifier differs: the names that do (None: unknown)


@dataclass(frozen=True)
class IutEndpoint:
    """One endpoint of the IUT's participants as discovery saw it, on any topic, and whether one
    of the harness's endpoints matched it (a reader of the IUT no harness writer matched gets
    nothing: on a misspelled topic, say)."""

    topic: str
    kind: str  # writer | reader
    type_name: str
    matched: bool = False


@dataclass(frozen=True)
class PlannedCommand:
    """A HandCmd_ the harness sends at ``at_s`` after the window opens; ``valid`` says whether a
    conforming bridge must actuate it (bridge plan)."""

    at_s: float
    msg: dict[str, Any]
    valid: bool = True
    label: str = ""


@dataclass(frozen=True)
class ObservationPlan:
    name: str  # controller | hand | hand-timeout | bridge
    side: str
    duration_s: float
    cmd_topic: str
    state_topics: tuple[str, ...]
    commands: tuple[PlannedCommand, ...] = ()
    min_iut_samples: int = 0  # record past duration_s until this many samples came from the IUT ...
    max_duration_s: float | None = None  # ... or this long (the cap); None: duration_s exactly
    # the plan to run before this one is run again (an inconclusive check's repeat): one that puts
    # the IUT back where the first run found it (hand-timeout: a hand in timeout, cleared)
    before_repeat: str | None = None


def observation_done(plan: ObservationPlan, elapsed_s: float, iut_samples: int) -> bool:
    """Whether an observation of ``plan`` that has recorded ``iut_samples`` samples from the IUT
    after ``elapsed_s`` seconds is complete: never before ``duration_s``, then as soon as
    ``min_iut_samples`` have come, and at ``max_duration_s`` whatever came (pure: the adapter
    asks it while it records)."""
    if elapsed_s < plan.duration_s:
        return False
    cap = plan.duration_s if plan.max_duration_s is None else max(plan.duration_s, plan.max_duration_s)
    return iut_samples >= plan.min_iut_samples or elapsed_s >= cap


@runtime_checkable
class BulkSamples(Protocol):
    """Samples a bulk reader hands the checks in place of a list (``capture validate`` of a long
    pcap: ``conformance.capture.pcap_validate.View``): a sequence of :class:`Sample` (len,
    indexing, slices, iteration) that also answers the checks' questions over a whole stream from
    columns, each exactly as the check's own loop over the samples would. A check asks
    ``isinstance(samples, BulkSamples)`` and otherwise runs that loop; this class is the one list
    of the questions."""

    def __len__(self) -> int: ...
    def __getitem__(self, k: Any) -> Any: ...
    def __iter__(self) -> Any: ...

    def select(self, writer: str, topic_prefix: str = "") -> BulkSamples:
        """The samples of ``writer`` (``iut``/``harness``) on topics starting with ``topic_prefix``."""
        ...

    def by_topic(self, keep: Callable[[str], bool]) -> BulkSamples:
        """The samples whose topic ``keep`` accepts."""
        ...

    def topic_groups(self) -> dict[str, BulkSamples]:
        """The samples by topic, the topics in the order they first appear."""
        ...

    def times(self) -> Any:
        """The samples' times, a numpy float64 column."""
        ...

    def flagged(self, bit: int) -> list[int]:
        """The indices of the samples whose screen flags (``conformance.capture.screens``) have ``bit``."""
        ...

    def q_columns(self, kind: str) -> tuple[Any, Any]:
        """(common, q): which samples are ``kind`` in the common layout, and their q (float64)."""
        ...

    def readings(self, a: int, b: int) -> tuple[int, int] | None:
        """(all, no-value) pressure readings of the samples ``a:b``; None if one is not common."""
        ...


@dataclass
class Observation:
    plan: ObservationPlan
    window: tuple[float, float]  # monotonic start and end
    # everything seen, both writers; a bulk reader passes a BulkSamples instead of a list
    samples: list[Sample] = field(default_factory=list)
    frames: list[WireFrame] = field(default_factory=list)
    announced: list[AnnouncedType] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)  # what the adapter saw go wrong (discarded runs, unsent commands)
    unsent: tuple[int, ...] = ()  # plan commands the adapter did not send (safety envelope, allow_hardware)
    endpoints: list[IutEndpoint] = field(default_factory=list)  # the IUT's, any topic (DDS adapters; else empty)
    # A bulk reader's screen (``capture validate`` of a long pcap): ``screen(key, samples)`` -> the
    # indices, ascending, of the ``samples`` a check's per-sample rule ``key`` could fail; every
    # other sample passes that rule (tests/test_capture_pcap.py proves each screen conservative
    # against the check itself). None: every sample is judged (:func:`judged`).
    screen: Callable[[str, list[Sample]], Sequence[int]] | None = None
    # How late the harness itself was (docs/suite.md, "Inconclusive"): (when a loop of the harness
    # woke, how late it was against its schedule), s; and the CPU run-queue wait of a launched
    # IUT's process group over the window (/proc/PID/schedstat), s (None: not launched or unknown)
    wakes: Sequence[tuple[float, float]] = ()
    iut_runq_s: float | None = None

    def judged(self, key: str, samples: list[Sample]) -> Sequence[int]:
        """The indices of ``samples`` a per-sample rule ``key`` must look at (see ``screen``)."""
        return range(len(samples)) if self.screen is None else self.screen(key, samples)

    def from_iut(self, topic_prefix: str = "") -> list[Sample]:
        if isinstance(self.samples, BulkSamples):
            return self.samples.select("iut", topic_prefix)  # type: ignore[return-value]
        return [s for s in self.samples if s.writer == "iut" and s.topic.startswith(topic_prefix)]

    def sent(self) -> list[Sample]:
        if isinstance(self.samples, BulkSamples):
            return self.samples.select("harness")  # type: ignore[return-value]
        return [s for s in self.samples if s.writer == "harness"]


def harness_lateness(obs: Observation, a: float, b: float) -> dict[str, float]:
    """How late the harness was between times ``a`` and ``b`` (s, the samples' time base): the
    worst lateness of a wake-up of its loops whose delay overlaps ``[a, b]`` (``wake``), the worst
    reception minus source time of a sample written in ``[a, b]`` (``rx``), and the larger of the
    two (``late``), rounded to the ms; with the launched IUT's run-queue wait (``iut_runq_wait_s``)
    when the adapter measured it. A bulk reader (a capture) has neither: its times are the wire's."""
    wake = max((late for t, late in obs.wakes if t >= a and t - late <= b), default=0.0)
    rx = 0.0
    if not isinstance(obs.samples, BulkSamples):
        rx = max((s.t_rx - s.t for s in obs.samples if s.t_rx is not None and a <= s.t <= b), default=0.0)
    out = {"harness_late_s": round(max(wake, rx, 0.0), 4), "harness_wake_late_s": round(max(wake, 0.0), 4),
           "harness_rx_late_s": round(max(rx, 0.0), 4)}
    if obs.iut_runq_s is not None:
        out["iut_runq_wait_s"] = round(obs.iut_runq_s, 4)
    return out


def missed_by_lateness(excess_s: float, late: dict[str, float]) -> bool:
    """A limit missed by ``excess_s`` (> 0) is inconclusive, not failed, when the harness was at
    least that late in the window (:func:`harness_lateness`): its own delay could be the miss."""
    return 0.0 < excess_s <= late.get("harness_late_s", 0.0)


@dataclass(frozen=True)
class ObservationVerdict:
    """An observation check's answer; ``evidence`` locates the offending sample for the report."""

    verdict: str  # a Verdict value
    detail: str = ""
    diagnosis: str | None = None
    measurements: dict[str, Any] = field(default_factory=dict)
    evidence: dict[str, Any] | None = None


def hold_command(side: str, fraction: float, *, timeout: int = 0, kp: float = 1.5, kd: float = 0.1) -> dict[str, Any]:
    """A HandCmd_ (JSON) holding every joint at ``fraction`` of its range (0 = min, 1 = max)."""
    lo, hi = limits(side)
    return {"motor_cmd": [{"mode": RisMode(i, 1, timeout).byte, "q": lo[i] + fraction * (hi[i] - lo[i]),
                           "dq": 0.0, "tau": 0.0, "kp": kp, "kd": kd, "reserve": 0}
                          for i in range(HAND.motors)],
            "reserve": [0, 0, 0, 0]}


BOTH = "both"  # side both: one observation of a driver's commands for both hands, judged per hand


def hand_view(obs: Observation, hand: str) -> Observation:
    """``obs`` (a ``side=both`` controller observation) as one hand's run would have recorded it
    for judging: its plan is ``hand``'s (side, command and state topics) and the IUT's commands
    on the other hand's command topic are left out. The checks judge each hand's view as a
    ``side=hand`` run (the suite: ``conformance.suite.kinds.observation``)."""
    other = cmd_topic(next(s for s in HAND_SIDES if s != hand))
    plan = replace(obs.plan, side=hand, cmd_topic=cmd_topic(hand), state_topics=state_topics(hand),
                   min_iut_samples=obs.plan.min_iut_samples // len(HAND_SIDES))
    return replace(obs, plan=plan, samples=[s for s in obs.samples if not (s.writer == "iut" and s.topic == other)])


def _params(group: str) -> dict[str, Any]:
    from conformance.checks.catalogue import PARAMS

    return dict(PARAMS.get(group, {}))


# The hand plan's phases: each holds every joint at a fraction of its range; below 0 and above 1
# command targets beyond the joint limits (P-HAND-3: the hand clamps them), both directions.
HAND_PHASES = (-0.5, 0.5, 1.5)
HAND_PHASE_S = 0.7  # long enough for the settle time of [params.motion], with states to spare


# The hand-timeout plan's invalid commands (STATE-008): after INVALID_AFTER_S of a valid hold at
# mid-range, each rule's command for INVALID_EACH_S, targeting INVALID_FRACTION of every range.
INVALID_AFTER_S = 0.6
INVALID_EACH_S = 0.08
INVALID_FRACTION = 0.9


def invalid_commands(side: str, fraction: float, *, timeout: int = 0,
                     soft: bool) -> list[tuple[str, dict[str, Any]]]:
    """One HandCmd_ (JSON) per rule of ``conformance.hand.command.RULES``, in its order, each
    holding every joint at ``fraction`` of its range and breaking that rule alone: six motor
    commands; every mode byte addressed to motor 0; status 3 on motor 2; NaN q on motor 0; a
    negative kd on every motor (``soft``: kp 0.02 and kd -0.0002, in range under the seed's
    factors, for a bridge; else kp 1.5 and kd -0.1, which a hand that follows it obeys).
    (label, message) pairs; ``tests/test_command_rules.py`` holds them to the rules."""
    good = hold_command(side, fraction, timeout=timeout)
    ms = good["motor_cmd"]
    neg = (hold_command(side, fraction, timeout=timeout, kp=0.02, kd=-0.0002) if soft
           else hold_command(side, fraction, timeout=timeout, kp=1.5, kd=-0.1))
    return [("6-motors", dict(good, motor_cmd=ms[:6])),
            ("ids-all-0", dict(good, motor_cmd=[dict(m, mode=RisMode(0, 1, timeout).byte) for m in ms])),
            ("status-3", dict(good, motor_cmd=[dict(m, mode=RisMode(2, 3, timeout).byte) if i == 2 else m
                                               for i, m in enumerate(ms)])),
            ("nan-q", dict(good, motor_cmd=[dict(ms[0], q="nan"), *ms[1:]])),
            ("negative-kd", neg)]


def plan_for(name: str, side: str, *, rate_hz: float = 100.0, hardware: bool = False) -> ObservationPlan:
    """The stimulus and window of each plan the catalogue uses (pure data). ``hardware``: a real
    hand may be listening (``--allow-hardware``): every command stays inside the safety envelope
    (``conformance.safety``), so the hand plan's targets beyond the limits become the envelope's
    edges (a hand that does not clamp cannot be told from one that does, there)."""
    if name == "controller":
        # A slow driver (the seed's grip demo publishes once per second) is observed until it has
        # sent enough commands to judge, within a cap a 0.5 Hz driver fits in (checks.toml).
        obs = _params("observe")
        hands = HAND_SIDES if side == BOTH else (side,)
        return ObservationPlan(name, side, 2.0, "" if side == BOTH else cmd_topic(side),
                               tuple(t for h in hands for t in state_topics(h)),
                               min_iut_samples=int(obs.get("min_commands", 4)) * len(hands),
                               max_duration_s=float(obs.get("max_observe_s", 10.0)))
    topics = state_topics(side)
    if name == "hand":
        step = 1.0 / rate_hz
        per_phase = round(HAND_PHASE_S * rate_hz)
        cmds = []
        for p, fraction in enumerate(HAND_PHASES):
            msg = hold_command(side, fraction)
            if hardware:
                msg = _inside_envelope(msg, side)
            cmds += [PlannedCommand((p * per_phase + k) * step, msg, label=f"hold-{fraction:g}")
                     for k in range(per_phase)]
        return ObservationPlan(name, side, len(HAND_PHASES) * HAND_PHASE_S + 0.3, cmd_topic(side), topics,
                               tuple(cmds))
    if name == "hand-timeout":
        # Held at mid-range (timeout bit set) until settled, then one invalid command per rule
        # (STATE-008: none moves a joint), held again briefly, then silence (STATE-005: the timeout
        # counts from that last command). Towards real hardware no invalid command is sent.
        step = 1.0 / rate_hz
        hold = hold_command(side, 0.5, timeout=1)
        settle = round(INVALID_AFTER_S * rate_hz)
        cmds = [PlannedCommand(k * step, hold, label="hold-0.5") for k in range(settle)]
        t = settle * step
        if not hardware:
            per_rule = round(INVALID_EACH_S * rate_hz)
            for label, msg in invalid_commands(side, INVALID_FRACTION, timeout=1, soft=False):
                cmds += [PlannedCommand(round(t + k * step, 6), msg, False, label) for k in range(per_rule)]
                t += per_rule * step
        cmds += [PlannedCommand(round(t + k * step, 6), hold, label="hold-0.5") for k in range(round(0.1 * rate_hz))]
        return ObservationPlan(name, side, round(cmds[-1].at_s + 2.0, 6), cmd_topic(side), topics, tuple(cmds),
                               before_repeat="hand-clear")
    if name == "hand-clear":
        # commands with the timeout bit clear: they clear a reported timeout (P-TIMEOUT-1), so a
        # repeated hand-timeout plan starts from a hand that is not in timeout, as the first did
        step = 1.0 / rate_hz
        cmds = [PlannedCommand(k * step, hold_command(side, 0.5)) for k in range(int(0.2 * rate_hz))]
        return ObservationPlan(name, side, 0.3, cmd_topic(side), topics, tuple(cmds))
    if name == "bridge":
        # Valid commands (kp 1.5 and kd 0.1 saturate k_pos and k_spd under dex3, so their reference
        # frames are the clamped ones, P-BRIDGE-2; the soft one is in range under the seed's
        # factors, so a strict profile has a command to actuate too), and one invalid command per
        # rule of P-BRIDGE-2, in the order conformance/hand/command.py applies them, with the
        # status-6 command of A3 after them; each is followed by 0.2 s of quiet so every frame is
        # attributed to the command it answers. The negative-gain command is the bridge's to
        # actuate (A22), so BRIDGE-004 judges its frames. Which commands must actuate is the
        # reference's call under the run's profile; ``valid`` is the dex3 reading. Towards real
        # hardware the adapter sends no invalid command (``unsent``) and the negative gain is left out.
        good = hold_command(side, 0.5)
        status6 = RisMode(5, 6, 0).byte  # A3: known but unnamed: refused or forwarded (conformance.checks.status6)
        bad_mode = dict(good, motor_cmd=[*good["motor_cmd"][:5], dict(good["motor_cmd"][5], mode=status6),
                                         good["motor_cmd"][6]])
        rules = invalid_commands(side, 0.5, soft=True)
        negative = [] if hardware else [(*rules[-1], True)]  # outside the safety envelope (kd < 0): not planned
        plan = [("hold-mid", good, True), *((label, msg, False) for label, msg in rules[:-1]),
                ("status-6", bad_mode, False), *negative,
                ("hold-0.3", hold_command(side, 0.3), True),
                ("soft-0.7", hold_command(side, 0.7, kp=0.02, kd=0.0002), True)]
        cmds = tuple(PlannedCommand(round(0.2 * k, 6), msg, valid, label) for k, (label, msg, valid) in enumerate(plan))
        return ObservationPlan(name, side, round(cmds[-1].at_s + 0.3, 6), cmd_topic(side), topics, cmds)
    raise ValueError(f"unknown observation plan {name!r}")


def _inside_envelope(msg: dict[str, Any], side: str) -> dict[str, Any]:
    """``msg`` with every q pulled inside the safety envelope's position bounds."""
    from conformance.safety import ENVELOPE

    motors = []
    for i, m in enumerate(msg["motor_cmd"]):
        lo, hi = ENVELOPE.bounds(side, i)["q"]
        inset = 1e-4  # float32 rounding of the sent value must not step outside
        motors.append(dict(m, q=min(max(m["q"], lo + inset), hi - inset)))
    return dict(msg, motor_cmd=motors)
