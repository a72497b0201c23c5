"""Capture files: recording by the adapters, `capture validate` and `capture replay` (real IUTs)."""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import pytest

from conformance.adapters.capture import CaptureWriter
from conformance.adapters.spec import open_iut
from conformance.capture import read_capture, validate_capture
from conformance.capture.replay import recorded_shim_requests
from conformance.cli import main
from conformance.codec.frame import MotorCmdFrame
from conformance.codec.mode import RisMode
from conformance.iut import IutError
from conformance.shim.examples import error_round, every_op_round
from conformance.shim.reference import ReferenceHandler

PY = shlex.quote(sys.executable)
SHIM = f"process:{PY} -m conformance.shim_server"
REF = "python:conformance.shim.reference:ReferenceHandler"
SHIMS = Path(__file__).parent / "shims"


class OffByOne(ReferenceHandler):
    """The reference, except mode.pack is off by one: replay must see the difference."""

    def handle(self, op: str, args: dict) -> dict:
        result = super().handle(op, args)
        return {"mode": result["mode"] + 1} if op == "mode.pack" else result


def frame(i: int, status: int = 1) -> bytes:
    return MotorCmdFrame(RisMode(i % 7, status, 0), i, 2 * i, 3 * i, 4, 5).encode()


def validate(path: Path):
    return validate_capture(*read_capture(path))


