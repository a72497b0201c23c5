"""Example databases for campaigns: a directory, Redis (shared across machines), or none.

``open_database("none" | PATH | "redis://HOST:PORT[/DB]")``. Campaigns wrap the database in
:class:`KeepingDatabase`: a campaign deliberately stops raising a bug it has already reported (so
generation moves on to new ones), and Hypothesis would take that for "fixed" and delete the
stored example; the wrapper keeps it, so the next campaign (or another worker) replays it.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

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
        return RedisExampleDatabase(client, key_prefix=b"dex3-fuzz:")
    return DirectoryBasedExampleDatabase(spec)
