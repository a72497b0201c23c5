"""One module per catalogue kind (``checks.toml``'s ``kind``): how the suite runs a check of it.

- ``cases`` (:mod:`.cases`): the check's enumerated cases, pipelined to the IUT, each judged
  against the reference (and the declared variants);
- ``property`` (:mod:`.property`): Hypothesis draws the inputs, failures are shrunk;
- ``vectors`` (:mod:`.vectors`): every test of one golden vector file, judged by the vectors
  package's own judges (:func:`conformance.vectors.cases.judge_vectors`);
- ``observation`` (:mod:`.observation`): an observation plan run once over DDS, its checks judging
  the recording.

Each module has one class, built once per run from the run's :class:`Job`, whose
``result(spec)`` gives the check's :class:`~conformance.checks.verdict.CheckResult`;
``conformance.suite.runner`` dispatches on the kind.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from conformance.checks.base import CheckContext
from conformance.suite.oracle import Oracle
from conformance.suite.results import RunSettings


@dataclass(frozen=True)
class Job:
    """What every check of one run shares: the open adapter, the ops its hello listed, the
    check context, the oracle and the settings."""

    iut: Any
    ops: frozenset[str]
    ctx: CheckContext
    oracle: Oracle
    settings: RunSettings
