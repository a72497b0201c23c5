"""``process:CMD``: a child process speaking the shim protocol (docs/iut-protocol.md) on stdin/stdout.

This module is the pump: it starts, feeds, reads, times and restarts the child; what the bytes
mean (ids, the window, duplicate and out-of-order replies) is the sans-I/O
:class:`~conformance.shim.session.ShimSession`'s, and stopping a process group is
:mod:`conformance.adapters.launch`'s.

CMD is split with :func:`shlex.split` and run without a shell (option ``shell=True`` runs it with
``/bin/sh -c CMD`` instead). The child gets its own process group, so a shim that forks helpers
is killed whole.

What callers may rely on:

- ``hello`` is the first request every child gets; :meth:`ProcessIut.hello` returns what the
  current child answered to it. A child that cannot be started or answers ``hello`` wrongly at
  open time is :class:`IutUnreachable`.
- Request ids increase by one per request sent and never repeat within an adapter, across
  restarts too.
- :meth:`ProcessIut.call_many` pipelines: it keeps up to ``window`` requests in flight and reads
  the replies in order, all with non-blocking I/O on one thread (stdin, stdout and stderr are all
  serviced, so a chatty stderr cannot deadlock the child).
- Timeout: each reply must arrive within ``timeout`` seconds (default 2) of the previous reply
  (or of the start of the batch), so a batch's time limit scales with its length.
- Failures are distinct: the child exits or is killed -> :class:`IutCrashed` (``returncode``,
  ``signal`` name and ``stderr_tail`` attributes, also in the message); no reply in time ->
  :class:`IutTimeout`; a line that is not JSON, an unexpected id, a second answer to one request,
  a reply without its fields -> :class:`IutProtocolError`. Each carries ``last_request``, the
  request the failure is charged to (for a duplicate answer: the request answered twice).
- After a failure the child is killed (SIGKILL to its process group), reaped, and restarted, and
  the batch goes on with the next request (requests in flight and unanswered are sent again to
  the new child).
- A crash or hang is charged to the request that caused it, however the shim flushes: when the
  child dies or stops answering with more than one request written to it and unanswered (a shim
  may hold its replies until its input is drained), those requests are replayed one at a time to
  a fresh child; the first one that crashes (or hangs) it on its own is the culprit and gets the
  failure (its message says so), the ones before it get their real answers, and pipelining
  resumes after it. If none of them fails alone, the first one is charged, with that said.
- Restart budget: at most ``max_restarts`` restarts (default 20) between calls of
  :meth:`ProcessIut.new_budget` (the suite calls it before each check; ``restarts`` counts
  them all). When a budget is used up, every further request until the next budget fails with
  :class:`IutRestartsExhausted` (verdict ``crashed``, the reason in its message); only a child
  that cannot be spawned at all is :class:`IutUnreachable`.
- :meth:`close` is idempotent and bounded (about 1.5 s at worst): it closes the child's stdin,
  waits briefly, then terminates and kills the group and reaps the child. No zombies are left.
"""

from __future__ import annotations

import errno
import json
import os
import select
import shlex
import signal
import subprocess
import time
from typing import Any

from conformance.adapters.capture import CaptureWriter, failure_fields, open_capture
from conformance.adapters.launch import describe_exit, signal_name, stop_group
from conformance.adapters.lifecycle import AdapterBase
from conformance.adapters.sandbox import sandbox_for_launch
from conformance.adapters.spec import IutSpecError, reject_unknown
from conformance.iut import (
    UNSENT,
    Hello,
    IutCrashed,
    IutFailure,
    IutProtocolError,
    IutRestartsExhausted,
    IutTimeout,
    IutUnreachable,
    Reply,
)
from conformance.shim.protocol import Request, hello_from_result
from conformance.shim.session import DEFAULT_WINDOW, Answered, Broken, Ended, ShimSession

