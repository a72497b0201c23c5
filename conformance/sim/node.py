"""A running simulated hand (or two) on a DDS domain: one participant, the model, the loop.

``SimNode(domain, sides=("left", "right"))`` reads HandCmd_ on ``rt/dex3/<side>/cmd`` and
publishes HandState_ at ``rate_hz`` on the selected state topic(s) of each side. Used by the
``sim`` IUT scheme (in-process) and the ``dex3-conformance sim`` verb (a process of its own).

State topic selection (``state_topic``): ``"seed"`` (default, ``rt/dex3/<side>/state``, the
seed's name), ``"sdk"`` (``rt/lf/dex3/<side>/state``, unitree_sdk2's C++ example), ``"both"``,
or a template containing ``{side}``.
"""

from __future__ import annotations

from typing import Any

from conformance.adapters.dds_config import check_network_envelope
from conformance.adapters.dds_link import DdsLink
from conformance.hand.model import SIDES, state_topics
from conformance.idl.cyclone_config import loopback_config
from conformance.sim.loop import DEFAULT_RATE_HZ, HandSimulator, SimLoop
from conformance.sim.model import SimConfigError, SimParams

STATE_TOPIC_CHOICES = ("seed", "sdk", "both")


def sim_state_topics(side: str, choice: str = "seed") -> tuple[str, ...]:
    """The state topics one simulated hand publishes on (see the module doc); SimConfigError if bad."""
    seed, sdk = state_topics(side)
    if choice == "seed":
        return (seed,)
    if choice == "sdk":
        return (sdk,)
    if choice == "both":
        return (seed, sdk)
    if "{side}" in choice:
        return (choice.format(side=side),)
    raise SimConfigError(f"state topic must be one of {', '.join(STATE_TOPIC_CHOICES)} or a template with {{side}}, "
                     f"not {choice!r}")


class SimNode:
    """Simulated hands on ``domain``; :meth:`close` stops them (idempotent)."""

    def __init__(self, domain: int, *, sides: tuple[str, ...] = SIDES, rate_hz: float = DEFAULT_RATE_HZ,
                 state_topic: str = "seed", time_constant_s: float = 0.05, timeout_s: float = 1.0,
                 press_sensors: int | None = None, interface: str = "lo", peers: tuple[str, ...] = ("127.0.0.1",),
                 allow_hardware: bool = False, capture: Any = None) -> None:
        check_network_envelope(domain, interface, peers, allow_hardware=allow_hardware)
        if not sides or any(s not in SIDES for s in sides):
            raise SimConfigError(f"sides must be among {SIDES}, not {sides!r}")
        self.domain = domain
        self.hands: list[HandSimulator] = []
        for side in sides:
            kw = {"press_sensors": press_sensors} if press_sensors is not None else {}
            params = SimParams(side=side, time_constant_s=time_constant_s, timeout_s=timeout_s, **kw)
            self.hands.append(HandSimulator(params, sim_state_topics(side, state_topic)))
        self.link = DdsLink(domain, loopback_config(domain, interface, peers), capture=capture)
        try:
            for h in self.hands:
                self.link.add_reader(h.cmd_topic, "HandCmd_")
                for t in h.state_topics:
                    self.link.add_writer(t, "HandState_")
            self.loop = SimLoop(self.link, self.hands, rate_hz)
            self.link.start()
            self.loop.start()
        except BaseException:
            self.link.close()
            raise
        self._closed = False

    def hand(self, side: str) -> HandSimulator:
        return next(h for h in self.hands if h.params.side == side)

    def stats(self) -> dict[str, Any]:
        """Loop counters and per-hand command counts."""
        out: dict[str, Any] = dict(self.loop.stats)
        for h in self.hands:
            out[h.params.side] = {"accepted": h.state.accepted, "rejected": h.state.rejected,
                                  "malformed": h.malformed, "last_rejection": h.state.last_rejection}
        return out

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.loop.stop()
        self.link.close()
