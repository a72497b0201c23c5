"""The harness never crashes on a case, nor on anything an IUT sends (issue 17.6).

An IUT is untrusted input: replies beyond the double range, nested 200 000 deep or longer than
the line limit end as verdicts, never tracebacks; docs/iut-protocol.md section 4 says what a JSON
number beyond the double range means, and the reference does exactly that. The reference handler
itself is fuzzed over arbitrary request JSON (Hypothesis here, atheris in a child): every request
gets a result or an IutError.
"""

from __future__ import annotations

import json
import os
import shlex
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conformance.cli import main
from conformance.iut import IutError
from conformance.shim.examples import every_op_round
from conformance.shim.reference import ReferenceHandler
from conformance.shim_server import answer
from conformance.suite.cases import encode_args

ROOT = Path(__file__).resolve().parents[1]
SHIM = Path(__file__).parent / "shims" / "codec_shim.py"
C_SHIM = ROOT / "fixtures" / "c" / "build" / "dex3_shim"
REF = "python:conformance.shim.reference:ReferenceHandler"
HUGE = 10 ** 400  # a JSON integer no double can hold


def shim(*args: str) -> str:
    return "process:" + shlex.join([sys.executable, str(SHIM), *args])


def run(tmp_path: Path, *args: str) -> tuple[int, dict]:
    out = tmp_path / "r.json"
    code = main(["run", *args, "--no-progress", "--color", "never", "--max-examples", "10",
                 "--report-json", str(out), "--report-junit", str(tmp_path / "j.xml"),
                 "--report-html", str(tmp_path / "r.html")])
    return code, json.loads(out.read_text())


def verdicts(report: dict) -> dict[str, str]:
    return {r["id"]: r["verdict"] for r in report["results"]}


# -- what a number beyond the double range means (docs section 4) ------------------------------------
def test_the_reference_reads_a_number_beyond_the_double_range_as_infinity() -> None:
    ref = ReferenceHandler()
    args = {"profile": "dex3", "tau": HUGE, "dq": 0.0, "q": 0.0, "kp": 0.0, "kd": 0.0}
    with pytest.raises(IutError) as e:
        ref.handle("scale.to_raw", args)
    assert e.value.kind == "nan"  # infinite, so "not a number where one is needed"
    with pytest.raises(IutError) as e:
        ref.handle("scale.to_raw", {**args, "tau": -HUGE})
    assert e.value.kind == "nan"
    motor = {"mode": 1, "q": HUGE, "dq": 0.0, "tau": 0.0, "kp": 0.0, "kd": 0.0, "reserve": 0}
    cdr = bytes.fromhex(ref.handle("hand_cmd.encode", {"hand_cmd": {"motor_cmd": [motor], "reserve": [0] * 4}})["cdr"])
    assert struct.unpack_from("<f", cdr, 12)[0] == float("inf")  # a binary32 field holds +inf


@pytest.mark.parametrize("iut", [REF, "c", "shim"])
def test_a_case_beyond_the_double_range_is_a_verdict_not_a_traceback(tmp_path: Path, iut: str) -> None:
    if iut == "c":
        iut = f"process:{C_SHIM}"
    elif iut == "shim":
        iut = shim()
    token = encode_args({"profile": "dex3", "tau": HUGE, "dq": 0.0, "q": 0.0, "kp": 0.0, "kd": 0.0})
    code, report = run(tmp_path, "--iut", iut, "--check", "SCALE-001", "--case", token)
    assert code == 0 and verdicts(report) == {"SCALE-001": "passed"}  # the C shim reads it as strtod does


# -- what an IUT sends ----------------------------------------------------------------------------
@pytest.mark.parametrize("flush", ["drain", "reply"])
def test_a_reply_nested_200000_deep_is_a_protocol_error(tmp_path: Path, flush: str) -> None:
    code, report = run(tmp_path, "--iut", shim("--flush", flush, "--deep", "mode.pack"), "--check", "MODE-002",
                       "--iut-opt", "max_restarts=2")
    assert code == 1 and verdicts(report) == {"MODE-002": "protocol-error"}
    assert "nests deeper" in report["results"][0]["failure"]["got"]["message"]


def test_a_line_longer_than_the_limit_is_a_protocol_error_on_the_case(tmp_path: Path) -> None:
    code, report = run(tmp_path, "--iut", shim("--long", f"mode.pack={17 << 20}"), "--check", "MODE-002",
                       "--check", "MODE-003", "--iut-opt", "max_restarts=2")
    assert code == 1  # reached, and broke: not "unreachable"
    assert verdicts(report) == {"MODE-002": "protocol-error", "MODE-003": "passed"}
    assert "longer than" in report["results"][0]["failure"]["got"]["message"]


