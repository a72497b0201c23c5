"""Cyclone DDS XML configuration for talking over loopback (pure: builds a string, no I/O).

Why: ``lo`` has no MULTICAST flag, so Cyclone's default SPDP multicast discovers nothing there;
pinning the interface, turning multicast off and listing unicast peers works for both the 0.10.2
C library and cyclonedds-python 11 (dex3-facts.md, "Cyclone DDS on loopback").

Callers may rely on: the result is a complete ``<CycloneDDS>`` document, usable directly as the
value of ``CYCLONEDDS_URI`` (Cyclone accepts inline XML there) or written to a file; the same
arguments always give the same string; values are XML-escaped.
"""

from __future__ import annotations

from collections.abc import Iterable
from xml.sax.saxutils import escape, quoteattr

#: Participants per host Cyclone will probe for with unicast discovery.
DEFAULT_MAX_PARTICIPANT_INDEX = 20


def loopback_config(
    domain: int | str = "any",
    interface: str = "lo",
    peers: Iterable[str] = ("127.0.0.1",),
    *,
    max_participant_index: int = DEFAULT_MAX_PARTICIPANT_INDEX,
) -> str:
    """The Cyclone XML for ``domain`` (an id, or ``"any"``) on ``interface`` with unicast
    ``peers``. ``ValueError`` for a domain id outside 0..232 or no peers.

    Unicast discovery needs ``ParticipantIndex=auto`` so each participant gets its own port;
    Cyclone then probes indices ``0..max_participant_index`` on every peer.
    """
    if domain != "any":
        if isinstance(domain, bool) or not isinstance(domain, int) or not 0 <= domain <= 232:
            raise ValueError(f"domain must be 'any' or an id in 0..232, not {domain!r}")
    peer_list = list(peers)
    if not peer_list:
        raise ValueError("at least one unicast peer is needed: loopback has no multicast")
    if not 0 <= max_participant_index <= 120:
        raise ValueError(f"max_participant_index {max_participant_index} outside 0..120")
    peer_xml = "".join(f"<Peer address={quoteattr(p)}/>" for p in peer_list)
    return (
        f"<CycloneDDS><Domain Id={quoteattr(str(domain))}><General><Interfaces>"
        f"<NetworkInterface name={quoteattr(interface)}/></Interfaces>"
        "<AllowMulticast>false</AllowMulticast></General>"
        f"<Discovery><Peers>{peer_xml}</Peers><ParticipantIndex>auto</ParticipantIndex>"
        f"<MaxAutoParticipantIndex>{escape(str(max_participant_index))}</MaxAutoParticipantIndex>"
        "</Discovery></Domain></CycloneDDS>"
    )
