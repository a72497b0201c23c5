"""Example databases for campaigns: a directory, Redis (shared across machines), or none.

``open_database("none" | PATH | "redis://HOST:PORT[/DB]")``. Campaigns wrap the database in
:class:`KeepingDatabase`: a campaign deliberately stops raising a bug it has already reported (so
generation moves on to new ones), and Hypothesis would take that for "fixed" and delete the
stored example; the wrapper keeps it, so the next campaign (or another worker) replays it.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from hypothesis.database import DirectoryBasedExampleDatabase, ExampleDatabase

from conformance.fuzz.inputs import FuzzUsageError


class KeepingDatabase(ExampleDatabase):
    """Delegates saves and fetches; ignores deletes (a move becomes a save). ``saves`` counts what
    this campaign stored (so a parallel run can show which worker contributed)."""

    def __init__(self, inner: ExampleDatabase) -> None:
        super().__init__()
        self.inner = inner
        self.saves = 0

    def save(self, key: bytes, value: bytes) -> None:
        self.saves += 1
        self.inner.save(key, value)

    def fetch(self, key: bytes) -> Iterable[bytes]:
        return self.inner.fetch(key)

    def delete(self, key: bytes, value: bytes) -> None:
        pass

    def move(self, src: bytes, dest: bytes, value: bytes) -> None:
        self.saves += 1
        self.inner.save(dest, value)

    def __repr__(self) -> str:
        return f"KeepingDatabase({self.inner!r})"


def open_database(spec: str | None, default_dir: Path | None = None) -> ExampleDatabase | None:
    """The database ``spec`` names (``None`` -> ``default_dir``, or no database without one)."""
    if spec is None:
        return DirectoryBasedExampleDatabase(str(default_dir)) if default_dir is not None else None
    if spec == "none":
        return None
    if spec.startswith("redis://"):
        import redis
        from hypothesis.extra.redis import RedisExampleDatabase

        try:
            client = redis.Redis.from_url(spec, socket_timeout=5, socket_connect_timeout=5)
        except ValueError as exc:  # redis-py's word for a URL it cannot read
            raise FuzzUsageError(f"--db {spec}: {exc}") from None
        return _listening(RedisExampleDatabase)(client, key_prefix=b"dex3-fuzz:")
    return DirectoryBasedExampleDatabase(spec)


_LISTENING: dict[type, type] = {}


def _listening(base: type) -> type:
    """``RedisExampleDatabase`` whose change listeners are called. Hypothesis' own (6.173.3)
    subscribes to its change channel when a listener is added but never reads it, so HypoFuzz's
    dashboard and workers would never hear what other processes and hosts save (the dashboard
    showed no report at all over Redis); this one reads the channel in a daemon thread."""
    if base not in _LISTENING:
        class ListeningRedisExampleDatabase(base):  # type: ignore[misc, valid-type]
            _thread: Any = None

            def _start_listening(self) -> None:
                super()._start_listening()
                self._thread = self._pubsub.run_in_thread(sleep_time=0.5, daemon=True,
                                                          exception_handler=_listener_failed)

            def _stop_listening(self) -> None:
                if self._thread is not None:
                    self._thread.stop()
                    self._thread.join(timeout=2)
                    self._thread = None
                super()._stop_listening()

        _LISTENING[base] = ListeningRedisExampleDatabase
    return _LISTENING[base]


def _listener_failed(exc: BaseException, pubsub: Any, thread: Any) -> None:
    print(f"dex3 fuzz: the Redis change listener stopped ({type(exc).__name__}: {exc}); "
          "changes are read again when the process starts a test", file=sys.stderr)
    thread.stop()
