"""Error precedence is written once (docs/iut-protocol.md, "Error precedence") and followed (issue 17.7).

Every row of the docs' own table is a request and the kind it must get; the reference, the C shim
and the independent Python shim tests/shims/codec_shim.py (written from the docs) all answer it.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Any

import pytest

from conformance.adapters.spec import open_iut

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "iut-protocol.md"
C_SHIM = ROOT / "fixtures" / "c" / "build" / "dex3_shim"
IUTS = {"reference": "python:conformance.shim.reference:ReferenceHandler",
        "c-shim": f"process:{C_SHIM}",
        "independent-shim": f"process:{sys.executable} {ROOT / 'tests' / 'shims' / 'codec_shim.py'}"}
_ROW = re.compile(r"\| `([\w.]+)` \| `(.*)` \| `(\w+)` \| (.*) \|")


def motors(text: str) -> dict[str, Any]:
    """The table's notation: "7 motors, m0.q=nan, m6.mode=7"."""
    first, *edits = [p.strip() for p in text.split(",")]
    n = int(first.split()[0])
    cmds = [{"mode": i, "q": 0.0, "dq": 0.0, "tau": 0.0, "kp": 0.0, "kd": 0.0, "reserve": 0} for i in range(n)]
    for edit in edits:
        m = re.fullmatch(r"m(\d+)\.(\w+)=(.*)", edit)
        assert m, edit
        try:
            value: Any = json.loads(m[3])
        except ValueError:
            value = m[3]
        cmds[int(m[1])][m[2]] = value
    return {"motor_cmd": cmds, "reserve": [0, 0, 0, 0]}


def rows() -> list[tuple[str, dict[str, Any], str, str]]:
    text = DOC.read_text("utf-8")
    section = text.split("### Error precedence", 1)[1].split("\n### ", 1)[0]
    out = []
    for line in section.splitlines():
        m = _ROW.match(line)
        if m:
            args = json.loads(m[2])
            if isinstance(args.get("hand_cmd"), str):
                args["hand_cmd"] = motors(args["hand_cmd"])
            out.append((m[1], args, m[3], m[4]))
    return out


def test_the_table_has_a_row_for_each_op_that_takes_a_profile() -> None:
    assert {op for op, *_ in rows()} == {"scale.to_raw", "scale.from_raw", "bridge.cmd_to_frames"}
    assert len(rows()) >= 12


@pytest.mark.parametrize("name", list(IUTS))
def test_every_precedence_rule_is_followed(name: str) -> None:
    if name == "c-shim" and not C_SHIM.exists():
        pytest.fail("the C shim is not built: make -C fixtures/c")
    table = rows()
    with open_iut(IUTS[name]) as iut:
        replies = iut.call_many([(op, args) for op, args, _, _ in table])
    wrong = [(op, rule, want, "ok" if r.ok else getattr(r.error, "kind", r.error))
             for (op, _, want, rule), r in zip(table, replies) if r.ok or r.error.kind != want]
    assert wrong == []
