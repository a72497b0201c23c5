"""Diagnoses name the real fault, once (issue 9, item 7): one cause told once for the checks it
affects, structured details in the JSON report, NaN reported by the finiteness check only, values
in one notation, shifted mode ids named, the offending value in ``got`` with window-relative time,
and the bridge's stale CRC, wrong header and frame-by-frame discards.

The observations are recorded data (what an adapter returns), judged by the real checks and runner;
the bridge frames come from tests/_docs_bridge.py, an encoder written from docs/protocol.md.
"""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
from _docs_bridge import crc32_core, my_bridge  # tests/ is on sys.path (pytest's prepend import mode)

from conformance.adapters.dds_types import IutTypeMismatch, judge_endpoint
from conformance.checks.base import CheckContext
from conformance.checks.catalogue import PARAMS, select
from conformance.checks.observation import Observation, Sample, WireFrame, hold_command, plan_for
from conformance.checks.registry import observation_impl
from conformance.checks.roles.wire import split_run
from conformance.codec.scaling import load_profile
from conformance.hand.model import cmd_topic
from conformance.idl.typeids import python_type_ids
from conformance.idl.variants import Uint8HandCmd_
from conformance.report.json_report import to_json
from conformance.report.terminal import render
from conformance.suite.results import RunSettings
from conformance.suite.runner import run_suite

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = json.loads((ROOT / "docs" / "report-schema.json").read_text())
CTX = CheckContext(profile=load_profile("dex3"), params=PARAMS)
T0 = 1000.0  # a monotonic clock far from zero, as on a real machine


def _obs(cmds: list[dict]) -> Observation:
    p = plan_for("controller", "left")
    return Observation(p, (T0, T0 + 2.0), [Sample(T0 + 0.01 * k, cmd_topic("left"), c) for k, c in enumerate(cmds)])


class Recorded:
    """An adapter that hands back one recorded observation (or raises what an adapter raises)."""

    roles = frozenset({"controller"})

    def __init__(self, result: Observation | Exception) -> None:
        self.result = result

    def observe(self, plan: object) -> Observation:
        if isinstance(self.result, Exception):
            raise self.result
        return self.result


def _run(result: Observation | Exception):
    return run_suite(Recorded(result), select(roles=["controller"]), RunSettings(iut="dds:role=controller,side=left,"
                                                                                     "domain=42"))


def test_nan_is_reported_by_the_finiteness_check_only():
    c = hold_command("left", 0.5)
    c["motor_cmd"][2] = dict(c["motor_cmd"][2], q="nan", kp="nan")
    obs = _obs([c])
    v3 = observation_impl("CMD-003")(obs, CTX)
    assert v3.verdict == "failed" and "motor_cmd[2].q = nan is not finite" in v3.detail
    for check in ("CMD-004", "CMD-005"):
        v = observation_impl(check)(obs, CTX)
        assert v.verdict == "passed", (check, v.detail)


def test_values_print_in_one_notation():
    c = hold_command("left", 0.5)
    c["motor_cmd"][0] = dict(c["motor_cmd"][0], q=1.2000000476837158, kp=7.0)
    d4 = observation_impl("CMD-004")(_obs([c]), CTX).detail
    d5 = observation_impl("CMD-005")(_obs([c]), CTX).detail
    assert "q = 1.2 outside the left hand's limits [-1.05, 1.05]" in d4, d4
    assert "kp = 7 outside [0, 5]" in d5, d5


def test_shifted_mode_ids_are_named():
    c = hold_command("left", 0.5)
    c["motor_cmd"] = [dict(m, mode=0x10 | (i + 1)) for i, m in enumerate(c["motor_cmd"])]
    v = observation_impl("CMD-002")(_obs([c]), CTX)
    assert v.verdict == "failed" and v.diagnosis.startswith("ids shifted by one"), v.diagnosis


def test_got_shows_the_offending_value_and_times_are_relative_to_the_window():
    good = hold_command("left", 0.5)
    bad = hold_command("left", 0.5)
    bad["motor_cmd"][4] = dict(bad["motor_cmd"][4], q=-3.0)
    report = _run(_obs([good, good, bad]))
    r = next(x for x in report.results if x.check_id == "CMD-004")
    assert r.failure is not None and r.failure.got["value"] == -3.0 and r.failure.got["field"] == "motor_cmd[4].q"
    assert r.failure.got["t_s"] == 0.02 and "t" not in r.failure.got  # as the message: "at t=0.020 s"
    assert "t=0.020 s" in r.message


