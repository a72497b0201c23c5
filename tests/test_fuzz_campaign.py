"""Campaigns: budgets, deterministic CI mode, saved findings replayed by id, a database that resumes."""

import sys
from pathlib import Path

import pytest

from conformance.cli import main
from conformance.fuzz.campaign import Campaign, CampaignConfig
from conformance.fuzz.findings import FindingStore

ROOT = Path(__file__).resolve().parents[1]
CRC16 = "python:fixtures.mutants.fuzz_crc16_gate:Handler"
EMPTY_CRASH = "python:fixtures.mutants.fuzz_empty_frame_crash:Handler"
REF = "python:conformance.shim.reference:ReferenceHandler"


@pytest.fixture(autouse=True)
def _repo_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))  # python:fixtures.mutants... imports from the repo


def campaign(tmp_path, iut, **kw):
    kw.setdefault("cases", 6000)
    return Campaign(CampaignConfig(iut=iut, findings=str(tmp_path / "f"), progress=False, **kw)).run()


def test_reference_has_no_findings_and_the_case_budget_is_kept(tmp_path):
    r = campaign(tmp_path, REF)
    assert r.findings == [] and 6000 <= r.cases < 6000 + 64 * 20


def test_ci_mode_is_deterministic(tmp_path):
    a = campaign(tmp_path / "a", CRC16, seed=5)
    b = campaign(tmp_path / "b", CRC16, seed=5)
    assert [f.id for f in a.findings] == [f.id for f in b.findings] != []
    assert a.cases == b.cases


def test_cli_prints_a_replay_command_that_reproduces(tmp_path, capsys):
    fdir = tmp_path / "findings"
    assert main(["fuzz", "--iut", CRC16, "--cases", "6000", "--findings", str(fdir)]) == 1
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if "replay:" in ln)
    cmd = line.split("replay:", 1)[1].split()
    assert cmd[:2] == ["dex3-conformance", "fuzz"]
    finding = FindingStore(fdir).all()[0]
    assert finding.cls == "actuation-on-invalid" and "crc:stale" in finding.signature
    assert main(cmd[1:]) == 1  # reproduces over the same transport
    assert main(cmd[1:-2] + ["replay", finding.id[:6], "--iut-override", REF]) == 0


def test_a_nightly_database_lets_the_next_campaign_resume(tmp_path):
    db = tmp_path / "db"
    first = campaign(tmp_path / "1", EMPTY_CRASH, mode="nightly", database=str(db))
    assert first.findings
    # replay only (no generation): whatever it finds came out of the database
    again = campaign(tmp_path / "2", EMPTY_CRASH, mode="nightly", database=str(db), replay_database_only=True)
    assert {f.signature for f in again.findings} >= {f.signature for f in first.findings}
    empty = campaign(tmp_path / "3", EMPTY_CRASH, mode="nightly", database=str(tmp_path / "empty"),
                     replay_database_only=True)
    assert empty.findings == []


def test_time_budget(tmp_path):
    """A 1 s budget and no case limit: the campaign runs until the budget and then stops.

    The lower bound is the campaign's own clock (it never stops before the budget); the upper one
    only says it stops. Measured (bench/timing_windows.py fuzz-budget, 40 runs, 2 busy-loop
    processes on 2 cores, the machine shared by 8 engineers, so pessimistic): the whole call took
    1.00..5.95 s (median 1.22, p95 5.28), spread 4.95 s; the former < 4 s bound lay inside it, so
    it is now the worst plus 3x the spread (25 s). The case count is only required to show that
    cases ran (> 100, formerly > 1000): throughput is bench/fuzz.py's to report, not a test's."""
    import time

    t0 = time.monotonic()
    r = campaign(tmp_path, REF, cases=None, budget_s=1.0)
    assert r.seconds >= 1.0 and time.monotonic() - t0 < 25 and r.cases > 100
    assert sys.modules.get("conformance.fuzz.profiles") is not None
