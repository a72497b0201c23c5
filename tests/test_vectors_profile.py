"""Issue 19: golden vectors for your own profile (vectors generate --profile P --out DIR).

The user profile here is a copy of the shipped dex3.toml on the rotor side with gear ratio 10,
nearest-even rounding and strict saturation, made the way docs/scaling.md tells a user to make
one. The independent C implementation in fixtures/c checks the generated set.
"""

import hashlib
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from conformance.cli import main

ROOT = Path(__file__).resolve().parents[1]
VECTORS = ROOT / "vectors"
DEX3_TOML = ROOT / "conformance" / "data" / "profiles" / "dex3.toml"
C_DIR = ROOT / "fixtures" / "c"
REF = "python:conformance.shim.reference:ReferenceHandler"
PROFILE_FILES = ("scaling_my-rotor.json", "bridge_my-rotor.json")


def rotor_toml(path: Path, gear: str = "10.0") -> Path:
    text = DEX3_TOML.read_text("utf-8")
    for key, value in (("name", '"my-rotor"'), ("side", '"rotor"'), ("gear_ratio", gear),
                       ("rounding", '"nearest-even"'), ("saturation", '"strict"')):
        text, n = re.subn(rf"^{key} = .*$", f"{key} = {value}", text, count=1, flags=re.MULTILINE)
        assert n == 1, key
    path.write_text(text, "utf-8")
    return path


def generate(profile: Path | str, out: Path) -> int:
    return main(["vectors", "generate", "--profile", str(profile), "--out", str(out)])


