"""What every adapter of this package shares: context-manager use and a sequential call_many."""

from __future__ import annotations

from typing import Any, Self

from conformance.iut import IutBroken, IutError, Reply


class AdapterBase:
    """Mixin: ``with open_iut(...) as iut:`` closes the adapter; ``call_many`` falls back to calls.

    Subclasses provide ``call`` and ``close``; ``close`` must be idempotent."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()  # type: ignore[attr-defined]

    def call_many(self, requests: list[tuple[str, dict[str, Any]]]) -> list[Reply]:
        """One Reply per request, in order; a failure is recorded and the run goes on."""
        out: list[Reply] = []
        for op, args in requests:
            try:
                out.append(Reply(result=self.call(op, args)))  # type: ignore[attr-defined]
            except (IutError, *IutBroken) as exc:
                out.append(Reply(error=exc))
        return out