def test_one_cause_is_told_once_listing_the_checks_it_affects_with_structured_details():
    ids = python_type_ids(Uint8HandCmd_)
    f = judge_endpoint("rt/dex3/left/cmd", "writer", ids.type_name, ids.minimal, ids.complete, "HandCmd_")
    report = _run(IutTypeMismatch([f]))
    controller = [s.id for s in select(roles=["controller"])]
    assert all(r.verdict.value == "type-mismatch" for r in report.results)
    shared = report.results[0].details
    assert shared is not None and shared["affects"] == controller
    assert all(r.details is shared for r in report.results)
    text = render(report)
    assert text.count(f.diagnosis) == 1, text  # the paragraph once, not once per check
    assert ", ".join(controller) in text
    doc = to_json(report)
    jsonschema.validate(doc, SCHEMA)
    ep = doc["results"][0]["details"]["endpoints"][0]
    assert ep["topic"] == "rt/dex3/left/cmd" and ep["endpoint"] == "writer" and ep["minimal"] == ids.minimal
    assert ep["expected_minimal"] != ids.minimal and ep["expected_type_name"] == ids.type_name


# ---------------------------------------------------------------- the bridge's wire
def _bridge_obs(frames_for) -> Observation:  # noqa: ANN001 - a function of (k, command, reference frames)
    p = plan_for("bridge", "left")
    frames: list[WireFrame] = []
    for k, c in enumerate(p.commands):
        frames += frames_for(k, c, my_bridge(c.msg))
    return Observation(p, (T0, T0 + p.duration_s), frames=frames)


def _with_crc(frame_hex: str, crc_hex: str) -> str:
    return frame_hex[:32] + crc_hex


def test_a_stale_crc_is_diagnosed_as_stale():
    first = my_bridge(plan_for("bridge", "left").commands[0].msg)

    def frames_for(k, c, mine):  # noqa: ANN001, ANN202
        if c.label == "hold-0.3":  # new fields, the CRC words of hold-mid's frames
            return [WireFrame(T0 + c.at_s + 0.01, _with_crc(f, first[i][32:]), k, "crc") for i, f in enumerate(mine)]
        return [WireFrame(T0 + c.at_s + 0.01, f, k) for f in mine]

    v = observation_impl("BRIDGE-004")(_bridge_obs(frames_for), CTX)
    assert v.verdict == "failed" and v.diagnosis.startswith("stale CRC"), v.diagnosis
    assert "command 0's (hold-mid)" in v.diagnosis


def test_another_wrong_crc_is_not_called_stale():
    def frames_for(k, c, mine):  # noqa: ANN001, ANN202
        if c.label == "hold-0.3":
            return [WireFrame(T0 + c.at_s + 0.01, _with_crc(f, "00000000"), k, "crc") for f in mine]
        return [WireFrame(T0 + c.at_s + 0.01, f, k) for f in mine]

    v = observation_impl("BRIDGE-004")(_bridge_obs(frames_for), CTX)
    assert v.verdict == "failed" and "wrong CRC word" in v.diagnosis and "stale" not in v.diagnosis


def test_a_bad_header_names_the_bytes():
    def frames_for(k, c, mine):  # noqa: ANN001, ANN202
        return [WireFrame(T0 + c.at_s + 0.01, f, k, "noise")
                for f in my_bridge(c.msg, head=b"\xfe\xef")]

    v = observation_impl("BRIDGE-004")(_bridge_obs(frames_for), CTX)
    assert v.verdict == "failed" and "start with fe ef instead of the header fe ee" in v.diagnosis, v.diagnosis


def test_discarded_frames_are_kept_apart_not_merged_into_one_run():
    mine = my_bridge(plan_for("bridge", "left").commands[0].msg)
    stale = b"".join(bytes.fromhex(_with_crc(f, "00000000")) for f in mine)
    pieces = split_run(100, stale)
    assert [o for o, _ in pieces] == [100 + 20 * i for i in range(7)]
    assert all(len(p) == 20 and p[:2] == b"\xfe\xee" for _, p in pieces)
    noise = bytes(range(37))
    assert split_run(5, noise) == [(5, noise)]  # not frame-shaped: kept as it is
    assert crc32_core([0]) == 0xC704DD7B  # docs/protocol.md P-CRC-1's check value: the encoder is right
