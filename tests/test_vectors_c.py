"""Issue 3: the independent C codec (fixtures/c) checks every vector it covers; any disagreement fails.

The build is part of the test: if the C runner does not compile, this fails rather than skips.
"""

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
VECTORS = ROOT / "vectors"
C_DIR = ROOT / "fixtures" / "c"
C_ALGORITHMS = {"dex3-ris-mode", "unitree-crc32-core", "dex3-motor-cmd-frame", "dex3-scaling",
                "dex3-hand-cmd-cdr", "dex3-hand-state-cdr", "dex3-bridge", "dex3-frame-stream"}

# Disagreements that are bugs of the Python reference, reported and left for its owner to fix
# (see docs/vectors.md, "Known issues"). The vectors carry the reference's answer; when the
# reference is fixed, regenerate, record an erratum for these tcIds and empty this set.
# (file, tcId) pairs where the reference is known to be wrong and the C implementation right.
# Empty: the last one (nearest-away of -0.49999999999999994) is fixed and recorded as an erratum.
KNOWN_REFERENCE_BUGS: set[tuple[str, int]] = set()


@pytest.fixture(scope="module")
def runner(tmp_path_factory) -> Path:
    if shutil.which("make") is None or shutil.which("cc") is None:
        pytest.fail("make and cc are needed to build the C vector runner")
    build = tmp_path_factory.mktemp("cbuild")
    p = subprocess.run(["make", "--no-print-directory", "-C", str(C_DIR), f"BUILD={build}",
                        f"{build}/vectors_runner"], capture_output=True, text=True, timeout=120, check=False)
    assert p.returncode == 0, f"C vector runner did not build:\n{p.stdout}\n{p.stderr}"
    return build / "vectors_runner"


def _run(runner: Path, files: list[Path]) -> tuple[subprocess.CompletedProcess, set, tuple[int, int]]:
    p = subprocess.run([str(runner), *map(str, files)], capture_output=True, text=True, timeout=60, check=False)
    last = p.stdout.strip().splitlines()[-1]
    m = re.fullmatch(r"(\d+) passed, (\d+) failed", last)
    assert m, f"last line is {last!r}"
    failures = {(f, int(t)) for f, t in re.findall(r"^FAIL (\S+) tcId (\d+):", p.stdout, re.MULTILINE)}
    return p, failures, (int(m.group(1)), int(m.group(2)))


def _expected_count(files: list[Path]) -> int:
    docs = [json.loads(f.read_text("utf-8")) for f in files]
    return sum(d["numberOfTests"] for d in docs if d["algorithm"] in C_ALGORITHMS)


def test_the_c_codec_agrees_with_every_vector_it_covers(runner):
    files = sorted(VECTORS.glob("*.json"))
    p, failures, (passed, failed) = _run(runner, files)
    assert failures == KNOWN_REFERENCE_BUGS, p.stdout[-3000:]
    assert failed == len(KNOWN_REFERENCE_BUGS)
    assert passed + failed == _expected_count(files)  # nothing silently skipped
    assert p.returncode == (1 if failed else 0)


def test_the_runner_fails_on_a_wrong_vector(runner, tmp_path):
    doc = json.loads((VECTORS / "frame.json").read_text("utf-8"))
    t = doc["testGroups"][0]["tests"][0]
    t["fields"]["pos_des"] ^= 1
    bad = tmp_path / "frame.json"
    bad.write_text(json.dumps(doc), "utf-8")
    p, failures, (_, failed) = _run(runner, [bad])
    assert failures == {("frame.json", t["tcId"])} and failed == 1 and p.returncode == 1


def test_the_make_target_prints_the_summary_last(runner):
    p = subprocess.run(["make", "--no-print-directory", "-s", "-C", str(C_DIR), f"BUILD={runner.parent}",
                        "vectors-check"], capture_output=True, text=True, timeout=120, check=False)
    assert re.fullmatch(r"\d+ passed, \d+ failed", p.stdout.strip().splitlines()[-1])


def test_the_runner_checks_nan_payloads_bit_for_bit(runner, tmp_path):
    text = (VECTORS / "hand_cmd.json").read_text("utf-8")
    assert '"f32:7f800001"' in text
    doc = json.loads(text)
    t = next(t for g in doc["testGroups"] for t in g["tests"] if "NanPayload" in t["flags"])
    t["message"]["motor_cmd"][0]["q"] = "f32:7fc00001" if t["message"]["motor_cmd"][0]["q"] != "f32:7fc00001" \
        else "f32:7fc00000"
    bad = tmp_path / "hand_cmd.json"
    bad.write_text(json.dumps(doc), "utf-8")
    _, failures, _ = _run(runner, [bad])
    assert failures == {("hand_cmd.json", t["tcId"])}


def test_verify_iut_runs_the_vectors_through_the_c_shim(runner):
    from conformance.adapters.spec import open_iut
    from conformance.vectors.verify import vector_files, verify_iut

    shim = runner.parent / "dex3_shim"
    p = subprocess.run(["make", "--no-print-directory", "-s", "-C", str(C_DIR), f"BUILD={runner.parent}", str(shim)],
                       capture_output=True, text=True, timeout=120, check=False)
    assert p.returncode == 0, p.stderr
    with open_iut(f"process:{shim}") as iut:
        ops = iut.hello().ops
        reports = [verify_iut(f, iut, ops) for f in vector_files(VECTORS)]
    failures = {(x.file, x.tc_id) for r in reports for x in r.problems}
    assert failures == KNOWN_REFERENCE_BUGS
    assert sum(r.passed for r in reports) > 1000
