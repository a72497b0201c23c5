"""Issue 3: generation is deterministic; tcIds are given out by an append-only registry."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conformance.cli import main
from conformance.vectors.generate import render
from conformance.vectors.registry import FILE_NAME, Registry

VECTORS = Path(__file__).resolve().parent.parent / "vectors"


def _committed() -> dict[str, str]:
    return {p.relative_to(VECTORS).as_posix(): p.read_text("utf-8") for p in VECTORS.rglob("*.json")}


def test_regeneration_into_a_temp_dir_is_byte_identical_to_the_committed_files(tmp_path):
    assert main(["vectors", "generate", "--out", str(tmp_path), "--from", str(VECTORS)]) == 0
    fresh = {p.relative_to(tmp_path).as_posix(): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    committed = {rel: (VECTORS / rel).read_bytes() for rel in _committed()}
    assert sorted(fresh) == sorted(committed), "vectors/ holds files the generator does not write, or misses some"
    changed = [rel for rel in fresh if fresh[rel] != committed[rel]]
    assert not changed, (f"regenerate with `dex3-conformance vectors generate` and commit: {changed}; if a published "
                         "test changed meaning, record an erratum (conformance/vectors/errata.py, docs/vectors.md)")


_RENDER_IN_CHILD = """
import json, sys
from pathlib import Path
from conformance.vectors.generate import render
from conformance.vectors.registry import Registry
reg = Registry.load(Path(sys.argv[1])) if sys.argv[1] else Registry()
json.dump(render(reg), sys.stdout)
"""


@pytest.mark.parametrize("registry", ["committed", "empty"])
def test_render_is_a_pure_function_of_the_registry(registry):
    """render() here equals render() in a second interpreter with another hash seed (set and dict
    iteration order, ids, time and environment cannot leak into the output unnoticed)."""
    path = VECTORS / FILE_NAME if registry == "committed" else None
    here = render(Registry.load(path) if path else Registry())
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    child = subprocess.run([sys.executable, "-c", _RENDER_IN_CHILD, str(path) if path else ""], env=env,
                           capture_output=True, text=True, timeout=120, check=True)
    assert json.loads(child.stdout) == here
    if path:  # the registry part of the output is the committed registry, byte for byte
        assert here[FILE_NAME] == (VECTORS / FILE_NAME).read_text("utf-8")


def _reject(name: str) -> None:
    raise ValueError(f"non-JSON constant {name}")


def test_texts_are_canonical_json_with_a_trailing_newline():
    for rel, text in _committed().items():
        assert text.endswith("}\n") and "\r" not in text, rel
        assert text.isascii(), rel
        json.loads(text, parse_constant=_reject)  # strict JSON: no NaN / Infinity literals


def test_a_new_key_gets_the_next_free_id_and_old_keys_keep_theirs():
    reg = Registry({"x.json": {"a": 1, "b": 2, "retired": 3}})
    ids = reg.assign("x.json", ["new", "b", "a", "newer"])
    assert ids == {"new": 4, "b": 2, "a": 1, "newer": 5}
    assert reg.files["x.json"]["retired"] == 3  # a retired key keeps its id, never reused
    assert Registry().assign("y.json", ["p", "q"]) == {"p": 1, "q": 2}


def test_every_committed_tcid_is_the_registrys_id_for_its_key():
    reg = Registry.load(VECTORS / FILE_NAME)
    for name, keys in reg.files.items():
        doc = json.loads((VECTORS / name).read_text("utf-8"))
        ids = [t["tcId"] for g in doc["testGroups"] for t in g["tests"]]
        assert len(ids) == len(set(ids)) == doc["numberOfTests"], name
        assert set(ids) <= set(keys.values()), name
        assert len(set(keys.values())) == len(keys), name
