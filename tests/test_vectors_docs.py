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
