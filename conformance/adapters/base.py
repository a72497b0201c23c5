"""The one interface every codec-level adapter offers (shim protocol: docs/iut-protocol.md).

An adapter answers shim operations (``hello``, ``mode.pack``, ``frame.decode``, ...). A reply
with ``ok: false`` becomes :class:`IutError` (the IUT said no, with a ``kind``); a broken IUT
becomes one of the transport failures below, each a distinct verdict in the suite.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol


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


class IutUnreachable(IutFailure):
    """The IUT could not be started or reached at all (CLI exit code 3)."""

    verdict = "unreachable"


@dataclass
class Reply:
    """One pipelined result: ``result`` when ok, else ``error`` (an IutError or IutFailure)."""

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


class CodecIut(Protocol):
    """What the codec-role checks and the fuzzer need from any adapter."""

    def hello(self) -> Hello: ...

    def call(self, op: str, args: dict[str, Any]) -> dict[str, Any]:
        """One request; raises IutError on an error reply, IutFailure on a broken IUT."""
        ...

    def call_many(self, requests: list[tuple[str, dict[str, Any]]]) -> list[Reply]:
        """Many requests, pipelined where the transport allows; one Reply each, in order.

        After an IutFailure the adapter restarts the IUT and goes on with the next request."""
        ...

    def close(self) -> None: ...