OPTIONS = ("timeout", "start_timeout", "window", "max_restarts", "capture", "shell", "env", "cwd")
DEFAULT_TIMEOUT = 2.0
DEFAULT_START_TIMEOUT = 10.0  # an interpreter importing a big library can take seconds to say hello
DEFAULT_MAX_RESTARTS = 20
_STDERR_TAIL = 4096
_CHANNEL = "shim"
_READ = 1 << 16
#: How a child is stopped after its goodbye and EOF on stdin: a moment to exit, SIGTERM, SIGKILL.
_STOP_STEPS = ((None, 0.5), (signal.SIGTERM, 0.5), (signal.SIGKILL, 2.0))
_KILL_STEPS = ((signal.SIGKILL, 2.0),)


class _Child:
    """One running shim process, its three non-blocking pipes and its :class:`ShimSession`."""

    def __init__(self, argv: list[str] | str, *, shell: bool, env: dict[str, str] | None, cwd: str | None) -> None:
        self.proc = subprocess.Popen(argv, shell=shell, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, bufsize=0, env=env, cwd=cwd, start_new_session=True)
        assert self.proc.stdin and self.proc.stdout and self.proc.stderr
        self.fd_in = self.proc.stdin.fileno()
        self.fd_out = self.proc.stdout.fileno()
        self.fd_err = self.proc.stderr.fileno()
        for fd in (self.fd_in, self.fd_out, self.fd_err):
            os.set_blocking(fd, False)
        self.session: ShimSession | None = None  # made when the child becomes the current one
        self.stderr_tail = bytearray()
        self.stdin_open = True
        self.stdout_open = True
        self.stderr_open = True

    def drain_stderr(self) -> None:
        while self.stderr_open:
            try:
                data = os.read(self.fd_err, 1 << 16)
            except BlockingIOError:
                return
            except (OSError, ValueError):
                data = b""
            if not data:
                self.stderr_open = False
                return
            self.stderr_tail += data
            del self.stderr_tail[:-_STDERR_TAIL]

    def kill(self) -> None:
        """SIGKILL the process group and reap; bounded."""
        if stop_group(self.proc, _KILL_STEPS):
            self._close_pipes()

    def read_stdout(self, session: ShimSession) -> None:
        """Hand what stdout has now to ``session``; EOF clears ``stdout_open``.

        Bounded: stops reading once the session's incomplete line is overlong (the session then
        reports it)."""
        while not session.overlong:
            try:
                data = os.read(self.fd_out, _READ)
            except BlockingIOError:
                break
            session.receive_data(data)
            if not data:
                self.stdout_open = False
                break
            if len(data) < _READ:
                break

    def stop(self, goodbye: bytes = b"") -> None:
        """Polite then firm: ``goodbye`` and EOF on stdin, SIGTERM, SIGKILL; about 1.5 s at worst."""
        if goodbye and self.stdin_open and self.proc.poll() is None:
            try:
                os.write(self.fd_in, goodbye)
            except OSError:
                pass  # full or broken pipe: EOF below says the same
        self.close_stdin()
        if stop_group(self.proc, _STOP_STEPS):
            self._close_pipes()

    def close_stdin(self) -> None:
        if self.stdin_open:
            self.stdin_open = False
            try:
                self.proc.stdin.close()  # type: ignore[union-attr]
            except OSError:
                pass

    def _close_pipes(self) -> None:
        self.drain_stderr()
        self.close_stdin()
        for f in (self.proc.stdout, self.proc.stderr):
            try:
                f.close()  # type: ignore[union-attr]
            except OSError:
                pass
        self.stdout_open = False

    def exit_description(self) -> tuple[int | None, str | None, str]:
        """(returncode, signal name, text) once the child has exited (waits up to 1 s for it)."""
        try:
            rc = self.proc.wait(1.0)
        except subprocess.TimeoutExpired:
            return None, None, "closed its stdout but is still running"
        return rc, signal_name(rc), describe_exit(rc)

    def stderr_text(self) -> str:
        self.drain_stderr()
        return self.stderr_tail.decode("utf-8", "replace").strip()


