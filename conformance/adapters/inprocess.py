"""``python:MODULE:OBJECT``: an IUT that is a Python object in this process.

OBJECT (a dotted attribute path inside MODULE) is either a class, instantiated with no
arguments, or an instance. Either way it must have ``handle(op: str, args: dict) -> dict``: return
the result object of the shim protocol (docs/iut-protocol.md) or raise
:class:`~conformance.iut.IutError` for an error reply. One ``handle`` method rather than
one method per op, so the object is exactly what ``conformance.shim_server`` serves over a pipe
(``ReferenceHandler`` works as ``python:conformance.shim.reference:ReferenceHandler``).

What callers may rely on:

- arguments and results go through a JSON round trip by default (``json_roundtrip=True``), so
  the object sees and returns what it would over the wire, cannot alias the caller's data, and a
  result that is not JSON (bytes, NaN floats, tuples as keys) is a protocol error as on the wire;
- any exception other than IutError raised by ``handle`` is :class:`IutCrashed` carrying the
  request (``{"id", "op", "args"}``); a non-dict result is :class:`IutProtocolError`;
- after a failure a class OBJECT is re-instantiated (a "restart"; an instance is kept), at most
  ``max_restarts`` times per budget (:meth:`InProcessIut.new_budget`; the suite begins one per
  check), after which every call until the next budget raises :class:`IutRestartsExhausted`
  (verdict ``crashed``); a handler that cannot be created at all is :class:`IutUnreachable`.
"""

from __future__ import annotations

import importlib
import json
import os
import sys
import traceback
from collections.abc import Callable
from typing import Any

from conformance.adapters.capture import failure_fields, open_capture
from conformance.adapters.lifecycle import AdapterBase
from conformance.adapters.spec import IutSpecError, reject_unknown
from conformance.iut import (
    UNSENT,
    Hello,
    IutCrashed,
    IutError,
    IutFailure,
    IutProtocolError,
    IutRestartsExhausted,
    IutUnreachable,
)
from conformance.shim.protocol import Request, hello_from_result, make_request

OPTIONS = ("json_roundtrip", "max_restarts", "capture")


#: The harness's own modules an IUT spec may name that moved (issue 10): old -> new.
MOVED = {"conformance.adapters.reference": "conformance.shim.reference"}


def load_object(target: str) -> Any:
    """``"pkg.mod:Name.attr"`` -> that object; IutSpecError for bad syntax, IutUnreachable if absent.

    The current directory is importable, as with ``python -m``: a console script does not put
    it on ``sys.path``, and a user naming ``python:my_pkg.shim:Handler`` from their checkout
    means the package in front of them."""
    module_name, sep, attr_path = target.partition(":")
    if not sep or not module_name or not attr_path:
        raise IutSpecError(f"python IUT must be MODULE:OBJECT, not {target!r}")
    if module_name in MOVED:  # a spec from before the move (a stored finding, a CI script): say where it went
        raise IutSpecError(f"{module_name} is now {MOVED[module_name]}: use "
                           f"python:{MOVED[module_name]}:{attr_path} (docs/architecture.md)")
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.append(cwd)  # appended, so nothing in the working tree shadows an installed module
    try:
        obj: Any = importlib.import_module(module_name)
    except Exception as exc:  # an IUT's import can fail any way at all
        raise IutUnreachable(f"cannot import {module_name!r}: {type(exc).__name__}: {exc}") from exc
    for part in attr_path.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise IutUnreachable(f"{module_name!r} has no attribute path {attr_path!r}") from None
    return obj


