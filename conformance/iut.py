"""The one interface every adapter offers (shim protocol: docs/iut-protocol.md), its errors and capabilities.

An adapter answers shim operations (``hello``, ``mode.pack``, ``frame.decode``, ...). A reply
with ``ok: false`` becomes :class:`IutError` (the IUT said no, with a ``kind``); a broken IUT
becomes one of the transport failures below, each a distinct verdict in the suite. An IUT not
reached at all is :class:`IutUnreachable`: no :class:`IutFailure`, never a verdict (exit 3).
What an adapter can do is typed: ``isinstance(iut, AnswersShimOps)`` etc., no attribute probes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable


class IutError(Exception):
    """The IUT answered with an error reply: ``kind`` is its error kind (``crc``, ``nan``...)."""

    def __init__(self, kind: str, message: str = "", where: str = "") -> None:
        self.kind, self.message = kind, message
        self.where = where  # the reference's own errors: the field or path at fault ("" if none)
        super().__init__(f"{kind}: {message}" if message else kind)


class IutFailure(Exception):
    """The IUT broke the transport. ``last_request`` is the request it was given last; ``details``
    what the adapter knows in structure (the DDS adapters: endpoints, identifiers, QoS, what was
    discovered), for the JSON report."""

    verdict = "protocol-error"

    def __init__(self, message: str, last_request: dict[str, Any] | None = None,
                 details: dict[str, Any] | None = None) -> None:
        self.last_request = last_request
        self.details = details
        super().__init__(message)


class IutCrashed(IutFailure):
    verdict = "crashed"


class IutTimeout(IutFailure):
    verdict = "timeout"


UNSENT = "not sent: "  # how every IutRestartsExhausted message names itself (reports count them)


class IutRestartsExhausted(IutCrashed):
    """Not sent: the IUT broke so often within the current restart budget (one check, in the
    suite) that the adapter stopped restarting it until the next budget begins. A verdict
    (``crashed``, or the verdict of the failure that kept recurring, e.g. ``protocol-error``) of
    the request it is charged to, not an unreachable IUT."""


class IutProtocolError(IutFailure):
    verdict = "protocol-error"


class IutUnreachable(Exception):
    """The IUT could not be started or reached at all (CLI exit code 3): the run ends."""

    reason = "unreachable"  # how captures and fuzz findings name it

    def __init__(self, message: str, last_request: dict[str, Any] | None = None,
                 details: dict[str, Any] | None = None) -> None:
        self.last_request = last_request
        self.details = details
        super().__init__(message)


#: Everything an adapter may put into :attr:`Reply.error` besides an :class:`IutError`.
IutBroken = (IutFailure, IutUnreachable)


def cause_of(exc: BaseException) -> str:
    """A broken IUT's name in reports and captures: the verdict, ``unreachable``, or the type."""
    if isinstance(exc, IutUnreachable):
        return IutUnreachable.reason
    return getattr(exc, "verdict", None) or type(exc).__name__


@dataclass
class Reply:
    """One pipelined result: ``result`` when ok, else ``error`` (an IutError, an IutFailure, or an
    IutUnreachable for a request that could not be sent because the IUT is gone for good)."""

    result: dict[str, Any] | None = None
    error: Exception | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


@dataclass
class Hello:
    name: str
    version: str
    ops: frozenset[str] = field(default_factory=frozenset)


@runtime_checkable
class AnswersShimOps(Protocol):
    """What the codec-role checks and the fuzzer need from any adapter: it answers shim ops."""

    def hello(self) -> Hello: ...

    def call(self, op: str, args: dict[str, Any]) -> dict[str, Any]:
        """One request; raises IutError on an error reply, IutFailure on a broken IUT."""
        ...

    def call_many(self, requests: list[tuple[str, dict[str, Any]]]) -> list[Reply]:
        """Many requests, pipelined where the transport allows; one Reply each, in order.

        After an IutFailure the adapter restarts the IUT and goes on with the next request."""
        ...

    def close(self) -> None: ...


class HandlesShimOps(Protocol):
    """A shim handler: ``handle(op, args)`` returns the result or raises IutError (the reference
    handler and its variants; what a ``python:`` IUT names)."""

    def handle(self, op: str, args: dict[str, Any] | None) -> dict[str, Any]: ...


@runtime_checkable
class ObservableOverDds(Protocol):
    """Observed over DDS: runs observation plans (``observe``) of the ``roles`` it names."""

    roles: frozenset[str]

    def observe(self, plan: Any) -> Any: ...


@runtime_checkable
class HasHandEndpoint(Protocol):
    """Hands out the harness-as-controller DDS adapter of one hand (``dds(side)``)."""

    roles: frozenset[str]

    def dds(self, side: str) -> Any: ...


@runtime_checkable
class HasBridgeEndpoint(Protocol):
    """Hands out the ``dds:role=bridge`` adapter of one hand's bridge (``bridge(side)``)."""

    roles: frozenset[str]

    def bridge(self, side: str) -> Any: ...
