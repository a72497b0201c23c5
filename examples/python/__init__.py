"""Example implementations under test (see examples/README.md)."""
