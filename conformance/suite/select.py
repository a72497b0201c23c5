"""Which checks a run selects, given the IUT's adapter and the user's selection.

With no ``--role`` and no ``--check``, a run selects what the adapter can reach: the shim-op
checks (codec and bridge roles) when it answers shim requests (``hello``/``call_many``), and the
observation checks of every role in its ``roles`` attribute (DDS adapters). An explicit role or
check id selects regardless; what the adapter cannot reach is then reported as skipped.
"""

from __future__ import annotations

from typing import Any

from conformance.checks.catalogue import CheckSpec, select
from conformance.errors import UserError
from conformance.iut import AnswersShimOps, ObservableOverDds


class SelectionError(UserError):
    """The selection is empty (a usage error)."""


def adapter_roles(iut: object) -> frozenset[str]:
    return frozenset(getattr(iut, "roles", None) or ())


def reachable(spec: CheckSpec, iut: AnswersShimOps | ObservableOverDds) -> bool:
    if spec.kind == "observation":
        plan_role = (spec.observation or "").split("-")[0]
        return isinstance(iut, ObservableOverDds) and plan_role in adapter_roles(iut)
    return isinstance(iut, AnswersShimOps)


def choose_checks(iut: AnswersShimOps | ObservableOverDds, settings: Any, ids: list[str], keyword: str | None) -> list[CheckSpec]:
    specs = select(ids=ids, keyword=keyword, roles=settings.roles)
    if not ids and not settings.roles:
        specs = [s for s in specs if reachable(s, iut)]
    if not specs:
        raise SelectionError("no check selected (see `dex3-conformance checks`)")
    return specs
