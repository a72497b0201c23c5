"""The process: adapter against REAL child processes: the Python shim and misbehaving shims."""

from __future__ import annotations

import os
import re
import shlex
import sys
import time
from pathlib import Path

import pytest

from conformance.adapters.process import ProcessIut
from conformance.adapters.spec import IutSpecError, open_iut
from conformance.iut import (
    IutCrashed,
    IutError,
    IutProtocolError,
    IutTimeout,
    IutUnreachable,
)
from conformance.shim.examples import error_round, every_op_round
from conformance.shim.reference import ReferenceHandler

PY = shlex.quote(sys.executable)
SHIM = f"process:{PY} -m conformance.shim_server"
BAD = Path(__file__).parent / "shims" / "misbehaving_shim.py"


def bad_shim(mode: str, tmp_path: Path, on: int = 3, once: bool = True) -> str:
    marker = f" --once {shlex.quote(str(tmp_path / 'fired'))}" if once else ""
    return f"process:{PY} {shlex.quote(str(BAD))} {mode} --on {on}{marker}"


def gone(pid: int) -> bool:
    """True when pid is neither running nor a zombie (reaped)."""
    return not Path(f"/proc/{pid}").exists()


def child_pid(iut: ProcessIut) -> int:
    assert iut._child is not None
    return iut._child.proc.pid


def test_python_shim_answers_every_op_like_the_reference() -> None:
    ref = ReferenceHandler()
    with open_iut(SHIM) as iut:
        assert iut.hello().ops >= {op for op, _ in every_op_round()}
        for op, args in every_op_round():
            assert iut.call(op, args) == ref.handle(op, args), op
        for (op, args), reply in zip(error_round(), iut.call_many(error_round()), strict=True):
            with pytest.raises(IutError) as want:
                ref.handle(op, args)
            assert isinstance(reply.error, IutError) and reply.error.kind == want.value.kind, op
        assert iut.restarts == 0


def test_pipelined_batch_keeps_order_and_ids() -> None:
    reqs = [("mode.unpack", {"mode": i % 256}) for i in range(3000)]
    with open_iut(SHIM, window=64) as iut:
        replies = iut.call_many(reqs)
        assert [r.result for r in replies] == [
            {"motor_id": i % 16, "status": (i % 256 >> 4) & 7, "timeout": (i % 256) >> 7} for i in range(3000)]
        assert iut.last_request is not None and iut.last_request["id"] == 3001  # hello was id 1


def test_close_is_idempotent_bounded_and_reaps() -> None:
    iut = open_iut(SHIM)
    pid = child_pid(iut)
    t = time.monotonic()
    iut.close()
    iut.close()
    assert time.monotonic() - t < 2.0
    assert gone(pid)
    with pytest.raises(IutUnreachable):
        iut.call("hello", {})


@pytest.mark.parametrize("mode, verdict, text", [
    ("crash", IutCrashed, "exited with status 3"),
    ("segv", IutCrashed, "SIGSEGV"),
    ("hang", IutTimeout, "no reply within"),
    ("partial", IutTimeout, "no reply within"),
    ("garbage", IutProtocolError, "not JSON"),
    ("wrong-id", IutProtocolError, "id 1003 where 3"),
    ("missing-ok", IutProtocolError, "exactly one of|boolean 'ok'"),
])
def test_misbehaviour_is_a_distinct_verdict_and_the_run_goes_on(mode: str, verdict: type, text: str,
                                                                  tmp_path: Path) -> None:
    """The per-request timeout must hold every healthy reply, the ones after the restart too.
    Measured (bench/timing_windows.py shim-restart-batch: this batch in crash mode, 100 runs, 2
    busy-loop processes on 2 cores, the machine shared by 8 engineers, so pessimistic): the whole
    6-request batch took 0.034..0.200 s (median 0.125, p95 0.172), spread 0.166 s. The former 0.3 s
    timeout left a 0.1 s margin, under 3x the spread; 1.0 s leaves 0.8 s (4.8x) and costs the two
    hanging modes 0.7 s each."""
    with open_iut(bad_shim(mode, tmp_path), timeout=1.0) as iut:
        first = child_pid(iut)
        replies = iut.call_many([("echo", {"k": k}) for k in range(6)])
        # Request 3 of the child is the 2nd of the batch (hello was the 1st).
        assert [r.ok for r in replies] == [True, False, True, True, True, True]
        err = replies[1].error
        assert type(err) is verdict, err
        assert err.last_request["op"] == "echo" and err.last_request["args"] == {"k": 1}
        assert re.search(text, str(err)), str(err)
        assert iut.restarts == 1 and gone(first)
        assert [r.result["op"] for r in replies if r.ok] == ["echo"] * 5
    if mode == "crash":
        assert err.returncode == 3 and "exiting on purpose" in err.stderr_tail
    if mode == "segv":
        assert err.signal == "SIGSEGV"


