"""Type verdicts (issue 9, item 3): the same declarations give the same verdict whatever the order
and timing of the IUT's endpoints, a mismatch is charged to the endpoint it concerns, and the
diagnosis is right for the IUT's cyclonedds-python version and says when only names differ.

The IUT is ``tests/_order_driver.py``, a driver written from the docs with its own declarations,
launched by the ``dds:`` adapter (real Cyclone participants on loopback, bounded waits).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from conformance.adapters.dds_domain import free_domain
from conformance.adapters.spec import open_iut
from conformance.checks.catalogue import select
from conformance.suite.results import RunSettings
from conformance.suite.runner import run_suite

pytestmark = pytest.mark.dds

DRIVER = Path(__file__).with_name("_order_driver.py")
CMD_CHECKS = [f"CMD-00{i}" for i in range(1, 9)]


def _run(*driver_args: str) -> dict[str, object]:
    launch = f"{sys.executable} {DRIVER} --domain {{domain}} --side {{side}} {' '.join(driver_args)}"
    with open_iut(f"dds:role=controller,side=left,domain={free_domain()},launch={launch}",
                  discovery_timeout=10.0) as iut:
        report = run_suite(iut, select(roles=["controller"]), RunSettings(side="left"))
    return {r.check_id: r for r in report.results}


# order of the driver's endpoints x the delay before its second one (inside the discovery window
# and the observation that follows it)
@pytest.mark.parametrize("order, delay", [("writer-first", 0.0), ("reader-first", 0.0), ("writer-first", 1.0),
                                          ("reader-first", 1.0), ("writer-first", 2.0)])
def test_a_wrong_state_reader_is_type_001s_alone_whatever_the_order_and_delay(order, delay):
    by = _run("--order", order, "--delay", str(delay), "--state", "uint8")
    t1 = by["TYPE-001"]
    assert t1.verdict.value == "type-mismatch", (order, delay, t1.message)
    assert "reader on rt/dex3/left/state" in t1.message and "HandState_" in t1.message
    assert "cmd" not in t1.message.split(" announces ")[0]  # charged to the state reader, not the command writer
    for check in CMD_CHECKS:  # the matched HandCmd_ writer's commands are judged on their own
        assert by[check].verdict.value == "passed", (order, delay, check, by[check].message)
    ends = t1.failure.got["endpoints"] if t1.failure and isinstance(t1.failure.got, dict) else []
    assert [e["endpoint"] for e in ends] == ["reader"]


@pytest.mark.parametrize("order", ["writer-first", "reader-first"])
def test_right_declarations_pass_whatever_the_order(order):
    by = _run("--order", order, "--delay", "1.0")
    assert by["TYPE-001"].verdict.value == "passed", by["TYPE-001"].message
    seen = by["TYPE-001"].measurements["endpoints"]
    assert {(e["endpoint"], e["topic"]) for e in seen} == {("writer", "rt/dex3/left/cmd"),
                                                           ("reader", "rt/dex3/left/state")}
    assert all(e["minimal"] and e["complete"] for e in seen)  # the identifiers it saw are recorded


def test_only_names_differ_is_said_and_which():
    by = _run("--cmd", "renamed")
    t1 = by["TYPE-001"]
    assert t1.verdict.value == "type-mismatch"
    assert "only names differ" in t1.failure.diagnosis
    assert "'driver::MotorCmd_' is named 'unitree_hg::msg::dds_::MotorCmd_'" in t1.failure.diagnosis
    assert by["CMD-001"].verdict.value == "passed"  # matched on the minimal identifier: its data is judged


def test_the_uint8_diagnosis_is_right_for_the_cyclonedds_python_version():
    """TK_UINT8 only comes from cyclonedds-python 0.11+; on 0.10.x (Unitree's SDK pins 0.10.2)
    ``types.uint8`` is TK_BYTE and announces the robot's identifiers."""
    from conformance.idl.type_judge import judge_endpoint
    from conformance.idl.typeids import python_type_ids
    from conformance.idl.variants import Uint8HandCmd_

    ids = python_type_ids(Uint8HandCmd_)
    f = judge_endpoint("rt/dex3/left/cmd", "writer", ids.type_name, ids.minimal, ids.complete, "HandCmd_")
    assert f.mismatch and "0.11" in f.diagnosis and "0.10" in f.diagnosis and "TK_BYTE" in f.diagnosis
    assert "Unitree's Python SDK declaration" not in f.diagnosis
    docs = (Path(__file__).parents[1] / "docs" / "checks.md").read_text("utf-8")
    # the mutant table's row (the per-check table names the mutant without its bug)
    line = next(line for line in docs.splitlines() if line.startswith("| `driver_uint8_mode` |"))
    assert "as Unitree's Python SDK does |" not in line and "0.11" in line


def _run_hand(*driver_args: str) -> dict[str, object]:
    launch = f"{sys.executable} {DRIVER} --role hand --domain {{domain}} --side {{side}} {' '.join(driver_args)}"
    with open_iut(f"dds:role=hand,side=left,domain={free_domain()},launch={launch}", discovery_timeout=10.0) as iut:
        report = run_suite(iut, select(roles=["hand"]), RunSettings(side="left"))
    return {r.check_id: r for r in report.results}


@pytest.mark.parametrize("order, delay", [("writer-first", 0.0), ("reader-first", 0.0), ("writer-first", 1.0),
                                          ("reader-first", 1.0)])
def test_a_hand_whose_command_reader_cannot_match_is_one_type_mismatch_whatever_the_order(order, delay):
    by = _run_hand("--order", order, "--delay", str(delay), "--cmd", "uint8")
    assert {r.verdict.value for r in by.values()} == {"type-mismatch"}, {k: r.message for k, r in by.items()}
    shared = by["TYPE-002"].details
    assert shared is not None and all(r.details is shared for r in by.values())  # one cause, told once
    assert [e["endpoint"] + " " + e["topic"] for e in shared["endpoints"]] == ["reader rt/dex3/left/cmd"]


def test_a_hand_with_the_robots_declarations_passes_type_002_whatever_the_order():
    for order in ("writer-first", "reader-first"):
        by = _run_hand("--order", order, "--delay", "1.0")
        t2 = by["TYPE-002"]
        assert t2.verdict.value == "passed", (order, t2.message)
        assert {(e["endpoint"], e["topic"]) for e in t2.measurements["endpoints"]} == {
            ("reader", "rt/dex3/left/cmd"), ("writer", "rt/dex3/left/state")}
