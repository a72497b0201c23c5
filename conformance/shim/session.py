"""The pipelined conversation with one shim (docs/iut-protocol.md sections 2-3), sans I/O.

In the manner of h11: the session never touches a pipe, a socket or a clock. The caller (the
``process:`` adapter's pump) hands it requests and gets bytes to write (:meth:`ShimSession.send`),
hands it whatever bytes the shim wrote (:meth:`ShimSession.receive_data`, ``b""`` for end of
stream) and asks for what happened, one event at a time (:meth:`ShimSession.next_event`):

- :class:`Answered`: the reply to the request awaited (an ok reply or an error reply);
- :class:`Broken`: the shim broke the protocol (a line that is not JSON, a wrong or repeated
  id, a reply out of order, a reply without its fields, a line longer than ``max_line``); the
  failure is charged to the request named by ``index``;
- :class:`Ended`: the shim closed its output before answering the request awaited;
- :data:`NEED_DATA`: nothing more can be said until more bytes arrive (or no request is
  outstanding).

One session lives as long as one shim: ids increase by one per request and never repeat
(``next_id`` carries on into the next shim's session); ``first_id`` is the id of this shim's
first request, so an id below it belongs to an older shim. Requests are sent in batches
(:meth:`start_batch`): within a batch a second answer to a request is charged to that request,
an answer to a request of an earlier batch to the request awaited. Time (the reply timeout)
and processes (crash, exit status, stderr) are the caller's.
"""

from __future__ import annotations

import bisect
import json
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from conformance.iut import IutError, IutFailure, IutProtocolError, Reply
from conformance.shim.protocol import Request, decode_reply_line, reply_outcome

DEFAULT_WINDOW = 1024
MAX_LINE = 16 << 20  # a reply longer than this is a runaway, not a reply


@dataclass(frozen=True)
class Answered:
    """The reply to ``request`` (batch position ``index``), as read from ``line``."""

    index: int
    request: Request
    reply: Reply
    line: bytes


@dataclass(frozen=True)
class Broken:
    """A protocol failure charged to the request at batch position ``index``. ``line`` is the
    offending line when there is one (``None``: nothing consumed). ``annotate``: the failure is
    about the line the shim wrote where a reply was awaited, so the caller may add what it knows
    of the shim (its stderr); a repeated answer or an overlong line is not."""

    index: int
    failure: IutFailure
    line: bytes | None
    annotate: bool = False


@dataclass(frozen=True)
class Ended:
    """The shim's output ended before the reply to ``request`` (batch position ``index``)."""

    index: int
    request: Request


class _NeedData:
    def __repr__(self) -> str:
        return "NEED_DATA"


NEED_DATA = _NeedData()
Event = Answered | Broken | Ended | _NeedData


