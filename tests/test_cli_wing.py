"""The command line is a wing (issue 10, item 3): one module per verb under conformance/cli/, and
nothing else in the package imports it (imports inside functions count: they are real edges).
Only ``python -m conformance`` (conformance/__main__.py) starts it."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "conformance"


def _imports(path: Path) -> set[str]:
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text("utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


def test_the_library_never_imports_the_cli() -> None:
    wing = PACKAGE / "cli"
    offenders = {str(p.relative_to(PACKAGE)): sorted(m for m in _imports(p) if m == "conformance.cli"
                                                     or m.startswith("conformance.cli."))
                 for p in PACKAGE.rglob("*.py") if wing not in p.parents and p.name != "__main__.py"}
    assert {k: v for k, v in offenders.items() if v} == {}


def test_no_cli_module_is_left_inside_a_library_package() -> None:
    assert sorted(str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*cli*.py") if "cli" not in p.parts[-2:-1]) == []


def test_every_verb_module_registers_its_verbs() -> None:
    from conformance.cli import _VERB_MODULES

    # a module whose name starts with "_" is a verb's helper (cli/_hypofuzz.py: fuzz --engine hypofuzz)
    on_disk = {f"conformance.cli.{p.stem}" for p in (PACKAGE / "cli").glob("*.py") if not p.stem.startswith("_")}
    assert set(_VERB_MODULES) == on_disk
