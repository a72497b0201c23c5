"""The ``capture`` verbs for serial dumps, as functions the CLI calls with its parsed options:
``capture validate --serial FILE`` and ``capture export-pcapng``. They print and return the exit
code (0 no problems, 1 problems, 2 the file cannot be read)."""

from __future__ import annotations

import json
import sys

EXIT_OK, EXIT_PROBLEMS, EXIT_USAGE = 0, 1, 2


def validate_serial(path: str, *, as_json: bool = False, max_problems: int = 50, fmt: str = "auto",
                    engine: str = "batch") -> int:
    from conformance.capture.serial_dump import SerialDumpError, validate_serial_file

    try:
        report = validate_serial_file(path, fmt, engine, max_listed=max(max_problems, 1))
    except SerialDumpError as exc:
        print(f"capture: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if as_json:
        print(json.dumps({"file": path, **report.to_json()}, indent=2))
    else:
        print(f"capture {path}:")
        print("\n".join(report.lines(max_problems)))
    return EXIT_OK if report.ok else EXIT_PROBLEMS
