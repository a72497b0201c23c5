"""Adapters: everything that does I/O to reach an implementation under test (IUT)."""
