"""Issue 6 item 5: `vectors promote ID` turns a fuzz finding into a golden vector with a new tcId.

Real findings come from short deterministic campaigns against mutants (tests/test_fuzz_campaign.py);
every promotion goes into a temporary copy of vectors/, never into the repository's files.
"""

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from conformance.cli import main
from conformance.fuzz.campaign import Campaign, CampaignConfig
from conformance.fuzz.findings import Finding, FindingStore
from conformance.vectors import promoted as P
from conformance.vectors.fmt import f64_bits
from conformance.vectors.generate import render
from conformance.vectors.registry import FILE_NAME, Registry
from conformance.vectors.verify import verify_iut, verify_reference

ROOT = Path(__file__).resolve().parents[1]
VECTORS = ROOT / "vectors"
CRC16 = "python:fixtures.mutants.fuzz_crc16_gate:Handler"
ROUNDS = "python:fixtures.mutants.codec_rounds_nearest:Handler"
EMPTY_CRASH = "python:fixtures.mutants.fuzz_empty_frame_crash:Handler"
REF = "python:conformance.shim.reference:ReferenceHandler"


@pytest.fixture(autouse=True)
def _repo_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))  # python:fixtures.mutants... imports from the repo


@pytest.fixture(scope="module")
def findings(tmp_path_factory):
    """One findings directory per mutant, from a short ci-mode campaign (seed 0)."""
    out = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(ROOT))
        for iut in (CRC16, ROUNDS, EMPTY_CRASH):
            root = tmp_path_factory.mktemp("findings")
            result = Campaign(CampaignConfig(iut=iut, cases=3000, seed=0, findings=str(root), progress=False)).run()
            assert result.findings, iut
            out[iut] = root
    return out


@pytest.fixture
def vectors(tmp_path):
    d = tmp_path / "vectors"
    shutil.copytree(VECTORS, d)
    return d


def _snapshot(directory: Path) -> dict[str, str]:
    return {p.relative_to(directory).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(directory.rglob("*")) if p.is_file()}


def _one(root: Path, signature_part: str) -> Finding:
    return next(f for f in FindingStore(root).all() if signature_part in f.signature)


def _promote(finding_id: str, root: Path, vectors: Path) -> int:
    return main(["vectors", "promote", finding_id, "--findings", str(root), "--vectors", str(vectors)])


def _promoted_tests(path: Path) -> list[tuple[dict, dict]]:
    doc = json.loads(path.read_text("utf-8"))
    return [(g, t) for g in doc["testGroups"] for t in g["tests"] if P.FLAG in t["flags"]]


def _failing(path: Path, iut_spec: str) -> set[int]:
    from conformance.adapters.spec import open_iut

    with open_iut(iut_spec) as iut:
        report = verify_iut(path, iut, iut.hello().ops)
    return {p.tc_id for p in report.problems}


def test_a_stale_crc_finding_becomes_a_new_frame_vector_that_catches_the_mutant(findings, vectors, capsys):
    root = findings[CRC16]
    finding = _one(root, "accepted-crc")
    repo_before = _snapshot(VECTORS)
    last_id = max(Registry.load(vectors / FILE_NAME).files["frame.json"].values())
    count = json.loads((vectors / "frame.json").read_text("utf-8"))["numberOfTests"]

    assert _promote(finding.id[:8], root, vectors) == 0
    out = capsys.readouterr().out
    assert f"frame.json tcId {last_id + 1}" in out and "PASS" in out

    [(group, test)] = _promoted_tests(vectors / "frame.json")
    assert test["tcId"] == last_id + 1 and group["type"] == "FrameInvalidTest"
    assert test["frame"] == finding.case["args"]["frame"] and test["result"] == "invalid"
    assert test["error"] == finding.expected["error"]["kind"] == "crc"  # the reference's answer
    assert finding.id in test["comment"]
    doc = json.loads((vectors / "frame.json").read_text("utf-8"))
    assert doc["numberOfTests"] == count + 1 and P.FLAG in doc["notes"]
    [entry] = P.load(vectors)
    assert entry["finding"] == finding.id and entry["op"] == "frame.decode" and entry["args"] == finding.case["args"]

    assert verify_reference(vectors / "frame.json").ok
    assert main(["vectors", "verify", "--dir", str(vectors)]) == 0
    assert _failing(vectors / "frame.json", REF) == set()
    assert test["tcId"] in _failing(vectors / "frame.json", CRC16)
    assert _snapshot(VECTORS) == repo_before  # the repository's vectors were not touched


