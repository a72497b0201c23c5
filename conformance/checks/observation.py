"""What DDS-role checks read: an :class:`Observation` recorded by an adapter, as plain data.

The contract with the DDS / simulator adapters (they do the I/O; the checks stay pure):

- An adapter that can play a role exposes ``roles: frozenset[str]`` (``"controller"``: the IUT
  is a driver and the harness plays the hand; ``"hand"``: the IUT is a hand or simulator and the
  harness plays the controller; ``"bridge"``: DDS in, RS485 frames out) and
  ``observe(plan: ObservationPlan) -> Observation``.
- ``observe`` runs the plan's stimulus (``plan.commands``, each at its offset from the start of
  the window, on ``plan.cmd_topic``), records for ``plan.duration_s`` (a bounded wait), and returns
  every sample it saw with its monotonic timestamp, the samples it sent, the RS485 frames it read,
  and the type name and XTypes identifiers each remote endpoint announced in discovery.
- It raises the adapter failures of ``conformance.adapters.base`` (``IutUnreachable`` when
  nothing could be started or nothing was ever discovered within its bound, ``IutTimeout`` when a
  peer discovered before is gone); a failure's ``details`` go into the report.

:func:`plan_for` builds the plans the catalogue's observation checks name (``observe:PLAN``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from conformance.codec.mode import RisMode
from conformance.hand.model import HAND, cmd_topic, limits, state_topics


@dataclass(frozen=True)
class Sample:
    """One DDS sample: monotonic time ``t`` (s), topic, the JSON mapping of the message
    (``conformance.idl.jsonmap``), and who wrote it (``iut`` or ``harness``)."""

    t: float
    topic: str
    msg: dict[str, Any]
    writer: str = "iut"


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


@dataclass
class Observation:
    plan: ObservationPlan
    window: tuple[float, float]  # monotonic start and end
    samples: list[Sample] = field(default_factory=list)  # everything seen, both writers
    frames: list[WireFrame] = field(default_factory=list)
    announced: list[AnnouncedType] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)  # what the adapter saw go wrong (discarded runs, unsent commands)
    unsent: tuple[int, ...] = ()  # plan commands the adapter did not send (safety envelope, allow_hardware)

    def from_iut(self, topic_prefix: str = "") -> list[Sample]:
        return [s for s in self.samples if s.writer == "iut" and s.topic.startswith(topic_prefix)]

    def sent(self) -> list[Sample]:
        return [s for s in self.samples if s.writer == "harness"]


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


def plan_for(name: str, side: str, *, rate_hz: float = 100.0) -> ObservationPlan:
    """The stimulus and window of each plan the catalogue uses (pure data)."""
    topics = state_topics(side)
    if name == "controller":
        return ObservationPlan(name, side, 2.0, cmd_topic(side), topics)
    if name == "hand":
        step = 1.0 / rate_hz
        cmds = [PlannedCommand(k * step, hold_command(side, 0.25 if k * step < 1.0 else 0.75))
                for k in range(int(2.0 * rate_hz))]
        return ObservationPlan(name, side, 2.5, cmd_topic(side), topics, tuple(cmds))
    if name == "hand-timeout":
        step = 1.0 / rate_hz
        cmds = [PlannedCommand(k * step, hold_command(side, 0.5, timeout=1)) for k in range(int(0.5 * rate_hz))]
        return ObservationPlan(name, side, 2.5, cmd_topic(side), topics, tuple(cmds))
    if name == "bridge":
        # Valid commands (kp 1.5 and kd 0.1 saturate k_pos and k_spd under dex3, so their reference
        # frames are the clamped ones, P-BRIDGE-2; the soft one is in range under the seed's
        # factors, so a strict profile has a command to actuate too), and one invalid command of
        # each kind P-BRIDGE-2 names; each is followed by 0.2 s of quiet so every frame is
        # attributed to the command it answers. Which commands must actuate is the reference's
        # call under the run's profile; ``valid`` is the dex3 reading.
        good = hold_command(side, 0.5)
        bad_count = dict(good, motor_cmd=good["motor_cmd"][:6])
        bad_nan = dict(good, motor_cmd=[dict(good["motor_cmd"][0], q="nan"), *good["motor_cmd"][1:]])
        status6 = RisMode(5, 6, 0).byte  # A3: known but unnamed: refused or forwarded (conformance.checks.status6)
        bad_mode = dict(good, motor_cmd=[*good["motor_cmd"][:5], dict(good["motor_cmd"][5], mode=status6),
                                         good["motor_cmd"][6]])
        cmds = (PlannedCommand(0.0, good, True, "hold-mid"), PlannedCommand(0.2, bad_count, False, "6-motors"),
                PlannedCommand(0.4, bad_nan, False, "nan-q"), PlannedCommand(0.6, bad_mode, False, "status-6"),
                PlannedCommand(0.8, hold_command(side, 0.3), True, "hold-0.3"),
                PlannedCommand(1.0, hold_command(side, 0.7, kp=0.02, kd=0.0002), True, "soft-0.7"))
        return ObservationPlan(name, side, 1.3, cmd_topic(side), topics, cmds)
    raise ValueError(f"unknown observation plan {name!r}")
