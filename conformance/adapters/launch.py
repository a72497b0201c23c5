"""Launching an IUT's own program next to an adapter (``serial:pty``, later ``dds:``), with placeholders.

``LaunchedPeer("my-iut --port {tty} --baud {baud}", tty="/dev/pts/3", baud=4000000)`` splits the
command with :func:`shlex.split` (no shell), fills ``{name}`` placeholders in each argument from
the keyword arguments, and starts it in its own process group with stdin closed, stdout and
stderr to a temporary file (so a chatty peer can never block on a full pipe). :meth:`stop` is
idempotent and bounded (about 1 s): SIGTERM, then SIGKILL to the whole group, then reap. With a
``sandbox`` (conformance.adapters.sandbox) the program runs in that private network namespace.
The child's ``PATH`` starts with the running harness's bin folder (:func:`harness_first_path`).
"""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from typing import Any

from conformance.adapters.sandbox import NetSandbox
from conformance.adapters.spec import IutSpecError
from conformance.iut import IutUnreachable

_TAIL = 4096
#: How :meth:`LaunchedPeer.stop` ends a peer: each signal to its group, then that long for it to exit.
STOP_STEPS: tuple[tuple[int | None, float], ...] = ((signal.SIGTERM, 0.5), (signal.SIGKILL, 2.0))


def signal_group(pid: int, sig: int) -> None:
    """Send ``sig`` to the process group led by ``pid``; a group already gone is no error."""
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def stop_group(proc: subprocess.Popen[Any], steps: tuple[tuple[int | None, float], ...] = STOP_STEPS) -> bool:
    """End ``proc`` and everything it forked into its process group; bounded by the steps' waits.

    Each step sends its signal (``None``: none, just wait) to the group and waits that long for
    ``proc`` to exit; the first step it exits in ends the sequence. Helpers left in the group
    are then killed. True when ``proc`` has exited (and is reaped)."""
    exited = False
    for sig, wait in steps:
        if sig is not None:
            signal_group(proc.pid, sig)
        try:
            proc.wait(wait)
            exited = True
            break
        except subprocess.TimeoutExpired:
            continue
    signal_group(proc.pid, signal.SIGKILL)  # helpers left in the group
    return exited


def signal_name(returncode: int | None) -> str | None:
    """The name of the signal that killed a process (``SIGSEGV``, or ``signal N``), else None."""
    if returncode is None or returncode >= 0:
        return None
    try:
        return signal.Signals(-returncode).name
    except ValueError:
        return f"signal {-returncode}"


def describe_exit(returncode: int | None) -> str:
    """How a process ended, for messages: ``was killed by SIGSEGV``, ``exited with status 3``."""
    if returncode is None:
        return "is running"
    name = signal_name(returncode)
    return f"was killed by {name}" if name else f"exited with status {returncode}"


def fill_placeholders(cmd: str, **values: Any) -> list[str]:
    """argv for ``cmd`` with ``{name}`` replaced in every argument; unknown names are config errors."""
    try:
        argv = shlex.split(cmd)
    except ValueError as exc:
        raise IutSpecError(f"cannot split launch command {cmd!r}: {exc}") from None
    if not argv:
        raise IutSpecError("empty launch command")
    try:
        return [arg.format(**values) for arg in argv]
    except (KeyError, IndexError, ValueError) as exc:
        raise IutSpecError(f"launch command {cmd!r}: unknown or bad placeholder {exc}; "
                           f"available: {', '.join('{' + k + '}' for k in values)}") from None


def harness_first_path(env: Mapping[str, str]) -> dict[str, str]:
    """``env`` with the running harness's own bin folder first on ``PATH``, so a launched command
    named ``dex3-conformance`` (or ``pytest``) is this harness's, whether or not its virtual
    environment is activated."""
    bindir = os.path.dirname(sys.executable)
    rest = [d for d in env.get("PATH", os.defpath).split(os.pathsep) if d and d != bindir]
    return dict(env, PATH=os.pathsep.join([bindir, *rest]))


class LaunchedPeer:
    """A running peer program; ``proc`` is its Popen, ``argv`` what was run."""

    def __init__(self, cmd: str, *, env: dict[str, str] | None = None, cwd: str | None = None,
                 sandbox: NetSandbox | None = None, **placeholders: Any) -> None:
        self.argv = fill_placeholders(cmd, **placeholders)
        self.sandbox = sandbox
        env = harness_first_path(os.environ if env is None else env)
        self._log = tempfile.TemporaryFile()  # noqa: SIM115 (lives as long as the peer)
        try:
            argv = sandbox.wrap(self.argv) if sandbox is not None else self.argv
            self.proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT,
                                         env=env, cwd=cwd, start_new_session=True)
        except OSError as exc:
            self._log.close()
            raise IutUnreachable(f"cannot launch {self.argv[0]!r}: {exc}") from None
        self._stopped = False

    def exited(self) -> int | None:
        """The exit status if the peer has exited (negative: killed by that signal), else None."""
        return self.proc.poll()

    def describe_exit(self) -> str:
        return describe_exit(self.proc.poll())

    def group_pids(self) -> list[int]:
        """The peer and every process in its process group (Linux /proc), peer first."""
        pids = [self.proc.pid]
        try:
            entries = os.listdir("/proc")
        except OSError:
            return pids
        for name in entries:
            if not name.isdigit() or int(name) == self.proc.pid:
                continue
            try:
                with open(f"/proc/{name}/stat", "rb") as fh:
                    stat = fh.read()
            except OSError:
                continue
            # Fields after the parenthesised command: state ppid pgrp ...
            fields = stat[stat.rfind(b")") + 2:].split()
            if len(fields) > 2 and int(fields[2]) == self.proc.pid:
                pids.append(int(name))
        return pids

    def runq_wait_ns(self) -> int | None:
        """The CPU run-queue wait so far (ns: time runnable but not running, the second field of
        /proc/PID/task/TID/schedstat) summed over every thread of the peer's process group; None
        where /proc has no schedstat. Its delta over a window tells a starved IUT from a slow one."""
        total, found = 0, False
        for pid in self.group_pids():
            try:
                tids = os.listdir(f"/proc/{pid}/task")
            except OSError:
                continue
            for tid in tids:
                try:
                    with open(f"/proc/{pid}/task/{tid}/schedstat", "rb") as fh:
                        total += int(fh.read().split()[1])
                        found = True
                except (OSError, IndexError, ValueError):
                    continue
        return total if found else None

    def has_open(self, path: str) -> bool:
        """True if the peer or a process of its group has ``path`` open (Linux /proc)."""
        for pid in self.group_pids():
            try:
                fds = os.listdir(f"/proc/{pid}/fd")
            except OSError:
                continue
            for fd in fds:
                try:
                    if os.readlink(f"/proc/{pid}/fd/{fd}") == path:
                        return True
                except OSError:
                    continue
        return False

    def output_tail(self) -> str:
        """The last few KiB of what the peer wrote on stdout/stderr."""
        try:
            size = os.fstat(self._log.fileno()).st_size
            self._log.seek(max(0, size - _TAIL))
            return self._log.read().decode("utf-8", "replace").strip()
        except (OSError, ValueError):
            return ""

    def stop(self) -> None:
        """Idempotent; leaves neither the peer nor anything it forked into its group."""
        if self._stopped:
            return
        self._stopped = True
        stop_group(self.proc)

    def close(self) -> None:
        self.stop()
        self._log.close()
