"""The op table (conformance/shim/ops.py) says what docs/iut-protocol.md section 6 says.

The docs are read as text: each ``### `op` `` heading is an operation; its ``Args `{...}` →
`{...}` `` line names the arguments and the result members; "optionally" / "Optional args" name
the optional ones; ``Example: `{...}` → `{...}` `` lines give an example request and its result.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from conformance.shim.ops import BY_NAME, NAMES, OPS, actuating_ops, target_ops
from conformance.shim.reference import ReferenceHandler

DOC = Path(__file__).resolve().parents[1] / "docs" / "iut-protocol.md"
_NAME = re.compile(r'"(\w+)"')


def _section6() -> str:
    text = DOC.read_text(encoding="utf-8")
    start = text.index("## 6. Operations")
    return text[start:text.index("\n## 7.", start)]


def _ops_in_docs() -> dict[str, str]:
    """op name -> the text of its section (a heading naming two ops gives both the same text)."""
    out = {}
    parts = re.split(r"^### (.+)$", _section6(), flags=re.M)
    for heading, body in zip(parts[1::2], parts[2::2], strict=True):
        for name in re.findall(r"`([\w.]+)`", heading):
            out[name] = " ".join(body.split())  # one line: the docs wrap anywhere
    return out


def _names(obj_text: str) -> tuple[str, ...]:
    """The member names of a ``{...}`` object as the docs write it (nested values not counted)."""
    inner = obj_text.strip()[1:-1]
    depth, top = 0, []
    for ch in inner:
        depth += ch in "[{"
        depth -= ch in "]}"
        top.append(ch if depth == 0 or ch in "[{" and depth == 1 else " ")
    return tuple(_NAME.findall("".join(top)))


def _signature(op: str, body: str) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    """(args, optional args, result members) the docs give for ``op``."""
    if op in ("hello", "shutdown"):
        assert "No arguments." in body
        result = re.search(r"Result:? `(\{[^`]*\})`", body)
        assert result, op
        return (), (), _names(result.group(1))
    same = re.search(r"Same as above for `\w+`, under the key `(\w+)`", body)
    if same:  # hand_state.*: hand_cmd.*'s signature under another key
        key = same.group(1)
        other = _ops_in_docs()[op.replace(key, "hand_cmd")]
        args, optional, result = _signature(op.replace(key, "hand_cmd"), other)
        swap = {"hand_cmd": key}
        return (tuple(swap.get(a, a) for a in args), optional, tuple(swap.get(r, r) for r in result))
    lines = re.findall(r"(?:`([\w.]+)` )?[Aa]rgs `(\{[^`]*\})`([^→]*)→\s*`(\{[^`]*\})`", body)
    mine = [m for m in lines if m[0] in ("", op)]
    assert len(mine) == 1, (op, lines)
    _, args_text, between, result_text = mine[0]
    optional = re.findall(r'optionally `"(\w+)"`', between)
    both = re.search(r'Optional args `"(\w+)"` \(.*?\) and `"(\w+)"`', body, flags=re.S)
    if both:  # scale.to_raw
        optional += both.groups()
    if re.search(r"optional `rounding` and `saturation` overrides|`rounding`/`saturation` are checked", body):
        optional += ["rounding", "saturation"]  # bridge.cmd_to_frames, scale.from_raw
    return _names(args_text), tuple(optional), _names(result_text)


def test_the_table_has_every_op_of_the_docs_and_no_other() -> None:
    assert set(NAMES) == set(_ops_in_docs())
    assert NAMES[0] == "hello" and len(NAMES) == len(OPS)


@pytest.mark.parametrize("op", NAMES)
def test_args_and_result_members_are_the_docs(op: str) -> None:
    args, optional, result = _signature(op, _ops_in_docs()[op])
    row = BY_NAME[op]
    assert row.args == args
    assert set(row.optional) == set(optional)
    assert row.result == result


def test_the_documented_examples_are_the_tables() -> None:
    docs = _ops_in_docs()
    documented = {}
    for op in NAMES:
        for req, res in re.findall(r"Example: `(\{[^`]*\})` → `([^`]*)`", docs[op]):
            documented[op] = (json.loads(req), json.loads(res) if res.startswith("{") else {"frame": json.loads(res)})
    crc = re.search(r'`"01000000020000000300000004000000"` \(words 1, 2, 3, 4\) → (\d+)', docs["crc32"])
    assert crc
    documented["crc32"] = ({"data": "01000000020000000300000004000000"}, {"crc": int(crc.group(1))})
    assert set(documented) == {"mode.pack", "crc32", "frame.encode", "scale.to_raw"}
    for op, (req, res) in documented.items():
        assert (BY_NAME[op].example, BY_NAME[op].expect) == (req, res), op
    # mode.unpack has no example line: the table's is mode.pack's read back
    assert BY_NAME["mode.unpack"].example == BY_NAME["mode.pack"].expect
    assert BY_NAME["mode.unpack"].expect == BY_NAME["mode.pack"].example


@pytest.mark.parametrize("op", [o for o in OPS if o.example is not None and o.name != "shutdown"], ids=lambda o: o.name)
def test_the_reference_answers_every_example_with_the_result_members(op) -> None:  # noqa: ANN001
    result = ReferenceHandler().handle(op.name, dict(op.example or {}))
    assert set(result) == set(op.result)
    if op.expect is not None:
        assert result == op.expect


def test_the_reference_serves_the_table_in_order() -> None:
    assert ReferenceHandler().ops == list(NAMES)


def test_actuating_and_targets() -> None:
    # docs section 6: the bridge "would send on RS485"; a frame the decoder accepts is acted on
    assert actuating_ops() == {"bridge.cmd_to_frames", "frame.decode"}
    assert target_ops("bridge") == ("bridge.cmd_to_frames",)
    assert set(target_ops("codec")) == set(NAMES) - {"hello", "shutdown", "bridge.cmd_to_frames"}


def test_the_fuzzer_exercises_the_table_ops() -> None:
    from conformance.strategies.requests import TARGET_OPS

    assert {t: set(ops) for t, ops in TARGET_OPS.items()} == {t: set(target_ops(t)) for t in TARGET_OPS}
