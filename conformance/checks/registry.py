"""Catalogue id -> check implementation: the one place that loads every implementation.

The implementations (``conformance.checks.codec``, ``conformance.checks.roles``) register
themselves with :func:`~conformance.checks.base.codec_check` and
:func:`~conformance.checks.base.observation_check` when imported; the look-ups here import them
first, so ``base`` (what a check is) never imports the checks built on it.
"""

from __future__ import annotations

from conformance.checks.base import _CODEC, _OBSERVATION, CodecCheck, ObservationJudge
from conformance.checks.catalogue import CATALOGUE


def _load_all() -> None:
    # Importing the modules runs their decorators.
    from conformance.checks import codec as _codec  # noqa: F401
    from conformance.checks import roles as _roles  # noqa: F401


def codec_impl(check_id: str) -> CodecCheck:
    _load_all()
    return _CODEC[check_id]


def observation_impl(check_id: str) -> ObservationJudge:
    _load_all()
    return _OBSERVATION[check_id]


def registered_ids() -> set[str]:
    """Ids with an implementation; vector checks share one (the vectors package's judges)."""
    _load_all()
    return set(_CODEC) | set(_OBSERVATION) | {c.id for c in CATALOGUE if c.kind == "vectors"}
