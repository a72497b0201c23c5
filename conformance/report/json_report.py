"""The JSON report; its schema is docs/report-schema.json (``schema_version`` 1).

Callers may rely on: :func:`to_json` output is plain JSON (``json.dumps(..., allow_nan=False)``
accepts it), results are in catalogue order, and every key the schema marks required is present.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from conformance import __version__
from conformance.shim.values import f64_json
from conformance.suite.results import SuiteReport

SCHEMA_ID = "dex3-conformance-report"
SCHEMA_VERSION = 1


def _plain(value: Any) -> Any:
    """Strict JSON: NaN and infinities (an IUT may send them) become the shim's strings."""
    if isinstance(value, float):
        return f64_json(value)
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if value is None or isinstance(value, (str, int, bool)):
        return value
    return str(value)


def to_json(report: SuiteReport) -> dict[str, Any]:
    s = report.settings
    ctx_profile = s.context().profile.describe()
    results = []
    for r in report.results:
        spec = report.specs[r.check_id]
        results.append({
            "id": r.check_id, "title": spec.title, "area": spec.area, "role": spec.role, "clause": spec.clause,
            "level": spec.level, "kind": spec.kind, "verdict": r.verdict.value, "message": r.message,
            "cases": r.cases, "failed_cases": r.failed_cases, "duration_s": round(r.duration_s, 6),
            "variant": r.variant, "measurements": _plain(r.measurements),
            "failure": _plain(r.failure.to_json()) if r.failure else None,
            "details": _plain(r.details) if r.details is not None else None,
            **({"missing": r.missing} if r.missing else {}),
        })
    return {
        "schema": SCHEMA_ID, "schema_version": SCHEMA_VERSION,
        "tool": {"name": "dex3-conformance", "version": __version__},
        "started": report.started, "duration_s": round(report.duration_s, 6),
        "iut": {"spec": s.iut, "options": _plain(s.iut_options), "name": report.iut_name,
                "version": report.iut_version, "ops": report.iut_ops,
                **({"output": report.iut_output} if report.iut_output is not None else {})},
        "settings": {"profile": ctx_profile, "profile_arg": s.profile, "side": s.side, "accepts": list(s.accepts),
                     "roles": list(s.roles), "max_examples": s.max_examples, "seed": s.seed, "case": s.case,
                     "vectors": s.vectors},
        "conformant": report.conformant, "exit_code": report.exit_code(),
        "counts": report.counts(),
        "results": results,
    }


def write(report: SuiteReport, path: str | Path) -> None:
    Path(path).write_text(json.dumps(to_json(report), indent=2, allow_nan=False) + "\n", "utf-8")
