"""Checks generate the hard inputs and say what they saw (issue 17.8)."""

from __future__ import annotations

import json
import math
import shlex
import struct
import sys
from pathlib import Path

import pytest
from hypothesis import Phase, find, settings

from conformance.checks.base import CheckContext
from conformance.checks.codec.frame import frame_diagnosis
from conformance.checks.registry import codec_impl
from conformance.cli import main
from conformance.codec.crc import crc32_bytes
from conformance.codec.layout import RAW_FIELDS
from conformance.codec.scaling import load_profile

ROOT = Path(__file__).resolve().parents[1]
SHIM = Path(__file__).parent / "shims" / "codec_shim.py"


@pytest.fixture(autouse=True)
def _repo_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(ROOT))


def run(tmp_path: Path, *args: str) -> tuple[int, dict]:
    out = tmp_path / "r.json"
    code = main(["run", *args, "--no-progress", "--color", "never", "--report-json", str(out)])
    return code, json.loads(out.read_text())


def test_scale_003_generates_values_whose_product_overflows_a_double() -> None:
    profile = load_profile("dex3")
    strategy = codec_impl("SCALE-003").strategy(CheckContext(profile=profile))

    def overflows(args: dict) -> bool:  # a finite input whose product with the factor is infinite (A25)
        return any(math.isfinite(args[profile.fields[r].physical])
                   and math.isinf(args[profile.fields[r].physical] * profile.scale(r)) for r in RAW_FIELDS)

    found = find(strategy, overflows, settings=settings(max_examples=200, database=None, phases=[Phase.generate]))
    assert overflows(found)


def test_a_shim_that_crashes_on_overflow_fails_scale_003_itself(tmp_path: Path) -> None:
    iut = "process:" + shlex.join([sys.executable, str(SHIM), "--crash-overflow"])
    code, report = run(tmp_path, "--iut", iut, "--check", "SCALE-003", "--max-examples", "100", "--seed", "1")
    assert code == 1 and report["results"][0]["verdict"] == "crashed"


def test_a_frame_big_endian_throughout_is_diagnosed_as_byte_order() -> None:
    fields = {"motor_id": 0, "status": 0, "timeout": 0, **{r: 0 for r in RAW_FIELDS}}
    body = struct.pack(">2sBBhhihh", b"\xfe\xee", 0, 0, 0, 0, 0, 0, 0)  # all zero: the same in both orders
    frame = body + crc32_bytes(body, word_order="big").to_bytes(4, "big")
    assert "byte order" in (frame_diagnosis(fields, frame) or "")


def test_a_property_check_counts_its_acceptable_cases(tmp_path: Path) -> None:
    code, report = run(tmp_path, "--iut", "python:fixtures.mutants.codec_rounds_nearest:Handler", "--check", "SCALE-001",
                       "--accept", "rounding=nearest-away", "--max-examples", "200", "--seed", "2")
    r = report["results"][0]
    assert r["verdict"] == "acceptable", r
    n = int(r["message"].split(" acceptable")[0].rsplit(" ", 1)[1])
    assert n > 1 and f"{r['cases']} generated cases" in r["message"]
