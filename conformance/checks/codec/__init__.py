"""Codec-role and bridge-role checks over the shim ops (one module per protocol area)."""

from conformance.checks.codec import bridge, cdr, crc, frame, mode, scale  # noqa: F401
