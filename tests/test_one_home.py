"""One home per protocol fact: a lint over conformance/ that bans re-implementations outside
their home, and proves on planted files that each rule can fail.

The homes (docs/architecture.md lists the packages; each fact below has one module):

- the mode byte: ``codec/mode.py`` (``RisMode``, ``Status``) from ``codec/layout.py``: no mode-bit
  arithmetic (``& 0x0F``, ``>> 4``, ``& 0x80``, ``0x70`` ...) and no ``STATUS_LOCK = 0`` anywhere else;
- the motor count: ``hand.toml`` through ``HAND.motors``: no ``range(7)``, no literal 7 or 9 as a
  motor/sensor count;
- float32 rounding, stepping and bit casts: ``codec/f32.py`` (``idl/cdr.py`` serialises floats as
  CDR, its job): no ``struct`` format with ``f``/``e`` and no ``_f32``/``_f32_step``-like helper
  elsewhere;
- command acceptance: ``hand/command.py``; the bridge, the simulator and the fuzzer's hand
  model call ``command_refusal`` and judge nothing themselves;
- type-identifier judging: ``idl/type_judge.py`` (the reference identifiers are read nowhere else);
- ``checks.toml``: read by ``data/checks_toml.py`` only;
- the JSON differ: ``idl/jsondiff.py``;
- the capture format name: ``adapters/capture.py``;
- Hypothesis strategies and mutators: ``strategies/``, which imports only codec, idl, hand, data.

A line may carry ``# one-home: <reason>`` when it models something else on purpose (a buggy
packer's layout, say); the reason is read by whoever reviews it.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PRAGMA = "# one-home:"


@dataclass(frozen=True)
class Hit:
    rule: str
    path: str
    line: int
    text: str

    def __str__(self) -> str:
        return f"{self.path}:{self.line}: [{self.rule}] {self.text.strip()}"


@dataclass
class Source:
    rel: str  # path relative to the package root's parent, e.g. conformance/sim/model.py
    text: str
    tree: ast.Module

    @property
    def lines(self) -> list[str]:
        return self.text.splitlines()

    def code_lines(self) -> Iterator[tuple[int, str]]:
        """(line number, code) with comments and string literals blanked out."""
        out = [list(line) for line in self.lines]
        try:
            for tok in tokenize.generate_tokens(io.StringIO(self.text).readline):
                if tok.type in (tokenize.COMMENT, tokenize.STRING):
                    (r0, c0), (r1, c1) = tok.start, tok.end
                    for r in range(r0, r1 + 1):
                        row = out[r - 1]
                        a = c0 if r == r0 else 0
                        b = c1 if r == r1 else len(row)
                        row[a:b] = " " * (b - a)
        except tokenize.TokenError:
            pass
        for i, row in enumerate(out, 1):
            yield i, "".join(row)

    def exempt(self, line: int) -> bool:
        return PRAGMA in self.lines[line - 1]


def _hit(rule: str, src: Source, line: int) -> Hit:
    return Hit(rule, src.rel, line, src.lines[line - 1])


# -- the rules ---------------------------------------------------------------------------------
# Each rule: (name, homes: the paths allowed to do it, check(src) -> line numbers).

_MODE_BITS = re.compile(r"&\s*(0x0?[fF]|15|0x0?7|7|0x70|0x80|128)\b(?!\.)|>>\s*[47]\b|<<\s*[47]\b")


def mode_bits(src: Source) -> Iterator[int]:
    """Bit arithmetic on a mode byte: its id, status or timeout field by hand."""
    for n, code in src.code_lines():
        if _MODE_BITS.search(code):
            yield n


def status_literals(src: Source) -> Iterator[int]:
    """``STATUS_LOCK = 0`` / ``STATUS_FOC = 1``: LOCK and FOC have one enum (codec.mode.Status)."""
    for node in ast.walk(src.tree):
        if isinstance(node, ast.Assign) and all(isinstance(v, ast.Constant) and type(v.value) is int for v in (
                node.value.elts if isinstance(node.value, ast.Tuple) else [node.value])):
            names = [t.id for t in node.targets if isinstance(t, ast.Name)]
            names += [e.id for t in node.targets if isinstance(t, ast.Tuple) for e in t.elts if isinstance(e, ast.Name)]
            if any(re.fullmatch(r"STATUS_(LOCK|FOC)", n) for n in names):
                yield node.lineno


def _is_count(node: ast.AST) -> bool:
    return isinstance(node, ast.Constant) and type(node.value) is int and node.value in (7, 9)


def motor_counts(src: Source) -> Iterator[int]:
    """A literal 7 (or 9) as a motor or sensor count: ``range(7)``, ``min_size=7``,
    ``motors: int = 7``, ``MOTOR_COUNT = 7``, ``st.just(7)``."""
    for node in ast.walk(src.tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            if name in ("range", "just") and node.args and _is_count(node.args[-1] if name == "range" else node.args[0]):
                yield node.lineno
            for kw in node.keywords:
                if kw.arg in ("min_size", "max_size", "motors", "sensors") and _is_count(kw.value):
                    yield node.lineno
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            pos = a.posonlyargs + a.args
            pairs = list(zip(pos[len(pos) - len(a.defaults):], a.defaults)) + list(zip(a.kwonlyargs, a.kw_defaults))
            for arg, default in pairs:
                if default is not None and _is_count(default) and re.search(r"motor|sensor|count", arg.arg):
                    yield default.lineno
        elif isinstance(node, ast.Assign) and _is_count(node.value):
            if any(isinstance(t, ast.Name) and re.search(r"MOTOR|SENSOR", t.id) for t in node.targets):
                yield node.lineno


_STRUCT_FNS = {"pack", "unpack", "pack_into", "unpack_from", "Struct", "iter_unpack"}


def f32_casts(src: Source) -> Iterator[int]:
    """float32 by hand: a ``struct`` format with ``f`` or ``e``, or a ``_f32``-like helper."""
    for node in ast.walk(src.tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in _STRUCT_FNS:
            owner = node.func.value
            if isinstance(owner, ast.Name) and owner.id == "struct" and node.args:
                fmt = node.args[0]
                if isinstance(fmt, ast.Constant) and isinstance(fmt.value, str) and re.search(r"[fe]", fmt.value):
                    yield node.lineno
                if isinstance(fmt, ast.BinOp):  # "<" + "f", self.e + "f"
                    for part in ast.walk(fmt):
                        if isinstance(part, ast.Constant) and isinstance(part.value, str) and re.search(r"[fe]", part.value):
                            yield node.lineno
                            break
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            if re.fullmatch(r"_*(to_)?f32(_(step|up|down|inside|or_inf|finite|bits|from_bits))?", node.name):
                yield node.lineno


def _docstrings(tree: ast.Module) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def _calls(node: ast.AST, name: str) -> bool:
    return any(isinstance(n, ast.Call) and ((isinstance(n.func, ast.Name) and n.func.id == name)
                                            or (isinstance(n.func, ast.Attribute) and n.func.attr == name))
               for n in ast.walk(node))


_ACCEPTANCE_NAMES = re.compile(r"_?(command_problem|command_refusal|cmd_problem|accepts?_command|is_acceptable)")
# Who decides acceptance by asking the one rule (the function named, in the module named).
_ACCEPTANCE_USERS = {
    "conformance/bridge.py": "cmd_to_frame_values",
    "conformance/sim/model.py": "command_problem",
    "conformance/fuzz/hand.py": "command_problem",
}


def acceptance(src: Source) -> Iterator[int]:
    """A command-acceptance function of its own, or a known user that stopped asking the rule."""
    want = _ACCEPTANCE_USERS.get(src.rel)
    docstrings = _docstrings(src.tree)
    for node in ast.walk(src.tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            if want == node.name:
                if not _calls(node, "command_refusal"):
                    yield node.lineno
            elif _ACCEPTANCE_NAMES.fullmatch(node.name):
                yield node.lineno
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and "negative gain" in node.value \
                and id(node) not in docstrings:
            yield node.lineno
    for n, code in src.code_lines():
        if re.search(r"\bk[pd]\s*<\s*0\b", code):
            yield n


def _constant_strings(src: Source, pred: Callable[[str], bool]) -> Iterator[int]:
    for node in ast.walk(src.tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and pred(node.value):
            yield node.lineno


def params_readers(src: Source) -> Iterator[int]:
    """Opening checks.toml (its [params] have one reader)."""
    return _constant_strings(src, lambda s: s == "checks.toml")


def capture_format(src: Source) -> Iterator[int]:
    """The capture format's name spelled out (one constant)."""
    return _constant_strings(src, lambda s: s == "dex3-conformance-capture")


