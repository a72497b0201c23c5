"""Issue 17 item 9: golden vectors for bridges (bridge_<profile>.json) and stream readers (stream.json).

Each must be able to fail: wrong IUTs (mutants, a C shim built from the docs), tampered files, and
promoted fuzz findings from campaigns against mutants, judged by the reference, the suite and the
independent C implementation in fixtures/c.
"""

import copy
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from conformance.cli import main
from conformance.codec.scaling import ROUNDING_MODES, SATURATION_POLICIES
from conformance.fuzz.campaign import Campaign, CampaignConfig
from conformance.fuzz.findings import FindingStore
from conformance.vectors import promoted as P
from conformance.vectors import stream_file
from conformance.vectors.verify import verify_iut, verify_reference

ROOT = Path(__file__).resolve().parents[1]
VECTORS = ROOT / "vectors"
BRIDGE = VECTORS / "bridge_dex3.json"
STREAM = VECTORS / "stream.json"
C_DIR = ROOT / "fixtures" / "c"
REF = "python:conformance.shim.reference:ReferenceHandler"


@pytest.fixture(autouse=True)
def _repo_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))


@pytest.fixture(scope="module")
def c_build(tmp_path_factory) -> Path:
    build = tmp_path_factory.mktemp("cbuild")
    p = subprocess.run(["make", "--no-print-directory", "-s", "-C", str(C_DIR), f"BUILD={build}",
                        f"{build}/vectors_runner", f"{build}/dex3_shim"], capture_output=True, text=True, timeout=180,
                       check=False)
    assert p.returncode == 0, p.stdout + p.stderr
    return build


def c_run(build: Path, files: list[Path]) -> tuple[int, str, tuple[int, int]]:
    p = subprocess.run([str(build / "vectors_runner"), *map(str, files)], capture_output=True, text=True, timeout=60,
                       check=False)
    m = re.fullmatch(r"(\d+) passed, (\d+) failed", p.stdout.strip().splitlines()[-1])
    assert m, p.stdout[-500:]
    return p.returncode, p.stdout, (int(m.group(1)), int(m.group(2)))


def _doc(path: Path) -> dict:
    return json.loads(path.read_text("utf-8"))


def _iut_problems(path: Path, spec: str) -> set[int]:
    from conformance.adapters.spec import open_iut

    with open_iut(spec) as iut:
        report = verify_iut(path, iut, iut.hello().ops)
    return {p.tc_id for p in report.problems}


# -- bridge_dex3.json ----------------------------------------------------------------------------------

def test_the_bridge_file_covers_every_policy_and_every_refusal_reason():
    doc = _doc(BRIDGE)
    assert doc["profile"]["name"] == "dex3" and doc["profile"]["source"] == "builtin:dex3"
    valid = next(g for g in doc["testGroups"] if g["type"] == "BridgeTest")
    invalid = next(g for g in doc["testGroups"] if g["type"] == "BridgeInvalidTest")
    pairs = {(r, s) for r in ROUNDING_MODES for s in SATURATION_POLICIES}
    for t in valid["tests"]:
        assert {(p["rounding"], p["saturation"]) for p in t["byPolicy"]} == pairs
    # the policies really disagree somewhere: rounding for half counts, saturation for beyond-range values
    other = {"rounding": "saturation", "saturation": "rounding"}
    differs = {k: [t for t in valid["tests"] if len({json.dumps([p["frames"], p["error"]]) for p in t["byPolicy"]
                                                      if p[other[k]] == valid[other[k]]}) > 1]
               for k in other}
    assert differs["saturation"] and differs["rounding"]
    assert any(p["error"] == "range" for t in valid["tests"] for p in t["byPolicy"])
    assert {t["reason"] for t in invalid["tests"]} == {"motor-count", "mode-id", "mode-status", "non-finite"}
    nan = [t for t in invalid["tests"] if t["reason"] == "non-finite"]
    assert {t["field"] for t in nan} == {"q", "dq", "tau", "kp", "kd"}
    assert any("CheckOrder" in t["flags"] and t["error"] == "invalid" and t["motor"] == 6 for t in invalid["tests"])


