"""JUnit XML: one <testcase> per check (classname ``dex3.AREA``, name the check id), failing
verdicts as <failure type=VERDICT>, skipped as <skipped>, inconclusive (the harness too busy to
judge a timing: no failure, no pass) as <skipped message="inconclusive: ...">, a MUST check skipped for want of the
harness's own data (an incomplete installation) as <error type="missing">, clause and level as
properties."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

from conformance.suite.results import SuiteReport


def to_xml(report: SuiteReport) -> str:
    counts = report.counts()
    failures = sum(counts[v] for v in ("failed", "type-mismatch", "protocol-error", "timeout", "crashed"))
    missing = {r.check_id for r in report.installation_problems}
    suite = ET.Element("testsuite", name="dex3-conformance", tests=str(len(report.results)),
                       failures=str(failures), errors=str(len(missing)),
                       skipped=str(counts["skipped"] + counts["inconclusive"] - len(missing)),
                       time=f"{report.duration_s:.3f}", timestamp=report.started)
    props = ET.SubElement(suite, "properties")
    for k, v in (("iut", report.settings.iut), ("profile", report.settings.profile),
                 ("side", report.settings.side), ("iut_name", report.iut_name)):
        ET.SubElement(props, "property", name=k, value=str(v))
    for r in report.results:
        spec = report.specs[r.check_id]
        case = ET.SubElement(suite, "testcase", classname=f"dex3.{spec.area}", name=r.check_id,
                             time=f"{r.duration_s:.3f}")
        cp = ET.SubElement(case, "properties")
        for k, v in (("title", spec.title), ("clause", spec.clause), ("level", spec.level),
                     ("verdict", r.verdict.value)):
            ET.SubElement(cp, "property", name=k, value=v)
        if r.failing:
            el = ET.SubElement(case, "failure", type=r.verdict.value, message=r.message[:500])
            body = [r.message]
            if r.failure:
                f = r.failure
                body += [f"case: {f.case}", f"input: {json.dumps(f.input, default=str)}",
                         f"expected: {json.dumps(f.expected, default=str)}", f"got: {json.dumps(f.got, default=str)}"]
                if f.diagnosis:
                    body.append(f"diagnosis: {f.diagnosis}")
                body.append(f"replay: {f.replay}")
            el.text = "\n".join(body)
        elif r.check_id in missing:
            ET.SubElement(case, "error", type="missing", message=r.message[:500]).text = r.missing
        elif r.verdict.value == "inconclusive":
            ET.SubElement(case, "skipped", message=f"inconclusive: {r.message}"[:500]).text = json.dumps(
                r.measurements, default=str)
        elif r.verdict.value == "skipped":
            ET.SubElement(case, "skipped", message=r.message)
        elif r.verdict.value == "acceptable":
            ET.SubElement(case, "system-out").text = f"acceptable: {r.message}"
    ET.indent(suite)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(suite, encoding="unicode") + "\n"


def write(report: SuiteReport, path: str | Path) -> None:
    Path(path).write_text(to_xml(report), "utf-8")
