"""Proof that the suite catches real bugs, check by check.

Every mutant in fixtures/mutants/mutants.toml declares the checks it must fail (``killed_by``) and
what their failure must say (``diagnosis``); codec mutants also declare one operation their bug
changes (``probe``: op, args and the answer they give). The tests here require:

- every check of conformance/data/checks.toml is declared by at least one mutant (pure);
- each mutant's run fails every declared check, with the declared verdict and diagnosis
  (in-process and as a ``process:`` shim for codec mutants, launched next to a ``dds:`` adapter
  for DDS ones); the exit code follows the runner's rule (1 when a MUST check failed or nothing passed);
- each codec mutant still has its bug: its answer to the probe is the declared one and differs
  from the reference's (a mutant that lost its bug and merely refuses the same operations fails);
- the recorded run in fixtures/mutants/results.json (written by ``python -m fixtures.mutants.sweep``,
  the source of docs/checks.md's mutation table) covers every mutant and met every declaration;
- the correct implementations (reference in-process, Python shim, C shim, correct driver and
  bridge) exit 0 with no failing check.

The catalogue and the mutants are data: a mutant added to mutants.toml is held to all of this."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from conformance.checks.catalogue import CATALOGUE
from conformance.iut import IutError
from conformance.shim.reference import ReferenceHandler
from fixtures.mutants import sweep

ROOT = Path(__file__).resolve().parents[1]
_TABLE = sweep.load_table()
MUTANTS = _TABLE["mutant"]  # codec/bridge mutants: Python handlers
DDS_MUTANTS = _TABLE["dds_mutant"]  # hands, drivers and bridges launched next to a dds: adapter
ALL = MUTANTS + DDS_MUTANTS
CHECK_IDS = {s.id for s in CATALOGUE}
FAILING = sweep.FAILING


@pytest.fixture(autouse=True)
def _repo_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(ROOT))
    monkeypatch.setenv("PYTHONPATH", str(ROOT))
    monkeypatch.chdir(ROOT)  # mutant args name files relative to the repository


def run(tmp_path: Path, iut: str, *args: str) -> tuple[int, dict[str, str]]:
    out = tmp_path / "r.json"
    from conformance.cli import main

    code = main(["run", "--iut", iut, "--no-progress", "--seed", "1", *args, "--report-json", str(out)])
    return code, {r["id"]: r["verdict"] for r in json.loads(out.read_text())["results"]}


def test_every_mutant_has_a_module_and_ids_are_unique() -> None:
    assert len(MUTANTS) >= 12 and DDS_MUTANTS
    ids = [m["id"] for m in ALL]
    assert len(ids) == len(set(ids)), sorted(i for i in ids if ids.count(i) > 1)
    for m in ALL:
        assert (ROOT / "fixtures" / "mutants" / f"{m['id']}.py").is_file(), m["id"]


def test_every_check_in_the_catalogue_is_declared_by_a_mutant() -> None:
    declared = {c for m in ALL for c in m["killed_by"]}
    assert not CHECK_IDS - declared, f"checks no mutant declares in killed_by: {sorted(CHECK_IDS - declared)}"


@pytest.mark.parametrize("mutant", ALL, ids=[m["id"] for m in ALL])
def test_every_mutant_declares_checks_and_a_diagnosis(mutant: dict) -> None:
    assert sweep.declaration_problems(mutant, CHECK_IDS) == []
    if mutant in MUTANTS:
        assert {"op", "args", "expect"} <= set(mutant.get("probe", {})), "a codec mutant declares its probe"


def test_the_judgement_fails_on_a_passing_check_or_a_missing_diagnosis() -> None:
    """The shared judge (fixtures/mutants/sweep.py) can fail: a declared check that passed, a
    failure that does not say the declared fragment, an unexpected exit code, a declaration
    without a diagnosis are all reported."""
    m = {"id": "x", "killed_by": ["CRC-001"], "diagnosis": "zlib"}
    bad = {"CRC-001": {"verdict": "failed", "message": "3 of 3 cases", "failure": {"diagnosis": "register init 0"}}}
    good = {"CRC-001": {"verdict": "failed", "message": "", "failure": {"diagnosis": "zlib's CRC-32"}}}
    assert sweep.problems(m, good, 1) == []
    assert sweep.problems(m, bad, 1) and sweep.problems(m, good, 0)
    assert sweep.problems(m, {"CRC-001": {"verdict": "passed", "message": ""}}, 1)
    assert sweep.declaration_problems({"id": "y", "killed_by": ["CRC-001"]}, CHECK_IDS)
    assert sweep.declaration_problems({"id": "z", "killed_by": ["NOPE-1"], "diagnosis": "a"}, CHECK_IDS)


def _answer(handler: object, op: str, args: dict) -> dict:
    try:
        return {"result": handler.handle(op, json.loads(json.dumps(args)))}  # type: ignore[attr-defined]
    except IutError as exc:
        return {"error": exc.kind}


@pytest.mark.parametrize("mutant", MUTANTS, ids=[m["id"] for m in MUTANTS])
def test_mutant_keeps_its_bug(mutant: dict) -> None:
    """The mutant's answer to its bug's operation is the declared one, and not the reference's."""
    import importlib

    probe = mutant["probe"]
    handler = importlib.import_module(f"fixtures.mutants.{mutant['id']}").Handler()
    got = _answer(handler, probe["op"], probe["args"])
    assert got == probe["expect"], f"{mutant['id']} lost its bug: {got}"
    assert _answer(ReferenceHandler(), probe["op"], probe["args"]) != got