def test_the_reference_and_the_c_shim_pass_the_bridge_file(c_build):
    assert _iut_problems(BRIDGE, REF) == set()
    assert _iut_problems(BRIDGE, f"process:{c_build / 'dex3_shim'}") == set()


@pytest.mark.parametrize("mutant", ["bridge_nan_actuates", "bridge_six_motors", "bridge_urdf_order",
                                    "codec_kp_kd_swapped", "codec_rounds_nearest"])
def test_bridge_mutants_fail_the_bridge_file(mutant):
    assert _iut_problems(BRIDGE, f"python:fixtures.mutants.{mutant}:Handler")


def test_a_rounding_variant_declared_is_acceptable_not_passed(tmp_path):
    out = tmp_path / "r.json"
    code = main(["run", "--iut", "python:fixtures.mutants.codec_rounds_nearest:Handler", "--check", "VEC-007",
                 "--accept", "rounding=nearest-away", "--no-progress", "--report-json", str(out)])
    r = {c["id"]: c for c in json.loads(out.read_text())["results"]}
    assert code == 0 and r["VEC-007"]["verdict"] == "acceptable", r["VEC-007"]


def test_a_tampered_bridge_vector_fails_the_reference_and_the_c_runner(tmp_path, c_build):
    doc = _doc(BRIDGE)
    t = next(t for g in doc["testGroups"] if g["type"] == "BridgeTest" for t in g["tests"] if "HalfCount" in t["flags"])
    frame = t["byPolicy"][4]["frames"][2]  # nearest-away, clamp: motor 2 carries the half count
    t["byPolicy"][4]["frames"][2] = frame[:8] + ("1" if frame[8] != "1" else "2") + frame[9:]
    bad = tmp_path / "bridge_dex3.json"
    shutil.copytree(VECTORS / "schema", tmp_path / "schema")
    bad.write_text(json.dumps(doc), "utf-8")
    report = verify_reference(bad)
    assert {p.tc_id for p in report.problems} == {t["tcId"]}
    code, out, (_, failed) = c_run(c_build, [bad])
    assert code == 1 and failed == 1 and f"tcId {t['tcId']}:" in out and "nearest-away" in out


def test_the_c_runner_checks_the_invalid_commands_reason(tmp_path, c_build):
    doc = _doc(BRIDGE)
    t = next(t for g in doc["testGroups"] if g["type"] == "BridgeInvalidTest" for t in g["tests"]
             if t["reason"] == "non-finite" and t["motor"] == 6)
    t["motor"] = 5
    bad = tmp_path / "bridge_dex3.json"
    bad.write_text(json.dumps(doc), "utf-8")
    code, out, (_, failed) = c_run(c_build, [bad])
    assert code == 1 and failed == 1 and "C names motor 6" in out


# -- stream.json ---------------------------------------------------------------------------------------

def test_every_stream_is_read_several_ways_and_the_events_cover_every_byte():
    doc = _doc(STREAM)
    tests = doc["testGroups"][0]["tests"]
    for t in tests:
        n = len(t["stream"]) // 2
        assert all(sum(c) == n for c in t["chunkings"])
        if n > 1:
            assert [1] * n in t["chunkings"] and [n] in t["chunkings"] and len(t["chunkings"]) >= 4
    reasons = {e.get("reason") for t in tests for e in t["events"]}
    assert reasons == {None, "noise", "crc", "truncated"}
    assert any("HeaderAtCandidateEnd" in t["flags"] for t in tests)


