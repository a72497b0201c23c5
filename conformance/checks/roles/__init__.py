"""Controller-, hand- and bridge-role checks over recorded observations (pure functions)."""

from conformance.checks.roles import controller, hand, types, wire  # noqa: F401
