"""The suite runner: drives the catalogue's checks against an IUT through an adapter.

Checks are pure (``conformance.checks``); this package does the calling, the batching, the
Hypothesis runs and the bookkeeping, and hands :class:`~conformance.suite.results.SuiteReport`
to the reports (``conformance.report``).
"""
