"""A self-contained HTML report: the conformance matrix (checks x verdicts), each failure, and for
every observation check (passed or failed) the picture of what was observed (SVG from
conformance.report.plots, inlined: the file works offline, opened from disk or as a CI artifact).

No external resources (styles, pictures and the small script are inline). The matrix is plain HTML, so it
reads without JavaScript; the script adds verdict filters and fills ``#shown-count``
("N of M checks shown"), which is how a headless browser test tells a rendered DOM from source.
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

from conformance.checks.verdict import Verdict
from conformance.report.json_report import to_json
from conformance.suite.results import EXIT_INCONCLUSIVE, SuiteReport

_CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;color:#222}
h1{font-size:1.4em} table{border-collapse:collapse;margin:1em 0}
th,td{border:1px solid #ccc;padding:3px 8px;text-align:left;vertical-align:top}
td.cell{text-align:center;width:5.5em} .hit{font-weight:bold} td:nth-child(-n+4){white-space:nowrap}
tfoot td{font-weight:bold}
.passed{background:#d9f2d9} .acceptable{background:#d5eef5} .skipped{background:#f7efcf} .inconclusive{background:#f2e2c4}
.failed,.protocol-error,.timeout,.crashed{background:#f6d3d3} .type-mismatch{background:#ecd5f2}
.banner{padding:.6em 1em;font-weight:bold;display:inline-block}
section.plot svg{max-width:100%;height:auto} section.plot{margin-bottom:1.5em}
pre{background:#f6f6f6;padding:.5em;white-space:pre-wrap;word-break:break-all;max-height:20em;overflow:auto}
.filters label{margin-right:1em}
"""

_JS = """
(function(){
  var rows = Array.prototype.slice.call(document.querySelectorAll('#matrix tbody tr'));
  var boxes = Array.prototype.slice.call(document.querySelectorAll('.filters input'));
  function apply(){
    var on = {}; boxes.forEach(function(b){ on[b.value] = b.checked; });
    var shown = 0;
    rows.forEach(function(r){ var v = on[r.dataset.verdict] !== false; r.hidden = !v; if (v) shown++; });
    document.getElementById('shown-count').textContent = shown + ' of ' + rows.length + ' checks shown';
  }
  boxes.forEach(function(b){ b.addEventListener('change', apply); });
  apply();
})();
"""


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _plots(report: SuiteReport, data: dict[str, Any]) -> list[str]:
    """One section per observation check whose plan was observed: its picture, the failing sample
    marked and linked to its failure entry."""
    from conformance.report.plots import plot

    out = []
    for r, result in zip(data["results"], report.results):
        spec = report.specs[r["id"]]
        obs = report.observations.get(spec.observation or "")
        if not spec.plot or obs is None:
            continue
        evidence = result.failure.got if result.failure and isinstance(result.failure.got, dict) else None
        svg = ""
        for hand, view in _views(obs):  # side both: one picture per hand, the failure on its own hand's
            mark = evidence if hand is None or (result.failure and result.failure.input.get("side") == hand) else None
            try:
                svg += (f"<h4>{_e(hand)} hand</h4>" if hand else "") + plot(spec.plot, view, r["id"], mark)
            except Exception as exc:  # noqa: BLE001 (a picture must never cost the report; say why it is missing)
                svg += f'<p class="plot-error">no picture: {_e(type(exc).__name__)}: {_e(exc)}</p>'
        link = f' <a href="#fail-{_e(r["id"])}">(failure)</a>' if r["failure"] else ""
        out.append(f'<section class="plot {_e(r["verdict"])}" id="plot-{_e(r["id"])}" data-plot="{_e(spec.plot)}">'
                   f'<h3>{_e(r["id"])}: {_e(r["verdict"])}{link}</h3><p>{_e(r["message"])}</p>{svg}</section>')
    return out


def _views(obs: Any) -> list[tuple[str | None, Any]]:
    """The observation to draw: itself, or each hand's view of a ``side=both`` one."""
    from conformance.checks.observation import BOTH, hand_view
    from conformance.hand.model import SIDES

    return [(hand, hand_view(obs, hand)) for hand in SIDES] if obs.plan.side == BOTH else [(None, obs)]