# Per-request timeouts wherever healthy replies must arrive (some after a restart): 1.0 s, from
# the figures in test_misbehaviour_is_a_distinct_verdict_and_the_run_goes_on (worst 0.200 s,
# spread 0.166 s under load; 0.5 s left 0.3 s, under 3x the spread).
def test_answering_twice_is_charged_to_the_request_answered_twice(tmp_path: Path) -> None:
    with open_iut(bad_shim("twice", tmp_path), timeout=1.0) as iut:
        replies = iut.call_many([("echo", {"k": k}) for k in range(5)])
        assert [r.ok for r in replies] == [True, False, True, True, True]
        err = replies[1].error
        assert isinstance(err, IutProtocolError) and "answered twice" in str(err)
        assert err.last_request["args"] == {"k": 1}
        assert iut.restarts == 1


def test_answering_twice_on_a_single_call_is_caught(tmp_path: Path) -> None:
    with open_iut(bad_shim("twice", tmp_path, on=2), timeout=1.0) as iut:
        with pytest.raises(IutProtocolError, match="twice|unsolicited"):
            iut.call("echo", {})
        assert iut.call("echo", {"after": 1})["op"] == "echo"


def test_a_late_second_answer_fails_the_next_call_and_then_recovers(tmp_path: Path) -> None:
    with open_iut(bad_shim("twice-late", tmp_path, on=2), timeout=1.0) as iut:
        assert iut.call("echo", {"first": 1})["op"] == "echo"  # its duplicate is still on the way
        time.sleep(0.4)
        with pytest.raises(IutProtocolError, match="second answer to an earlier request") as exc:
            iut.call("echo", {"second": 1})
        assert exc.value.last_request["args"] == {"second": 1}
        assert iut.call("echo", {"third": 1})["op"] == "echo"
        assert iut.restarts == 1


def test_single_call_failures_raise_and_recover(tmp_path: Path) -> None:
    with open_iut(bad_shim("crash", tmp_path, on=2), timeout=1.0) as iut:
        with pytest.raises(IutCrashed) as exc:
            iut.call("echo", {"x": 1})
        assert exc.value.last_request["args"] == {"x": 1}
        assert iut.call("echo", {})["n"] == 2  # a fresh child: hello was its request 1


def test_stderr_flood_does_not_deadlock(tmp_path: Path) -> None:
    with open_iut(bad_shim("stderr-flood", tmp_path), timeout=2.0) as iut:
        replies = iut.call_many([("echo", {})] * 4)
        assert all(r.ok for r in replies)


def test_restarts_are_bounded_per_budget_then_crashed_not_unreachable(tmp_path: Path) -> None:
    # Without --once the shim crashes on its 2nd request every time: each restart crashes again.
    # The first crash (5 in flight) is isolated in a fresh child (restart 1, which crashes too:
    # restart 2); the second one finds the budget used up: the rest are charged, not sent.
    with open_iut(bad_shim("crash", tmp_path, on=2, once=False), max_restarts=2, timeout=1.0) as iut:
        replies = iut.call_many([("echo", {})] * 5)
        kinds = [type(r.error).__name__ for r in replies]
        assert kinds == ["IutCrashed", "IutCrashed"] + ["IutRestartsExhausted"] * 3
        assert all(r.error.verdict == "crashed" for r in replies)
        assert "restart budget used up" in str(replies[-1].error)
        assert iut.restarts == 2
        with pytest.raises(IutUnreachable):
            iut.hello()
        iut.new_budget()  # the next check: a fresh child, a fresh budget
        assert iut.hello().name == "misbehaving"
        assert type(iut.call_many([("echo", {})])[0].error).__name__ == "IutCrashed"


def test_hang_on_hello_is_unreachable_within_start_timeout(tmp_path: Path) -> None:
    t = time.monotonic()
    with pytest.raises(IutUnreachable, match="no reply"):
        open_iut(bad_shim("hang", tmp_path, on=1), start_timeout=0.3)
    assert time.monotonic() - t < 3.0


def test_missing_program_is_unreachable_and_bad_spec_is_config_error() -> None:
    with pytest.raises(IutUnreachable, match="cannot start"):
        open_iut("process:/nonexistent/shim-binary")
    with pytest.raises(IutSpecError):
        open_iut("process:")
    with pytest.raises(IutSpecError):
        open_iut(SHIM, baud=1)
    with pytest.raises(IutSpecError):
        open_iut("process:'unterminated")


def test_killed_from_outside_is_a_crash_then_recovers() -> None:
    with open_iut(SHIM, timeout=1.0) as iut:
        pid = child_pid(iut)
        os.kill(pid, 9)
        time.sleep(0.05)
        replies = iut.call_many([("mode.unpack", {"mode": 1})] * 3)
        assert isinstance(replies[0].error, IutCrashed) and "SIGKILL" in str(replies[0].error)
        assert all(r.ok for r in replies[1:])
        assert gone(pid)
