"""A private network namespace for the programs the harness launches, and for the harness's own
DDS participants that talk to them.

Why: a launched IUT may ignore ``{config}``/``CYCLONEDDS_URI`` and pick the first Ethernet
interface (Unitree's SDK does so without an interface argument), then send discovery multicast to
the real network for as long as it runs. Inside the sandbox there is only a loopback interface, so
nothing the IUT sends can leave the machine, whatever it configures.

How: one worker thread per process calls ``unshare(CLONE_NEWNET)`` (a namespace belongs to the
calling thread, so the rest of the process, the Redis client of a fuzz campaign say, stays on the
host's network), brings ``lo`` up, and then runs the harness's DDS domain creation for sandboxed
runs (Cyclone opens its sockets and starts its threads in the creating thread, so they live in the
namespace). Launched programs enter it through ``nsenter --net`` (util-linux), which execs the
program itself (same pid, same process group). This needs CAP_SYS_ADMIN (root); elsewhere the
sandbox is unavailable and :func:`sandbox_for_launch` says why.

Policy (:func:`set_policy`): ``off`` for library callers unless they ask; the CLI and the pytest
plugin turn it ``on`` unless ``--allow-hardware`` (hardware runs need the real network) or
``--no-sandbox`` (the explicit opt-out where namespaces are unavailable) is given.

Callers may rely on: with the policy on, :func:`sandbox_for_launch` returns the process's one
:class:`NetSandbox` or raises :class:`SandboxUnavailable`, never silently returns None; a program
started with :meth:`NetSandbox.wrap` and a domain created with :meth:`NetSandbox.run` share one
namespace whose only interface is ``lo``.
"""

from __future__ import annotations

import ctypes
import fcntl
import os
import queue
import shutil
import socket
import struct
import threading
from collections.abc import Callable
from typing import Any, TypeVar

from conformance.adapters.spec import IutSpecError

T = TypeVar("T")

_CLONE_NEWNET = 0x40000000
_SIOCGIFFLAGS, _SIOCSIFFLAGS = 0x8913, 0x8914
_IFF_UP = 0x1


class SandboxUnavailable(IutSpecError):
    """This machine cannot give the launched IUT a private network namespace (the reason says why).
    A configuration error (exit 2): the user either runs where namespaces exist or says
    ``--no-sandbox``; the harness never goes on unsandboxed by itself."""


def bring_loopback_up() -> None:
    """Set ``lo`` up in the calling thread's network namespace (a new one starts with it down)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        req = struct.pack("16sH14x", b"lo", 0)
        flags = struct.unpack("16sH14x", fcntl.ioctl(s.fileno(), _SIOCGIFFLAGS, req))[1]
        fcntl.ioctl(s.fileno(), _SIOCSIFFLAGS, struct.pack("16sH14x", b"lo", flags | _IFF_UP))


class NetSandbox:
    """A network namespace holding only ``lo`` (up), and a thread that lives in it."""

    def __init__(self) -> None:
        self._nsenter = shutil.which("nsenter")
        if self._nsenter is None:
            raise SandboxUnavailable("nsenter (util-linux) is not installed")
        self._jobs: queue.Queue[tuple[Callable[[], Any], queue.Queue[tuple[bool, Any]]] | None] = queue.Queue()
        ready: queue.Queue[BaseException | int] = queue.Queue()
        self._thread = threading.Thread(target=self._serve, args=(ready,), name="dex3-netns", daemon=True)
        self._thread.start()
        got = ready.get(timeout=10)
        if isinstance(got, BaseException):
            self._jobs.put(None)
            raise SandboxUnavailable(str(got))
        self._ns_fd = got
        self.ns_path = f"/proc/{os.getpid()}/fd/{self._ns_fd}"

    def _serve(self, ready: queue.Queue[BaseException | int]) -> None:
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.unshare(_CLONE_NEWNET) != 0:
                err = ctypes.get_errno()
                raise OSError(err, f"unshare(CLONE_NEWNET): {os.strerror(err)} (needs root / CAP_SYS_ADMIN)")
            bring_loopback_up()
            fd = os.open(f"/proc/self/task/{threading.get_native_id()}/ns/net", os.O_RDONLY | os.O_CLOEXEC)
        except BaseException as exc:  # noqa: BLE001 (handed to the constructor)
            ready.put(exc)
            return
        ready.put(fd)
        while (job := self._jobs.get()) is not None:
            fn, out = job
            try:
                out.put((True, fn()))
            except BaseException as exc:  # noqa: BLE001 (re-raised in the caller's thread)
                out.put((False, exc))

    def run(self, fn: Callable[[], T]) -> T:
        """``fn()`` called in the namespace's thread (sockets it opens, threads it starts live there)."""
        out: queue.Queue[tuple[bool, Any]] = queue.Queue()
        self._jobs.put((fn, out))
        ok, value = out.get()
        if not ok:
            raise value
        return value  # type: ignore[no-any-return]

    def wrap(self, argv: list[str]) -> list[str]:
        """``argv`` run inside the namespace (nsenter execs it: same pid, same process group)."""
        return [str(self._nsenter), f"--net={self.ns_path}", "--", *argv]

    def interfaces(self) -> list[str]:
        """The interface names the namespace holds (``['lo']``)."""
        return self.run(lambda: [name for _, name in socket.if_nameindex()])


_lock = threading.Lock()
_policy = "off"
_sandbox: NetSandbox | None = None
_unavailable: str | None = None


def set_policy(policy: str) -> None:
    """``on``: launched programs run in the sandbox; ``off``: on the host's network."""
    global _policy
    if policy not in ("on", "off"):
        raise ValueError(f"sandbox policy must be 'on' or 'off', not {policy!r}")
    _policy = policy


def policy() -> str:
    return _policy


def _shared() -> NetSandbox | None:
    """The process's one sandbox, made on first use (None if it cannot be made; see _unavailable)."""
    global _sandbox, _unavailable
    with _lock:
        if _sandbox is None and _unavailable is None:
            try:
                _sandbox = NetSandbox()
            except SandboxUnavailable as exc:
                _unavailable = str(exc)
        return _sandbox


def sandbox_for_launch(allow_hardware: bool = False) -> NetSandbox | None:
    """The sandbox a launched program (and the participants that talk to it) must use, or None
    when the policy is off or the run is aimed at hardware. SandboxUnavailable with the reason
    when the policy is on and no namespace can be made here."""
    if _policy != "on" or allow_hardware:
        return None
    sandbox = _shared()
    if sandbox is None:
        raise SandboxUnavailable(f"cannot give the launched IUT a private network namespace: {_unavailable}; "
                                 "pass --no-sandbox to launch it on this machine's own network")
    return sandbox