@pytest.mark.parametrize("mutant", MUTANTS, ids=[m["id"] for m in MUTANTS])
def test_mutant_in_process_fails_its_checks_with_its_diagnosis(mutant: dict, tmp_path: Path) -> None:
    code, results = sweep.run_codec(mutant, tmp_path, "--max-examples", "5", "--no-shrink")
    assert sweep.problems(mutant, results, code) == []


@pytest.mark.slow
@pytest.mark.parametrize("mutant", MUTANTS, ids=[m["id"] for m in MUTANTS])
def test_mutant_as_a_process_shim_is_caught(mutant: dict, tmp_path: Path) -> None:
    spec = f"process:{sys.executable} -m conformance.shim_server --handler fixtures.mutants.{mutant['id']}:Handler"
    from conformance.cli import main

    checks = [a for c in mutant["killed_by"] for a in ("--check", c)]
    out = tmp_path / "r.json"
    code = main(["run", "--iut", spec, "--no-progress", "--seed", "1", "--max-examples", "5", "--no-shrink", *checks,
                 *mutant.get("args", []), "--report-json", str(out)])
    results = {r["id"]: r for r in json.loads(out.read_text())["results"]}
    # only the declared checks run and all of them fail: nothing passed, so the run exits 1
    assert code == 1 and sweep.problems(mutant, results, code) == []


def test_the_recorded_run_covers_every_mutant_and_met_every_declaration() -> None:
    """docs/checks.md's mutation table comes from fixtures/mutants/results.json; it must be a run
    of the mutants as declared now (re-run `python -m fixtures.mutants.sweep --missing`, or
    `--only ID`, after adding or changing a mutant)."""
    runs = sweep.load_results()["runs"]
    missing = [m["id"] for m in ALL if m["id"] not in runs]
    assert not missing, f"not in results.json: {missing}; run `python -m fixtures.mutants.sweep --missing`"
    for m in ALL:
        rec = runs[m["id"]]
        assert rec["problems"] == [], (m["id"], rec["problems"])
        failed = {c for c, v in rec["verdicts"].items() if v in FAILING}
        assert set(m["killed_by"]) <= failed, (m["id"], "declares more than the recorded run failed: re-run the sweep")
        assert set(rec["verdicts"]) <= CHECK_IDS, (m["id"], "recorded against another catalogue: re-run the sweep")


CORRECT = [pytest.param("python:conformance.shim.reference:ReferenceHandler", id="reference"),
           pytest.param(f"process:{sys.executable} -m conformance.shim_server", id="python-shim"),
           pytest.param("c-shim", id="c-shim")]


@pytest.mark.parametrize("iut", CORRECT)
def test_correct_implementations_conform(iut: str, tmp_path: Path, request: pytest.FixtureRequest) -> None:
    if iut == "c-shim":  # built once per session by tests/conftest.py (a build failure fails, never skips)
        iut = f"process:{request.getfixturevalue('c_shim')}"
    code, verdicts = run(tmp_path, iut, "--max-examples", "15")
    # refusing a status-6 command is acceptable by A3 (tests/test_status6.py), not passed
    bad = {c: v for c, v in verdicts.items() if v != ("acceptable" if c == "BRIDGE-002" else "passed")}
    assert code == 0 and not bad, bad


DDS_AT_ONCE = 4  # DDS runs in flight at once (each a harness and an IUT process; 2 cores)


@pytest.mark.slow
@pytest.mark.dds
def test_dds_mutants_are_caught_and_the_correct_driver_and_bridge_conform(tmp_path: Path) -> None:
    """The DDS runs go DDS_AT_ONCE at a time (each on its own free domain: they mostly wait on the
    network), in two waves: the bridge runs (two processes each) start when the hand and driver
    runs are done, so they do not double the load those runs' timing-sensitive checks see on a
    2-core machine."""
    control = {"id": "driver_correct", "iut": "dds:role=controller,side=left,domain={domain}",
               "launch": "{python} -m fixtures.mutants.driver_correct --domain {domain} --side {side}", "killed_by": []}
    bridge = {"id": "bridge_reference", "iut": "dds:role=bridge,side=left,domain={domain}",
              "launch": "{python} -m conformance bridge --domain {domain} --side {side} --tty {tty} --profile {profile}",
              "role": "bridge", "killed_by": []}
    bad: dict[str, object] = {}
    for wave in sweep.dds_waves([*DDS_MUTANTS, control, bridge]):
        for i in range(0, len(wave), DDS_AT_ONCE):
            started = [(m, *sweep.start_dds(m, tmp_path)) for m in wave[i:i + DDS_AT_ONCE]]
            for m, proc, out in started:
                code, results, err = sweep.finish_dds(proc, out, timeout=120)
                if not results:
                    bad[m["id"]] = f"no report (exit {code}); stderr: {err}"
                elif not m["killed_by"]:
                    # the correct bridge refuses status 6: acceptable by A3, with A3 in the message
                    failing = {c: r["verdict"] for c, r in results.items() if r["verdict"] != "passed"
                               and not (r["verdict"] == "acceptable" and "A3" in r["message"]
                                        and c in ("BRIDGE-002", "BRIDGE-005"))}
                    if code != 0 or failing:
                        bad[m["id"]] = (code, failing)
                elif p := sweep.problems(m, results, code):
                    bad[m["id"]] = p
    assert not bad, bad
