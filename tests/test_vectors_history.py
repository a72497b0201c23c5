"""Issue 3: an existing tcId never changes meaning; the committed files are held against git history."""

import copy
import json
import shutil
import subprocess
from pathlib import Path

import pytest

from conformance.vectors.history import check_history, compare_files, compare_registries
from conformance.vectors.registry import Registry
from conformance.vectors.verify import vector_files

VECTORS = Path(__file__).resolve().parent.parent / "vectors"
FRAME = json.loads((VECTORS / "frame.json").read_text("utf-8"))


def _first(doc):
    return doc["testGroups"][0]["tests"][0]


def _git_out(*args):
    p = subprocess.run(["git", *args], cwd=VECTORS, capture_output=True, text=True, timeout=30, check=False)
    return p.stdout.strip() if p.returncode == 0 else None


def test_the_committed_vectors_keep_their_meaning_against_git():
    """Fails, never passes vacuously, when there is nothing to compare: outside a git work tree,
    in a shallow clone (.ci/run deepens CI's clone; `git fetch --unshallow` does it by hand), or
    when no vector file has an earlier differing version to be held against."""
    assert _git_out("rev-parse", "--show-toplevel"), "vectors/ is not in a git work tree: tcId stability cannot be checked"
    assert _git_out("rev-parse", "--is-shallow-repository") == "false", \
        "shallow clone: the vectors' history is cut off (run `git fetch --unshallow`)"
    names = [p.name for p in vector_files(VECTORS)]
    problems, notes = check_history(VECTORS, names)
    assert not problems, [str(p) for p in problems[:5]]
    compared = [n for n in names if f"{n}: no previous version" not in notes]
    assert compared, f"no vector file had a previous version to compare with: {notes}"


def test_a_reworded_comment_is_free():
    new = copy.deepcopy(FRAME)
    _first(new)["comment"] = "reworded"
    assert compare_files("frame.json", FRAME, new) == []


def test_a_changed_expected_value_needs_an_erratum():
    new = copy.deepcopy(FRAME)
    _first(new)["fields"]["k_pos"] ^= 1
    [p] = compare_files("frame.json", FRAME, new)
    assert p.tc_id == _first(FRAME)["tcId"] and "erratum" in p.message
    new["errata"].append({"tcIds": [_first(FRAME)["tcId"]], "kind": "changed", "since": "0.2.0", "reason": "x"})
    assert compare_files("frame.json", FRAME, new) == []


@pytest.mark.parametrize("change", ["result", "flags", "group"])
def test_result_flags_and_group_parameters_are_part_of_the_meaning(change):
    new = copy.deepcopy(FRAME)
    if change == "result":
        _first(new)["result"] = "acceptable"
    elif change == "flags":
        _first(new)["flags"].append("Extreme")
    else:
        new["testGroups"][0]["header"] = "eefe"
    assert compare_files("frame.json", FRAME, new)


def test_a_removed_test_needs_a_retired_erratum_and_errata_are_append_only():
    new = copy.deepcopy(FRAME)
    gone = new["testGroups"][0]["tests"].pop(0)
    assert compare_files("frame.json", FRAME, new)
    new["errata"].append({"tcIds": [gone["tcId"]], "kind": "changed", "since": "0.2.0", "reason": "x"})
    assert compare_files("frame.json", FRAME, new)  # 'changed' does not retire
    new["errata"].append({"tcIds": [gone["tcId"]], "kind": "retired", "since": "0.2.0", "reason": "x"})
    assert compare_files("frame.json", FRAME, new) == []
    assert compare_files("frame.json", new, FRAME)  # dropping the errata again is refused


def test_renumbering_fails():
    old = Registry({"a.json": {"k1": 1, "k2": 2}})
    assert compare_registries(old, Registry({"a.json": {"k1": 1, "k2": 2, "k3": 3}})) == []
    assert compare_registries(old, Registry({"a.json": {"k1": 2, "k2": 1}}))
    assert compare_registries(old, Registry({"a.json": {"k1": 1}}))
    assert compare_registries(Registry(), Registry({"a.json": {"k1": 1, "k2": 1}}))


def _git(cwd, *args):
    subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True,
                   env={"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
                        "GIT_COMMITTER_EMAIL": "t@t", "HOME": str(cwd), "PATH": "/usr/bin:/bin"})


def test_in_a_fresh_clone_the_last_commit_is_held_against_the_one_before(tmp_path):
    repo = tmp_path / "r"
    shutil.copytree(VECTORS, repo / "vectors")
    _git(repo, "init", "-q")
    _git(repo, "add", ".")
    _git(repo, "commit", "-q", "-m", "first")
    names = ["frame.json"]
    assert check_history(repo / "vectors", names)[0] == []  # the very first commit: nothing to compare
    p = repo / "vectors" / "frame.json"
    doc = json.loads(p.read_text("utf-8"))
    _first(doc)["fields"]["k_pos"] ^= 1
    p.write_text(json.dumps(doc, indent=2) + "\n", "utf-8")
    assert check_history(repo / "vectors", names)[0]  # uncommitted change: against HEAD
    _git(repo, "commit", "-q", "-am", "silently change an expected value")
    clone = tmp_path / "clone"
    _git(tmp_path, "clone", "-q", str(repo), str(clone))
    [problem] = check_history(clone / "vectors", names)[0]  # CI: HEAD against HEAD~1
    assert problem.tc_id == _first(doc)["tcId"]
