"""Capture files, offline: the record format, the checks ``capture validate`` runs and the replay
of a capture against an IUT through its adapter (``capture replay``, :mod:`.replay`). No I/O
beyond reading the file given (docs/capture.md); recording lives in ``conformance.adapters.capture``."""

from conformance.capture.format import (
           CaptureFormatError,
           Record,
           parse_capture,
           read_capture,
)
from conformance.capture.validate import CaptureReport, Problem, validate_capture

__all__ = [
           "CaptureFormatError",
           "CaptureReport",
           "Problem",
           "Record",
           "parse_capture",
           "read_capture",
           "validate_capture",
]
