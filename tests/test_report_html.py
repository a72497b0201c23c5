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
from conformance.suite.runner import RunSettings, run_suite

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