def test_the_c_reader_agrees_and_a_tampered_stream_vector_fails(tmp_path, c_build):
    code, out, (passed, failed) = c_run(c_build, [STREAM])
    assert code == 0 and failed == 0 and passed == _doc(STREAM)["numberOfTests"], out[-1000:]
    doc = _doc(STREAM)
    t = next(t for t in doc["testGroups"][0]["tests"] if "FrameInsideCandidate" in t["flags"])
    t["events"][0]["discarded"] += t["events"][1]["frame"][:2]  # the run swallows the frame's first byte
    t["events"][1]["offset"] += 1
    bad = tmp_path / "stream.json"
    bad.write_text(json.dumps(doc), "utf-8")
    code, out, (_, failed) = c_run(c_build, [bad])
    assert code == 1 and failed == 1 and f"tcId {t['tcId']}:" in out
    shutil.copytree(VECTORS / "schema", tmp_path / "schema")
    assert {p.tc_id for p in verify_reference(bad).problems} == {t["tcId"]}


def test_the_skipping_reader_mutant_fails_the_stream_vectors():
    from conformance.fuzz.targets import events_json
    from fixtures.mutants.fuzz_reader_skips import Reader

    failing = set()
    for t in _doc(STREAM)["testGroups"][0]["tests"]:
        data = bytes.fromhex(t["stream"])
        for lengths in t["chunkings"]:
            r, events, pos = Reader(), [], 0
            for n in lengths:
                events += r.feed(data[pos:pos + n])
                pos += n
            if events_json(events + r.close()) != t["events"]:
                failing.add(t["tcId"])
    flags = {f for t in _doc(STREAM)["testGroups"][0]["tests"] if t["tcId"] in failing for f in t["flags"]}
    assert "FrameInsideCandidate" in flags


def test_a_stream_whose_events_depend_on_the_chunking_is_refused(monkeypatch):
    real = stream_file.events_of
    monkeypatch.setattr(stream_file, "events_of", lambda data, lengths: real(data, lengths) if len(lengths) == 1
                        else [])
    with pytest.raises(ValueError, match="depend on the chunking"):
        stream_file.stream_test("k", "", bytes.fromhex("feee10" + "00" * 13 + "73d71398"), [])


# -- promote: bridge and stream-reader findings ---------------------------------------------------------

@pytest.fixture(scope="module")
def fuzz_findings(tmp_path_factory):
    root = tmp_path_factory.mktemp("findings")
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(ROOT))
        for target, iut in (("bridge", "python:fixtures.mutants.fuzz_nan_bridge:Handler"),
                            ("reader", "python:fixtures.mutants.fuzz_reader_skips:Reader")):
            result = Campaign(CampaignConfig(iut=iut, target=target, cases=2000, seed=0, findings=str(root),
                                             progress=False)).run()
            assert result.findings, target
    return root


def test_bridge_and_reader_findings_become_vectors_the_mutants_fail(fuzz_findings, tmp_path, capsys, c_build):
    vectors = tmp_path / "vectors"
    shutil.copytree(VECTORS, vectors)
    found = FindingStore(fuzz_findings).all()
    bridge = next(f for f in found if f.target == "bridge")
    readers = [f for f in found if f.target == "reader"]
    for f in [bridge, *readers]:
        assert main(["vectors", "promote", f.id, "--findings", str(fuzz_findings), "--vectors", str(vectors)]) == 0
    out = capsys.readouterr().out
    tc = int(re.search(rf"promoted finding {bridge.id} to bridge_dex3.json tcId (\d+) \(BridgeInvalidTest\)", out)[1])
    assert tc in _iut_problems(vectors / "bridge_dex3.json", "python:fixtures.mutants.fuzz_nan_bridge:Handler")
    assert _iut_problems(vectors / "bridge_dex3.json", REF) == set()
    doc = _doc(vectors / "stream.json")
    promoted = [t for t in doc["testGroups"][0]["tests"] if P.FLAG in t["flags"]]
    assert len(promoted) == len({f.case["chunks"] and "".join(f.case["chunks"]) for f in readers})
    own = [len(bytes.fromhex(c)) for c in readers[0].case["chunks"] if c]
    assert any(own in t["chunkings"] for t in promoted)
    code, text, (_, failed) = c_run(c_build, [vectors / "bridge_dex3.json", vectors / "stream.json"])
    assert code == 0 and failed == 0, text[-800:]
    before = (vectors / "meta" / "promoted.json").read_text()
    assert main(["vectors", "promote", bridge.id, "--findings", str(fuzz_findings), "--vectors", str(vectors)]) == 0
    assert "already promoted" in capsys.readouterr().out and (vectors / "meta" / "promoted.json").read_text() == before