class InProcessIut(AdapterBase):
    """A handler object called directly; see the module docstring for the guarantees."""

    def __init__(self, make_handler: Callable[[], Any], *, label: str = "python", json_roundtrip: bool = True,
                 max_restarts: int = 100, capture: Any = None) -> None:
        self.label = label
        self.restarts = 0
        self.budget_restarts = 0  # since the current budget began (new_budget)
        self._exhausted = False
        self.max_restarts = max_restarts
        self._make = make_handler
        self._json = json_roundtrip
        self._next_id = 1
        self.last_request: Request | None = None
        self._closed = False
        self._handler = self._start()
        self._capture, self._own_capture = open_capture(capture, iut=label, adapter="python")

    def _start(self) -> Any:
        try:
            handler = self._make()
        except Exception as exc:
            raise IutUnreachable(f"{self.label}: creating the handler failed: {type(exc).__name__}: {exc}") from exc
        if not callable(getattr(handler, "handle", None)):
            raise IutUnreachable(f"{self.label}: {handler!r} has no handle(op, args) method")
        return handler

    def _restart(self) -> None:
        if self.budget_restarts >= self.max_restarts:
            self._handler = None
            self._exhausted = True
            return
        self.restarts += 1
        self.budget_restarts += 1
        if self._capture is not None:
            self._capture.event("shim", "restart", restarts=self.restarts)
        try:
            self._handler = self._start()
        except IutUnreachable:
            self._handler = None

    def new_budget(self) -> None:
        """Begin a new restart budget (the suite calls this before each check)."""
        self.budget_restarts = 0
        if self._exhausted and not self._closed:
            self._exhausted = False
            try:
                self._handler = self._start()
            except IutUnreachable:
                self._handler = None

    def hello(self) -> Hello:
        result = self.call("hello", {})
        return hello_from_result(result, self.last_request)

    def call(self, op: str, args: dict[str, Any] | None = None) -> dict[str, Any]:
        """The result of ``op``; IutError for an error reply; IutFailure if the handler broke."""
        if self._closed:
            raise IutUnreachable(f"{self.label}: adapter is closed")
        req = make_request(self._next_id, op, args)
        self._next_id += 1
        self.last_request = req
        if self._handler is None:
            if self._exhausted:
                raise IutRestartsExhausted(f"{self.label}: {UNSENT}restart budget used up ({self.max_restarts} "
                                           "restarts allowed per check)", req)
            raise IutUnreachable(f"{self.label}: gave up after {self.restarts} restarts", req)
        cap = self._capture
        if cap is not None:
            cap.message("tx", "shim", req)
        try:
            result = self._invoke(req)
        except IutError as exc:
            if cap is not None:
                cap.message("rx", "shim", {"id": req["id"], "ok": False,
                                           "error": {"kind": exc.kind, "message": exc.message}})
            raise
        except IutFailure as exc:
            if cap is not None:
                cap.event("shim", "failure", **failure_fields(exc))
            self._restart()
            raise
        if cap is not None:
            cap.message("rx", "shim", {"id": req["id"], "ok": True, "result": result})
        return result

    def _invoke(self, req: Request) -> dict[str, Any]:
        args = req["args"]
        if self._json:
            try:
                args = json.loads(json.dumps(args, allow_nan=False))
            except (TypeError, ValueError) as exc:
                # The harness's own request could not go on the wire: a harness bug, not the IUT's.
                raise ValueError(f"request args are not JSON: {exc}") from None
        try:
            result = self._handler.handle(req["op"], args)
        except IutError as exc:
            if not isinstance(exc.kind, str) or not exc.kind:
                raise IutProtocolError(f"error without a kind: {exc!r}", req) from None
            raise
        except Exception as exc:
            where = traceback.extract_tb(exc.__traceback__)[-1]
            raise IutCrashed(f"{self.label} raised {type(exc).__name__}: {exc} "
                             f"(at {where.filename}:{where.lineno})", req) from exc
        if not isinstance(result, dict):
            raise IutProtocolError(f"result is {type(result).__name__}, not an object", req)
        if self._json:
            try:
                result = json.loads(json.dumps(result, allow_nan=False))
            except (TypeError, ValueError, RecursionError) as exc:
                raise IutProtocolError(f"result is not JSON: {exc}", req) from None
        return result

    def close(self) -> None:
        """Idempotent. Calls the handler's own ``close()`` if it has one."""
        if self._closed:
            return
        self._closed = True
        close = getattr(self._handler, "close", None)
        self._handler = None
        if self._capture is not None:
            self._capture.event("shim", "close", restarts=self.restarts)
            if self._own_capture:
                self._capture.close()
        if callable(close):
            try:
                close()
            except Exception:  # noqa: BLE001, S110 (closing must not fail the run; the IUT is gone either way)
                pass


def open_python(body: str, **options: Any) -> InProcessIut:
    """Factory for ``python:MODULE:OBJECT`` (options: json_roundtrip, max_restarts, capture)."""
    reject_unknown("python", options, OPTIONS)
    obj = load_object(body)
    make = obj if isinstance(obj, type) else (lambda: obj)
    return InProcessIut(make, label=f"python:{body}", **options)
