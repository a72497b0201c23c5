"""Capture files, offline: the record format and the checks ``capture validate`` runs. No I/O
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
