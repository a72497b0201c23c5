"""The ``dds:`` spec body, the network safety envelope and the Cyclone config it implies. Pure.

Spec body (``dds:BODY``), comma-separated ``key=value`` pairs::

    role=hand|controller,side=left|right|both,domain=N[,state_topic=T][,interface=lo][,peers=A+B][,launch=CMD]

- ``role`` is the IUT's role: ``hand`` (the IUT publishes HandState_; the harness plays the
  controller), ``controller`` (the IUT publishes HandCmd_; the harness plays the hand) or
  ``bridge`` (the IUT reads HandCmd_ and writes RS485 frames on a serial line; the harness
  publishes and reads the line: ``conformance.adapters.bridge_role``).
- ``side``: the hand whose commands (controller) or states (hand, bridge) are judged. ``both``
  (role controller only) judges both hands' commands in one run. In role controller the harness
  plays both hands whatever ``side`` says (:attr:`DdsTarget.hands_played`), as the robot does.
- ``state_topic``: one of the two names of dex3-facts.md (A10), or ``both`` (the default: the
  harness listens/publishes on both and reports which one the IUT used). In role controller the
  other hand's states go on the same name family (:meth:`DdsTarget.state_topics_of`).
- ``peers``: unicast discovery peers, ``+``-separated (default ``127.0.0.1``).
- ``launch`` must come last: everything after ``launch=`` (commas included) is the command.

The network envelope (callers may rely on it): without ``allow_hardware=True`` only DDS domains
1..232 on the loopback interface with loopback peers are allowed. Domain 0 is the robot's, and any
other interface or peer can reach a real robot; asking for them without the opt-in raises
:class:`NetworkEnvelopeError` (an ``IutSpecError``: a configuration error, nothing started).
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass

from conformance.adapters.spec import HardwareRefused, IutSpecError
from conformance.hand.model import SIDES, state_topics
from conformance.idl.cyclone_config import loopback_config

ROLES = ("hand", "controller", "bridge")  # bridge: conformance.adapters.bridge_role
KEYS = ("role", "side", "domain", "state_topic", "interface", "peers", "launch")
LOOPBACK_INTERFACES = ("lo", "127.0.0.1")
BOTH = "both"  # side=both: both hands' commands judged in one run (role controller)
MAX_DOMAIN = 232  # Cyclone's port mapping (7400 + 250 * domain) runs out of ports above this


class NetworkEnvelopeError(HardwareRefused):
    """The spec asks for a domain, interface or peer outside the loopback safety envelope."""


@dataclass(frozen=True)
class DdsTarget:
    """A parsed ``dds:`` spec. ``state_topic`` None means both state topic names."""

    role: str
    side: str
    domain: int
    state_topic: str | None = None
    interface: str = "lo"
    peers: tuple[str, ...] = ("127.0.0.1",)
    launch: str | None = None

    @property
    def hands(self) -> tuple[str, ...]:
        """The hands whose traffic is judged: ``side``'s, or both for ``side=both``."""
        return SIDES if self.side == BOTH else (self.side,)

    @property
    def hands_played(self) -> tuple[str, ...]:
        """The hands the harness plays: both in role controller (a driver may wait for every
        hand's state before it commands any, as Unitree's teleoperation controller does), else
        ``side``'s."""
        return SIDES if self.role == "controller" else self.hands

    def state_topics_of(self, hand: str) -> tuple[str, ...]:
        """``hand``'s state topics: both names (the seed's first), or the one of the selected
        ``state_topic``'s family (``rt/lf/dex3/left/state`` -> ``rt/lf/dex3/right/state``)."""
        names = state_topics(hand)
        if not self.state_topic:
            return names
        family = next(k for s in SIDES for k, t in enumerate(state_topics(s)) if t == self.state_topic)
        return (names[family],)

    @property
    def state_topics(self) -> tuple[str, ...]:
        """The state topics of the judged hand(s): the selected name, or both (the seed's first)."""
        return tuple(t for h in self.hands for t in self.state_topics_of(h))

    def cyclone_xml(self) -> str:
        """The Cyclone DDS configuration for this target (unicast discovery, multicast off)."""
        return loopback_config(self.domain, self.interface, self.peers)

    def spec(self) -> str:
        """The canonical spec string (``launch`` last)."""
        parts = [f"role={self.role}", f"side={self.side}", f"domain={self.domain}"]
        if self.state_topic:
            parts.append(f"state_topic={self.state_topic}")
        if self.interface != "lo":
            parts.append(f"interface={self.interface}")
        if self.peers != ("127.0.0.1",):
            parts.append("peers=" + "+".join(self.peers))
        if self.launch:
            parts.append(f"launch={self.launch}")
        return "dds:" + ",".join(parts)


