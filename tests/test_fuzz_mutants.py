"""Proof: within a small fixed budget the fuzzer finds every mutant in fixtures/mutants/, and
nothing against the correct implementations (reference in-process, Python shim, C shim, and the
strict independent Python shim tests/shims/codec_shim.py): the fuzzer judges like the suite, so a
decoder refusing what A24 leaves open (non-zero CDR padding, as both shims do) is no finding."""

import sys
import tomllib
from pathlib import Path

import pytest

from conformance.fuzz.campaign import Campaign, CampaignConfig

ROOT = Path(__file__).resolve().parents[1]
MUTANTS = ROOT / "fixtures" / "mutants"
CASES = {"codec": 5000, "bridge": 800}  # the documented budget (docs/fuzzing.md), seed 0, ci mode
C_SHIM = ROOT / "fixtures" / "c" / "build" / "dex3_shim"
STRICT_SHIM = ROOT / "tests" / "shims" / "codec_shim.py"


# the stream-reader mutants (a Reader, not a shim Handler): judged by the reader target below
READERS = sorted(p.stem for p in MUTANTS.glob("fuzz_reader_*.py"))


def _mutants():
    listed = tomllib.loads((MUTANTS / "mutants.toml").read_text())["mutant"]
    own = [{"id": p.stem} for p in sorted(MUTANTS.glob("fuzz_*.py")) if p.stem not in READERS]
    return listed + own


def _profile(m):
    args = m.get("args", [])
    return args[args.index("--profile") + 1] if "--profile" in args else "dex3"


def run(tmp_path, iut, target, profile="dex3"):
    return Campaign(CampaignConfig(iut=iut, target=target, profile=profile, cases=CASES[target], seed=0,
                                   findings=str(tmp_path), progress=False)).run()


@pytest.fixture(autouse=True)
def _repo_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))
    monkeypatch.chdir(ROOT)  # profile paths in mutants.toml are relative to the repo


@pytest.mark.parametrize("m", _mutants(), ids=lambda m: m["id"])
def test_every_mutant_is_found_within_the_budget(m, tmp_path):
    target = "bridge" if m["id"].startswith("bridge") or "bridge" in m["id"] else "codec"
    r = run(tmp_path, f"python:fixtures.mutants.{m['id']}:Handler", target, _profile(m))
    assert r.findings, f"{m['id']} survived {r.cases} cases"


@pytest.mark.parametrize("name", READERS)
def test_the_stream_reader_mutants_are_found(name, tmp_path):
    r = Campaign(CampaignConfig(iut=f"python:fixtures.mutants.{name}:Reader", target="reader",
                                cases=400, seed=0, findings=str(tmp_path), progress=False)).run()
    assert r.findings, f"{name} survived {r.cases} cases"


CORRECT = {
    "reference": "python:conformance.shim.reference:ReferenceHandler",
    "python-shim": f"process:{sys.executable} -m conformance.shim_server",
    "c-shim": f"process:{C_SHIM}",
    "strict-python-shim": f"process:{sys.executable} {STRICT_SHIM}",
}


@pytest.mark.parametrize("name", list(CORRECT))
@pytest.mark.parametrize("target", ["codec", "bridge"])
def test_nothing_is_found_against_correct_implementations(name, target, tmp_path, request):
    if name == "c-shim":
        request.getfixturevalue("c_shim")  # built by the session fixture (tests/conftest.py), never skipped
    r = run(tmp_path, CORRECT[name], target)
    assert r.findings == [], [f.summary() for f in r.findings]
    assert r.cases >= CASES[target]


def test_a_declared_variant_is_no_finding(tmp_path):
    mutant = "python:fixtures.mutants.codec_rounds_nearest:Handler"
    plain = run(tmp_path / "a", mutant, "codec")
    assert any("scale.to_raw" in f.signature for f in plain.findings)
    declared = Campaign(CampaignConfig(iut=mutant, target="codec", cases=CASES["codec"], seed=0,
                                       findings=str(tmp_path / "b"), progress=False,
                                       accepts=("rounding=nearest-away",))).run()
    assert not [f for f in declared.findings if "scale.to_raw" in f.signature], \
        [f.summary() for f in declared.findings]
    assert all(f.accepts == ["rounding=nearest-away"] for f in declared.findings)


def test_reader_reference_has_no_findings(tmp_path):
    r = Campaign(CampaignConfig(iut="python:conformance.codec.reader:FrameReader", target="reader", cases=400,
                                seed=0, findings=str(tmp_path), progress=False)).run()
    assert r.findings == []