class ProcessIut(AdapterBase):
    """A shim child process; see the module docstring for the guarantees."""

    def __init__(self, cmd: str, *, timeout: float = DEFAULT_TIMEOUT, start_timeout: float = DEFAULT_START_TIMEOUT,
                 window: int = DEFAULT_WINDOW, max_restarts: int = DEFAULT_MAX_RESTARTS, capture: Any = None,
                 shell: bool = False, env: dict[str, str] | None = None, cwd: str | None = None) -> None:
        if not cmd.strip():
            raise IutSpecError("process IUT needs a command: process:CMD")
        if timeout <= 0 or start_timeout <= 0 or window < 1 or max_restarts < 0:
            raise IutSpecError("timeout and start_timeout must be > 0, window >= 1, max_restarts >= 0")
        try:
            self._argv: list[str] | str = cmd if shell else shlex.split(cmd)
        except ValueError as exc:
            raise IutSpecError(f"cannot split command {cmd!r}: {exc}") from None
        sandbox = sandbox_for_launch()  # the shim runs in the network sandbox when the policy is on
        if sandbox is not None:
            self._argv, shell = sandbox.wrap(["/bin/sh", "-c", cmd] if shell else list(self._argv)), False
        self.label = f"process:{cmd}"
        self.timeout = float(timeout)
        self.start_timeout = float(start_timeout)
        self.window = int(window)
        self.max_restarts = int(max_restarts)
        self.restarts = 0
        self.budget_restarts = 0  # restarts since the current budget began (new_budget)
        self._exhausted = False  # the budget is used up: no restarts until new_budget()
        self._last_verdict = "crashed"  # of the last failure: what requests not sent are charged as
        self.last_request: Request | None = None
        self._shell, self._env, self._cwd = shell, env, cwd
        self._next_id = 1
        self._child: _Child | None = None
        self._spare: _Child | None = None  # started after a restart, taken by the next one
        self._hello: Hello | None = None
        self._closed = False
        self._dead_reason = ""
        self._cap: CaptureWriter | None
        self._cap, self._own_cap = open_capture(capture, iut=self.label, adapter="process",
                                                extra={"timeout": self.timeout, "window": self.window})
        try:
            self._start()
        except (IutFailure, IutUnreachable) as exc:
            self._shutdown_child()
            if self._cap is not None:
                self._cap.event(_CHANNEL, "failure", **failure_fields(exc))
                if self._own_cap:
                    self._cap.close()
            if isinstance(exc, IutUnreachable):
                raise
            raise IutUnreachable(f"{self.label}: {exc}", exc.last_request) from exc

    # -- child lifecycle ---------------------------------------------------------------------
    def _start(self) -> None:
        """Spawn a child and get its hello; raises IutFailure (or IutUnreachable if it cannot spawn)."""
        try:
            child = self._take_spare() or self._spawn()
        except OSError as exc:
            raise IutUnreachable(f"{self.label}: cannot start: {exc}") from None
        child.session = ShimSession(self._next_id, window=self.window, label=self.label)
        self._child = child
        self._hello = None
        replies, failure = self._exchange([("hello", {})], 0, self.start_timeout)
        if failure is not None:
            raise failure[1]
        err = replies[0].error
        if err is not None:
            raise IutProtocolError(f"hello was refused: {err}", self.last_request)
        self._hello = hello_from_result(replies[0].result or {}, self.last_request)
        if self._cap is not None:
            self._cap.event(_CHANNEL, "start", pid=child.proc.pid, hello={
                "name": self._hello.name, "version": self._hello.version, "ops": sorted(self._hello.ops)})

    def _spawn(self) -> _Child:
        return _Child(self._argv, shell=self._shell, env=self._env, cwd=self._cwd)

    def _take_spare(self) -> _Child | None:
        """The spare child started after the last restart, if it is still running (it has read
        nothing yet: its hello is the first request it gets, as for any child)."""
        spare, self._spare = self._spare, None
        if spare is not None and spare.proc.poll() is None:
            return spare
        if spare is not None:
            spare.kill()
        return None

    def _keep_spare(self) -> None:
        # After a restart, start the next child at once: a shim that crashed once will likely crash
        # again, and its start-up (an interpreter importing a library) then overlaps useful work.
        if self._spare is None and not self._closed:
            try:
                self._spare = self._spawn()
            except OSError:
                self._spare = None

    def _shutdown_child(self, polite: bool = False) -> None:
        child, self._child = self._child, None
        self._hello = None
        if child is None:
            return
        if not polite:
            child.kill()
            return
        bye = {"id": self._next_id, "op": "shutdown", "args": {}}
        self._next_id += 1
        if self._cap is not None:
            self._cap.message("tx", _CHANNEL, bye)
        child.stop((json.dumps(bye, separators=(",", ":")) + "\n").encode())

    def _restart(self) -> None:
        """Kill the current child and start a new one; on giving up the adapter is dead (until
        the next budget when the budget ran out, for good when the shim cannot be spawned)."""
        self._shutdown_child()
        last = ""
        while self.budget_restarts < self.max_restarts:
            self.restarts += 1
            self.budget_restarts += 1
            if self._cap is not None:
                self._cap.event(_CHANNEL, "restart", restarts=self.restarts)
            try:
                self._start()
                self._keep_spare()
                return
            except IutUnreachable as exc:
                self._shutdown_child()
                self._dead_reason = str(exc)
                return
            except IutFailure as exc:
                last = f"; the last restart failed: {exc}"
                self._shutdown_child()
        self._shutdown_child()
        self._exhausted = True
        self._dead_reason = (f"restart budget used up: the shim broke {self.budget_restarts + 1} times "
                             f"({self.max_restarts} restarts allowed per check){last}")

    def new_budget(self) -> None:
        """Begin a new restart budget (the suite calls this before each check); a shim stopped
        because the last budget ran out is started again."""
        self.budget_restarts = 0
        if self._closed or self._child is not None or not self._exhausted:
            return
        self._exhausted = False
        self._dead_reason = ""
        self._restart()

    # -- the public interface ----------------------------------------------------------------
    def hello(self) -> Hello:
        """What the current child answered to its first request (restart: the new child's)."""
        if self._hello is None:
            raise IutUnreachable(f"{self.label}: {self._dead_reason or 'not running'}", self.last_request)
        return self._hello

    def call(self, op: str, args: dict[str, Any] | None = None) -> dict[str, Any]:
        """One request, not pipelined. Raises IutError, or an IutFailure (then the child restarts)."""
        reply = self.call_many([(op, {} if args is None else args)])[0]
        if reply.error is not None:
            raise reply.error
        return reply.result  # type: ignore[return-value]

    def call_many(self, requests: list[tuple[str, dict[str, Any]]]) -> list[Reply]:
        """One Reply per request, in order; failures become that request's error and the run goes on."""
        replies: list[Reply | None] = [None] * len(requests)
        i = 0
        while i < len(requests):
            if self._closed or self._child is None:
                reason = "adapter is closed" if self._closed else self._dead_reason or "not running"
                exhausted = self._exhausted and not self._closed
                err = IutRestartsExhausted if exhausted else IutUnreachable
                for j in range(i, len(requests)):
                    op, args = requests[j]
                    e = err(f"{self.label}: {UNSENT}{reason}", {"id": None, "op": op, "args": args})
                    if exhausted:
                        e.verdict = self._last_verdict  # charged as what kept happening
                    replies[j] = Reply(error=e)
                break
            done, failure = self._exchange(requests, i, self.timeout)
            for j, r in enumerate(done):
                replies[i + j] = r
            if failure is None:
                break
            index, exc, inflight = failure
            self._last_verdict = exc.verdict
            if self._cap is not None:
                self._cap.event(_CHANNEL, "failure", **failure_fields(exc))
            self._restart()
            if inflight > 1 and isinstance(exc, (IutCrashed, IutTimeout)):
                index, exc = self._isolate(requests, index, inflight, exc, replies)
            replies[index] = Reply(error=exc)
            i = index + 1
        return replies  # type: ignore[return-value]

    def _isolate(self, requests: list[tuple[str, dict[str, Any]]], first: int, inflight: int,
                 failure: IutFailure, replies: list[Reply | None]) -> tuple[int, IutFailure]:
        """Replay the ``inflight`` requests from ``first`` one at a time to fresh children; the
        first that fails alone is the culprit: (its index, its failure). Replies of the requests
        before it are filled in. If none fails alone, ``first`` is charged with ``failure``."""
        for k in range(first, min(first + inflight, len(requests))):
            if self._child is None:  # the budget ran out while looking
                failure.args = (f"{failure} (not isolated: the restart budget ran out while the requests "
                                "in flight were replayed one at a time)",)
                return k, failure
            done, again = self._exchange(requests, k, self.timeout, stop=k + 1)
            if again is None:
                replies[k] = done[0]
                continue
            exc = again[1]
            if self._cap is not None:
                self._cap.event(_CHANNEL, "failure", **failure_fields(exc))
            self._restart()
            if isinstance(exc, (IutCrashed, IutTimeout)):
                exc.args = (f"{exc} (found by replaying the {inflight} requests in flight one at a time: "
                            f"this one {exc.verdict} a fresh shim on its own)",)
            return k, exc
        failure.args = (f"{failure} ({inflight} requests were in flight; replayed one at a time, none "
                        "failed on its own: the failure depends on what came before)",)
        return first, failure

    def close(self) -> None:
        """Idempotent and bounded; leaves no process behind."""
        if self._closed:
            return
        self._closed = True
        if self._spare is not None:
            self._spare.kill()
            self._spare = None
        self._shutdown_child(polite=True)
        if self._cap is not None:
            self._cap.event(_CHANNEL, "close", restarts=self.restarts)
            if self._own_cap:
                self._cap.close()

    def __del__(self) -> None:
        # A forgotten adapter must not leave a child running.
        try:
            if not self._closed and self._child is not None:
                self._child.kill()
            if self._spare is not None:
                self._spare.kill()
        except Exception:  # noqa: BLE001, S110 (interpreter shutdown: nothing left to report to)
            pass

    # -- the pipelined exchange: the pump around the child's session ---------------------------
    def _exchange(self, requests: list[tuple[str, dict[str, Any]]], start: int, timeout: float,
                  stop: int | None = None) -> tuple[list[Reply], tuple[int, IutFailure, int] | None]:
        """Send requests[start:stop] to the current child, pipelined; collect replies in order.

        Returns (replies for requests[start:start+k], failure) where failure is None when all
        were answered, else (index into ``requests``, the IutFailure charged to it, how many
        requests from that index on had been written whole to the child); replies already
        collected for requests after that index are dropped (they are sent again)."""
        child = self._child
        assert child is not None and child.session is not None
        session = child.session
        session.start_batch()
        try:
            return self._pump(child, session, requests, start, timeout, len(requests) if stop is None else stop)
        finally:
            self._next_id = session.next_id

    def _pump(self, child: _Child, session: ShimSession, requests: list[tuple[str, dict[str, Any]]], start: int,
              timeout: float, n: int) -> tuple[list[Reply], tuple[int, IutFailure, int] | None]:
        cap = self._cap
        out: list[Reply] = []
        wbuf = bytearray()
        wpos = 0
        written = 0  # bytes of this batch written to the child
        sent = start
        deadline = time.monotonic() + timeout

        def fail(index: int, exc: IutFailure) -> tuple[list[Reply], tuple[int, IutFailure, int]]:
            self.last_request = exc.last_request
            return out[: index - start], (index, exc, session.sent_whole(index - start, written))

        while start + session.answered < n:
            # Queue more requests while the window allows; the session assigns the ids.
            if sent < n and session.room and len(wbuf) - wpos < (1 << 16):
                before = len(session.batch)
                take = min(n - sent, session.room, 512)
                data = session.send(requests[sent:sent + take])
                sent += take
                if cap is not None:
                    for req in session.batch[before:]:
                        cap.message("tx", _CHANNEL, req)
                del wbuf[:wpos]
                wpos = 0
                wbuf += data
            awaiting = session.awaiting
            self.last_request = awaiting

            # Write as much as the pipe takes now.
            if wpos < len(wbuf) and child.stdin_open:
                try:
                    wrote = os.write(child.fd_in, memoryview(wbuf)[wpos:])
                    wpos += wrote
                    written += wrote
                except BlockingIOError:
                    pass
                except OSError as exc:
                    if exc.errno not in (errno.EPIPE, errno.EBADF):
                        raise
                    child.close_stdin()  # the child is gone; read what it left, then report the exit

            # Take every reply already received before waiting for more.
            ev = session.next_event()
            while isinstance(ev, Answered):
                if cap is not None:
                    cap.line("rx", _CHANNEL, ev.line)
                out.append(ev.reply)
                deadline = time.monotonic() + timeout
                ev = session.next_event()
            if isinstance(ev, Broken):
                if cap is not None and ev.line is not None:
                    cap.line("rx", _CHANNEL, ev.line)
                exc = self._with_stderr(ev.failure, child) if ev.annotate else ev.failure
                return fail(start + ev.index, exc)
            if isinstance(ev, Ended):
                return fail(start + ev.index, self._crash(child, ev.request))
            if start + session.answered >= n:
                break

            awaiting = session.awaiting
            if sent < n and session.room and len(wbuf) - wpos < (1 << 16):
                continue  # replies freed window space: queue more before waiting
            now = time.monotonic()
            if now >= deadline:
                assert awaiting is not None
                exc = IutTimeout(f"{self.label}: no reply within {timeout:g} s to request id "
                                 f"{awaiting['id']}" + _tail(child.stderr_text()), awaiting)
                return fail(start + session.answered, exc)
            rlist = [child.fd_out, child.fd_err] if child.stderr_open else [child.fd_out]
            wlist = [child.fd_in] if child.stdin_open and wpos < len(wbuf) else []
            try:
                readable, _, _ = select.select(rlist, wlist, [], deadline - now)
            except InterruptedError:
                continue
            if child.fd_err in readable:
                child.drain_stderr()
            if child.fd_out in readable:
                child.read_stdout(session)

        # A second answer to the last request often arrives in the same write: catch it now.
        if out and child.stdout_open:
            try:
                readable, _, _ = select.select([child.fd_out], [], [], 0)
            except InterruptedError:
                readable = []
            if readable:
                child.read_stdout(session)
            extra = session.trailing()
            if extra is not None:
                if cap is not None and extra.line is not None:
                    cap.line("rx", _CHANNEL, extra.line)
                return fail(start + extra.index, extra.failure)
        if session.batch:
            self.last_request = session.batch[-1]
        return out, None

    def _crash(self, child: _Child, req: Request) -> IutCrashed:
        rc, sig, text = child.exit_description()
        stderr = child.stderr_text()
        exc = IutCrashed(f"{self.label} {text} before answering request id {req['id']}" + _tail(stderr), req)
        exc.returncode = rc  # type: ignore[attr-defined]
        exc.signal = sig  # type: ignore[attr-defined]
        exc.stderr_tail = stderr  # type: ignore[attr-defined]
        return exc

    def _with_stderr(self, exc: IutProtocolError, child: _Child) -> IutProtocolError:
        tail = child.stderr_text()
        if tail:
            exc.args = (str(exc) + _tail(tail),)
        return exc


def _tail(stderr: str, lines: int = 10) -> str:
    if not stderr:
        return ""
    return "; stderr tail:\n" + "\n".join(stderr.splitlines()[-lines:])


def open_process(body: str, **options: Any) -> ProcessIut:
    """Factory for ``process:CMD``. Options: timeout, start_timeout, window, max_restarts,
    capture, shell, env (a dict), cwd."""
    reject_unknown("process", options, OPTIONS)
    return ProcessIut(body, **options)
