"""The import graph of conformance/ keeps to the layers of docs/architecture.md (issue 10).

The layer table is read from docs/architecture.md (its one home). The graph is built from the
source with ast: every ``import`` and ``from ... import`` anywhere in a module counts (inside a
function, under ``if TYPE_CHECKING:``), relative imports resolved, ``from package import module``
an edge to that module. The test fails on a module circle, a package circle, an import from a
lower layer to a higher one, and a module that is in no layer; and the checker itself is shown
to fail on a planted violation of each kind.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"

# ---------------------------------------------------------------------------------------------
# ALLOW-LIST, for the branches of issue 10 not merged yet. Every entry is a violation that one of
# the other branches removes; the entry names that branch. The lead empties this list at merge:
# an entry that no longer matches a violation fails the test (so none outlives its fix).
#
# (importer module, imported module): imports from a lower layer to a higher one.
ALLOWED_UPWARD: dict[tuple[str, str], str] = {
}
# Module circles (the modules of one strongly connected component).
ALLOWED_CIRCLES: dict[frozenset[str], str] = {
}
# ---------------------------------------------------------------------------------------------


def read_layers(text: str) -> dict[str, int]:
    """Package or top-level module name (``codec``, ``safety``, ``__init__``) -> its layer, from
    the markdown table under the heading "Layers" (rows ``| N | `a/`, `b.py` |``)."""
    section = text.split("## Layers", 1)
    if len(section) != 2:
        raise ValueError("docs/architecture.md has no '## Layers' section")
    out: dict[str, int] = {}
    for line in section[1].splitlines():
        m = re.fullmatch(r"\|\s*(\d+)\s*\|(.*)\|\s*", line)
        if m is None:
            if out and not line.startswith("|"):
                break  # the table ended
            continue
        for token in re.findall(r"`([^`]+)`", m.group(2)):
            name = token.removeprefix("conformance/").removesuffix("/").removesuffix(".py")
            if name in out and out[name] != int(m.group(1)):
                raise ValueError(f"{token} is in two layers")
            out[name] = int(m.group(1))
    if not out:
        raise ValueError("docs/architecture.md's layer table is empty")
    return out


def module_names(root: Path) -> dict[str, Path]:
    mods = {}
    for p in sorted((root / "conformance").rglob("*.py")):
        parts = p.relative_to(root).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = p
    return mods


def _imported(name: str, path: Path, node: ast.Import | ast.ImportFrom, mods: dict[str, Path]) -> Iterable[str]:
    if isinstance(node, ast.Import):
        yield from (a.name for a in node.names)
        return
    base = node.module or ""
    if node.level:
        pkg = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        pkg = pkg[:len(pkg) - (node.level - 1)]
        base = ".".join(pkg + ([node.module] if node.module else []))
    for a in node.names:
        sub = f"{base}.{a.name}"
        yield sub if sub in mods else base


def import_graph(root: Path) -> dict[str, set[str]]:
    """Module -> the modules of conformance it imports (anywhere in its source)."""
    mods = module_names(root)
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        out = set()
        for node in ast.walk(ast.parse(path.read_text("utf-8"), str(path))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target in _imported(name, path, node, mods):
                    while target and target not in mods:  # conformance.x.y.Name -> conformance.x.y
                        target = target.rpartition(".")[0]
                    if target and target != name and (target == "conformance" or target.startswith("conformance.")):
                        out.add(target)
        graph[name] = out
    return graph


def package_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def circles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[frozenset[str]] = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph.get(start, ()))))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.add(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(frozenset(comp))
    return out


def problems(graph: dict[str, set[str]], layers: dict[str, int],
             upward_allowed: Iterable[tuple[str, str]] = (),
             circles_allowed: Iterable[frozenset[str]] = ()) -> list[str]:
    """Every breach of the layering, as sentences (empty when the graph keeps to it)."""
    upward_allowed, circles_allowed = set(upward_allowed), set(circles_allowed)
    out = []
    for m in sorted(graph):
        if package_of(m) not in layers:
            out.append(f"{m} is in no layer of docs/architecture.md (add its package to the table)")
    seen_upward = set()
    for a in sorted(graph):
        for b in sorted(graph[a]):
            la, lb = layers.get(package_of(a)), layers.get(package_of(b))
            if la is not None and lb is not None and lb > la:
                if (a, b) in upward_allowed:
                    seen_upward.add((a, b))
                else:
                    out.append(f"{a} (layer {la}) imports {b} (layer {lb}), a higher layer")
    found = circles(graph)
    for c in found:
        if c not in circles_allowed:
            out.append(f"module circle: {', '.join(sorted(c))}")
    packages: dict[str, set[str]] = {}
    for a, targets in graph.items():
        for b in targets:
            if package_of(a) != package_of(b) and (a, b) not in upward_allowed:
                packages.setdefault(package_of(a), set()).add(package_of(b))
    for c in circles(packages):
        out.append(f"package circle: {', '.join(sorted(c))}")
    out += [f"allowed upward import {a} -> {b} is gone: remove it from the allow-list"
            for a, b in sorted(upward_allowed - seen_upward)]
    out += [f"allowed module circle {sorted(c)} is gone: remove it from the allow-list"
            for c in circles_allowed - set(found)]
    return out


def test_the_import_graph_keeps_to_the_layers_of_docs_architecture() -> None:
    layers = read_layers(DOC.read_text("utf-8"))
    found = problems(import_graph(ROOT), layers, ALLOWED_UPWARD, ALLOWED_CIRCLES)
    assert found == [], "\n".join(found)


def test_every_allowed_violation_names_the_branch_that_removes_it() -> None:
    owners = set(ALLOWED_UPWARD.values()) | set(ALLOWED_CIRCLES.values())
    assert owners <= {"shim-core", "facts", "cli-errors"}, owners


def test_the_table_is_read_from_the_doc() -> None:
    layers = read_layers(DOC.read_text("utf-8"))
    assert layers["__init__"] == 0 < layers["idl"] < layers["checks"] < layers["adapters"] < layers["fuzz"]
    assert layers["fuzz"] < layers["vectors"] < layers["suite"] < layers["report"] < layers["cli"]
    assert layers["pytest_plugin"] == layers["cli"] and layers["shim_server"] == layers["sim"]
    with pytest.raises(ValueError, match="two layers"):
        read_layers("## Layers\n\n| layer | x |\n|---|---|\n| 0 | `a/` |\n| 1 | `a.py` |\n")


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in {"conformance/__init__.py": "", **files}.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return tmp_path


LAYERS = read_layers("## Layers\n\n| layer | packages |\n|---|---|\n| 0 | `conformance/__init__`, `low/` |\n"
                     "| 1 | `mid/`, `side.py` |\n| 2 | `high/` |\n\ntext\n")


def test_a_planted_upward_import_inside_a_function_fails(tmp_path: Path) -> None:
    root = _tree(tmp_path, {"conformance/low/__init__.py": "", "conformance/high/__init__.py": "",
                            "conformance/high/top.py": "X = 1\n",
                            "conformance/low/base.py": "def f():\n    from conformance.high.top import X\n    return X\n"})
    assert problems(import_graph(root), LAYERS) == [
        "conformance.low.base (layer 0) imports conformance.high.top (layer 2), a higher layer"]
    assert problems(import_graph(root), LAYERS, [("conformance.low.base", "conformance.high.top")]) == []


def test_a_planted_module_circle_fails_even_under_type_checking(tmp_path: Path) -> None:
    root = _tree(tmp_path, {"conformance/mid/__init__.py": "", "conformance/mid/a.py": "from . import b\n",
                            "conformance/mid/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                                                    "    from conformance.mid.a import Thing\n"})
    assert problems(import_graph(root), LAYERS) == ["module circle: conformance.mid.a, conformance.mid.b"]


def test_a_planted_package_circle_within_one_layer_fails(tmp_path: Path) -> None:
    root = _tree(tmp_path, {"conformance/mid/__init__.py": "", "conformance/mid/a.py": "import conformance.side\n",
                            "conformance/mid/b.py": "", "conformance/side.py": "from conformance.mid import b\n"})
    assert problems(import_graph(root), LAYERS) == ["package circle: mid, side"]


def test_a_module_in_no_layer_and_a_stale_allowance_fail(tmp_path: Path) -> None:
    root = _tree(tmp_path, {"conformance/low/__init__.py": "", "conformance/nowhere.py": ""})
    assert problems(import_graph(root), LAYERS, [("conformance.low", "conformance.high")]) == [
        "conformance.nowhere is in no layer of docs/architecture.md (add its package to the table)",
        "allowed upward import conformance.low -> conformance.high is gone: remove it from the allow-list"]


def test_the_runner_has_one_kind_module_for_every_catalogue_kind() -> None:
    from conformance.checks.catalogue import KINDS as CATALOGUE_KINDS
    from conformance.suite.runner import KINDS

    assert tuple(KINDS) == CATALOGUE_KINDS
    assert {k: cls.__module__ for k, cls in KINDS.items()} == {k: f"conformance.suite.kinds.{k}" for k in KINDS}
