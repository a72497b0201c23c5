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
ALL = tomllib.loads((ROOT / "fixtures" / "mutants" / "mutants.toml").read_text())["mutant"]
MUTANTS = [m for m in ALL if "iut" not in m]  # codec/bridge mutants: Python handlers
DDS_MUTANTS = [m for m in ALL if "iut" in m]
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
    code, verdicts = run(tmp_path, f"python:fixtures.mutants.{mutant['id']}:Handler", "--max-examples", "5",
                         *mutant.get("args", []))
    assert code == 1
    missed = [c for c in mutant["killed_by"] if verdicts[c] not in FAILING]
    assert not missed, f"{mutant['id']} not caught by {missed}: {verdicts}"


@pytest.mark.slow
@pytest.mark.parametrize("mutant", MUTANTS, ids=[m["id"] for m in MUTANTS])
def test_mutant_as_a_process_shim_is_caught(mutant: dict, tmp_path: Path) -> None:
    spec = f"process:{sys.executable} -m conformance.shim_server --handler fixtures.mutants.{mutant['id']}:Handler"
    checks = [a for c in mutant["killed_by"] for a in ("--check", c)]
    code, verdicts = run(tmp_path, spec, "--max-examples", "5", *checks, *mutant.get("args", []))
    assert code == 1 and all(verdicts[c] in FAILING for c in mutant["killed_by"]), verdicts


# The C shim rounds nearest-away with C's round(), which is right for q*s = -0.49999999999999994
# (0); the reference's round_half (and so vectors/scaling_dex3.json tcId 118, generated from it)
# says -1 because `x - floor(x)` rounds to exactly 0.5 there. Found by this suite (VEC-004); strict,
# so the test turns red once codec/scaling.py and the vector are fixed and this mark must go.
_C_ROUNDING_BUG = pytest.mark.xfail(strict=True, reason="reference round_half nearest-away bug near -0.5 "
                                    "(vectors/scaling_dex3.json tcId 118); the C shim is right")
CORRECT = [pytest.param("python:conformance.adapters.reference:ReferenceHandler", id="reference"),
           pytest.param(f"process:{sys.executable} -m conformance.shim_server", id="python-shim"),
           pytest.param(f"process:{C_SHIM}", id="c-shim", marks=_C_ROUNDING_BUG)]


@pytest.mark.parametrize("iut", CORRECT)
def test_correct_implementations_conform(iut: str, tmp_path: Path) -> None:
    if iut.endswith("dex3_shim") and not C_SHIM.exists():
        subprocess.run(["make", "-s", "-C", str(ROOT / "fixtures" / "c")], check=True, timeout=120)
    code, verdicts = run(tmp_path, iut, "--max-examples", "15")
    bad = {c: v for c, v in verdicts.items() if v != "passed"}
    assert code == 0 and not bad, bad


@pytest.mark.slow
@pytest.mark.dds
@pytest.mark.parametrize("mutant", DDS_MUTANTS, ids=[m["id"] for m in DDS_MUTANTS])
def test_dds_mutant_is_caught_over_real_dds(mutant: dict, tmp_path: Path) -> None:
    from conformance.suite.sim_fallback import real_sim_available

    # The DDS mutants are the simulator with one bug; they exist once conformance.sim is in the tree.
    if not real_sim_available():
        pytest.skip("conformance.sim (the DDS simulator, issue 4) is not in this tree yet")
    launch = mutant["launch"].replace("{python}", sys.executable)
    code, verdicts = run(tmp_path, mutant["iut"], "--iut-opt", f"launch={launch}", *mutant.get("args", []))
    assert code == 1 and all(verdicts[c] in FAILING for c in mutant["killed_by"]), verdicts
