"""The ``sim`` IUT scheme: the project's simulated hands, reached like any other IUT.

``sim`` (the default of ``dex3-conformance run``) starts both simulated hands in this process on
a free non-zero DDS domain with the loopback config, and returns a :class:`SimIut` that is

- a codec IUT: the simulator is built on the reference codec, so ``hello``/``call``/``call_many``
  are served in-process by the reference handler (shim protocol, docs/iut-protocol.md);
- a hand-role DDS IUT (``roles == {"hand"}``): ``observe(plan)`` runs the plan over real Cyclone
  participants against the simulated hand of ``plan.side`` (``conformance.adapters.dds``).

``sim:process`` runs the simulator as a child process instead (``python -m conformance sim``),
so its DDS traffic crosses process boundaries; everything else is the same.

``sim:bridge`` is the reference firmware bridge instead (``dex3-conformance bridge`` in a child
process, reached by ``conformance.adapters.bridge_role`` over DDS and a pty; ``roles ==
{"bridge"}``, no codec ops). Options: ``domain``, ``profile`` (``dex3-conformance run`` sets it
to its ``--profile``), ``discovery_timeout``, ``capture``, ``baud``, ``frame_timeout``.

Options: ``rate`` (state rate, Hz, default 500), ``state_topic`` (``seed``/``sdk``/``both``,
default ``seed``), ``time_constant`` (s, 0.05), ``press_sensors`` (9), ``domain`` (default: a free
one in 100..230), ``discovery_timeout`` (s, 10), ``capture``, ``json_roundtrip``, ``max_restarts``.
"""

from __future__ import annotations

import shlex
import sys
from typing import Any, Self

from conformance.adapters import dds
from conformance.adapters.capture import open_capture
from conformance.adapters.dds import DdsIut
from conformance.adapters.dds_config import DdsTarget
from conformance.adapters.dds_domain import free_domain
from conformance.adapters.inprocess import InProcessIut
from conformance.adapters.launch import LaunchedPeer
from conformance.adapters.lifecycle import AdapterBase
from conformance.adapters.sandbox import sandbox_for_launch
from conformance.adapters.spec import IutSpecError, reject_unknown
from conformance.iut import Hello, IutCrashed, IutUnreachable, Reply
from conformance.shim.reference import ReferenceHandler
from conformance.sim.loop import simulated_hand
from conformance.sim.model import SimConfigError
from conformance.sim.node import STATE_TOPIC_CHOICES, SimNode

OPTIONS = ("rate", "state_topic", "time_constant", "press_sensors", "domain", "discovery_timeout", "capture",
           "json_roundtrip", "max_restarts")


class SimHandler(ReferenceHandler):
    """The simulator's codec: the reference one."""

    name = "dex3-conformance sim (reference codec; simulated hands on DDS)"


class SimIut(AdapterBase):
    """Simulated hands on a DDS domain plus their codec (see the module docstring)."""

    roles = frozenset({"hand"})

    def __init__(self, *, process: bool = False, domain: int | None = None, rate: float = 500.0,
                 state_topic: str = "seed", time_constant: float = 0.05, press_sensors: int | None = None,
                 discovery_timeout: float = 10.0, capture: Any = None, json_roundtrip: bool = True,
                 max_restarts: int = 100) -> None:
        self.domain = domain if domain is not None else free_domain()
        self.label = f"sim{':process' if process else ''} (DDS domain {self.domain})"
        self._capture, self._own_capture = open_capture(capture, iut=self.label, adapter="sim",
                                                        extra={"domain": self.domain})
        self._discovery_timeout = discovery_timeout
        self._dds: dict[str, DdsIut] = {}
        self.node: SimNode | None = None
        self.child: LaunchedPeer | None = None
        self._sandbox: Any = None  # sim:process runs in the network sandbox, and so do its DDS adapters
        self._closed = False
        self.codec = InProcessIut(SimHandler, label="sim", json_roundtrip=json_roundtrip, max_restarts=max_restarts,
                                  capture=self._capture)
        try:
            if process:
                cmd = (f"{shlex.quote(sys.executable)} -m conformance sim --domain {self.domain} --side both "
                       f"--rate {rate} --state-topic {shlex.quote(state_topic)} --time-constant {time_constant}"
                       + (f" --press-sensors {press_sensors}" if press_sensors is not None else ""))
                self._sandbox = sandbox_for_launch()
                self.child = LaunchedPeer(cmd, sandbox=self._sandbox)
            else:
                self.node = SimNode(self.domain, rate_hz=rate, state_topic=state_topic, time_constant_s=time_constant,
                                    press_sensors=press_sensors)
        except BaseException:
            self.close()
            raise

    # -- codec (shim ops) --------------------------------------------------------------------
    def hello(self) -> Hello:
        return self.codec.hello()

    def call(self, op: str, args: dict[str, Any] | None = None) -> dict[str, Any]:
        return self.codec.call(op, args)

    def call_many(self, requests: list[tuple[str, dict[str, Any]]]) -> list[Reply]:
        return self.codec.call_many(requests)

    # -- DDS (hand role) ---------------------------------------------------------------------
    def dds(self, side: str) -> DdsIut:
        """The harness-as-controller adapter for the simulated ``side`` hand (made on first use)."""
        if self._closed:
            raise IutUnreachable(f"{self.label}: adapter is closed")
        if self.child is not None and self.child.exited() is not None:
            raise IutCrashed(f"{self.label}: the simulator process {self.child.describe_exit()}: "
                             f"{self.child.output_tail()[-1500:]}")
        if side not in self._dds:
            self._dds[side] = DdsIut(DdsTarget("hand", side, self.domain), capture=self._capture,
                                     discovery_timeout=self._discovery_timeout, sandbox=self._sandbox)
        return self._dds[side]

    def observe(self, plan: Any) -> Any:
        """Run an ObservationPlan against the simulated hand of ``plan.side``."""
        return self.dds(plan.side).observe(plan)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for d in self._dds.values():
            d.close()
        if self.node is not None:
            self.node.close()
        if self.child is not None:
            self.child.close()
        self.codec.close()
        if self._capture is not None and self._own_capture:
            self._capture.close()


