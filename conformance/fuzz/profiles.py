"""Hypothesis settings profiles for fuzz campaigns: ``ci`` and ``nightly``.

- ``ci``: derandomised (the same examples every run, given the same ``--seed``), no example
  database unless one is named, quiet; for gating a pull request on a fixed budget.
- ``nightly``: random exploration, the persistent example database, every phase; for long runs
  that resume where the last one stopped.

Neither runs Hypothesis' ``explain`` phase: it re-runs a whole batch per choice to say which
parts of the input matter, seconds per finding, and our findings carry the exact case anyway.
Note that a forced seed (``--seed``, and ``ci`` always) makes Hypothesis ignore the example
database: deterministic campaigns are reproduced by their seed, exploratory ones by the database.
Both have no deadline (an IUT over a pipe is slow by nature; hangs are our own oracle) and
suppress the health checks that judge a *test*, not an IUT. Registered at import; a campaign
derives its per-run settings from one of them (``settings(get_profile(name), ...)``).
"""

from __future__ import annotations

from hypothesis import HealthCheck, Phase, Verbosity, settings

_QUIET_CHECKS = [HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large,
                 HealthCheck.large_base_example]

# Hypothesis' own defaults as the parent, not the profile the process happens to have loaded (a
# user's conftest, CI=true's "ci", the project's tests' derandomised "dex3-tests"): a campaign's
# randomness and database are these profiles' and the campaign's own, wherever it runs.
_PARENT = settings.get_profile("default")
settings.register_profile("ci", parent=_PARENT, derandomize=True, database=None, deadline=None, verbosity=Verbosity.quiet,
                          suppress_health_check=_QUIET_CHECKS, print_blob=False, report_multiple_bugs=False,
                          phases=(Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink))
settings.register_profile("nightly", parent=_PARENT, derandomize=False, deadline=None, verbosity=Verbosity.quiet,
                          suppress_health_check=_QUIET_CHECKS, print_blob=False, report_multiple_bugs=False,
                          phases=(Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink))

MODES = ("ci", "nightly")


def profile(mode: str) -> settings:
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, not {mode!r}")
    return settings.get_profile(mode)
