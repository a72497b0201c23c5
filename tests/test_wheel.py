"""The harness installed the way users install it: a wheel in a fresh virtual environment, used
from a directory outside the repository (issue 14).

One module-scoped build (``python -m build``: the sdist, then the wheel from the sdist) and one
fresh environment, made by running the README's "Use it in your own CI" script verbatim from an
empty directory. Offline: the build runs without isolation (setuptools and wheel come from the
test extras) and pip installs from ``.wheelhouse/``, the dependencies' wheels that
``./bootstrap.sh test`` downloads (PIP_NO_INDEX, PIP_FIND_LINKS), so the test needs no network.
Everything after that uses only the installed wheel: no editable install, no source tree on the
path (each command runs with a clean environment, so the checkout cannot leak in).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shlex
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
C_SHIM = ROOT / "fixtures" / "c" / "build" / "dex3_shim"
WHEELHOUSE = ROOT / ".wheelhouse"  # made by ./bootstrap.sh test

pytestmark = pytest.mark.slow


def readme_ci_script() -> str:
    """The sh block of the README's "Use it in your own CI" section: what users copy."""
    text = (ROOT / "README.md").read_text("utf-8")
    section = text.split("## Use it in your own CI", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```sh\n(.*?)```", section, re.S)
    assert len(blocks) == 1, "the section must hold exactly one sh block: the CI script"
    return blocks[0]


def _env(**extra: str) -> dict[str, str]:
    """A user's environment: no PYTHONPATH, no virtual environment of ours, not in the checkout."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTEST_ADDOPTS")}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if not p.startswith(str(ROOT)))
    env.update(PIP_NO_INDEX="1", PIP_FIND_LINKS=str(WHEELHOUSE), PIP_DISABLE_PIP_VERSION_CHECK="1")
    env.update(extra)
    return env


def _run(cmd: list[str], cwd: Path, timeout: float, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, cwd=cwd, env=_env(**env), capture_output=True, text=True, timeout=timeout)


def _wheel_contents(path: Path) -> dict[str, str]:
    """name -> sha256 of every file in a wheel, except RECORD (which lists the hashes itself)."""
    with zipfile.ZipFile(path) as z:
        return {n: hashlib.sha256(z.read(n)).hexdigest() for n in z.namelist() if not n.endswith("/RECORD")}


@pytest.fixture(scope="module")
def dists(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    assert (WHEELHOUSE / ".stamp").is_file(), "no .wheelhouse: ./bootstrap.sh test downloads it"
    out = tmp_path_factory.mktemp("dist")
    # python -m build with no flags builds the sdist, then the wheel *from the sdist*
    proc = _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out), str(ROOT)], out, 600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    direct = tmp_path_factory.mktemp("direct")
    proc = _run([sys.executable, "-m", "build", "--no-isolation", "--wheel", "--outdir", str(direct), str(ROOT)],
                direct, 600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    (wheel,), (sdist,), (direct_wheel,) = out.glob("*.whl"), out.glob("*.tar.gz"), direct.glob("*.whl")
    return {"wheel": wheel, "sdist": sdist, "direct": direct_wheel}


@pytest.fixture(scope="module")
def user(dists: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """An empty directory outside the repository after the README's CI script ran there against
    the C shim: the script's own venv is then the installed harness for the other tests."""
    assert C_SHIM.is_file(), "fixtures/c/build/dex3_shim is built by the README's commands (bootstrap.sh)"
    home = tmp_path_factory.mktemp("user-project")
    assert not str(home).startswith(str(ROOT))
    script = home / "dex3-ci.sh"
    script.write_text(readme_ci_script(), "utf-8")
    proc = _run(["sh", str(script)], home, 600, HARNESS=str(dists["wheel"]), IUT=f"process:{shlex.quote(str(C_SHIM))}")
    return {"home": home, "proc": proc, "bin": home / ".dex3-venv" / "bin"}


def test_the_wheel_ships_the_vectors_catalogue_profiles_and_idl(dists: dict[str, Path]) -> None:
    names = set(_wheel_contents(dists["wheel"]))
    shipped_vectors = {p.relative_to(ROOT / "vectors").as_posix() for p in (ROOT / "vectors").rglob("*.json")}
    assert shipped_vectors, "the repository has no vectors/"
    assert {f"conformance/golden/{n}" for n in shipped_vectors} <= names
    for needed in ("conformance/data/checks.toml", "conformance/data/frame.toml", "conformance/data/hand.toml",
                   "conformance/data/profiles/dex3.toml", "conformance/idl/unitree_hg.idl",
                   "conformance/idl/reference_ids.json"):
        assert needed in names


def test_the_sdist_builds_the_same_wheel(dists: dict[str, Path]) -> None:
    from_sdist, direct = _wheel_contents(dists["wheel"]), _wheel_contents(dists["direct"])
    assert from_sdist.keys() == direct.keys()
    assert {n for n in from_sdist if from_sdist[n] != direct[n]} == set()


def test_the_readme_ci_script_passes_against_the_c_shim(user: dict[str, object]) -> None:
    proc = user["proc"]
    assert isinstance(proc, subprocess.CompletedProcess)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    assert re.search(r"^dex3-conformance \d+\.\d+\.\d+$", proc.stdout, re.M)
    assert "mode.json" in proc.stdout and "sha256" in proc.stdout  # --version lists the vector files
    summary = proc.stdout.split("SUMMARY", 1)[1]
    assert "CONFORMANT" in summary and "skipped" not in summary.split("\nCONFORMANT", 1)[0]
    home = user["home"]
    assert isinstance(home, Path)
    suite = ET.parse(home / "dex3-junit.xml").getroot()
    assert int(suite.get("tests", "0")) > 30 and suite.get("skipped") == "0" and suite.get("errors") == "0"
    assert suite.get("failures") == "0"
    plugin = ET.parse(home / "dex3-pytest.xml").getroot()
    plugin = plugin.find("testsuite") if plugin.tag == "testsuites" else plugin
    assert plugin is not None
    cases = plugin.findall("testcase")
    assert len(cases) == int(suite.get("tests", "0"))  # every check a test item
    assert {c.get("name") for c in cases} >= {"VEC-001", "VEC-004", "FRAME-001"}
    assert plugin.get("skipped") == "0" and plugin.get("failures") == "0" and plugin.get("errors") == "0"


def _installed(user: dict[str, object], *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    home, bindir = user["home"], user["bin"]
    assert isinstance(home, Path) and isinstance(bindir, Path)
    return _run([str(bindir / "dex3-conformance"), *args], home, timeout)


def test_installed_harness_imports_from_site_packages_not_the_checkout(user: dict[str, object]) -> None:
    bindir = user["bin"]
    assert isinstance(bindir, Path)
    proc = _run([str(bindir / "python"), "-c", "import conformance, sys; print(conformance.__file__)"],
                Path(str(user["home"])), 60)
    assert proc.returncode == 0, proc.stderr
    assert "site-packages" in proc.stdout and not proc.stdout.startswith(str(ROOT))


def test_installed_run_against_a_python_shim_skips_nothing(user: dict[str, object]) -> None:
    python = Path(str(user["bin"])) / "python"
    proc = _installed(user, "run", "--iut", f"process:{shlex.quote(str(python))} -m conformance.shim_server",
                      "--no-progress", "--report-json", "py.json")
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    report = json.loads((Path(str(user["home"])) / "py.json").read_text())
    assert report["counts"]["skipped"] == 0 and report["counts"]["passed"] > 30


def test_installed_run_against_the_simulator_is_conformant_with_nothing_skipped(user: dict[str, object]) -> None:
    proc = _installed(user, "run", "--no-progress", "--report-json", "sim.json")
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    report = json.loads((Path(str(user["home"])) / "sim.json").read_text())
    assert report["conformant"] and report["counts"]["skipped"] == 0


def test_installed_vectors_verify_selfcheck_and_fuzz(user: dict[str, object]) -> None:
    verify = _installed(user, "vectors", "verify")
    assert verify.returncode == 0, verify.stdout[-3000:] + verify.stderr[-2000:]
    for name in ("mode.json", "crc.json", "frame.json", "scaling_dex3.json", "hand_cmd.json", "hand_state.json"):
        assert name in verify.stdout
    selfcheck = _installed(user, "selfcheck")
    assert selfcheck.returncode == 0, selfcheck.stdout + selfcheck.stderr
    fuzz = _installed(user, "fuzz", "--budget", "10s", "--seed", "1", timeout=120)
    assert fuzz.returncode == 0, fuzz.stdout[-3000:] + fuzz.stderr[-2000:]


def test_a_run_without_its_vectors_is_an_incomplete_installation_not_conformant(user: dict[str, object]) -> None:
    """Skipped MUST checks are never silent: with the shipped vectors gone the run exits 2 and
    says why, instead of CONFORMANT with VEC checks skipped."""
    home = Path(str(user["home"]))
    empty = home / "no-vectors"
    empty.mkdir(exist_ok=True)
    proc = _installed(user, "run", "--iut", f"process:{shlex.quote(str(C_SHIM))}", "--vectors", str(empty),
                      "-k", "VEC or MODE", "--no-progress")
    assert proc.returncode == 2, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "INCOMPLETE INSTALLATION" in proc.stdout and "CONFORMANT" not in proc.stdout.replace("NOT CONFORMANT", "")
    assert "VEC-001" in proc.stdout and "no golden vector file mode.json" in proc.stdout


def test_installed_vectors_for_a_profile_of_ones_own(user: dict[str, object]) -> None:
    """Issue 19 from an installed wheel: generate the vectors of a user profile (rotor side, gear
    ratio 10, nearest-even, strict), then run a Python shim under that profile with them: no VEC
    check is skipped, and the profile-dependent files carry the profile."""
    home = Path(str(user["home"]))
    text = (ROOT / "conformance" / "data" / "profiles" / "dex3.toml").read_text("utf-8")
    for key, value in (("name", '"my-rotor"'), ("side", '"rotor"'), ("gear_ratio", "10.0"),
                       ("rounding", '"nearest-even"'), ("saturation", '"strict"')):
        text = re.sub(rf"^{key} = .*$", f"{key} = {value}", text, count=1, flags=re.M)
    (home / "my-rotor.toml").write_text(text, "utf-8")
    gen = _installed(user, "vectors", "generate", "--profile", "my-rotor.toml", "--out", "my-vectors")
    assert gen.returncode == 0, gen.stdout[-2000:] + gen.stderr[-2000:]
    scaling = json.loads((home / "my-vectors" / "scaling_my-rotor.json").read_text())
    assert scaling["profile"]["name"] == "my-rotor"
    python = Path(str(user["bin"])) / "python"
    proc = _installed(user, "run", "--iut", f"process:{shlex.quote(str(python))} -m conformance.shim_server",
                      "--profile", "my-rotor.toml", "--vectors", "my-vectors", "-k", "VEC", "--no-progress",
                      "--report-json", "rotor.json")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    report = json.loads((home / "rotor.json").read_text())
    assert report["counts"]["skipped"] == 0 and {r["id"] for r in report["results"]} >= {"VEC-004", "VEC-007"}


def test_the_hypofuzz_engine_ships_and_says_which_extra_it_needs(dists: dict[str, Path],
                                                                 user: dict[str, object]) -> None:
    """fuzz --engine hypofuzz (issue 13): its tests are in the wheel; without the fuzz extra (not in
    this environment: the README's script installs the plain wheel) the verb says how to get it,
    exit 2, before anything starts."""
    assert "conformance/fuzz/hypofuzz_targets.py" in _wheel_contents(dists["wheel"])
    r = _installed(user, "fuzz", "--engine", "hypofuzz", "--budget", "1s")
    assert r.returncode == 2 and "pip install 'dex3-conformance[fuzz]'" in r.stderr, r.stdout + r.stderr
