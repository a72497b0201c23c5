"""Differential: the C shim (fixtures/c) and the Python shim, both as real child processes through
the process: adapter, give the same answers to the same requests."""

from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from conformance.adapters.spec import open_iut
from conformance.shim.examples import error_round, every_op_round

pytestmark = pytest.mark.cpeer

CDIR = Path(__file__).resolve().parents[1] / "fixtures" / "c"
C_SHIM = CDIR / "build" / "dex3_shim"
PY_SHIM = f"process:{shlex.quote(sys.executable)} -m conformance.shim_server"


@pytest.fixture(scope="module")
def c_shim() -> Path:
    # make is a no-op when the shim is up to date; test_c_shim.py reports build problems in detail.
    proc = subprocess.run(["make", "-C", str(CDIR)], check=False, capture_output=True, text=True, timeout=300)
    if proc.returncode != 0 or not C_SHIM.exists():
        pytest.fail(f"make -C fixtures/c failed (exit {proc.returncode}):\n{proc.stderr[-2000:]}")
    return C_SHIM


def _outcome(reply):
    return ("ok", reply.result) if reply.ok else ("error", getattr(reply.error, "kind", repr(reply.error)))


def test_c_and_python_shims_answer_alike(c_shim: Path) -> None:
    requests = every_op_round() + error_round()
    with open_iut(PY_SHIM) as py, open_iut(f"process:{shlex.quote(str(c_shim))}") as c:
        assert c.hello().ops == py.hello().ops
        py_replies, c_replies = py.call_many(requests), c.call_many(requests)
        for (op, args), rp, rc in zip(requests, py_replies, c_replies, strict=True):
            if op == "hello":
                assert rc.ok and rp.ok and sorted(rc.result["ops"]) == sorted(rp.result["ops"])
                continue
            assert _outcome(rc) == _outcome(rp), (op, args)
        assert c.restarts == 0 and py.restarts == 0


def test_c_shim_pipelines_a_large_batch(c_shim: Path) -> None:
    requests = [("mode.unpack", {"mode": i % 256}) for i in range(20000)]
    with open_iut(f"process:{shlex.quote(str(c_shim))}") as c:
        replies = c.call_many(requests)
    assert all(r.ok for r in replies)
    assert replies[147].result == {"motor_id": 3, "status": 1, "timeout": 1}
