"""docs/vectors.md: the Python and C examples work as printed (run from the repository root)."""

import json
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = (ROOT / "docs" / "vectors.md").read_text("utf-8")


def _block(lang: str) -> str:
    blocks = re.findall(rf"^```{lang}\n(.*?)^```$", DOC, re.DOTALL | re.MULTILINE)
    assert len(blocks) == 1, f"expected one ```{lang} block in docs/vectors.md"
    return blocks[0]


def test_the_python_example_passes_on_the_committed_vectors(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    exec(compile(_block("python"), "docs/vectors.md", "exec"), {"__name__": "example"})  # noqa: S102
    assert capsys.readouterr().out.strip().endswith("0 failed")


def test_the_c_example_compiles_and_passes(tmp_path):
    src = tmp_path / "example.c"
    src.write_text(_block("c"), "utf-8")
    build = tmp_path / "build"
    subprocess.run(["make", "--no-print-directory", "-s", "-C", str(ROOT / "fixtures" / "c"), f"BUILD={build}",
                    f"{build}/libdex3.a"], check=True, capture_output=True, timeout=120)
    exe = tmp_path / "example"
    p = subprocess.run(["cc", "-std=c11", "-Wall", "-Wextra", "-Werror", f"-I{ROOT / 'fixtures' / 'c'}", "-o",
                        str(exe), str(src), str(build / "libdex3.a"), "-lcjson", "-lm"],
                       capture_output=True, text=True, timeout=120, check=False)
    assert p.returncode == 0, p.stderr
    run = subprocess.run([str(exe)], cwd=ROOT, capture_output=True, text=True, timeout=30, check=False)
    n = json.loads((ROOT / "vectors" / "frame.json").read_text("utf-8"))["numberOfTests"]
    assert run.returncode == 0 and run.stdout.strip() == f"{n} passed, 0 failed", run.stdout[-500:]


def _tagged(lang: str, tag: str) -> str:
    blocks = re.findall(rf"^```{lang} {tag}\n(.*?)^```$", DOC, re.DOTALL | re.MULTILINE)
    assert len(blocks) == 1, f"expected one ```{lang} {tag} block in docs/vectors.md"
    return blocks[0]


def _your_profile(tmp_path: Path, c_source: str) -> subprocess.CompletedProcess:
    """The "Vectors for your profile" commands as printed, in a directory laid out like the
    repository root (the shipped TOML where the docs copy it from), the C test beside them."""
    import os
    import sys

    shipped = tmp_path / "conformance" / "data" / "profiles"
    shipped.mkdir(parents=True)
    (shipped / "dex3.toml").write_bytes((ROOT / "conformance" / "data" / "profiles" / "dex3.toml").read_bytes())
    (tmp_path / "my_scaling_test.c").write_text(c_source, "utf-8")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    return subprocess.run(["bash", "-e", "-c", _tagged("sh", "your-profile")], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300, check=False)


def test_the_your_profile_example_runs_and_the_users_c_test_passes(tmp_path):
    p = _your_profile(tmp_path, _tagged("c", "your-profile"))
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    doc = json.loads((tmp_path / "my-vectors" / "scaling_my-rotor.json").read_text("utf-8"))
    assert doc["profile"]["name"] == "my-rotor" and doc["profile"]["source"] == "file:my-rotor.toml"
    n = sum(len(g["tests"]) for g in doc["testGroups"] if g["type"] != "ScaleFromRawTest")
    assert p.stdout.strip().splitlines()[-1] == f"{n} passed, 0 failed"


def test_the_users_c_test_catches_a_firmware_that_truncates(tmp_path):
    source = _tagged("c", "your-profile")
    assert "rint(value" in source
    p = _your_profile(tmp_path, source.replace("rint(value", "trunc(value"))
    assert p.returncode != 0 and re.search(r"\d+ passed, [1-9]\d* failed", p.stdout), p.stdout[-1000:]