def test_promoting_twice_changes_nothing_and_regeneration_keeps_the_vector(findings, vectors, tmp_path, capsys):
    root = findings[CRC16]
    finding = _one(root, "accepted-crc")
    assert _promote(finding.id, root, vectors) == 0
    first = _snapshot(vectors)
    [(_, test)] = _promoted_tests(vectors / "frame.json")
    capsys.readouterr()

    assert _promote(finding.id, root, vectors) == 0
    assert f"already promoted: frame.json tcId {test['tcId']}" in capsys.readouterr().out
    assert _snapshot(vectors) == first and len(P.load(vectors)) == 1

    fresh = tmp_path / "fresh"
    assert main(["vectors", "generate", "--out", str(fresh), "--from", str(vectors)]) == 0
    assert _snapshot(fresh) == first  # the promoted vector is data the generator reads: byte-identical


def test_a_scaling_finding_gets_the_references_raw_value_not_the_iuts(findings, vectors):
    root = findings[ROUNDS]
    finding = _one(root, "scale.to_raw")
    assert _promote(finding.id, root, vectors) == 0
    [(group, test)] = _promoted_tests(vectors / "scaling_dex3.json")
    field = group["field"]
    assert group["type"] == "ScaleToRawTest" and field in finding.signature
    args = finding.case["args"]
    value = args[{"tor_des": "tau", "spd_des": "dq", "pos_des": "q", "k_pos": "kp", "k_spd": "kd"}[field]]
    assert test["valueBits"] == f64_bits(value)
    assert test["raw"] == finding.expected["result"][field] != finding.got["result"][field]
    assert test["rawByRounding"]["truncate"] == test["raw"]
    assert verify_reference(vectors / "scaling_dex3.json").ok
    assert test["tcId"] in _failing(vectors / "scaling_dex3.json", ROUNDS)


def test_a_finding_an_existing_vector_already_covers_adds_nothing(findings, vectors, capsys):
    root = findings[EMPTY_CRASH]
    finding = _one(root, "crash:frame.decode")
    assert finding.case["args"] == {"frame": ""}
    before = _snapshot(vectors)
    assert _promote(finding.id, root, vectors) == 0
    out = capsys.readouterr().out
    truncated_0 = Registry.load(vectors / FILE_NAME).files["frame.json"]["truncated 0"]
    assert f"nothing promoted: frame.json tcId {truncated_0} already makes the same requests" in out
    assert _snapshot(vectors) == before


def _synthetic(root: Path, op: str, args: dict, expected: dict) -> Finding:
    f = Finding(cls="differential", signature=f"differential:{op}:x", detail="", target="codec", iut="python:x:Y",
                case={"op": op, "args": args, "tags": []}, expected=expected, got={"result": {}})
    FindingStore(root).save(f)
    return f


