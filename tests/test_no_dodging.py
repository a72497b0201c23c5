"""No dodging with ``unsupported`` (issue 17.3).

An op a shim lists in ``hello`` must answer every input the protocol defines for it; only the
optional overrides, another profile than dex3 and sequences beyond the capacity may be refused,
and those cases are skipped with the reason. The shim is tests/shims/codec_shim.py (written from
docs/iut-protocol.md).
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import pytest

from conformance.cli import main
from conformance.shim.protocol import SEQUENCE_CAPACITY, unsupported_allowed

SHIM = Path(__file__).parent / "shims" / "codec_shim.py"


def shim(*args: str) -> str:
    return "process:" + shlex.join([sys.executable, str(SHIM), *args])


def run(tmp_path: Path, *args: str) -> tuple[int, dict]:
    out = tmp_path / "r.json"
    code = main(["run", *args, "--no-progress", "--color", "never", "--max-examples", "20",
                 "--report-json", str(out)])
    return code, json.loads(out.read_text())


def by_id(report: dict) -> dict[str, dict]:
    return {r["id"]: r for r in report["results"]}


def test_answering_unsupported_to_nan_fails_the_cases_and_the_run(tmp_path: Path) -> None:
    code, report = run(tmp_path, "--iut", shim("--dodge-nan"), "-k", "SCALE or VEC-004")
    r = by_id(report)
    assert code == 1 and not report["conformant"]
    assert r["SCALE-004"]["verdict"] == "failed" and "listed in hello" in r["SCALE-004"]["message"]
    assert r["VEC-004"]["verdict"] == "failed" and "listed in hello" in r["VEC-004"]["message"]


def test_refusing_the_optional_overrides_is_skipped_with_the_reason(tmp_path: Path) -> None:
    code, report = run(tmp_path, "--iut", shim("--no-overrides"), "-k", "SCALE or VEC-004 or BRIDGE")
    r = by_id(report)
    assert code == 0 and report["conformant"]
    assert r["VEC-004"]["verdict"] == "passed" and "skipped" in r["VEC-004"]["message"]
    assert not [i for i, x in r.items() if x["verdict"] == "failed"]


def test_the_summary_says_which_ops_are_missing_and_how_many_checks_they_cost(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, report = run(tmp_path, "--iut", shim("--ops", "mode.pack,mode.unpack"), "-k", "MODE or SCALE")
    out = capsys.readouterr().out
    assert "scale.to_raw not implemented: 6 checks skipped" in out
    assert "scale.from_raw not implemented: 2 checks skipped" in out
    assert code == 0  # the mode checks (MUST) ran and passed


def test_a_run_where_every_must_check_was_skipped_is_not_conformant(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # CRC-003 (SHOULD) passes; CRC-001/002 (MUST) need nothing more, but FRAME and SCALE are skipped:
    # select only checks whose MUST ones all need ops the shim does not list.
    code, report = run(tmp_path, "--iut", shim("--ops", "crc32"), "--check", "CRC-003", "--check", "SCALE-001",
                       "--check", "FRAME-001")
    r = by_id(report)
    assert r["CRC-003"]["verdict"] == "passed"
    assert r["SCALE-001"]["verdict"] == "skipped" and r["FRAME-001"]["verdict"] == "skipped"
    assert code == 1 and not report["conformant"]
    assert "every MUST check was skipped" in capsys.readouterr().out


@pytest.mark.parametrize(("op", "args", "allowed"), [
    ("scale.to_raw", {"profile": "dex3", "tau": "nan", "dq": 0, "q": 0, "kp": 0, "kd": 0}, False),
    ("scale.to_raw", {"profile": "dex3", "tau": 0, "dq": 0, "q": 0, "kp": 0, "kd": 0, "rounding": "truncate"}, True),
    ("scale.to_raw", {"profile": "other", "tau": 0, "dq": 0, "q": 0, "kp": 0, "kd": 0}, True),
    ("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": {}, "saturation": "strict"}, True),
    ("frame.decode", {"frame": "00"}, False),
    ("mode.pack", {"motor_id": 0, "status": 0, "timeout": 0, "rounding": "truncate"}, False),
    ("hand_cmd.encode", {"hand_cmd": {"motor_cmd": [{}] * (SEQUENCE_CAPACITY + 1), "reserve": [0] * 4}}, True),
    ("hand_cmd.encode", {"hand_cmd": {"motor_cmd": [{}] * SEQUENCE_CAPACITY, "reserve": [0] * 4}}, False),
])
def test_where_unsupported_is_an_answer(op: str, args: dict, allowed: bool) -> None:
    assert (unsupported_allowed(op, args) is not None) is allowed


def test_a_decoded_sequence_over_the_capacity_may_be_unsupported_a_truncated_one_not() -> None:
    from conformance.idl import encode_hand_cmd, hand_cmd_from_json

    motor = {"mode": 0, "q": 0.0, "dq": 0.0, "tau": 0.0, "kp": 0.0, "kd": 0.0, "reserve": 0}
    big = encode_hand_cmd(hand_cmd_from_json({"motor_cmd": [motor] * 65, "reserve": [0] * 4})).hex()
    assert unsupported_allowed("hand_cmd.decode", {"cdr": big}) is not None
    assert unsupported_allowed("hand_cmd.decode", {"cdr": big[:-8]}) is None  # invalid, whatever its count