def test_numbers_beyond_the_double_range_in_a_reply_are_judged_and_reported(tmp_path: Path) -> None:
    result = '{"tau":1e400,"dq":-' + "9" * 400 + '.0,"q":0.0,"kp":0.0,"kd":0.0}'
    code, report = run(tmp_path, "--iut", shim("--reply", f"scale.from_raw={result}"), "-k", "SCALE")
    assert code == 1 and verdicts(report)["SCALE-005"] == "failed"  # a wrong answer, and the reports were written
    got = next(r for r in report["results"] if r["id"] == "SCALE-005")["failure"]["got"]
    assert got["result"]["tau"] == "inf" and got["result"]["dq"] == "-inf"


def test_a_nan_literal_in_a_reply_is_not_json(tmp_path: Path) -> None:
    code, report = run(tmp_path, "--iut", shim("--reply", "mode.pack={\"mode\":NaN}"), "--check", "MODE-002")
    assert code == 1 and verdicts(report) == {"MODE-002": "protocol-error"}


# -- the reference handler never raises ---------------------------------------------------------------
_LEAF = (st.none() | st.booleans() | st.integers() | st.integers(min_value=10 ** 300, max_value=HUGE)
         | st.integers(max_value=-10 ** 300, min_value=-HUGE) | st.floats(allow_nan=False, allow_infinity=False)
         | st.text(max_size=12) | st.sampled_from(["nan", "inf", "-inf", "f32:7fc00000", "f32:zz", "dex3", "nope",
                                                    "truncate", "strict", "00" * 20, "fe" * 10]))
JSON = st.recursive(_LEAF, lambda c: st.lists(c, max_size=8) | st.dictionaries(st.text(max_size=8), c, max_size=8),
                    max_leaves=30)
OPTIONAL = ["rounding", "saturation", "profile", "res", "unknown"]


@st.composite
def requests(draw: st.DrawFn) -> tuple[str, object]:
    """Any op with arbitrary JSON args, or a valid request with members replaced by arbitrary JSON."""
    op, args = draw(st.sampled_from(every_op_round()))
    if draw(st.integers(0, 3)) == 0:
        return draw(st.sampled_from([*ReferenceHandler().ops, "no.such.op"])), draw(JSON)
    args = json.loads(json.dumps(args))
    for k in list(args):
        if draw(st.integers(0, 2)) == 0:
            args[k] = draw(JSON)
    if draw(st.booleans()):
        args[draw(st.sampled_from(OPTIONAL))] = draw(JSON)
    return op, args


_HANDLER = ReferenceHandler()


@settings(max_examples=1000, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(requests())
def test_the_reference_answers_every_request_with_a_result_or_an_iut_error(req: tuple[str, object]) -> None:
    op, args = req
    try:
        result = _HANDLER.handle(op, args)  # type: ignore[arg-type]
    except IutError as exc:
        assert exc.kind in {"invalid", "unsupported", "range", "nan", "length", "header", "crc"}
        return
    json.dumps(result, allow_nan=False)  # a result the shim can write


@settings(max_examples=300, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(st.binary(max_size=200) | requests().map(lambda r: json.dumps({"id": 1, "op": r[0], "args": r[1]}).encode()))
def test_the_python_shim_answers_every_line(line: bytes) -> None:
    reply, _ = answer(_HANDLER, line)
    assert reply["ok"] in (True, False)


def test_the_python_shim_answers_a_request_nested_too_deep() -> None:
    reply, _ = answer(ReferenceHandler(), b'{"id":1,"op":"mode.pack","args":' + b"[" * 100_000 + b"]" * 100_000 + b"}")
    assert reply["ok"] is False and reply["error"]["kind"] == "invalid"


def test_atheris_finds_no_request_the_reference_cannot_answer(tmp_path: Path) -> None:
    from conformance.fuzz.engine_atheris import request_seed_corpus

    corpus = request_seed_corpus(tmp_path / "corpus")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "conformance.fuzz.engine_atheris", "--target", "request", "--iut", REF,
                        f"-artifact_prefix={tmp_path}/", "-max_total_time=3", "-max_len=4096",
                        "-print_final_stats=1", str(corpus)],
                       env=env, capture_output=True, text=True, timeout=90)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "stat::number_of_executed_units" in r.stderr and not list(tmp_path.glob("crash-*"))


def test_a_profile_name_no_file_system_can_look_up_is_unsupported() -> None:
    # found by the atheris request target: os.stat raised "File name too long" out of the reference
    with pytest.raises(IutError) as e:
        ReferenceHandler().handle("scale.to_raw", {"profile": "d" * 5000, "tau": 0, "dq": 0, "q": 0, "kp": 0, "kd": 0})
    assert e.value.kind == "unsupported"
