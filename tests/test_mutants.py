"""Proof that the suite catches real bugs: every mutant in fixtures/mutants/mutants.toml makes
`dex3-conformance run` exit 1 with its expected checks failing, in-process and as a `process:`
shim; every correct implementation (the reference in-process, the Python shim, the C shim)
exits 0 with no failing check."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from conformance.cli import main

ROOT = Path(__file__).resolve().parents[1]
_TABLE = tomllib.loads((ROOT / "fixtures" / "mutants" / "mutants.toml").read_text())
MUTANTS = _TABLE["mutant"]  # codec/bridge mutants: Python handlers
DDS_MUTANTS = _TABLE["dds_mutant"]  # hands and drivers launched next to a dds: adapter
ALL = MUTANTS + DDS_MUTANTS
C_SHIM = ROOT / "fixtures" / "c" / "build" / "dex3_shim"
FAILING = {"failed", "type-mismatch", "protocol-error", "timeout", "crashed"}


@pytest.fixture(autouse=True)
def _repo_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(ROOT))
    monkeypatch.setenv("PYTHONPATH", str(ROOT))
    monkeypatch.chdir(ROOT)  # mutant args name files relative to the repository


def run(tmp_path: Path, iut: str, *args: str) -> tuple[int, dict[str, str]]:
    out = tmp_path / "r.json"
    code = main(["run", "--iut", iut, "--no-progress", "--seed", "1", *args, "--report-json", str(out)])
    return code, {r["id"]: r["verdict"] for r in json.loads(out.read_text())["results"]}


def test_there_are_at_least_twelve_mutants_each_with_a_module() -> None:
    assert len(MUTANTS) >= 12 and DDS_MUTANTS
    for m in ALL:
        assert (ROOT / "fixtures" / "mutants" / f"{m['id']}.py").is_file(), m["id"]


@pytest.mark.parametrize("mutant", MUTANTS, ids=[m["id"] for m in MUTANTS])
def test_mutant_in_process_is_caught_by_its_checks(mutant: dict, tmp_path: Path) -> None:
    code, verdicts = run(tmp_path, f"python:fixtures.mutants.{mutant['id']}:Handler", "--max-examples", "5", "--no-shrink",
                         *mutant.get("args", []))
    assert code == 1
    missed = [c for c in mutant["killed_by"] if verdicts[c] not in FAILING]
    assert not missed, f"{mutant['id']} not caught by {missed}: {verdicts}"


@pytest.mark.slow
@pytest.mark.parametrize("mutant", MUTANTS, ids=[m["id"] for m in MUTANTS])
def test_mutant_as_a_process_shim_is_caught(mutant: dict, tmp_path: Path) -> None:
    spec = f"process:{sys.executable} -m conformance.shim_server --handler fixtures.mutants.{mutant['id']}:Handler"
    checks = [a for c in mutant["killed_by"] for a in ("--check", c)]
    code, verdicts = run(tmp_path, spec, "--max-examples", "5", "--no-shrink", *checks, *mutant.get("args", []))
    assert code == 1 and all(verdicts[c] in FAILING for c in mutant["killed_by"]), verdicts


CORRECT = [pytest.param("python:conformance.adapters.reference:ReferenceHandler", id="reference"),
           pytest.param(f"process:{sys.executable} -m conformance.shim_server", id="python-shim"),
           pytest.param(f"process:{C_SHIM}", id="c-shim")]


@pytest.mark.parametrize("iut", CORRECT)
def test_correct_implementations_conform(iut: str, tmp_path: Path) -> None:
    if iut.endswith("dex3_shim") and not C_SHIM.exists():
        subprocess.run(["make", "-s", "-C", str(ROOT / "fixtures" / "c")], check=True, timeout=120)
    code, verdicts = run(tmp_path, iut, "--max-examples", "15")
    # refusing a status-6 command is acceptable by A3 (tests/test_status6.py), not passed
    bad = {c: v for c, v in verdicts.items() if v != ("acceptable" if c == "BRIDGE-002" else "passed")}
    assert code == 0 and not bad, bad


def _dds_run(mutant: dict, tmp_path: Path) -> tuple[subprocess.Popen[bytes], Path]:
    from conformance.adapters.dds_domain import free_domain

    domain = free_domain()
    out = tmp_path / f"{mutant['id']}.json"
    launch = mutant["launch"].replace("{python}", sys.executable)
    argv = [sys.executable, "-m", "conformance", "run", "--iut", mutant["iut"].replace("{domain}", str(domain)),
            "--iut-opt", f"launch={launch}", "--no-progress", *mutant.get("args", []), "--report-json", str(out)]
    return subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE), out


@pytest.mark.slow
@pytest.mark.dds
def test_dds_mutants_are_caught_and_the_correct_driver_and_bridge_conform(tmp_path: Path) -> None:
    """The DDS runs in parallel (each on its own free domain: they mostly wait on the network), in
    two waves: the bridge runs (two processes each) start when the hand and driver runs are done,
    so they do not double the load those runs' timing-sensitive checks see on a 2-core machine."""
    control = {"id": "driver_correct", "iut": "dds:role=controller,side=left,domain={domain}",
               "launch": "{python} -m fixtures.mutants.driver_correct --domain {domain} --side {side}", "killed_by": []}
    bridge = {"id": "bridge_reference", "iut": "dds:role=bridge,side=left,domain={domain}",
              "launch": "{python} -m conformance bridge --domain {domain} --side {side} --tty {tty} --profile {profile}",
              "role": "bridge", "killed_by": []}
    runs = [*DDS_MUTANTS, control, bridge]
    waves = [[m for m in runs if m.get("role") != "bridge"], [m for m in runs if m.get("role") == "bridge"]]
    for wave in waves:
        _judge_wave([(m, *_dds_run(m, tmp_path)) for m in wave])


def _judge_wave(started: list[tuple[dict, subprocess.Popen[bytes], Path]]) -> None:
    for m, proc, out in started:
        try:
            code = proc.wait(timeout=90)
        finally:
            proc.kill()
        assert out.exists(), f"{m['id']}: no report; stderr: {proc.stderr.read().decode()[-2000:] if proc.stderr else ''}"
        results = {r["id"]: r for r in json.loads(out.read_text())["results"]}
        verdicts = {c: r["verdict"] for c, r in results.items()}
        if not m["killed_by"]:
            # the correct bridge refuses status 6: acceptable by A3, with A3 in the message
            a3 = {c for c, r in results.items() if r["verdict"] == "acceptable" and "A3" in r["message"]}
            assert code == 0 and {v for c, v in verdicts.items() if c not in a3} == {"passed"}, (m["id"], verdicts)
            assert a3 <= {"BRIDGE-002", "BRIDGE-005"}, (m["id"], a3)
        else:
            assert code == 1 and all(verdicts[c] in FAILING for c in m["killed_by"]), (m["id"], verdicts)
            for c in m["killed_by"]:
                assert verdicts[c] == m.get("verdict", verdicts[c]), (m["id"], c, results[c]["message"])
                said = (results[c]["failure"] or {}).get("diagnosis") or ""
                assert m.get("diagnosis", "") in said, (m["id"], c, results[c]["failure"])