def parse_body(body: str) -> dict[str, str]:
    """``"role=hand,side=left,launch=a,b"`` -> ``{"role": "hand", "side": "left", "launch": "a,b"}``."""
    out: dict[str, str] = {}
    rest = body.strip()
    while rest:
        if rest.startswith("launch="):
            out["launch"] = rest[len("launch="):].strip()
            break
        item, _, rest = rest.partition(",")
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in KEYS:
            raise IutSpecError(f"dds: spec item {item!r} is not one of {', '.join(k + '=...' for k in KEYS)}")
        if key in out:
            raise IutSpecError(f"dds: {key} given twice")
        out[key] = value.strip()
    return out


def _is_loopback(address: str) -> bool:
    if address == "localhost":
        return True
    try:
        return ipaddress.ip_address(address).is_loopback
    except ValueError:
        return False


def check_network_envelope(domain: int, interface: str, peers: tuple[str, ...], *, allow_hardware: bool) -> None:
    """Raise NetworkEnvelopeError unless the target stays inside the loopback envelope (or the
    caller opted in with ``allow_hardware``). Domain ids outside 0..232 are always refused."""
    if not 0 <= domain <= MAX_DOMAIN:
        allowed = f"0..{MAX_DOMAIN}" if allow_hardware else f"1..{MAX_DOMAIN} (0, the robot's, only with --allow-hardware)"
        raise IutSpecError(f"dds: domain {domain} outside {allowed}")
    if allow_hardware:
        return
    outside = []
    if domain == 0:
        outside.append("domain 0 is the robot's DDS domain")
    if interface not in LOOPBACK_INTERFACES:
        outside.append(f"interface {interface!r} is not loopback")
    outside += [f"peer {p!r} is not a loopback address" for p in peers if not _is_loopback(p)]
    if outside:
        raise NetworkEnvelopeError(
            "dds: outside the network safety envelope (loopback interface 'lo', loopback peers, domains "
            f"1..{MAX_DOMAIN}): {'; '.join(outside)}. A real hand may be listening there; pass "
            "allow_hardware=True (CLI --allow-hardware) to go ahead.")


def target_from_body(body: str, *, launch: str | None = None, allow_hardware: bool = False) -> DdsTarget:
    """The checked :class:`DdsTarget` for a spec body (``launch`` may also come as an option)."""
    items = parse_body(body)
    missing = [k for k in ("role", "side", "domain") if k not in items]
    if missing:
        raise IutSpecError(f"dds: spec needs {', '.join(k + '=' for k in missing)} "
                           "(e.g. dds:role=hand,side=left,domain=42)")
    role, side = items["role"], items["side"]
    if role not in ROLES:
        raise IutSpecError(f"dds: role must be one of {', '.join(ROLES)} (the IUT's role), not {role!r}")
    if side == BOTH and role != "controller":
        raise IutSpecError("dds: side=both judges a driver's commands for both hands (role=controller); a "
                           f"{role} is run once per side (side=left, side=right)")
    if side not in (*SIDES, BOTH):
        raise IutSpecError(f"dds: side must be one of {', '.join(SIDES)} (or both, role=controller), not {side!r}")
    try:
        domain = int(items["domain"])
    except ValueError:
        raise IutSpecError(f"dds: domain must be an integer, not {items['domain']!r}") from None
    state_topic = items.get("state_topic") or None
    if state_topic == "both":
        state_topic = None
    names = [t for h in (SIDES if side == BOTH else (side,)) for t in state_topics(h)]
    if state_topic is not None and state_topic not in names:
        raise IutSpecError(f"dds: state_topic {state_topic!r} is not a {side} state topic; "
                           f"use one of {', '.join(names)} or both")
    interface = items.get("interface", "lo") or "lo"
    peers = tuple(p for p in items.get("peers", "127.0.0.1").split("+") if p) or ("127.0.0.1",)
    if "launch" in items and launch is not None:
        raise IutSpecError("dds: launch given both in the spec and as an option")
    check_network_envelope(domain, interface, peers, allow_hardware=allow_hardware)
    return DdsTarget(role, side, domain, state_topic, interface, peers, items.get("launch") or launch)