BRIDGE_OPTIONS = ("domain", "profile", "discovery_timeout", "capture", "baud", "frame_timeout")


class SimBridgeIut:
    """``sim:bridge``: the reference firmware bridge (``dex3-conformance bridge``) as a child
    process on a free domain, one per side asked for, each reached through ``dds:role=bridge``
    with a pty the harness makes (``conformance.adapters.bridge_role``)."""

    roles = frozenset({"bridge"})

    def __init__(self, *, domain: int | None = None, **options: Any) -> None:
        self.domain = domain if domain is not None else free_domain()
        self.label = f"sim:bridge (DDS domain {self.domain})"
        self._options = options
        self._bridges: dict[str, Any] = {}
        self._closed = False

    def bridge(self, side: str) -> Any:
        """The adapter of the ``side`` bridge (started on first use)."""
        from conformance.adapters.bridge_role import open_bridge

        if self._closed:
            raise IutUnreachable(f"{self.label}: adapter is closed")
        if side not in self._bridges:
            launch = (f"{shlex.quote(sys.executable)} -m conformance bridge --domain {{domain}} --side {{side}} "
                      "--tty {tty} --profile {profile} --baud {baud}")
            self._bridges[side] = open_bridge(f"role=bridge,side={side},domain={self.domain},launch={launch}",
                                              **self._options)
        return self._bridges[side]

    def observe(self, plan: Any) -> Any:
        return self.bridge(plan.side).observe(plan)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for b in self._bridges.values():
            b.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_sim_bridge(**options: Any) -> SimBridgeIut:
    reject_unknown("sim:bridge", options, BRIDGE_OPTIONS)
    domain = options.get("domain")
    if domain is not None and (isinstance(domain, bool) or not isinstance(domain, int) or not 1 <= domain <= 232):
        raise IutSpecError(f"sim: domain must be an integer in 1..232 (never 0, the robot's), not {domain!r}")
    return SimBridgeIut(**options)


def open_sim(body: str, **options: Any) -> Any:
    """Factory for ``sim``, ``sim:process`` and ``sim:bridge`` (options: see the module docstring)."""
    if body == "bridge":
        return open_sim_bridge(**options)
    reject_unknown("sim", options, OPTIONS)
    if body not in ("", "process", "inprocess"):
        raise IutSpecError(f"sim takes no body, 'process' or 'bridge', not {body!r}")
    topic = options.get("state_topic", "seed")
    if topic not in STATE_TOPIC_CHOICES and "{side}" not in str(topic):
        raise IutSpecError(f"sim: state_topic must be one of {', '.join(STATE_TOPIC_CHOICES)} or a template with {{side}}")
    domain = options.get("domain")
    if domain is not None and (isinstance(domain, bool) or not isinstance(domain, int) or not 1 <= domain <= 232):
        raise IutSpecError(f"sim: domain must be an integer in 1..232 (never 0, the robot's), not {domain!r}")
    try:
        return SimIut(process=body == "process", **options)
    except SimConfigError as exc:  # a setting out of range; any other error is the harness's, not the spec's
        raise IutSpecError(f"sim: {exc}") from None


def open_dds(body: str, **options: Any) -> Any:
    """Factory for ``dds:...`` (``conformance.adapters.dds.open_dds``, options there): registered
    here, above both, so that in ``role=controller`` the harness plays this package's simulated
    hand while the adapters never import the simulator."""
    return dds.open_dds(body, simulated_hand=simulated_hand, **options)
