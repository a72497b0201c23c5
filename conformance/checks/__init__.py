"""The conformance check catalogue (see docs/checks.md once the suite lands)."""
