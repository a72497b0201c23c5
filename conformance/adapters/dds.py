"""``dds:role=hand|controller,side=left|right,domain=N[,...]``: an IUT reached over Cyclone DDS.

The spec body and the network safety envelope are in ``conformance.adapters.dds_config``
(docs/dds.md has the user's view). ``role`` is the IUT's role:

- ``role=hand``: the IUT is a hand (or a simulator, or the robot's service). The harness is the
  controller: it writes HandCmd_ on ``rt/dex3/<side>/cmd`` and reads HandState_ on the selected
  state topic or on both (A10), recording which one the IUT used. It also reads the state topics
  the run does not expect (the other hand's, and the other name when one is selected), so a hand
  that publishes on a wrong one is observed and diagnosed (STATE-007), not reported as a QoS
  mismatch after the whole discovery wait.
- ``role=controller``: the IUT is a driver. The harness is the robot's whole hand service: it
  reads the IUT's HandCmd_ on both hands' command topics and publishes both simulated hands'
  HandState_ (``conformance.sim``) on every state topic name (``DdsTarget.hands_played``,
  ``state_topics_of``), each hand driven by its own side's commands, as on a G1: a driver that
  waits for both hands' states before it commands either (Unitree's teleoperation controller)
  gets them, and one that swaps the sides is observed (and diagnosed by the checks from the
  joint limits) rather than reported as silence. ``side`` picks the hand whose commands are
  judged; ``side=both`` judges both (the observation holds both, the suite judges each hand).

On both sides it also listens with the legacy (pre-2025) layout, so a legacy peer is recognised.

What callers may rely on:

- :meth:`DdsIut.discover` waits at most ``discovery_timeout`` seconds. It returns a
  :class:`Discovery` when the IUT's endpoints the role needs are matched (whatever else the IUT
  announces: a wrong type on another endpoint, or on one Cyclone matched on the minimal identifier
  despite another name, is TYPE-001/002's to judge from the observation); it raises
  :class:`~conformance.adapters.dds_types.IutTypeMismatch` (verdict ``type-mismatch``) when an
  endpoint the role needs announces another type and so cannot match, or the samples arrive only
  on the legacy layout; :class:`~conformance.iut.IutProtocolError` when the IUT announces
  the reference type but nothing matches (incompatible QoS, e.g. a best-effort writer);
  :class:`~conformance.iut.IutCrashed` when a launched IUT exits after its endpoints were
  discovered; :class:`~conformance.iut.IutUnreachable` (exit 3) when it exits before any
  appeared, or when nothing was ever announced ("silence", naming the likely causes).
  "Discovered" is what DDS saw (``DdsLink.reached``), however late the harness polled; a launched
  driver that exited cleanly after sending commands is returned as discovered (its run was
  recorded from its launch and is judged: ``run_plan``); and
  :class:`~conformance.iut.IutTimeout` ("silence") when an IUT discovered before is gone.
  Failures carry ``details`` (endpoints, identifiers, QoS) for the report.
- :meth:`DdsIut.observe` takes an ``ObservationPlan`` and returns an ``Observation``
  (``conformance.checks.observation``): every sample seen or sent in the window, as data.
- :meth:`DdsIut.publish` and :meth:`DdsIut.record` are the low-level pieces (raw CDR samples with
  monotonic timestamps: ``dds_link.DdsSample``).
- With ``allow_hardware`` (a real hand may be listening), every command the harness sends must lie
  inside ``conformance.safety.ENVELOPE``; others are refused with ValueError before any byte
  goes out.
- :meth:`close` is idempotent and bounded: it stops a launched IUT (its whole process group).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any, Self

from conformance.adapters.capture import open_capture
from conformance.adapters.dds_config import DdsTarget, target_from_body
from conformance.adapters.dds_link import DdsLink, DdsSample, MatchedEndpoint
from conformance.adapters.dds_observe import Discovery, run_plan
from conformance.adapters.dds_peer import (
    LaunchesPeer,
    check_discovery_timeout,
    check_envelope,
    construct,
    discovery_details,
    exited_error,
    silence_causes,
)
from conformance.adapters.dds_types import IutTypeMismatch, TypeFinding, judge_announced
from conformance.adapters.launch import LaunchedPeer
from conformance.adapters.spec import reject_unknown
from conformance.hand.model import SIDES, cmd_topic, state_topics
from conformance.iut import (
    IutProtocolError,
    IutTimeout,
    IutUnreachable,
)

#: Every Dex3 topic: both hands' command topics and both state names of each (TYPE-001/002 list
#: the IUT's endpoints on all of them, whichever hand the run judges).
DEX3_TOPICS = {**{cmd_topic(s): "HandCmd_" for s in SIDES}, **{t: "HandState_" for s in SIDES for t in state_topics(s)}}
OPTIONS = ("allow_hardware", "capture", "launch", "env", "cwd", "discovery_timeout", "sim_rate", "time_constant",
           "press_sensors")
DEFAULT_DISCOVERY_TIMEOUT = 10.0

#: ``(link, target, rate_hz, time_constant_s, press_sensors) -> loop``: the simulated hand the
#: harness plays in role controller, publishing its state on ``link`` (``start()``/``stop()``).
SimulatedHand = Callable[[DdsLink, DdsTarget, float, float, "int | None"], Any]
_POLL_S = 0.05
_MISMATCH_SETTLE_S = 0.3  # after a first wrong type is seen, let the peer's other endpoints show up
_TYPE_LOOKUP_S = 0.5  # per type object, when only names differ
_STRAY_SETTLE_S = 0.3  # a state writer matched on a wrong topic only: let one on the right topic show up


class DdsIut(LaunchesPeer):
    """The IUT behind one ``dds:`` spec (see the module docstring)."""

    def __init__(self, target: DdsTarget, *, allow_hardware: bool = False, capture: Any = None,
                 discovery_timeout: float = DEFAULT_DISCOVERY_TIMEOUT, env: dict[str, str] | None = None,
                 cwd: str | None = None, sim_rate: float = 500.0, time_constant: float = 0.05,
                 press_sensors: int | None = None, link: DdsLink | None = None, sandbox: Any = None,
                 simulated_hand: SimulatedHand | None = None) -> None:
        self.target = target
        self.label = target.spec()
        self.roles = frozenset({target.role})
        self.allow_hardware = allow_hardware
        self.discovery_timeout = float(discovery_timeout)
        self.cmd_topic = cmd_topic(target.hands[0])
        # the command topics the harness reads as the hand: the judged hand's first, then the other's
        self.cmd_topics = ((self.cmd_topic, *(cmd_topic(s) for s in SIDES if s != target.hands[0]))
                           if target.role == "controller" else (self.cmd_topic,))
        # role controller: every state topic of every hand the harness plays
        self.played_state_topics = tuple(t for h in target.hands_played for t in target.state_topics_of(h))
        # role hand: the state topics the run does not expect, read so a hand on one is diagnosed
        self.stray_state_topics = (tuple(t for s in SIDES for t in state_topics(s) if t not in target.state_topics)
                                   if target.role == "hand" else ())
        self.last_discovery: Discovery | None = None
        self._names: dict[str, tuple[str, ...] | None] = {}
        self._seen = False  # an endpoint of the IUT was discovered at least once (exit 3 vs a verdict)
        self._capture, self._own_capture = open_capture(capture, iut=self.label, adapter="dds",
                                                        extra={"domain": target.domain, "role": target.role})
        self._closed = False
        self._peer: LaunchedPeer | None = None
        self._config_dir: tempfile.TemporaryDirectory[str] | None = None
        self._sim: Any = None
        self._choose_sandbox(bool(target.launch), sandbox)
        self.link = link or DdsLink(target.domain, target.cyclone_xml(), capture=self._capture, sandbox=self.sandbox)
        try:
            self._setup_endpoints(simulated_hand, sim_rate, time_constant, press_sensors)
            self.link.start()
            if self._sim is not None:
                self._sim.start()
            if target.launch:
                self._launch(target.launch, env, cwd)
        except BaseException:
            self.close()
            raise

    # -- set-up ------------------------------------------------------------------------------
    def _setup_endpoints(self, simulated_hand: SimulatedHand | None, sim_rate: float, time_constant: float,
                         press_sensors: int | None) -> None:
        t = self.target
        if t.role == "hand":  # the harness is the controller
            self.link.add_writer(self.cmd_topic, "HandCmd_")
            for topic in t.state_topics:
                self.link.add_reader(topic, "HandState_", "current")
                self.link.add_reader(topic, "HandState_", "legacy")
            for topic in self.stray_state_topics:
                self.link.add_reader(topic, "HandState_", "current")
            return
        # the harness is the hand: the IUT's commands in, the simulated hand's state out
        if simulated_hand is None:
            raise TypeError("role=controller needs the simulated hand the harness plays (simulated_hand=; the dds: "
                            "scheme passes conformance.sim's)")
        for topic in self.cmd_topics:
            self.link.add_reader(topic, "HandCmd_", "current")
            self.link.add_reader(topic, "HandCmd_", "legacy")
        for topic in self.played_state_topics:
            self.link.add_writer(topic, "HandState_")
        self._sim = simulated_hand(self.link, t, sim_rate, time_constant, press_sensors)

    def _launch(self, cmd: str, env: dict[str, str] | None, cwd: str | None) -> None:
        if self.target.role == "controller":
            # a driver's run is recorded from its launch: a short driver may match, send all its
            # commands and exit before a starved harness gets round to discovery (or before
            # enough of them fell in the window); the first observation then judges its whole run
            self.link.start_recording()
        self._launch_peer(cmd, env, cwd, prefix="dex3-dds-", cmd_topic=self.cmd_topic,
                          state_topic=self.target.state_topics[0])

    # -- discovery ---------------------------------------------------------------------------
    def _expected(self) -> dict[str, str]:
        out = dict.fromkeys(self.cmd_topics, "HandCmd_")
        states = self.played_state_topics if self.target.role == "controller" else self.target.state_topics
        out.update({t: "HandState_" for t in (*states, *self.stray_state_topics)})
        return out

    def _needed(self, matched: list[MatchedEndpoint]) -> tuple[bool, tuple[str, ...]]:
        """(the role's required IUT endpoints are matched, state topics the IUT uses)."""
        states = tuple(t for t in self.target.state_topics
                       if any(m.topic == t and m.layout == "current" for m in matched))
        if self.target.role == "hand":
            cmd_reader = any(m.topic == self.cmd_topic and m.kind == "reader" for m in matched)
            state_writer = any(m.topic in states and m.kind == "writer" for m in matched)
            return cmd_reader and state_writer, states
        return bool(self._cmd_topics_used(matched)), states

    def _needs_endpoint(self, f: TypeFinding) -> bool:
        """Is ``f`` an endpoint the role's observation relies on? Controller: the IUT's HandCmd_
        writers (the data the CMD checks judge). Hand: its HandCmd_ reader (the stimulus) and its
        HandState_ writers (the data)."""
        if self.target.role == "controller":
            return f.kind == "writer" and f.topic in self.cmd_topics
        return (f.kind == "reader" and f.topic == self.cmd_topic) or (
            f.kind == "writer" and f.topic in self.target.state_topics)

    def findings(self, *, include_gone: bool = False) -> list[TypeFinding]:
        """A finding for every endpoint the IUT announces now on the role's topics (``include_gone``:
        and every one it announced since the harness's participant was created)."""
        return judge_announced(self.link.announced(include_gone=include_gone), self._expected(),
                               self._name_differences)

    def every_finding(self) -> list[TypeFinding]:
        """A finding for every endpoint the IUT announces now on any Dex3 topic (both hands'
        command topics and both state names of each): what TYPE-001/002 list."""
        return judge_announced(self.link.announced(every_topic=True), DEX3_TOPICS, self._name_differences)

    def endpoints(self) -> list[Any]:
        """Every endpoint of the IUT's participants (those with one on a Dex3 topic), on any topic:
        what the silence diagnosis names (``dds_observe.iut_endpoints``)."""
        from conformance.adapters.dds_observe import iut_endpoints

        return iut_endpoints(self.link.announced(every_topic=True), self.link.matched(), DEX3_TOPICS)

    def _name_differences(self, complete: str, kind: str) -> tuple[str, ...] | None:
        """Which names differ in the peer's type objects (type lookup, once per identifier)."""
        if complete not in self._names:
            from conformance.idl.discovery import fetch_type_objects
            from conformance.idl.type_judge import name_differences

            self._names[complete] = name_differences(
                fetch_type_objects(self.link.participant, complete, _TYPE_LOOKUP_S), complete, kind)
        return self._names[complete]

    def _stray_used(self, matched: list[MatchedEndpoint]) -> tuple[str, ...]:
        """Role hand: the unexpected state topics on which an IUT writer matched, while the IUT's
        command reader matched too (it is the hand under test, publishing on a wrong topic)."""
        if not any(m.topic == self.cmd_topic and m.kind == "reader" for m in matched):
            return ()
        return tuple(t for t in self.stray_state_topics if any(m.topic == t and m.kind == "writer" for m in matched))

    def _cmd_topics_used(self, matched: list[MatchedEndpoint]) -> tuple[str, ...]:
        return tuple(t for t in self.cmd_topics
                     if any(m.topic == t and m.kind == "writer" and m.layout == "current" for m in matched))

    def _check_peer(self, *, discovering: bool = False) -> None:
        """IutCrashed if the launched IUT died (non-zero status or a signal) after its endpoints were
        discovered, IutUnreachable if before any appeared. A clean exit is a finished IUT (a
        controller that sent its commands), except while discovering."""
        rc = self._peer.exited() if self._peer is not None else None
        if rc is None or (rc == 0 and not discovering):
            return
        assert self._peer is not None
        # what DDS saw, not only what a poll noticed: a starved harness may poll after the IUT left
        raise exited_error(self.label, self._peer, self._seen or self.link.reached())

    def _finished_run(self) -> list[MatchedEndpoint] | None:
        """Role controller, a launched driver that exited cleanly after it was reached and sent
        commands recorded since its launch: its command writers as discovery announced them (the
        endpoints the harness would have matched had it looked in time); else None."""
        if self.target.role != "controller" or self._peer is None or self._peer.exited() != 0:
            return None
        sent_on = {s.topic for s in self.link.recorded() if s.direction == "rx" and s.layout == "current"}
        writers = [MatchedEndpoint(a.topic_name, "writer", a.participant_key, a.type_name, "current")
                   for a in self.link.announced(include_gone=True)
                   if a.kind == "publication" and a.topic_name in sent_on and a.topic_name in self.cmd_topics]
        return writers or None

    def discover(self, timeout: float | None = None) -> Discovery:
        """Wait (bounded) until the IUT's endpoints for the role are matched; see the module doc."""
        wait = self.discovery_timeout if timeout is None else timeout
        start = time.monotonic()
        deadline = start + wait
        first_bad: float | None = None
        # a hand already seen on a wrong topic only is not given the settle time again (next plan)
        prev = self.last_discovery
        first_stray: float | None = (start - _STRAY_SETTLE_S if prev is not None and prev.stray_state_topics
                                     and not prev.state_topics_used else None)
        while True:
            finished = self._finished_run()
            if finished is None:
                self._check_peer(discovering=True)
            matched = finished or self.link.matched()
            findings = self.findings(include_gone=finished is not None)
            self._seen = self._seen or bool(matched or findings)
            ok, states = self._needed(matched)
            # Once the endpoints the role needs are matched, the observation runs and a wrong type
            # (a driver's HandState_ reader; a HandCmd_ writer Cyclone matched on the minimal
            # identifier despite another name) is TYPE-001/002's to report, on that endpoint. Only
            # a needed endpoint that cannot match makes the whole observation a type mismatch.
            stray = self._stray_used(matched)
            bad = [f for f in findings if f.mismatch and self._needs_endpoint(f)]
            now = time.monotonic()
            if not ok and stray:
                # states on a wrong topic only: the observation records them, STATE-007 diagnoses
                first_stray = first_stray or now
                ok = now - first_stray >= _STRAY_SETTLE_S
            if ok:
                self.last_discovery = Discovery(matched, findings, states, now - start, self.link.legacy_rx,
                                                cmd_topics_used=self._cmd_topics_used(matched),
                                                stray_state_topics=stray)
                if not states and stray:
                    self.last_discovery.notes.append(
                        f"the IUT writes HandState_ on {', '.join(stray)}, not on {' or '.join(self.target.state_topics)}")
                for hand in self.target.hands if self.target.role == "controller" else ():
                    if cmd_topic(hand) not in self.last_discovery.cmd_topics_used:
                        self.last_discovery.notes.append(
                            f"the IUT writes HandCmd_ on {', '.join(self.last_discovery.cmd_topics_used)}, not on the "
                            f"{hand} hand's {cmd_topic(hand)}")
                return self.last_discovery
            if bad or self.link.legacy_rx:
                # A wrong type name can still match (the minimal identifier has no name): a
                # mismatch is reported even when Cyclone matched the endpoint.
                first_bad = first_bad or now
                if now - first_bad >= _MISMATCH_SETTLE_S or now >= deadline:
                    raise self._mismatch(findings)
            if now >= deadline:
                break
            time.sleep(min(_POLL_S, max(0.0, deadline - now)))
        self.last_discovery = Discovery(matched, findings, states, time.monotonic() - start, self.link.legacy_rx)
        if self.target.role == "hand":
            role_needs = (f"a HandCmd_ reader on {self.cmd_topic} and a HandState_ writer on "
                          f"{' or '.join(self.target.state_topics)}")
        else:
            role_needs = f"a HandCmd_ writer on {' or '.join(self.cmd_topics)}"
        topics = set(self._expected())
        announced = [a for a in self.link.announced() if a.topic_name in topics]
        output = f"; the launched IUT's output: {self._peer.output_tail()[-1500:] or '(none)'}" if self._peer else ""
        if self.target.role == "controller" and findings and not any(
                f.kind == "writer" and f.topic in self.cmd_topics for f in findings):
            # readers only: not a QoS problem, a driver that waits before it creates its writers
            from conformance.checks.roles.common import describe_silence

            raise IutTimeout(f"{self.label}: silence: the driver created no HandCmd_ writer within {wait:g} s "
                             f"(needed: {role_needs}): {describe_silence(self.endpoints(), None)}{output}",
                             details=discovery_details("timeout", announced, role_needs, wait))
        if findings:
            raise IutProtocolError(
                f"{self.label}: the IUT announces {len(findings)} endpoint(s) of the reference type "
                f"({', '.join(f.kind + ' on ' + f.topic + ' of ' + f.participant for f in findings)}) but the role's "
                "endpoints did not match "
                f"within {wait:g} s (needed: {role_needs}): incompatible QoS? The harness uses RELIABLE, VOLATILE; "
                "a BEST_EFFORT writer does not match a RELIABLE reader",
                details=discovery_details("protocol-error", announced, role_needs, wait))
        silence = (f"{self.label}: silence: no endpoint of the IUT was discovered on {', '.join(self._expected())} "
                   f"within {wait:g} s (needed: {role_needs}); {silence_causes(self.target.domain, self._peer is not None)}"
                   f"{output}")
        if not self._seen:
            raise IutUnreachable(silence)  # nothing at all ever: not reached (exit 3)
        raise IutTimeout(silence, details=discovery_details("timeout", announced, role_needs, wait))

    def _mismatch(self, findings: list[TypeFinding]) -> IutTypeMismatch:
        if any(f.mismatch for f in findings):
            exc = IutTypeMismatch(findings)
        else:  # samples on the legacy layout only: the peer announced no type information
            exc = IutTypeMismatch(findings, f"type mismatch: {self.link.legacy_rx} sample(s) arrived with the legacy "
                                  "layout (pre-2025 unitree_sdk2) and none with the reference layout")
        if self._capture is not None:
            self._capture.event("dds", "failure", verdict=exc.verdict, message=str(exc))
        return exc

    # -- traffic -----------------------------------------------------------------------------
    def publish(self, msg: Any, topic: str | None = None) -> DdsSample:
        """Write one message: a HandCmd_/HandState_ (reference dataclass), its JSON mapping, or
        CDR bytes (sent as they are). Default topic: the command topic (harness as controller)
        or the first state topic (harness as hand)."""
        from conformance.idl import cdr, jsonmap
        from conformance.idl.types import HandCmd_, HandState_

        if topic is None:
            topic = self.cmd_topic if self.target.role == "hand" else self.played_state_topics[0]
        if topic not in self.link.writer_topics:
            raise ValueError(f"the harness has no writer on {topic!r} in role {self.target.role!r}")
        is_cmd = topic == self.cmd_topic
        if isinstance(msg, (bytes, bytearray, memoryview)):
            raw = bytes(msg)
            if self.allow_hardware and is_cmd:
                self._check_envelope(jsonmap.hand_cmd_to_json(cdr.decode_hand_cmd(raw)))
            return self.link.write(topic, raw)
        if isinstance(msg, dict):
            msg = jsonmap.hand_cmd_from_json(msg) if is_cmd else jsonmap.hand_state_from_json(msg)
        if is_cmd and not isinstance(msg, HandCmd_) or not is_cmd and not isinstance(msg, HandState_):
            raise TypeError(f"{type(msg).__name__} cannot go on {topic}")
        if self.allow_hardware and is_cmd:
            self._check_envelope(jsonmap.hand_cmd_to_json(msg))
        return self.link.write(topic, cdr.encode(msg))

    def _check_envelope(self, cmd_json: dict[str, Any]) -> None:
        check_envelope(cmd_json, self.target.side)

    def record(self, duration_s: float) -> list[DdsSample]:
        """Every sample sent or received during the next ``duration_s`` seconds (bounded)."""
        self.link.start_recording()
        try:
            _sleep_checked(time.monotonic() + duration_s, self._check_peer)
        finally:
            samples = self.link.stop_recording()
        return samples

    # -- observation (for the role checks) ------------------------------------------------
    def observe(self, plan: Any) -> Any:
        """Run ``plan`` (``conformance.checks.observation.ObservationPlan``) and return the
        ``Observation``: discovery first (bounded), then the plan's commands at their offsets
        while recording, for ``plan.duration_s``."""
        if self._closed:
            raise IutUnreachable(f"{self.label}: adapter is closed")
        role = plan.name.split("-")[0]
        if role not in self.roles:
            raise IutUnreachable(f"{self.label}: the IUT's role is {self.target.role!r}; plan {plan.name!r} "
                                 f"needs an IUT in role {role!r}")
        if plan.side != self.target.side:
            raise IutUnreachable(f"{self.label}: the IUT is the {self.target.side} hand's but the run asked for "
                                 f"side {plan.side!r} (pass --side {self.target.side})")
        disc = self.discover()
        if self.target.role == "hand":  # the state topics this run expects (state_topic=, A10)
            plan = replace(plan, state_topics=self.target.state_topics)
        return run_plan(self, plan, disc)

    # -- end ---------------------------------------------------------------------------------
    def close(self) -> None:
        """Idempotent and bounded."""
        if self._closed:
            return
        self._closed = True
        if self._sim is not None:
            self._sim.stop()
        self._stop_peer()
        link = getattr(self, "link", None)
        if link is not None:
            link.close()
        self._release()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _sleep_checked(until: float, check: Any) -> None:
    while True:
        check()
        left = until - time.monotonic()
        if left <= 0:
            return
        time.sleep(min(left, 0.05))


def open_dds(body: str, *, simulated_hand: SimulatedHand | None = None, **options: Any) -> DdsIut:
    """Factory for ``dds:...`` (options: see ``OPTIONS`` and docs/dds.md); ``role=bridge`` is
    ``conformance.adapters.bridge_role.open_bridge``'s. ``simulated_hand``: the hand the harness
    plays for ``role=controller`` (the ``dds`` scheme is ``conformance.sim.adapter.open_dds``,
    which passes the simulator's: adapters do not import the simulator)."""
    from conformance.adapters.dds_config import parse_body

    if parse_body(body).get("role") == "bridge":
        from conformance.adapters.bridge_role import open_bridge

        return open_bridge(body, **options)  # type: ignore[return-value]
    reject_unknown("dds", options, OPTIONS)
    allow = bool(options.pop("allow_hardware", False))
    target = target_from_body(body, launch=options.pop("launch", None), allow_hardware=allow)
    check_discovery_timeout(options, DEFAULT_DISCOVERY_TIMEOUT)
    return construct(DdsIut, target, allow, {**options, "simulated_hand": simulated_hand})
