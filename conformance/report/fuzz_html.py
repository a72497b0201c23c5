"""The HTML summary of a fuzz campaign (``dex3-conformance fuzz --report-html PATH``).

One self-contained file (inline style and SVG, works offline): what was fuzzed and how, the
throughput (cases per second) and the distinct behaviours and findings over time, drawn from the
campaign's progress timeline, and every finding with its class, signature, detail and the
one-line command that replays it.
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

from conformance.report.plots import pyplot, svg_text

_CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse;margin:1em 0} th,td{border:1px solid #ccc;padding:3px 8px;text-align:left;vertical-align:top}
pre{background:#f6f6f6;padding:.4em;white-space:pre-wrap;word-break:break-all;margin:0}
.none{background:#d9f2d9;padding:.5em 1em;display:inline-block} .some{background:#f6d3d3;padding:.5em 1em;display:inline-block}
svg{max-width:100%;height:auto} pre.replay{min-width:28em}
"""


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def timeline_svg(timeline: list[tuple[float, int, int, int]]) -> str:
    """Cases per second (between successive ticks) and distinct behaviours and findings over time."""
    fig, (ax_rate, ax_beh) = pyplot().subplots(2, 1, sharex=True, figsize=(8.5, 4.6))
    ts = [t for t, *_ in timeline]
    if len(timeline) >= 2:
        rate_t, rate_v = [], []
        for (t0, c0, _, _), (t1, c1, _, _) in zip(timeline, timeline[1:]):
            if t1 > t0:
                rate_t.append(t1)
                rate_v.append((c1 - c0) / (t1 - t0))
        for a in ax_rate.step(rate_t, rate_v, where="pre", color="#36c", lw=1.2):
            a.set_gid("cases-per-s")
    for a in ax_beh.step(ts, [b for *_, b in timeline], where="post", color="#d60", lw=1.2, label="distinct behaviours"):
        a.set_gid("behaviours")
    for a in ax_beh.step(ts, [f for _, _, f, _ in timeline], where="post", color="#c00", lw=1.2, label="findings"):
        a.set_gid("findings")
    ax_rate.set_ylabel("cases/s", fontsize=8)
    ax_beh.set_ylabel("count", fontsize=8)
    ax_beh.set_xlabel("time since the campaign started [s]", fontsize=8)
    ax_beh.legend(fontsize=7, loc="upper left")
    ax_rate.set_title("throughput, behaviours and findings over time", fontsize=9)
    return svg_text(fig)


def render(meta: dict[str, Any], timeline: list[tuple[float, int, int, int]], findings: list[Any],
           replay: dict[str, str]) -> str:
    """``meta``: what the campaign was (iut, target, engine, mode, seed, budget, cases, seconds);
    ``findings``: Finding objects; ``replay``: finding id -> its replay command."""
    rows = "".join(
        f'<tr id="finding-{_e(f.id)}"><td><code>{_e(f.id)}</code></td><td>{_e(f.cls)}</td><td>{_e(f.signature)}</td>'
        f"<td>{_e(f.detail)}</td><td><pre class=replay>{_e(replay.get(f.id, ''))}</pre></td></tr>" for f in findings)
    facts = "".join(f"<tr><th>{_e(k)}</th><td><code>{_e(v)}</code></td></tr>" for k, v in meta.items())
    banner = (f'<p class="some">{len(findings)} finding{"" if len(findings) == 1 else "s"}</p>' if findings
              else '<p class="none">no finding</p>')
    table = (f"<table id=findings><thead><tr><th>id</th><th>class</th><th>signature</th><th>detail</th>"
             f"<th>replay</th></tr></thead><tbody>{rows}</tbody></table>") if findings else ""
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>dex3-conformance fuzz: {_e(meta.get("iut", ""))}</title>
<style>{_CSS}</style></head><body>
<h1>dex3-conformance fuzz campaign</h1>
{banner}
<table id=campaign>{facts}</table>
<h2>Over time</h2>
<section id="timeline">{timeline_svg(timeline)}</section>
<h2>Findings ({len(findings)})</h2>
{table or "<p>none</p>"}
</body></html>
"""


def write(path: str | Path, meta: dict[str, Any], timeline: list[tuple[float, int, int, int]], findings: list[Any],
          replay: dict[str, str]) -> None:
    Path(path).write_text(render(meta, timeline, findings, replay), "utf-8")