def snapshot(d: Path) -> dict[str, bytes]:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def rotor(tmp_path_factory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("rotor")
    toml = rotor_toml(d / "my-rotor.toml")
    out = d / "vectors"
    assert generate(toml, out) == 0
    return toml, out


def run_suite(tmp_path: Path, *args: str) -> tuple[int, dict[str, dict]]:
    report = tmp_path / "report.json"
    code = main(["run", "--iut", REF, "--no-progress", "-k", "VEC", *args, "--report-json", str(report)])
    results = json.loads(report.read_text())["results"] if report.exists() else []
    return code, {r["id"]: r for r in results}


def test_the_profile_files_name_their_profile_and_the_others_are_the_projects(rotor):
    toml, out = rotor
    digest = hashlib.sha256(toml.read_bytes()).hexdigest()
    for name in PROFILE_FILES:
        doc = json.loads((out / name).read_text())
        assert doc["profile"] == {"name": "my-rotor", "source": "file:my-rotor.toml", "sha256": digest}
        assert any(digest in line for line in doc["header"])
    scaling = json.loads((out / "scaling_my-rotor.json").read_text())
    kp = next(g for g in scaling["testGroups"] if g["field"] == "k_pos")
    assert kp["side"] == "rotor" and kp["gearRatio"] == 10.0 and kp["scale"] == 1280000.0 * (1.0 / 100.0)
    assert {g["rounding"] for g in scaling["testGroups"]} == {"nearest-even"}
    independent = [p.name for p in VECTORS.glob("*.json") if not p.name.startswith(("scaling_", "bridge_"))]
    assert len(independent) >= 7
    for name in independent:
        assert (out / name).read_bytes() == (VECTORS / name).read_bytes(), name
    assert not list(out.glob("scaling_dex3.json")) and not list(out.glob("bridge_dex3.json"))


def test_reruns_are_byte_identical_and_keep_the_tcids(rotor, tmp_path, monkeypatch):
    toml, out = rotor
    before = snapshot(out)
    assert generate(toml, out) == 0
    assert snapshot(out) == before
    # a fresh directory, from another working directory, with the TOML somewhere else: same bytes
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    shutil.copyfile(toml, elsewhere / "my-rotor.toml")
    monkeypatch.chdir(elsewhere)
    assert generate("my-rotor.toml", tmp_path / "fresh") == 0
    assert snapshot(tmp_path / "fresh") == before
    # the registry keeps a file's ids: a test removed from the file keeps its id when it comes back
    reg = json.loads((out / "meta" / "tcids.json").read_text())["files"]["scaling_my-rotor.json"]
    assert sorted(reg.values()) == list(range(1, len(reg) + 1))
    doc = json.loads((out / "scaling_my-rotor.json").read_text())
    assert all(reg_id in reg.values() for reg_id in (t["tcId"] for g in doc["testGroups"] for t in g["tests"]))


def test_the_shipped_profile_reproduces_the_projects_own_files(tmp_path):
    assert generate("dex3", tmp_path / "v") == 0
    assert snapshot(tmp_path / "v") == snapshot(VECTORS)


def test_generate_profile_needs_out_and_a_readable_profile(tmp_path, capsys):
    assert main(["vectors", "generate", "--profile", "dex3"]) == 2
    assert "needs --out DIR" in capsys.readouterr().err
    assert generate(tmp_path / "missing.toml", tmp_path / "v") == 2
    assert "cannot read profile file" in capsys.readouterr().err
    assert not (tmp_path / "v").exists()


def test_the_c_implementation_verifies_the_rotor_set(rotor, tmp_path):
    _, out = rotor
    build = tmp_path / "build"
    p = subprocess.run(["make", "--no-print-directory", "-s", "-C", str(C_DIR), f"BUILD={build}",
                        f"{build}/vectors_runner"], capture_output=True, text=True, timeout=180, check=False)
    assert p.returncode == 0, p.stderr
    files = sorted(out.glob("*.json"))
    r = subprocess.run([str(build / "vectors_runner"), *map(str, files)], capture_output=True, text=True,
                       timeout=60, check=False)
    assert r.returncode == 0, r.stdout[-2000:]
    for name in PROFILE_FILES:
        n = json.loads((out / name).read_text())["numberOfTests"]
        assert f"{name}: {n} passed, 0 failed" in r.stdout
    # and it is not fooled: a scale the rotor profile does not give fails every test of its group
    doc = json.loads((out / "scaling_my-rotor.json").read_text())
    g = next(g for g in doc["testGroups"] if g["field"] == "k_pos")
    g["gearRatio"] = 20.0
    bad = tmp_path / "scaling_my-rotor.json"
    bad.write_text(json.dumps(doc), "utf-8")
    r = subprocess.run([str(build / "vectors_runner"), str(bad)], capture_output=True, text=True, timeout=60,
                       check=False)
    assert r.returncode == 1 and "scaleBits differ" in r.stdout


def test_run_with_the_profiles_vectors_skips_no_vec_check(rotor, tmp_path):
    toml, out = rotor
    code, r = run_suite(tmp_path, "--profile", str(toml), "--vectors", str(out))
    assert code == 0
    vec = {k: v for k, v in r.items() if k.startswith("VEC-")}
    assert len(vec) >= 7 and all(v["verdict"] == "passed" for v in vec.values()), vec
    assert "scaling_my-rotor.json" in vec["VEC-004"]["message"] and "bridge_my-rotor.json" in vec["VEC-007"]["message"]


def test_run_without_the_profiles_vectors_says_how_to_make_them(rotor, tmp_path):
    toml, _ = rotor
    code, r = run_suite(tmp_path, "--profile", str(toml), "--vectors", str(VECTORS))
    assert r["VEC-004"]["verdict"] == "skipped" and "vectors generate --profile" in r["VEC-004"]["message"]


def test_vectors_for_another_profile_are_refused(rotor, tmp_path, capsys):
    toml, out = rotor
    other = rotor_toml(tmp_path / "my-rotor.toml", gear="12.0")  # same name, another TOML
    code, _ = run_suite(tmp_path, "--profile", str(other), "--vectors", str(out), "--check", "VEC-004")
    err = capsys.readouterr().err
    assert code == 2 and "refused" in err and "was generated for profile 'my-rotor'" in err
    assert main(["vectors", "verify", "--dir", str(out), "--profile", str(other)]) == 2
    assert "refused" in capsys.readouterr().err
    assert main(["vectors", "verify", "--dir", str(out), "--profile", str(other), "--iut", REF]) == 2
    assert main(["vectors", "verify", "--dir", str(out)]) == 2
    assert "give its TOML with --profile PATH" in capsys.readouterr().err
    assert main(["vectors", "verify", "--dir", str(VECTORS), "--profile", str(toml)]) == 2  # dex3's files
    assert main(["vectors", "verify", "--dir", str(out), "--profile", str(toml)]) == 0
    assert main(["vectors", "verify", "--dir", str(out), "--profile", str(toml), "--iut", REF]) == 0


def test_a_profile_file_judges_an_iut_by_that_profile(rotor, tmp_path):
    toml, out = rotor
    # a mutant that truncates where the user's profile says nearest-even
    code, r = run_suite(tmp_path, "--profile", str(toml), "--vectors", str(out), "--iut",
                        "python:fixtures.mutants.codec_truncates_under_nearest:Handler")
    assert code == 1 and r["VEC-004"]["verdict"] == "failed" and r["VEC-007"]["verdict"] == "failed"


def test_a_bridge_finding_promoted_into_the_profiles_directory_survives_regeneration(tmp_path, monkeypatch, capsys):
    from conformance.fuzz.findings import Finding, FindingStore

    monkeypatch.chdir(tmp_path)
    toml = rotor_toml(tmp_path / "my-rotor.toml")
    assert generate("my-rotor.toml", tmp_path / "v") == 0
    cmd = {"motor_cmd": [{"mode": 0x10 + i, "q": 0.0, "dq": 0.0, "tau": 0.5 if i == 3 else 0.0, "kp": 0.0,
                          "kd": 0.0, "reserve": 0} for i in range(7)], "reserve": [0, 0, 0, 0]}
    f = Finding(cls="differential", signature="differential:bridge.cmd_to_frames:x", detail="", target="bridge",
                iut="x", case={"op": "bridge.cmd_to_frames", "args": {"profile": toml.name, "hand_cmd": cmd},
                               "tags": []}, expected={}, got={}, profile=toml.name)
    FindingStore(tmp_path / "f").save(f)
    assert main(["vectors", "promote", f.id, "--findings", "f", "--vectors", "v"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"to bridge_my-rotor\.json tcId \d+ \(BridgeTest\)", out) and "PASS" in out
    before = snapshot(tmp_path / "v")
    assert generate("my-rotor.toml", tmp_path / "v") == 0
    assert snapshot(tmp_path / "v") == before
    assert not (tmp_path / "v" / "bridge_dex3.json").exists()
