"""Fuzz findings stay true (issue 17.2 and 17.5): a crash finding names the request that crashes a
fresh shim on its own and replays; a finding's id includes its IUT; signatures tell crashes
apart; the time to the first finding and progress lines are printed; no HypothesisWarning noise.

The shim is tests/shims/codec_shim.py (written from docs/iut-protocol.md), which with
``--crash-rate`` exits on a fixed fraction of requests chosen by a hash of op and args.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from conformance.adapters.spec import open_iut
from conformance.cli import main
from conformance.fuzz.campaign import Campaign, CampaignConfig
from conformance.fuzz.findings import Finding, FindingStore
from conformance.iut import IutCrashed

ROOT = Path(__file__).resolve().parents[1]
SHIM = Path(__file__).parent / "shims" / "codec_shim.py"


def shim(*args: str) -> str:
    return "process:" + shlex.join([sys.executable, str(SHIM), *args])


@pytest.mark.parametrize("flush", ["drain", "reply"])
def test_a_crash_finding_holds_the_request_that_crashes_a_fresh_shim_and_replays(
        tmp_path: Path, flush: str, capsys: pytest.CaptureFixture[str]) -> None:
    iut = shim("--flush", flush, "--crash-rate", "0.02")
    r = Campaign(CampaignConfig(iut=iut, target="codec", cases=1500, seed=3, findings=str(tmp_path),
                                progress=False)).run()
    crashes = [f for f in r.findings if f.cls == "crash"]
    assert crashes, [f.summary() for f in r.findings]
    for f in crashes:
        assert f.signature.endswith(":crashed:exit-3"), f.signature  # how it died is part of the signature
        with open_iut(iut) as alone:  # a fresh shim, the finding's request on its own
            reply = alone.call_many([(f.case["op"], f.case["args"])])[0]
            assert isinstance(reply.error, IutCrashed), f.summary()
        assert main(["fuzz", "--findings", str(tmp_path), "replay", f.id]) == 1
        assert "reproduces" in capsys.readouterr().out


def test_a_finding_id_includes_its_iut_and_list_shows_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    common = {"cls": "crash", "signature": "crash:frame.decode:crashed", "detail": "", "target": "codec",
              "case": {"op": "frame.decode", "args": {"frame": ""}, "tags": []}, "expected": {}, "got": {}}
    a = Finding(iut="process:./shim-a", **common)
    b = Finding(iut="process:./shim-b", **common)
    assert a.id != b.id
    store = FindingStore(tmp_path)
    store.save(a)
    store.save(b)
    assert {f.iut for f in store.all()} == {"process:./shim-a", "process:./shim-b"}
    assert main(["fuzz", "--findings", str(tmp_path), "list"]) == 0
    out = capsys.readouterr().out
    assert "process:./shim-a" in out and "process:./shim-b" in out


def test_the_cli_prints_the_first_finding_time_progress_lines_and_no_hypothesis_warning(tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "conformance", "fuzz", "--iut",
                        "python:fixtures.mutants.fuzz_crc16_gate:Handler", "--budget", "7s", "--findings",
                        str(tmp_path), "--json"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stderr[-2000:]
    out = json.loads(r.stdout)
    assert out["findings"] and out["first_finding_s"] is not None and 0 < out["first_finding_s"] < 7
    lines = [ln for ln in r.stderr.splitlines() if "cases" in ln and "/s" in ln]
    assert len(lines) >= 2 and "\r" not in r.stderr  # stderr is a pipe: plain lines, every few seconds
    assert "HypothesisWarning" not in r.stderr


def test_a_signature_names_the_field_so_one_finding_cannot_hide_another() -> None:
    from conformance.fuzz.oracles import judge
    from conformance.shim.outcome import Outcome, reference_outcome
    from conformance.shim.reference import ReferenceHandler
    from conformance.strategies.cases import Case

    ref = ReferenceHandler()
    base = {"profile": "dex3", "tau": 0.0, "dq": 0.0, "q": 0.0, "kp": 0.0, "kd": 0.0}
    accepted = Outcome(result={"tor_des": 0, "spd_des": 0, "pos_des": 0, "k_pos": 0, "k_spd": 0})
    sigs = set()
    for field in ("tau", "dq"):  # an IUT that forgets the NaN check of two different fields: two bugs
        case = Case("scale.to_raw", {**base, field: "nan"})
        flag = judge(case, reference_outcome(ref, case.op, case.args), accepted)
        assert flag is not None and flag.signature.endswith(f"@{field}")
        sigs.add(flag.signature)
    assert len(sigs) == 2