def test_process_capture_validates_and_replays_the_same(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    cap = tmp_path / "shim.jsonl"
    with open_iut(SHIM, capture=str(cap)) as iut:
        iut.call_many(every_op_round() + error_round())
    header = json.loads(cap.read_text().splitlines()[0])
    assert header["format"] == "dex3-conformance-capture" and header["iut"].startswith("process:")
    report = validate(cap)
    assert report.ok, report.problems
    n = len(every_op_round() + error_round())
    assert report.counts["shim_requests"] == n + 2  # + hello at start + shutdown at close
    assert report.counts["shim_error_replies"] == len(error_round())
    assert main(["capture", "validate", str(cap)]) == 0
    # Same traffic to the in-process reference: identical outcomes (hello is not compared).
    assert main(["capture", "replay", str(cap), "--iut", REF]) == 0
    assert "SAME" in capsys.readouterr().out
    assert main(["capture", "replay", str(cap), "--iut", "python:test_capture:OffByOne"]) == 1
    out = capsys.readouterr().out
    assert "DIFFERENT: 1 differences" in out and "mode.pack" in out


def test_in_process_capture_records_errors_and_crashes(tmp_path: Path) -> None:
    cap = tmp_path / "py.jsonl"
    with open_iut(REF, capture=str(cap)) as iut:
        iut.call("mode.unpack", {"mode": 7})
        with pytest.raises(IutError):
            iut.call("frame.decode", {"frame": "00"})
    report = validate(cap)
    assert report.ok and report.counts["shim_ok_replies"] == 1 and report.counts["shim_error_replies"] == 1


@pytest.mark.parametrize("mode", ["garbage", "twice", "crash", "wrong-id"])
def test_misbehaving_shim_capture_fails_validation_and_replay_shows_the_verdict(mode: str, tmp_path: Path) -> None:
    cap = tmp_path / f"{mode}.jsonl"
    spec = f"process:{PY} {shlex.quote(str(SHIMS / 'misbehaving_shim.py'))} {mode} --on 3 --once {tmp_path / 'fired'}"
    # 1.0 s per request: healthy replies after a restart took up to 0.200 s under load (spread
    # 0.166 s; bench/timing_windows.py shim-restart-batch), so 0.5 s was under 3x the spread
    with open_iut(spec, capture=str(cap), timeout=1.0) as iut:
        replies = iut.call_many([("echo", {"k": k}) for k in range(4)])
    assert [r.ok for r in replies] == [True, False, True, True]
    report = validate(cap)
    assert not report.ok
    assert any(mode_word in str(p) for p in report.problems for mode_word in ("protocol-error", "crashed"))
    items, _ = recorded_shim_requests(read_capture(cap)[1], "shim")
    outcomes = [(args.get("k"), o[0]) for _, _, args, o in items]
    # The failing request keeps the adapter's verdict; the rest were answered. The capture also
    # holds the adapter's isolation replays (the requests in flight at the crash, re-sent one at a
    # time to a fresh child to find the culprit): each request's first record is what it got.
    first: dict[object, str] = {}
    for k, o in outcomes:
        first.setdefault(k, o)
    assert list(first.items()) == [(0, "ok"), (1, "failure"), (2, "ok"), (3, "ok")], outcomes


def test_serial_capture_validates_and_replays_against_a_new_peer(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps({"chunks": [], "then": "echo"}))
    launch = f"{PY} {shlex.quote(str(SHIMS / 'serial_peer.py'))} {{tty}} {{baud}} {shlex.quote(str(plan))}"
    cap = tmp_path / "serial.jsonl"
    with open_iut("serial:pty", launch=launch, capture=str(cap), timeout=3.0) as iut:
        for turn in range(3):
            iut.write(b"".join(frame(7 * turn + i) for i in range(7)))
            assert len(iut.expect_frames(7).frames) == 7
    report = validate(cap)
    assert report.ok, report.problems
    assert report.counts["serial_rx_frames"] == 21 and report.counts["serial_tx_frames"] == 21
    assert main(["capture", "replay", str(cap), "--iut", "serial:pty", "--iut-opt", f"launch={launch}",
                 "--iut-opt", "timeout=3"]) == 0, capsys.readouterr().out
    assert "serial_turns_compared: 3" in capsys.readouterr().out


def _handmade(path: Path, rx_chunks: list[bytes], extra_lines: list[str] = ()) -> Path:
    w = CaptureWriter(path, iut="handmade", adapter="serial")
    for chunk in rx_chunks:
        w.bytes("rx", "serial", chunk)
    w.close()
    with open(path, "a") as fh:
        fh.writelines(line + "\n" for line in extra_lines)
    return path


def test_validate_reports_noise_bad_crc_truncation_and_undefined_status(tmp_path: Path) -> None:
    bad = bytearray(frame(2))
    bad[5] ^= 1
    cap = _handmade(tmp_path / "c.jsonl", [frame(0)[:7], frame(0)[7:] + b"\x00\x01", bytes(bad),
                                           frame(3, status=5), frame(4, status=6), frame(5)[:10]])
    report = validate(cap)
    text = "\n".join(map(str, report.problems))
    assert "(noise)" in text and "(crc)" in text and "(truncated)" in text and "undefined status 5" in text
    assert len(report.problems) == 4
    assert any("unnamed" in str(n) for n in report.notes)  # status 6: documented, unnamed
    assert report.counts["serial_rx_frames"] == 3
    assert main(["capture", "validate", str(cap)]) == 1


def test_validate_clean_split_frames_pass_and_malformed_lines_fail(tmp_path: Path) -> None:
    f = b"".join(frame(i) for i in range(3))
    ok = _handmade(tmp_path / "ok.jsonl", [f[:1], f[1:33], f[33:]])
    assert validate(ok).ok
    broken = _handmade(tmp_path / "broken.jsonl", [f], ['{"t": 1, "dir": "sideways", "ch": "serial", "hex": ""}',
                                                        "not json", '{"t": 2, "dir": "rx", "ch": "serial"}'])
    report = validate(broken)
    assert len(report.problems) == 3 and all("malformed" in p.message for p in report.problems)


def test_validate_shim_order_and_unanswered(tmp_path: Path) -> None:
    w = CaptureWriter(tmp_path / "s.jsonl", iut="handmade", adapter="process")
    w.message("tx", "shim", {"id": 1, "op": "mode.unpack", "args": {"mode": 1}})
    w.message("tx", "shim", {"id": 2, "op": "mode.unpack", "args": {"mode": 2}})
    w.message("rx", "shim", {"id": 2, "ok": True, "result": {}})
    w.message("tx", "shim", {"id": 3, "op": "crc32", "args": {"data": ""}})
    w.message("tx", "shim", {"id": 4, "op": "shutdown", "args": {}})
    w.close()
    problems = [p.message for p in validate(tmp_path / "s.jsonl").problems]
    assert len(problems) == 2, problems
    assert "id 2 where 1 was expected" in problems[0] and "1 earlier" in problems[0]
    assert "crc32 (id 3) was never answered" in problems[1]


def test_not_a_capture_is_a_usage_error(tmp_path: Path) -> None:
    p = tmp_path / "x.jsonl"
    p.write_text('{"hello": 1}\n')
    assert main(["capture", "validate", str(p)]) == 2
    assert main(["capture", "validate", str(tmp_path / "missing.jsonl")]) == 2
    assert main(["capture", "replay", str(p), "--iut", REF]) == 2


def test_records_from_many_threads_are_written_in_timestamp_order(tmp_path):
    # A DDS link records tx from the caller's thread and rx from its receive thread.
    import threading

    from conformance.adapters.capture import CaptureWriter

    w = CaptureWriter(tmp_path / "c.jsonl", iut="x", adapter="test")

    def spam(ch: str) -> None:
        for i in range(2000):
            w.bytes("tx", ch, bytes([i & 0xFF]) * 8)

    threads = [threading.Thread(target=spam, args=(f"ch{k}",)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=30)
    w.close()
    lines = (tmp_path / "c.jsonl").read_text().splitlines()[1:]
    stamps = [json.loads(line)["t"] for line in lines]
    assert len(stamps) == 8000 and stamps == sorted(stamps)
