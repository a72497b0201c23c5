"""Cyclone DDS domains in this process: one configured ``Domain`` per id, shared and refcounted.

Why: Cyclone allows one domain instance per id and process, and the first participant on an id
fixes its configuration. The in-process simulator and the harness's own participant share a
domain, so both go through :func:`acquire_domain`, which creates the ``Domain`` with the given
Cyclone XML once, refuses a different XML for an id already in use, and deletes the domain when
the last lease is released (no threads or sockets outlive the adapters).

:func:`free_domain` picks a non-zero domain id nobody on this host is using (its discovery port
for participant index 0 can be bound), for ``sim`` and tests that need a private domain.
"""

from __future__ import annotations

import random
import socket
import threading
from dataclasses import dataclass
from typing import Any

from cyclonedds.domain import Domain

# Cyclone's default port mapping (DDSI spec 9.6.1.1): PB + DG * domain + d1 + PG * index.
_PB, _DG, _PG, _D1 = 7400, 250, 2, 10
_MAX_INDEX = 20  # conformance.idl.cyclone_config.DEFAULT_MAX_PARTICIPANT_INDEX

_lock = threading.Lock()
_domains: dict[int, tuple[Domain, str, int, Any]] = {}  # id -> (Domain, xml, leases, sandbox or None)


class DomainConfigConflict(RuntimeError):
    """The domain id is already in use in this process with another configuration."""


@dataclass
class DomainLease:
    """Keeps domain ``domain_id`` alive until :meth:`release` (idempotent)."""

    domain_id: int
    _released: bool = False

    def release(self) -> None:
        if self._released:
            return
        self._released = True
        with _lock:
            dom, xml, n, sandbox = _domains[self.domain_id]
            if n > 1:
                _domains[self.domain_id] = (dom, xml, n - 1, sandbox)
                return
            del _domains[self.domain_id]
        dom.__del__()  # cyclonedds-python's dds_delete (idempotent); now, not at garbage collection


def acquire_domain(domain_id: int, xml: str, sandbox: Any = None) -> DomainLease:
    """A lease on ``domain_id`` configured with ``xml``; DomainConfigConflict if it is already in
    use here with different XML, or on the other side of the network sandbox. With ``sandbox``
    (conformance.adapters.sandbox.NetSandbox) the domain's sockets and threads live in it."""
    with _lock:
        if domain_id in _domains:
            dom, have, n, where = _domains[domain_id]
            if have != xml:
                raise DomainConfigConflict(f"DDS domain {domain_id} is already open in this process with another "
                                           "Cyclone configuration")
            if where is not sandbox:
                raise DomainConfigConflict(f"DDS domain {domain_id} is already open in this process "
                                           f"{'outside' if sandbox is not None else 'inside'} the network sandbox")
            _domains[domain_id] = (dom, have, n + 1, where)
        else:
            make = lambda: Domain(domain_id, xml)  # noqa: E731
            _domains[domain_id] = (sandbox.run(make) if sandbox is not None else make(), xml, 1, sandbox)
    return DomainLease(domain_id)


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def domain_in_use(domain_id: int) -> bool:
    """True if a participant of ``domain_id`` on this host holds one of its unicast discovery ports
    (or this process has the domain open)."""
    with _lock:
        if domain_id in _domains:
            return True
    base = _PB + _DG * domain_id + _D1
    return not all(_port_free(base + _PG * i) for i in range(0, _MAX_INDEX + 1, 5))


_RNG = random.Random()  # seeded from the OS: separate processes pick independently
_HANDED_OUT: set[int] = set()
_HANDED_LOCK = threading.Lock()


def free_domain(lo: int = 100, hi: int = 230, *, rng: random.Random | None = None) -> int:
    """A domain id in ``lo..hi`` (never 0) that looks unused on this host; RuntimeError if none.

    An id is handed out once per process: several runs started back to back, before any has
    bound its ports, must not land on one domain (they would see each other's endpoints)."""
    if lo < 1 or hi > 232 or lo > hi:
        raise ValueError(f"domain range {lo}..{hi} must lie within 1..232")
    ids = list(range(lo, hi + 1))
    (rng or _RNG).shuffle(ids)
    with _HANDED_LOCK:
        for d in ids:
            if d not in _HANDED_OUT and not domain_in_use(d):
                _HANDED_OUT.add(d)
                return d
        for d in ids:  # every id handed out once already (a long-lived process): reuse idle ones
            if not domain_in_use(d):
                return d
    raise RuntimeError(f"no free DDS domain in {lo}..{hi}")
