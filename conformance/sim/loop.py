"""The simulated hand's DDS side: a thin loop around the pure model (``conformance.sim.model``).

:class:`HandSimulator` holds one hand's model state. Commands arrive through
:meth:`HandSimulator.on_sample` (called by ``DdsLink``'s receiving thread with the reception time
as data), are decoded by the strict reference codec and queued; :meth:`HandSimulator.tick` applies
the queued commands at their reception times, advances the model to the tick time and returns
the HandState_ bytes. :class:`SimLoop` calls ``tick`` for every hand at ``rate_hz`` on its own
thread and writes the bytes on each hand's state topics.

Callers may rely on: ticks are scheduled on absolute deadlines (no drift); a tick that falls more
than 5 periods behind is skipped, not bunched, and counted in ``stats["overruns"]``; malformed CDR
and legacy-layout samples actuate nothing (counted as ``malformed`` / ``legacy``); :meth:`SimLoop.stop`
is idempotent and returns within about one period.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import Any

from conformance.adapters.dds_link import DdsLink, DdsSample
from conformance.hand.model import cmd_topic
from conformance.sim.model import (
    HandSim,
    SimConfigError,
    SimParams,
    advance,
    apply_command,
    initial_state,
    state_values,
)
from conformance.sim.wire import StatePacker

DEFAULT_RATE_HZ = 500.0
_MAX_BEHIND = 5


class HandSimulator:
    """One hand: model state, its command queue and the topics it uses."""

    def __init__(self, params: SimParams, state_topics: tuple[str, ...], *, t0_ns: int | None = None) -> None:
        self.params = params
        self.cmd_topic = cmd_topic(params.side)
        self.state_topics = state_topics
        self.state: HandSim = initial_state(params, time.monotonic_ns() if t0_ns is None else t0_ns)
        self._queue: collections.deque[tuple[int, Any]] = collections.deque()
        self._packer = StatePacker(len(self.state.motors), params.press_sensors)
        self.malformed = 0
        self.legacy = 0

    def on_sample(self, sample: DdsSample) -> None:
        """For ``DdsLink.on_rx``: queue a command received on this hand's command topic."""
        if sample.topic != self.cmd_topic or sample.kind != "HandCmd_":
            return
        if sample.layout != "current":
            self.legacy += 1
            return
        from conformance.idl.cdr import CdrError

        try:
            cmd = sample.decode()
        except CdrError:
            self.malformed += 1
            return
        self._queue.append((sample.t_ns, cmd))

    def tick(self, t_ns: int) -> bytes:
        """Apply the queued commands, advance to ``t_ns``, return the HandState_ CDR bytes."""
        state = self.state
        while self._queue:
            t_cmd, cmd = self._queue.popleft()
            state = apply_command(state, cmd, max(t_cmd, state.t_ns), self.params)
        state = advance(state, t_ns, self.params)
        self.state = state
        return self._packer.pack_values(state_values(state, self.params))


class SimLoop:
    """Publishes every hand's state at ``rate_hz`` on ``link`` (which must have the writers)."""

    def __init__(self, link: DdsLink, hands: list[HandSimulator], rate_hz: float = DEFAULT_RATE_HZ) -> None:
        if not 0 < rate_hz <= 10_000:
            raise SimConfigError(f"state rate {rate_hz} Hz outside (0, 10000]")
        self.link, self.hands, self.rate_hz = link, hands, rate_hz
        for h in hands:
            link.on_rx(h.on_sample)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.stats = {"ticks": 0, "overruns": 0, "write_errors": 0}

    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="sim-loop", daemon=True)
            self._thread.start()

    def _run(self) -> None:
        period = round(1e9 / self.rate_hz)
        deadline = time.monotonic_ns()
        while not self._stop.is_set():
            now = time.monotonic_ns()
            if now < deadline:
                self._stop.wait((deadline - now) / 1e9)
                continue
            for h in self.hands:
                raw = h.tick(now)
                for topic in h.state_topics:
                    try:
                        self.link.write(topic, raw)
                    except RuntimeError:
                        self.stats["write_errors"] += 1
            self.stats["ticks"] += 1
            deadline += period
            if now - deadline > _MAX_BEHIND * period:
                self.stats["overruns"] += 1
                deadline = now + period

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


def simulated_hand(link: DdsLink, target: Any, rate_hz: float, time_constant_s: float,
                   press_sensors: int | None) -> SimLoop:
    """The simulated hands of ``target.hands_played`` (both: the robot's whole hand service), each
    publishing on its ``target.state_topics_of(hand)`` over ``link`` and driven by its own side's
    commands: what the ``dds:`` adapter plays in role controller (``conformance.adapters.dds.SimulatedHand``)."""
    extra = {"press_sensors": press_sensors} if press_sensors is not None else {}
    return SimLoop(link, [HandSimulator(SimParams(side=hand, time_constant_s=time_constant_s, **extra),
                                        target.state_topics_of(hand)) for hand in target.hands_played], rate_hz)
