"""The IUT error family (conformance/iut.py): an unreachable IUT is never a verdict.

``IutUnreachable`` is no ``IutFailure``: nothing judges it, the run ends and the CLI exits 3.
"""

from __future__ import annotations

import pytest

from conformance.adapters.lifecycle import AdapterBase
from conformance.cli import main
from conformance.iut import (
    IutBroken,
    IutCrashed,
    IutFailure,
    IutRestartsExhausted,
    IutUnreachable,
    Reply,
    cause_of,
)
from conformance.shim.outcome import outcome_of

MISSING = "process:/nonexistent/dex3_shim"


def test_unreachable_is_not_a_failure_but_both_are_broken() -> None:
    assert not issubclass(IutUnreachable, IutFailure)
    assert not hasattr(IutUnreachable("x"), "verdict")
    assert issubclass(IutRestartsExhausted, IutFailure)  # "not sent": a verdict of the request charged
    assert all(isinstance(e, IutBroken) for e in (IutUnreachable("x"), IutCrashed("x")))
    assert cause_of(IutUnreachable("x")) == "unreachable" and cause_of(IutCrashed("x")) == "crashed"
    assert IutUnreachable("x", {"id": 1}).last_request == {"id": 1}


def test_the_suite_never_judges_an_unreachable_reply() -> None:
    with pytest.raises(IutUnreachable):
        outcome_of(Reply(error=IutUnreachable("gone")))
    assert outcome_of(Reply(error=IutCrashed("died"))).failure == "crashed"
    with pytest.raises(TypeError):  # no adapter exception at all: a harness bug, not the IUT's
        outcome_of(Reply(error=RuntimeError("?")))


def test_the_fuzzer_ends_its_campaign_on_an_unreachable_reply() -> None:
    for e in (IutUnreachable("gone"), IutRestartsExhausted("not sent: budget")):
        got = outcome_of(Reply(error=e), fuzzing=True)
        assert got.failure == "unreachable" and got.message == str(e)
    assert outcome_of(Reply(error=RuntimeError("boom")), fuzzing=True).failure == "crashed"


class _Gone(AdapterBase):
    def call(self, op: str, args: dict) -> dict:
        raise IutUnreachable("adapter is closed")

    def close(self) -> None:
        pass


def test_the_sequential_call_many_records_an_unreachable_iut_per_request() -> None:
    replies = _Gone().call_many([("hello", {}), ("crc32", {"data": ""})])
    assert [type(r.error) for r in replies] == [IutUnreachable, IutUnreachable]


@pytest.mark.parametrize("argv", [
    ["run", "--no-progress", "--iut", MISSING],
    ["vectors", "verify", "--iut", MISSING],
    ["fuzz", "--iut", MISSING, "--budget", "5"],
])
def test_an_iut_that_cannot_start_exits_3(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 3
    assert "unreachable" in capsys.readouterr().err.lower()
