"""The sans-I/O shim session (conformance/shim/session.py): bytes in, replies out, no process at all.

Replies are written here by hand from docs/iut-protocol.md sections 2-3 (one JSON object a line,
``id`` echoed, in request order), not produced by the reference handler.
"""

from __future__ import annotations

import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from conformance.iut import IutError, IutProtocolError
from conformance.shim.session import NEED_DATA, Answered, Broken, Ended, ShimSession


def _ok(rid: object, **result: object) -> bytes:
    return json.dumps({"id": rid, "ok": True, "result": result}).encode() + b"\n"


def _err(rid: object, kind: str) -> bytes:
    return json.dumps({"id": rid, "ok": False, "error": {"kind": kind, "message": "no"}}).encode() + b"\n"


def _events(s: ShimSession, limit: int = 100) -> list[object]:
    out = []
    for _ in range(limit):  # bounded
        ev = s.next_event()
        if ev is NEED_DATA:
            return out
        out.append(ev)
        if not isinstance(ev, Answered):
            return out
    raise AssertionError("no NEED_DATA after 100 events")


def test_send_assigns_increasing_ids_and_writes_one_compact_line_each() -> None:
    s = ShimSession(7, label="t")
    data = s.send([("hello", {}), ("crc32", {"data": "00000000"})])
    assert data == b'{"id":7,"op":"hello","args":{}}\n{"id":8,"op":"crc32","args":{"data":"00000000"}}\n'
    assert [r["id"] for r in s.batch] == [7, 8] and s.next_id == 9 and s.in_flight == 2
    assert s.send([]) == b""


def test_args_that_are_not_json_are_a_value_error() -> None:
    s = ShimSession()
    with pytest.raises(ValueError, match="not JSON"):
        s.send([("scale.to_raw", {"q": float("nan")})])


def test_the_window_bounds_what_is_in_flight() -> None:
    s = ShimSession(1, window=2)
    s.send([("hello", {}), ("hello", {})])
    assert s.room == 0
    with pytest.raises(ValueError, match="window"):
        s.send([("hello", {})])
    s.receive_data(_ok(1))
    assert isinstance(s.next_event(), Answered) and s.room == 1
    s.send([("hello", {})])
    assert s.room == 0


@given(st.lists(st.integers(1, 40), min_size=1, max_size=30))
def test_replies_in_any_chunks_come_out_whole_and_in_order(cuts: list[int]) -> None:
    s = ShimSession(1, label="t")
    s.send([("mode.pack", {"motor_id": i, "status": 1, "timeout": 0}) for i in range(5)])
    stream = b"".join([_ok(1, mode=16), _err(2, "range"), _ok(3, mode=18), _ok(4, mode=19), _ok(5, mode=20)])
    got: list[object] = []
    pos = 0
    for c in cuts:  # split anywhere, lines cut in the middle included
        s.receive_data(stream[pos:pos + c])
        pos += c
        got += _events(s)
    s.receive_data(stream[pos:])
    got += _events(s)
    assert [type(e) for e in got] == [Answered] * 5
    assert [e.request["id"] for e in got] == [1, 2, 3, 4, 5]  # type: ignore[attr-defined]
    assert got[0].reply.result == {"mode": 16}  # type: ignore[attr-defined]
    err = got[1].reply.error  # type: ignore[attr-defined]
    assert isinstance(err, IutError) and err.kind == "range"
    assert s.next_event() is NEED_DATA and s.trailing() is None


def test_a_split_line_waits_for_its_end() -> None:
    s = ShimSession(1)
    s.send([("hello", {})])
    line = _ok(1, name="x")
    s.receive_data(line[:5])
    assert s.next_event() is NEED_DATA
    s.receive_data(line[5:-1])
    assert s.next_event() is NEED_DATA  # no newline yet
    s.receive_data(b"\n")
    ev = s.next_event()
    assert isinstance(ev, Answered) and ev.line == line[:-1]


def test_a_second_answer_in_the_batch_is_charged_to_the_request_answered_twice() -> None:
    s = ShimSession(10, label="t")
    s.send([("hello", {}), ("hello", {}), ("hello", {})])
    s.receive_data(_ok(10) + _ok(11) + _ok(10))
    evs = _events(s)
    assert [type(e) for e in evs] == [Answered, Answered, Broken]
    br = evs[2]
    assert isinstance(br, Broken) and br.index == 0 and not br.annotate
    assert "request id 10 was answered twice" in str(br.failure) and br.failure.last_request["id"] == 10


