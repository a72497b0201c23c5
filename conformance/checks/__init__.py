"""The conformance check catalogue and every check, pure functions of data (docs/checks.md)."""