def test_unknown_ids_and_unsupported_findings_exit_2_and_write_nothing(vectors, tmp_path, capsys):
    root = tmp_path / "f"
    bridge = _synthetic(root, "bridge.cmd_to_frames", {"hand_cmd": {"motor_cmd": "seven", "reserve": [0, 0, 0, 0]}},
                        {"error": {"kind": "invalid", "message": ""}})
    unpack = _synthetic(root, "mode.unpack", {"mode": -1}, {"error": {"kind": "range", "message": ""}})
    before = _snapshot(vectors)
    assert _promote("0123456789ab", root, vectors) == 2
    assert "no finding '0123456789ab'" in capsys.readouterr().err
    assert _promote(bridge.id, root, vectors) == 2
    assert "bridge.cmd_to_frames: the HandCmd_ is not well formed" in capsys.readouterr().err
    assert _promote(unpack.id, root, vectors) == 2
    assert "mode.json has no test type for a mode.unpack that must fail" in capsys.readouterr().err
    program = _synthetic(root, "hand.program", {"side": "left", "steps": [{"do": "silence", "s": 1.2}]}, {})
    assert _promote(program.id, root, vectors) == 2
    assert "hand.program: a timed program" in capsys.readouterr().err
    assert main(["vectors", "promote", "--findings", str(root), "--vectors", str(vectors)]) == 2
    assert _snapshot(vectors) == before


def test_list_shows_what_each_finding_would_become(findings, vectors, capsys):
    root = findings[CRC16]
    finding = _one(root, "accepted-crc")
    args = ["vectors", "promote", "--list", "--findings", str(root), "--vectors", str(vectors)]
    assert main(args) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith(finding.id))
    assert "new" in line and "frame.json FrameInvalidTest" in line
    assert _promote(finding.id, root, vectors) == 0
    capsys.readouterr()
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "promoted     frame.json tcId" in out and "0 promotable, 1 promoted" in out


def test_the_generator_refuses_an_entry_it_cannot_place():
    reg = Registry.load(VECTORS / FILE_NAME)
    with pytest.raises(ValueError, match="bridge"):
        render(reg, [{"finding": "x", "op": "bridge.cmd_to_frames", "args": {}, "comment": ""}])


def test_promotion_makes_the_users_own_directory_and_run_picks_it_up(findings, tmp_path, monkeypatch, capsys):
    """Issue 16 item 1: a fresh --vectors DIR is made from the built-in vectors (all their tests,
    same tcIds) plus the finding; `run --vectors DIR` runs the built-in tests and the new one."""
    root = findings[CRC16]
    finding = _one(root, "accepted-crc")
    repo_before = _snapshot(VECTORS)
    mine = tmp_path / "our" / "vectors"
    assert _promote(finding.id, root, mine) == 0
    capsys.readouterr()
    builtin = json.loads((VECTORS / "frame.json").read_text("utf-8"))
    doc = json.loads((mine / "frame.json").read_text("utf-8"))
    assert doc["numberOfTests"] == builtin["numberOfTests"] + 1
    ids = {t["tcId"] for g in builtin["testGroups"] for t in g["tests"]}
    assert ids < {t["tcId"] for g in doc["testGroups"] for t in g["tests"]}
    [(_, test)] = _promoted_tests(mine / "frame.json")
    assert _snapshot(VECTORS) == repo_before
    monkeypatch.chdir(tmp_path)  # a folder of the user's, without vectors/
    case = f"tc{test['tcId']}"
    assert main(["run", "--iut", CRC16, "--check", "VEC-003", "--case", case, "--vectors", str(mine), "--no-progress"]) == 1
    assert f"frame.json tcId {test['tcId']}" in capsys.readouterr().out
    assert main(["run", "--iut", REF, "--check", "VEC-003", "--vectors", str(mine), "--no-progress", "-v"]) == 0
    assert f"{doc['numberOfTests']} vectors of frame.json" in capsys.readouterr().out  # built-in tests and the new one
    # without --vectors (no ./vectors here) the built-in directory has no such test
    assert main(["run", "--iut", CRC16, "--check", "VEC-003", "--case", case, "--no-progress"]) == 2


def test_promotion_refuses_the_harness_own_vectors(findings, capsys):
    root = findings[CRC16]
    before = _snapshot(VECTORS)
    assert _promote(_one(root, "accepted-crc").id, root, VECTORS) == 2
    assert "harness's built-in vector directory" in capsys.readouterr().err
    assert _snapshot(VECTORS) == before