def test_bridge_vector_takes_one_command_and_checks_the_expected_frames():
    doc = _doc(BRIDGE)
    t = next(t for g in doc["testGroups"] if g["type"] == "BridgeTest" for t in g["tests"] if "HalfCount" in t["flags"])
    pv = P.bridge_vector(t["handCmd"], "dex3", {"rounding": "nearest-away"}, t["byPolicy"][4]["frames"], "x")
    assert pv.file == "bridge_dex3.json" and pv.group == "BridgeTest"
    assert pv.test.data["byPolicy"] == t["byPolicy"] and pv.test.data["frames"] == t["frames"]
    with pytest.raises(P.Unsupported, match="not the frames the finding expected"):
        P.bridge_vector(t["handCmd"], "dex3", {}, t["byPolicy"][4]["frames"])  # truncate gives other frames
    broken = copy.deepcopy(t["handCmd"])
    broken["motor_cmd"][3]["q"] = "nan"
    pv = P.bridge_vector(broken, "dex3")
    assert pv.group == "BridgeInvalidTest" and pv.test.data["motor"] == 3 and pv.test.data["field"] == "q"


def test_a_finding_an_existing_stream_test_covers_adds_nothing(tmp_path, capsys):
    from conformance.fuzz.findings import Finding

    vectors = tmp_path / "vectors"
    shutil.copytree(VECTORS, vectors)
    t = _doc(STREAM)["testGroups"][0]["tests"][2]
    data = bytes.fromhex(t["stream"])
    root = tmp_path / "f"
    f = Finding(cls="differential", signature="differential:reader.feed:x", detail="", target="reader", iut="x",
                case={"chunks": [data.hex()], "tags": []}, expected={}, got={})
    FindingStore(root).save(f)
    assert main(["vectors", "promote", f.id, "--findings", str(root), "--vectors", str(vectors)]) == 0
    assert f"stream.json tcId {t['tcId']} already makes" in capsys.readouterr().out


def test_verify_reader_runs_the_stream_vectors_against_a_python_reader(capsys):
    assert main(["vectors", "verify", "--reader", "python:conformance.codec.reader:FrameReader"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"stream\.json +dex3-frame-stream +\d+ +\d+ +0  PASS", out) and "n/a  (not a stream file)" in out
    assert main(["vectors", "verify", "--reader", "python:fixtures.mutants.fuzz_reader_skips:Reader", str(STREAM)]) == 1
    assert "stream.json tcId" in capsys.readouterr().out
    assert main(["vectors", "verify", "--reader", "process:./x"]) == 2
    assert main(["vectors", "verify", "--reader", "python:no_such_module_here:R"]) == 3


def test_a_reader_that_raises_fails_the_test_not_the_run():
    class Crashes:
        def feed(self, data):
            if b"\xfe" in data:
                raise RuntimeError("boom")
            return []

        def close(self):
            return []

    problems = stream_file.reader_problems(_doc(STREAM), Crashes)
    assert problems and all("raised RuntimeError: boom" in p.message for p in problems)
    assert len({p.tc_id for p in problems}) == len(problems)


def test_the_reader_that_decided_early_fails_only_the_straddling_header_vector():
    from fixtures.mutants.fuzz_reader_decides_early import Reader

    doc = _doc(STREAM)
    failing = {p.tc_id for p in stream_file.reader_problems(doc, Reader)}
    flags = {t["tcId"]: t["flags"] for t in doc["testGroups"][0]["tests"]}
    assert failing and all("HeaderAtCandidateEnd" in flags[i] for i in failing)
