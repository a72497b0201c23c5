"""The HTML report as a browser shows it: loaded in headless Chromium (Debian's `chromium`,
installed by `bootstrap.sh test`), the rendered DOM must hold the matrix and the failures.

The `#shown-count` line is written by the report's inline script, so finding it filled in proves
the test reads the rendered DOM, not the file's source."""

from __future__ import annotations

import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from conformance.adapters.inprocess import InProcessIut
from conformance.checks.catalogue import select
from conformance.report.html import render
from conformance.suite.results import RunSettings
from conformance.suite.runner import run_suite

ROOT = Path(__file__).resolve().parents[1]
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run"]


def chromium() -> str:
    exe = shutil.which("chromium")
    assert exe, "Debian's chromium is required for this test (bootstrap.sh test installs it)"
    return exe


class Dom(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.rows: list[dict[str, str]] = []
        self.ids: set[str] = set()
        self.text: dict[str, str] = {}
        self._in: str | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if a.get("id"):
            self.ids.add(a["id"] or "")
            self._in = a["id"]
        if tag == "tr" and "data-verdict" in a:
            self.rows.append({"id": a.get("id") or "", "verdict": a["data-verdict"] or "",
                              "hidden": "hidden" in a})

    def handle_data(self, data: str) -> None:
        if self._in:
            self.text[self._in] = self.text.get(self._in, "") + data

    def handle_endtag(self, tag: str) -> None:
        self._in = None


@pytest.fixture(scope="module")
def report_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import sys
    sys.path.insert(0, str(ROOT))
    from fixtures.mutants.codec_zlib_crc import Handler

    specs = select(keyword="CRC or MODE or FRAME")
    rep = run_suite(InProcessIut(Handler), specs, RunSettings(iut="python:fixtures.mutants.codec_zlib_crc:Handler",
                                                             max_examples=5))
    path = tmp_path_factory.mktemp("html") / "report.html"
    path.write_text(render(rep), "utf-8")
    return path


def _browser(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    profile = tmp_path / "chromium-profile"
    return subprocess.run([chromium(), *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True,
                          text=True, timeout=60, check=False)


def test_rendered_dom_shows_the_matrix_and_the_failures(report_file: Path, tmp_path: Path) -> None:
    done = _browser(tmp_path, "--dump-dom", report_file.as_uri())
    assert done.returncode == 0, done.stderr[-2000:]
    dom = Dom()
    dom.feed(done.stdout)
    n = len(select(keyword="CRC or MODE or FRAME"))
    assert len(dom.rows) == n
    assert dom.text.get("shown-count") == f"{n} of {n} checks shown"  # written by the script
    verdicts = {r["id"]: r["verdict"] for r in dom.rows}
    assert verdicts["row-CRC-001"] == "failed" and verdicts["row-MODE-002"] == "passed"
    assert "fail-CRC-001" in dom.ids and "fail-MODE-002" not in dom.ids
    assert dom.text.get("verdict-banner") == "NOT CONFORMANT"
    assert re.search(r"zlib", done.stdout) and "--check CRC-001 --case" in done.stdout


def test_screenshot_renders(report_file: Path, tmp_path: Path) -> None:
    shot = tmp_path / "report.png"
    done = _browser(tmp_path, f"--screenshot={shot}", "--window-size=1280,900", report_file.as_uri())
    assert done.returncode == 0, done.stderr[-2000:]
    data = shot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


class PlotDom(HTMLParser):
    """Per ``section.plot``: the ids inside it, and the link inside each ``fail-marker`` group."""

    def __init__(self) -> None:
        super().__init__()
        self.sections: dict[str, dict[str, list[str | None] | str | None]] = {}
        self._section: str | None = None
        self._stack: list[str] = []  # open tags inside the section
        self._marker_at: int | None = None  # stack depth of an open fail-marker group

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if self._section is None:
            if tag == "section" and (a.get("class") or "").startswith("plot"):
                self._section, self._stack = a.get("id") or "", []
                self.sections[self._section] = {"ids": [], "marker_links": [], "plot": a.get("data-plot")}
            return
        sec = self.sections[self._section]
        self._stack.append(tag)
        if a.get("id"):
            sec["ids"].append(a["id"])  # type: ignore[union-attr]
            if a["id"] == "fail-marker":
                self._marker_at = len(self._stack)
        if tag == "a" and self._marker_at is not None:
            sec["marker_links"].append(a.get("xlink:href") or a.get("href"))  # type: ignore[union-attr]

    def handle_startendtag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.handle_starttag(tag, attrs)
        if self._section is not None and self._stack and tag != "section":
            self.handle_endtag(tag)

    def handle_endtag(self, tag: str) -> None:
        if self._section is None:
            return
        if not self._stack:
            if tag == "section":
                self._section = None
            return
        while self._stack and self._stack.pop() != tag:
            pass
        if self._marker_at is not None and len(self._stack) < self._marker_at:
            self._marker_at = None


@pytest.fixture(scope="module")
def hand_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A hand whose joints never move (tests/shims/frozen_hand.py), judged over DDS, HTML report."""
    import shlex
    import sys

    from conformance.adapters.dds_domain import free_domain
    from conformance.cli import main

    out = tmp_path_factory.mktemp("hand-html") / "report.html"
    launch = f"{shlex.quote(sys.executable)} {shlex.quote(str(ROOT / 'tests' / 'shims' / 'frozen_hand.py'))} " \
             "--domain {domain} --side both"
    code = main(["run", "--iut", f"dds:role=hand,side=left,domain={free_domain()},launch={launch}", "--no-progress",
                 "--report-html", str(out)])
    assert code == 1
    return out


def test_a_failing_state_002_is_drawn_one_curve_per_joint_with_the_failing_sample_linked(hand_report: Path,
                                                                                         tmp_path: Path) -> None:
    from conformance.hand.model import HAND

    done = _browser(tmp_path, "--dump-dom", hand_report.as_uri())
    assert done.returncode == 0, done.stderr[-2000:]
    dom, plots = Dom(), PlotDom()
    dom.feed(done.stdout)
    plots.feed(done.stdout)
    assert dom.text.get("shown-count", "").endswith("checks shown")  # the rendered DOM, not the source
    sec = plots.sections["plot-STATE-002"]
    assert sec["plot"] == "joints"
    ids = sec["ids"]
    assert isinstance(ids, list)
    assert sorted(i for i in ids if i.startswith("q-joint-")) == [f"q-joint-{i}" for i in range(HAND.motors)]
    assert sorted(i for i in ids if i.startswith("target-joint-")) == [f"target-joint-{i}" for i in range(HAND.motors)]
    assert sum(1 for i in ids if i.startswith("limits-joint-")) == HAND.motors
    assert sec["marker_links"] == ["#fail-STATE-002"]  # the failing sample, linked to its failure entry
    assert "fail-STATE-002" in dom.ids
    # passing observation checks are drawn too (the rate, with its jitter histogram)
    rate = plots.sections["plot-STATE-006"]
    assert rate["plot"] == "rate" and "rate-instant" in rate["ids"] and "jitter-bar" in rate["ids"]  # type: ignore[operator]
    assert rate["marker_links"] == []


@pytest.mark.parametrize("role", ["controller", "bridge"])
def test_every_observation_check_of_the_controller_and_bridge_roles_gets_its_picture(tmp_path: Path, role: str) -> None:
    import shlex
    import sys

    from conformance.adapters.dds_domain import free_domain
    from conformance.checks.catalogue import select
    from conformance.cli import main

    out = tmp_path / "r.html"
    if role == "bridge":
        iut = "sim:bridge"
    else:
        launch = f"{shlex.quote(sys.executable)} -m fixtures.mutants.driver_correct --domain {{domain}} --side {{side}}"
        iut = f"dds:role=controller,side=left,domain={free_domain()},launch={launch}"
    opts = ["--iut-opt", f"cwd={ROOT}"] if role == "controller" else []
    assert main(["run", "--iut", iut, *opts, "--role", role, "--no-progress", "--report-html", str(out)]) == 0
    plots = PlotDom()
    plots.feed(out.read_text("utf-8"))
    want = {f"plot-{s.id}": s.plot for s in select(roles=(role,)) if s.plot}
    assert want and {k: v["plot"] for k, v in plots.sections.items()} == want
    assert "plot-error" not in out.read_text("utf-8")


def test_a_fuzz_campaign_writes_its_html_summary(tmp_path: Path) -> None:
    """fuzz --report-html: cases/s, behaviours and findings over time, and every finding with its
    replay command, in the rendered DOM (the zlib-CRC mutant gives findings in a few seconds)."""
    import json
    import os
    import sys

    out = tmp_path / "fuzz.html"
    proc = subprocess.run([sys.executable, "-m", "conformance", "fuzz", "--iut",
                           "python:fixtures.mutants.codec_zlib_crc:Handler", "--budget", "3s", "--seed", "1",
                           "--findings", str(tmp_path / "f"), "--json", "--report-html", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 1, proc.stderr[-2000:]
    found = json.loads(proc.stdout.strip().splitlines()[-1])["findings"]
    assert found
    done = _browser(tmp_path, "--dump-dom", out.as_uri())
    assert done.returncode == 0, done.stderr[-2000:]
    dom = Dom()
    dom.feed(done.stdout)
    assert {"timeline", "findings", "campaign"} <= dom.ids
    for gid in ("cases-per-s", "behaviours", "findings"):
        assert f'id="{gid}"' in done.stdout
    for f in found:
        assert f"finding-{f['id']}" in dom.ids and f["replay"] in html_unescape(done.stdout)


def html_unescape(text: str) -> str:
    import html

    return html.unescape(text)