def render(report: SuiteReport) -> str:
    data = to_json(report)
    verdicts = [v.value for v in Verdict]
    head = "".join(f"<th>{_e(v)}</th>" for v in verdicts)
    rows = []
    for r in data["results"]:
        cells = "".join(
            f'<td class="cell {v if v == r["verdict"] else ""}">{"<span class=hit>X</span>" if v == r["verdict"] else ""}</td>'
            for v in verdicts)
        link = f'<a href="#fail-{_e(r["id"])}">{_e(r["id"])}</a>' if r["failure"] else _e(r["id"])
        rows.append(f'<tr data-verdict="{_e(r["verdict"])}" id="row-{_e(r["id"])}"><td>{link}</td>'
                    f'<td>{_e(r["area"])}</td><td>{_e(r["level"])}</td><td>{_e(r["clause"])}</td>'
                    f'<td>{_e(r["title"])}</td>{cells}</tr>')
    failures = []
    for r in data["results"]:
        f = r["failure"]
        if not f:
            continue
        parts = [f'<section class="failure {_e(r["verdict"])}" id="fail-{_e(r["id"])}">',
                 f'<h3>{_e(r["id"])}: {_e(r["verdict"])}</h3>',
                 f'<p>{_e(r["title"])} <em>({_e(r["level"])}, clause {_e(r["clause"])})</em></p>',
                 f'<p>{_e(r["message"])}</p><dl>']
        for label, key in (("case", "case"), ("op", "op"), ("diagnosis", "diagnosis")):
            if f.get(key):
                parts.append(f"<dt>{label}</dt><dd><code>{_e(f[key])}</code></dd>")
        parts.append("</dl>")
        for label, key in (("input", "input"), ("expected", "expected"), ("got", "got")):
            parts.append(f"<h4>{label}</h4><pre>{_e(json.dumps(f[key], indent=1, sort_keys=True))}</pre>")
        if report.specs[r["id"]].plot and report.observations.get(report.specs[r["id"]].observation or ""):
            parts.append(f'<p><a href="#plot-{_e(r["id"])}">the picture of this observation</a></p>')
        parts.append(f'<h4>replay</h4><pre class="replay">{_e(f["replay"])}</pre></section>')
        failures.append("".join(parts))
    foot = "".join(f'<td class="cell">{data["counts"][v]}</td>' for v in verdicts)
    counts = " ".join(f'<span class="{_e(k)}">{_e(k)}: {n}</span>' for k, n in data["counts"].items() if n)
    banner_cls = "passed" if data["conformant"] else "failed"
    banner = "CONFORMANT" if data["conformant"] else "NOT CONFORMANT"
    if data["exit_code"] == EXIT_INCONCLUSIVE:  # no MUST failure; a MUST timing the harness could not judge
        banner_cls, banner = "inconclusive", "INCONCLUSIVE (the harness was too busy to judge)"
    filters = "".join(f'<label><input type="checkbox" value="{_e(v)}" checked> {_e(v)}</label>' for v in verdicts)
    iut = data["iut"]
    plots = _plots(report, data)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>dex3-conformance: {_e(iut["spec"])}</title>
<style>{_CSS}</style></head><body>
<h1>dex3-conformance report</h1>
<p>IUT <code>{_e(iut["spec"])}</code> {_e(iut["name"])} {_e(iut["version"])};
profile <code>{_e(data["settings"]["profile_arg"])}</code>, side {_e(data["settings"]["side"])};
started {_e(data["started"])}, {data["duration_s"]:.2f} s.</p>
<p><span id="verdict-banner" class="banner {banner_cls}">{banner}</span> {counts}</p>
<h2>Conformance matrix</h2>
<div class="filters">{filters}</div>
<p id="shown-count"></p>
<table id="matrix"><thead><tr><th>check</th><th>area</th><th>level</th><th>clause</th><th>title</th>{head}</tr></thead>
<tbody>{"".join(rows)}</tbody>
<tfoot><tr><td colspan="5">{len(rows)} checks</td>{foot}</tr></tfoot></table>
<h2>Failures ({len(failures)})</h2>
{"".join(failures) or "<p>none</p>"}
<h2>Observations ({len(plots)})</h2>
{"".join(plots) or "<p>no observation check ran</p>"}
<script>{_JS}</script>
</body></html>
"""


def write(report: SuiteReport, path: str | Path) -> None:
    Path(path).write_text(render(report), "utf-8")
