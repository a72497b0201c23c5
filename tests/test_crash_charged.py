"""A crash or hang is charged to the request that caused it, whatever the shim's flushing (issue 17.1).

The shim is tests/shims/codec_shim.py, written from docs/iut-protocol.md: with ``--flush drain``
it holds its replies until its input is drained (allowed by section 3, what the C shim does),
so when it dies every reply since the last flush is lost with it; ``--flush reply`` writes each
reply at once.
"""

from __future__ import annotations

import json
import shlex
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from conformance.adapters.spec import open_iut
from conformance.cli import main
from conformance.iut import IutCrashed, IutTimeout

SHIM = Path(__file__).parent / "shims" / "codec_shim.py"
FLUSHES = ["drain", "reply"]


def shim(*args: str) -> str:
    return "process:" + shlex.join([sys.executable, str(SHIM), *args])


CULPRIT = {"motor_id": 5, "status": 1, "timeout": 0}
CRASH_ONE = ["--crash", "mode.pack:" + json.dumps({"motor_id": 5, "status": 1, "timeout": 0})]


def mode_requests() -> list[tuple[str, dict]]:
    return [("mode.pack", {"motor_id": m, "status": s, "timeout": t})
            for t in (0, 1) for s in range(8) for m in range(16)]


@pytest.mark.parametrize("flush", FLUSHES)
def test_the_crashing_request_is_charged_and_every_other_gets_its_answer(flush: str) -> None:
    reqs = mode_requests()
    with open_iut(shim("--flush", flush, *CRASH_ONE)) as iut:
        replies = iut.call_many(reqs)
        bad = [i for i, r in enumerate(replies) if not r.ok]
        assert [reqs[i][1] for i in bad] == [CULPRIT]
        err = replies[bad[0]].error
        assert isinstance(err, IutCrashed) and err.last_request["args"] == CULPRIT
        assert "crashing on purpose" in str(err)  # the shim's stderr tail
        for (_, a), r in zip(reqs, replies):
            if r.ok:
                assert r.result == {"mode": a["motor_id"] | a["status"] << 4 | a["timeout"] << 7}
        assert iut.restarts <= 2  # the crash, and at most one more while isolating it


@pytest.mark.parametrize("flush", FLUSHES)
def test_the_hanging_request_is_charged(flush: str) -> None:
    reqs = mode_requests()[:40]
    culprit = {"motor_id": 3, "status": 0, "timeout": 0}
    with open_iut(shim("--flush", flush, "--hang", "mode.pack:" + json.dumps(culprit)), timeout=0.3) as iut:
        replies = iut.call_many(reqs)
        bad = [i for i, r in enumerate(replies) if not r.ok]
        assert [reqs[i][1] for i in bad] == [culprit]
        assert isinstance(replies[bad[0]].error, IutTimeout)


def run(tmp_path: Path, *args: str) -> tuple[int, dict]:
    out = tmp_path / "r.json"
    code = main(["run", *args, "--no-progress", "--color", "never", "--max-examples", "10",
                 "--report-json", str(out), "--report-junit", str(tmp_path / "j.xml"),
                 "--report-html", str(tmp_path / "r.html")])
    return code, json.loads(out.read_text())


@pytest.mark.parametrize("flush", FLUSHES)
def test_suite_charges_the_crash_to_its_case_and_goes_on(tmp_path: Path, flush: str,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    code, report = run(tmp_path, "--iut", shim("--flush", flush, *CRASH_ONE), "-k", "MODE or CRC or FRAME")
    r = {x["id"]: x for x in report["results"]}
    assert code == 1
    assert r["MODE-002"]["verdict"] == "crashed"
    failure = r["MODE-002"]["failure"]
    assert failure["case"] == "id5-status1-timeout0" and failure["last_request"]["args"] == CULPRIT
    assert "crashing on purpose" in failure["got"]["message"]
    crashed = [x for x in r.values() if x["verdict"] == "crashed"]
    for x in crashed:  # every check that sends the culprit: charged to it alone, the others answered
        assert x["failed_cases"] == 1 and x["failure"]["last_request"]["args"] == CULPRIT, x["id"]
    assert {x["verdict"] for x in r.values() if x not in crashed} <= {"passed", "acceptable"}
    assert {"CRC-001", "FRAME-001"} <= {i for i, x in r.items() if x["verdict"] == "passed"}
    assert ET.parse(tmp_path / "j.xml").getroot().get("failures") == str(len(crashed))
    assert "MODE-002" in (tmp_path / "r.html").read_text()
    assert "unreachable" not in capsys.readouterr().err


@pytest.mark.parametrize("flush", FLUSHES)
def test_a_shim_crashing_on_every_case_of_one_check_exhausts_that_check_only(tmp_path: Path, flush: str) -> None:
    code, report = run(tmp_path, "--iut", shim("--flush", flush, "--crash", "mode.unpack"),
                       "-k", "MODE or CRC", "--iut-opt", "max_restarts=4")
    r = {x["id"]: x for x in report["results"]}
    assert code == 1  # reached, and broke: not 3
    unpack = [i for i, x in r.items() if x["verdict"] == "crashed"]
    assert unpack and all("not sent" in r[i]["message"] and "restart budget" in r[i]["message"] for i in unpack)
    assert all(r[i]["failed_cases"] == r[i]["cases"] for i in unpack)
    # every check after the exhausted one ran with a budget of its own
    assert {r[i]["verdict"] for i in ("CRC-001", "CRC-002", "CRC-003", "MODE-001", "MODE-002")} == {"passed"}
    assert (tmp_path / "j.xml").exists() and (tmp_path / "r.html").exists()