class ShimSession:
    """One shim's side of the conversation; see the module docstring."""

    def __init__(self, next_id: int = 1, *, window: int = DEFAULT_WINDOW, label: str = "",
                 max_line: int = MAX_LINE) -> None:
        if window < 1:
            raise ValueError("window must be >= 1")
        self.first_id = next_id  # this shim's first request (its hello): ids below belong to older shims
        self.next_id = next_id
        self.window = window
        self.label = label
        self.max_line = max_line
        self._buf = bytearray()  # an incomplete last line
        self._lines: deque[bytes] = deque()  # complete lines not yet consumed
        self._eof = False
        self._encode = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode
        self.start_batch()

    # -- requests --------------------------------------------------------------------------
    def start_batch(self) -> None:
        """Begin a new batch: positions (``index``) count from its first request again."""
        self.batch: list[Request] = []  # the requests sent in this batch, in order
        self.answered = 0  # how many of them have their reply
        self._ends: list[int] = []  # _ends[k]: stream offset just past request k's newline
        self._queued = 0

    @property
    def in_flight(self) -> int:
        """Requests of this batch sent and not answered."""
        return len(self.batch) - self.answered

    @property
    def room(self) -> int:
        """How many more requests the window lets :meth:`send` take now."""
        return max(0, self.window - self.in_flight)

    @property
    def awaiting(self) -> Request | None:
        """The request whose reply comes next (None when every request sent is answered)."""
        return self.batch[self.answered] if self.answered < len(self.batch) else None

    def send(self, requests: Iterable[tuple[str, Any]]) -> bytes:
        """The bytes that send ``requests`` (op, args), one line each; ids are assigned here.

        Raises ValueError when the window has no room for them or an ``args`` is not JSON."""
        lines = []
        for op, args in requests:
            if self.in_flight >= self.window:
                raise ValueError(f"the window ({self.window} requests in flight) is full")
            req = {"id": self.next_id, "op": op, "args": args}
            self.next_id += 1
            self.batch.append(req)
            try:
                line = self._encode(req)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"request {op!r} args are not JSON: {exc}") from None
            lines.append(line)
            self._queued += len(line) + 1  # requests are ASCII: json escapes everything else
            self._ends.append(self._queued)
        return ("\n".join(lines) + "\n").encode() if lines else b""

    def sent_whole(self, index: int, written: int) -> int:
        """How many requests from batch position ``index`` on the shim could have read whole
        once ``written`` bytes of this batch's :meth:`send` output reached it."""
        return max(0, bisect.bisect_right(self._ends, written) - index)

    # -- replies ---------------------------------------------------------------------------
    def receive_data(self, data: bytes) -> None:
        """Bytes the shim wrote, in any chunks; ``b""`` means its output ended."""
        if not data:
            self._eof = True
            return
        nl = data.rfind(b"\n")
        if nl < 0:
            self._buf += data
        else:  # the incomplete line is copied once per newline, not once per chunk
            self._buf += data[:nl]
            self._lines.extend(bytes(self._buf).split(b"\n"))
            self._buf = bytearray(data[nl + 1:])

    @property
    def ended(self) -> bool:
        """The shim's output has ended (lines already received may still be read)."""
        return self._eof

    @property
    def overlong(self) -> bool:
        """The incomplete line is longer than ``max_line``: stop reading, it is no reply."""
        return len(self._buf) > self.max_line

    def next_event(self) -> Event:
        """What the bytes received so far say next (see the module docstring)."""
        req = self.awaiting
        if req is None:
            return NEED_DATA
        index = self.answered
        if self._lines:
            line = self._lines.popleft()
            try:
                obj = decode_reply_line(line, req)
                dup = self._check_id(obj, req)
                if dup is not None:
                    return Broken(dup[0], dup[1], line)
                outcome = reply_outcome(obj, None, req)
            except IutProtocolError as exc:
                return Broken(index, exc, line, annotate=True)
            self.answered += 1
            reply = Reply(error=outcome) if isinstance(outcome, IutError) else Reply(result=outcome)
            return Answered(index, req, reply, line)
        if self.overlong:
            self._buf = bytearray()
            return Broken(index, IutProtocolError(f"reply line longer than {self.max_line} bytes", req), None)
        if self._eof:
            return Ended(index, req)
        return NEED_DATA

    def trailing(self) -> Broken | None:
        """After the batch's last reply: anything more the shim wrote is unsolicited output,
        charged to the batch's last request (and dropped), else None."""
        if not (self._lines or self._buf) or not self.batch:
            return None
        line = self._lines[0] if self._lines else bytes(self._buf)
        self._lines.clear()
        self._buf = bytearray()
        last = self.batch[-1]
        return Broken(len(self.batch) - 1, IutProtocolError(
            f"{self.label}: unsolicited output after the reply to id {last['id']}: {line[:200]!r}", last), line)

    def _check_id(self, obj: dict[str, Any], req: Request) -> tuple[int, IutProtocolError] | None:
        """None when the reply carries the id awaited; (position, failure) for a second answer
        to a request of this batch; raises IutProtocolError for any other wrong id."""
        rid = obj.get("id")
        want = req["id"]
        is_int = isinstance(rid, int) and not isinstance(rid, bool)
        if is_int and rid == want:
            return None
        if is_int and self.first_id <= rid < want:
            first_sent = self.batch[0]["id"]
            if rid >= first_sent:  # charged to the request answered twice
                k = rid - first_sent
                return k, IutProtocolError(f"{self.label}: request id {rid} was answered twice", self.batch[k])
            raise IutProtocolError(f"{self.label}: a second answer to an earlier request (id {rid}) "
                                   f"arrived where id {want} was expected", req)
        if is_int and want < rid < self.next_id:
            raise IutProtocolError(f"{self.label}: reply to id {rid} arrived before the reply to id {want}", req)
        raise IutProtocolError(f"{self.label}: reply has id {rid!r} where {want} was expected", req)