_DIFFERS = re.compile(r"_?(same_json|json_equal|diff_json|json_diff|diff_values|_same_number|first_json_difference)")


def json_differs(src: Source) -> Iterator[int]:
    """A JSON differ of its own (a first_difference over dicts and lists, by any of its names)."""
    for node in ast.walk(src.tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            recursive_over_json = node.name == "first_difference" and "isinstance" in ast.unparse(node) and \
                "dict" in ast.unparse(node)
            if _DIFFERS.fullmatch(node.name) or recursive_over_json:
                yield node.lineno


def type_judging(src: Source) -> Iterator[int]:
    """Reading the reference type identifiers (to compare them) outside the one judge."""
    for node in ast.walk(src.tree):
        if isinstance(node, ast.Name | ast.Attribute):
            name = node.id if isinstance(node, ast.Name) else node.attr
            if name in ("load_reference_ids", "python_reference_ids", "python_type_ids"):
                yield node.lineno
        if isinstance(node, ast.alias) and node.name in ("load_reference_ids", "python_reference_ids"):
            yield getattr(node, "lineno", 1)


def strategy_modules(src: Source) -> Iterator[int]:
    """A strategies/mutators module outside conformance/strategies/."""
    if Path(src.rel).name in ("strategies.py", "mutators.py"):
        yield 1


_STRATEGY_DEPS = ("conformance.codec", "conformance.idl", "conformance.hand", "conformance.data",
                  "conformance.strategies",
                  "conformance.shim.ops")  # the op table: which ops the request strategies exercise


def strategy_imports(src: Source) -> Iterator[int]:
    """conformance/strategies/ is layer 2: codec, idl, hand, data and the shim's op table only."""
    if not src.rel.startswith("conformance/strategies/"):
        return
    for node in ast.walk(src.tree):
        mods = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            mods = [node.module]
        elif isinstance(node, ast.Import):
            mods = [a.name for a in node.names]
        for m in mods:
            if m.startswith("conformance") and not m.startswith(_STRATEGY_DEPS):
                yield node.lineno


RULES: dict[str, tuple[Callable[[Source], Iterator[int]], tuple[str, ...]]] = {
    # rule: (check, homes). A home is a file, or a directory ending in "/".
    "mode-bits": (mode_bits, (
        "conformance/codec/mode.py", "conformance/codec/layout.py",
        "conformance/codec/crc.py",  # CRC arithmetic, no mode byte
        "conformance/codec/f32.py",  # float32 exponent/mantissa fields, no mode byte
        "conformance/idl/reference_ids.py", "conformance/idl/type_judge.py",  # XTypes flags
        "conformance/adapters/sandbox.py",  # ioctl flags
    )),
    "status-literal": (status_literals, ("conformance/codec/mode.py",)),
    "motor-count": (motor_counts, ("conformance/hand/model.py",)),
    "f32": (f32_casts, ("conformance/codec/f32.py", "conformance/idl/cdr.py",
                        "conformance/idl/fastdecode.py")),  # the CDR codecs: float fields in their layouts
    "acceptance": (acceptance, ("conformance/hand/command.py",)),
    "params-reader": (params_readers, ("conformance/data/checks_toml.py",)),
    "capture-format": (capture_format, ("conformance/adapters/capture.py",)),
    "json-differ": (json_differs, ("conformance/idl/jsondiff.py",)),
    "type-judge": (type_judging, (
        "conformance/idl/type_judge.py", "conformance/idl/typeids.py", "conformance/idl/reference_ids.py",
        "conformance/idl/gen_reference_ids.py", "conformance/idl/idlc.py",
    )),
    "strategy-module": (strategy_modules, ("conformance/strategies/",)),
    "strategy-imports": (strategy_imports, ()),
}

# Re-implementations another branch of issue 10 removes (explicit, commented; the lead empties
# this at merge). Each entry: (rule, path, why).
PENDING: tuple[tuple[str, str, str], ...] = (
    ("motor-count", "conformance/codec/selfcheck.py",
     "codec (layer 0) cannot read HAND (layer 1); the selfcheck verb moves with branch cli-errors"),
)


def _homed(rel: str, homes: tuple[str, ...]) -> bool:
    return any(rel == h or (h.endswith("/") and rel.startswith(h)) for h in homes)


def scan(root: Path) -> list[Hit]:
    """Every re-implementation under ``root``/conformance (``root`` is the repository)."""
    hits: list[Hit] = []
    pending = {(r, p) for r, p, _ in PENDING}
    for path in sorted((root / "conformance").rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        text = path.read_text("utf-8")
        src = Source(rel, text, ast.parse(text, rel))
        for rule, (check, homes) in RULES.items():
            if _homed(rel, homes) or (rule, rel) in pending:
                continue
            for n in sorted(set(check(src))):
                if not src.exempt(n):
                    hits.append(_hit(rule, src, n))
    return hits


def test_every_fact_has_one_home():
    hits = scan(ROOT)
    assert not hits, "re-implemented outside its home:\n" + "\n".join(map(str, hits))


def test_pending_entries_still_exist():
    """An allowance for another branch's file must name a file that still needs it."""
    for rule, rel, _ in PENDING:
        path = ROOT / rel
        if not path.exists():
            continue  # moved by the other branch: the lead removes the entry at merge
        src = Source(rel, path.read_text("utf-8"), ast.parse(path.read_text("utf-8")))
        assert list(RULES[rule][0](src)), f"{rel} no longer needs its {rule!r} allowance: remove it"


PLANTED = {
    "mode-bits": ["def f(mode):\n    return mode & 0x0F\n", "def f(m):\n    return (m >> 4) & 0x07\n",
                  "def f(i, s):\n    return i | s << 4 | 0x80\n", "def f(m):\n    return bool(m & 0x80)\n"],
    "status-literal": ["STATUS_LOCK, STATUS_FOC = 0, 1\n", "STATUS_FOC = 1\n"],
    "motor-count": ["def f():\n    return [i for i in range(7)]\n", "MOTOR_COUNT = 7\n",
                    "def f(motors: int = 7, sensors: int = 9):\n    pass\n",
                    "import hypothesis.strategies as st\nx = st.lists(st.floats(), min_size=7, max_size=7)\n"],
    "f32": ["import struct\ndef g(x):\n    return struct.unpack('<f', struct.pack('<f', x))[0]\n",
            "import struct\nF = struct.Struct('<f')\n", "def _f32_step(x, up):\n    return x\n",
            "import struct\ndef g(e, v):\n    return struct.pack(e + 'f', v)\n"],
    "acceptance": ["def command_problem(cmd):\n    return None\n",
                   "def f(m):\n    if m.kp < 0 or m.kd < 0:\n        return 'no'\n"],
    "params-reader": ["from importlib import resources\n"
                      "t = resources.files('conformance.data').joinpath('checks.toml').read_text()\n"],
    "capture-format": ["FORMAT = 'dex3-conformance-capture'\n"],
    "json-differ": ["def same_json(a, b):\n    return a == b\n",
                    "def first_difference(a, b):\n    if isinstance(a, dict):\n        return None\n"],
    "type-judge": ["from conformance.idl.reference_ids import load_reference_ids\nIDS = load_reference_ids()\n"],
    "strategy-imports": ["from conformance.checks.base import Case\n"],
}


def _plant(tmp_path: Path, rel: str, text: str) -> list[Hit]:
    target = tmp_path / rel
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(text, "utf-8")
    return scan(tmp_path)


@pytest.mark.parametrize("rule, text", [(r, t) for r, ts in PLANTED.items() for t in ts],
                         ids=[f"{r}-{i}" for r, ts in PLANTED.items() for i, _ in enumerate(ts)])
def test_a_planted_violation_is_found(tmp_path, rule, text):
    where = "conformance/strategies/planted.py" if rule == "strategy-imports" else "conformance/planted.py"
    hits = _plant(tmp_path, where, text)
    assert any(h.rule == rule for h in hits), (rule, hits)


def test_a_planted_strategies_module_outside_its_home_is_found(tmp_path):
    hits = _plant(tmp_path, "conformance/fuzz/strategies.py", "X = 1\n")
    assert [h.rule for h in hits] == ["strategy-module"]


@pytest.mark.parametrize("user", sorted(_ACCEPTANCE_USERS))
def test_a_user_that_stops_asking_the_rule_is_found(tmp_path, user):
    fn = _ACCEPTANCE_USERS[user]
    hits = _plant(tmp_path, user, f"def {fn}(cmd):\n    return None\n")
    assert [h.rule for h in hits] == ["acceptance"], hits
    assert not _plant(tmp_path, user, f"def {fn}(cmd):\n    return command_refusal(cmd, negative_gains='refuse')\n")


def test_the_same_code_in_its_home_and_with_a_pragma_passes(tmp_path):
    assert not _plant(tmp_path, "conformance/codec/mode.py", "def f(mode):\n    return mode & 0x0F\n")
    assert not _plant(tmp_path, "conformance/planted.py",
                      "def f(i, s):\n    return i << 4 | s  # one-home: a buggy packer's layout, modelled\n")
    assert not _plant(tmp_path, "conformance/planted.py", "# mode & 0x0F, range(7)\nX = 'range(7) & 0x0F'\n")