def test_a_second_answer_to_an_earlier_batch_is_charged_to_the_request_awaited() -> None:
    s = ShimSession(1, label="t")
    s.send([("hello", {})])
    s.receive_data(_ok(1))
    assert isinstance(s.next_event(), Answered)
    s.start_batch()
    s.send([("hello", {})])
    s.receive_data(_ok(1))
    br = s.next_event()
    assert isinstance(br, Broken) and br.index == 0 and br.annotate
    assert "a second answer to an earlier request (id 1) arrived where id 2 was expected" in str(br.failure)


def test_a_reply_out_of_order_is_a_protocol_error() -> None:
    s = ShimSession(1, label="t")
    s.send([("hello", {}), ("hello", {})])
    s.receive_data(_ok(2) + _ok(1))
    br = s.next_event()
    assert isinstance(br, Broken) and br.index == 0
    assert "reply to id 2 arrived before the reply to id 1" in str(br.failure)


@pytest.mark.parametrize("rid", [99, 0, -1, "1", True, None, 1.5])
def test_a_reply_for_an_unknown_id_is_a_protocol_error(rid: object) -> None:
    s = ShimSession(1, label="t")
    s.send([("hello", {})])
    s.receive_data(_ok(rid))
    br = s.next_event()
    assert isinstance(br, Broken) and isinstance(br.failure, IutProtocolError)
    assert f"reply has id {rid!r} where 1 was expected" in str(br.failure)


def test_ids_of_an_older_shim_are_unknown_to_a_new_session() -> None:
    s = ShimSession(5, label="t")  # ids 1..4 went to the shim before this one
    s.send([("hello", {})])
    s.receive_data(_ok(3))
    br = s.next_event()
    assert isinstance(br, Broken) and "reply has id 3 where 5 was expected" in str(br.failure)


@pytest.mark.parametrize("line, text", [
    (b"not json", "not JSON"),
    (b"[1]", "not a JSON object"),
    (b'{"id": 1, "result": {}}', "boolean 'ok'"),
    (b'{"id": 1, "ok": true}', "exactly one of"),
    (b'{"id": 1, "ok": false, "error": {}}', "error.kind"),
    (b'{"id": 1, "ok": true, "result": NaN}', "not JSON"),
])
def test_lines_that_are_no_reply_are_charged_to_the_request_awaited(line: bytes, text: str) -> None:
    s = ShimSession(1)
    s.send([("hello", {})])
    s.receive_data(line + b"\n")
    br = s.next_event()
    assert isinstance(br, Broken) and br.index == 0 and br.annotate and br.line == line
    assert text in str(br.failure)


def test_an_overlong_line_is_a_protocol_error_and_is_dropped() -> None:
    s = ShimSession(1, max_line=100)
    s.send([("hello", {})])
    s.receive_data(b"x" * 100)
    assert not s.overlong and s.next_event() is NEED_DATA
    s.receive_data(b"x")
    assert s.overlong
    br = s.next_event()
    assert isinstance(br, Broken) and "longer than 100 bytes" in str(br.failure) and br.line is None
    assert not s.overlong


def test_end_of_output_before_the_reply_is_ended_after_the_lines_received() -> None:
    s = ShimSession(1)
    s.send([("hello", {}), ("hello", {})])
    s.receive_data(_ok(1) + b'{"id": 2, "ok"')  # the second reply never ends
    s.receive_data(b"")
    assert s.ended
    evs = _events(s)
    assert [type(e) for e in evs] == [Answered, Ended] and evs[1].request["id"] == 2  # type: ignore[attr-defined]


def test_output_after_the_last_reply_is_unsolicited() -> None:
    s = ShimSession(1, label="t")
    s.send([("hello", {})])
    s.receive_data(_ok(1) + b"garbage")
    assert isinstance(s.next_event(), Answered)
    assert s.next_event() is NEED_DATA  # nothing outstanding: the caller decides
    br = s.trailing()
    assert isinstance(br, Broken) and br.index == 0 and br.line == b"garbage"
    assert "unsolicited output after the reply to id 1" in str(br.failure)
    assert s.trailing() is None  # dropped


def test_sent_whole_counts_the_requests_written_completely() -> None:
    s = ShimSession(1)
    data = s.send([("hello", {}), ("hello", {}), ("hello", {})])
    first = data.index(b"\n") + 1
    assert s.sent_whole(0, 0) == 0
    assert s.sent_whole(0, first - 1) == 0
    assert s.sent_whole(0, first) == 1
    assert s.sent_whole(0, len(data)) == 3
    assert s.sent_whole(1, len(data)) == 2
    assert s.sent_whole(3, len(data)) == 0
