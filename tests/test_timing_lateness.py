"""Timing verdicts that know how late the harness was (issue 25, item 3; docs/suite.md,
"Inconclusive: when the harness was too busy to judge").

The paused harness: a correct independent hand (fixtures/iuts/servo_hand.py, written from the
docs) judged by STATE-005 while the harness process is stopped (SIGSTOP) for 300 ms of every
second, the pauses timed so one begins just before the hand's timeout report is due: today's
harness stamped a state when it took it, and measured the report the pause late (1.27..1.30 s:
NOT CONFORMANT). Measured between source timestamps, with the harness's own lateness recorded,
every run passes or is inconclusive. The same hand reporting 600 ms late on an idle machine still
fails.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from conformance.adapters.dds_domain import free_domain

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
HELPER = ROOT / "tests" / "_paused_harness.py"
PAUSE_S, PERIOD_S = 0.3, 1.0
LEAD_S = 0.985  # a pause begins this long after the last command: just before the 1 s report is due


def _servo(extra: str = "") -> str:
    return f"{PY} -m fixtures.iuts.servo_hand --domain {{domain}} --side {{side}} --servo second-order --rate 100 {extra}"


def _harness(launch: str, runs: int, paused: bool) -> tuple[list[dict], float]:
    """``runs`` STATE-005 runs in one harness process (tests/_paused_harness.py), stopped for
    PAUSE_S of every PERIOD_S when ``paused``, the pauses' phase set by the commands it sends."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([PY, str(HELPER), "--launch", launch, "--domain", str(free_domain()), "--runs", str(runs)],
                         cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    last_sent = [0.0]
    results: list[dict] = []
    paused_s = [0.0]

    def read() -> None:
        assert p.stdout is not None
        for line in p.stdout:
            d = json.loads(line)
            if "sent" in d:
                last_sent[0] = d["sent"]
            else:
                results.append(d)

    def pause() -> None:
        anchor, done = time.monotonic(), 0.0  # done: the end of the last pause
        while p.poll() is None:
            base = last_sent[0] + LEAD_S if last_sent[0] else anchor
            # the first pause of the grid base + k * PERIOD_S that begins after the last one ended
            start = base + max(0, -(-(done - base) // PERIOD_S)) * PERIOD_S
            now = time.monotonic()
            if now < start:
                time.sleep(min(0.002, start - now))
                continue
            try:
                os.kill(p.pid, signal.SIGSTOP)
                time.sleep(PAUSE_S)
                os.kill(p.pid, signal.SIGCONT)
            except ProcessLookupError:
                return
            paused_s[0] += PAUSE_S
            done = time.monotonic()

    threads = [threading.Thread(target=read, daemon=True)] + ([threading.Thread(target=pause, daemon=True)]
                                                               if paused else [])
    for t in threads:
        t.start()
    try:
        p.wait(timeout=90)
    finally:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGCONT)
            p.kill()
            p.wait(5)
    for t in threads:
        t.join(5)
    assert p.returncode == 0, p.stderr.read() if p.stderr else ""
    assert len(results) == runs, results
    return results, paused_s[0]


def _fuzz_late_hand() -> object:
    """The hand fuzzer's program "stop, then the closing silence" on the 600 ms-late hand."""
    from conformance.fuzz.hand_target import HandTarget
    from conformance.idl.jsonmap import hand_cmd_to_json
    from conformance.idl.types import make_hand_cmd

    spec = f"dds:role=hand,side=left,domain={free_domain()}"
    with HandTarget(spec, {"launch": _servo("--timeout-s 1.6"), "discovery_timeout": 20}) as target:
        return target.run([{"do": "command", "cmd": hand_cmd_to_json(make_hand_cmd(timeout=True)), "why": "stop"},
                           {"do": "silence", "why": "closing"}])


@pytest.mark.dds
def test_a_paused_harness_never_fails_a_correct_hand_and_a_late_hand_still_fails(monkeypatch) -> None:
    """20 paused runs (5 harness processes of 4 runs each, at once), then, on a harness nobody
    pauses, the late hand judged by the suite and by the hand fuzzer (at once). Costs 35-50 s on
    this 2-core machine under the load of five other test runs (load average 13-17), most of it
    the 20 runs' real time (each observes the 2.5 s of plan hand-timeout)."""
    from concurrent.futures import ThreadPoolExecutor

    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the hand fixture is launched as a program
    with ThreadPoolExecutor(5) as pool:
        paused = [pool.submit(_harness, _servo(), 4, True) for _ in range(5)]
        runs = [r for f in paused for r in f.result()[0]]
        pauses = sum(f.result()[1] for f in paused)
        # then, the paused harnesses gone, the late hand: by the suite and by the hand fuzzer
        late = pool.submit(_harness, _servo("--timeout-s 1.6"), 1, False)
        fuzzed = pool.submit(_fuzz_late_hand)
        [wrong] = late.result()[0]
        finding = fuzzed.result()
    assert pauses > 0
    verdicts = [r["verdict"] for r in runs]
    assert len(verdicts) == 20 and set(verdicts) <= {"passed", "inconclusive"}, [
        (r["verdict"], r["message"]) for r in runs if r["verdict"] not in ("passed", "inconclusive")]
    for r in runs:  # every timed window says how late the harness was, and what the launched hand waited
        assert "harness_late_s" in r["measurements"] and "iut_runq_wait_s" in r["measurements"], r
        assert r["exit_code"] == (0 if r["verdict"] == "passed" else 5), r
    print(f"paused harness: {verdicts.count('passed')} passed, {verdicts.count('inconclusive')} inconclusive "
          f"of 20; harness lateness up to {max(r['measurements']['harness_late_s'] for r in runs)} s")
    # the hand that reports 600 ms late, on an idle harness: the harness's lateness cannot cover it
    assert wrong["verdict"] == "failed" and wrong["exit_code"] == 1, wrong
    assert 1.55 <= wrong["measurements"]["latency_s"] <= 1.75, wrong
    assert wrong["measurements"]["harness_late_s"] < 0.35, wrong  # not so busy that 600 ms late could be ours
    # ... and for the hand fuzzer it is still a finding
    assert finding is not None and finding.signature == "differential:hand:timeout-late", finding


# -- the verdict, pure: judged, ranked, repeated, reported -------------------------------------------
def _timeout_obs(latency: float, wakes: tuple = (), rx_late: float = 0.0):
    """A hand-timeout observation whose hand reports its timeout ``latency`` s after the last
    command; ``wakes``: the harness's late wake-ups, (when, how late), ``when`` counted from the
    last command (the plan's shape is not this test's); ``rx_late``: every state taken that late."""
    from conformance.checks.observation import Observation, Sample, plan_for
    from conformance.hand.model import state_topics

    p = plan_for("hand-timeout", "left")
    t_last = max(c.at_s for c in p.commands)
    wakes = [(t_last + t, late) for t, late in wakes]
    sent = [Sample(c.at_s, p.cmd_topic, c.msg, "harness") for c in p.commands]
    got = []
    for k in range(int(p.duration_s * 100)):
        t = k / 100 + 0.005
        fired = t > t_last + latency
        got.append(Sample(t, state_topics("left")[0],
                          {"motor_state": [{"mode": i | 0x10 | int(fired) << 7, "q": 0.0} for i in range(7)]},
                          t_rx=t + rx_late))
    return Observation(p, (0.0, p.duration_s), samples=sorted(sent + got, key=lambda s: s.t), wakes=list(wakes))


def _judge(obs):
    from conformance.checks.base import CheckContext
    from conformance.checks.catalogue import PARAMS
    from conformance.checks.registry import observation_impl
    from conformance.codec.scaling import load_profile

    return observation_impl("STATE-005")(obs, CheckContext(profile=load_profile("dex3"), params=PARAMS))


@pytest.mark.parametrize(("latency", "wakes", "rx_late", "expected"), [
    (1.0, (), 0.0, "passed"),
    (1.4, (), 0.0, "failed"),  # an idle harness: 150 ms past the limit is the hand's
    (1.4, ((1.41, 0.3),), 0.0, "inconclusive"),  # the harness's loop woke 300 ms late meanwhile
    (1.4, ((-0.19, 0.3),), 0.0, "failed"),  # ... but before the window: no excuse
    (1.4, (), 0.2, "inconclusive"),  # every state taken 200 ms after it was written
    (1.6, ((1.41, 0.3),), 0.0, "failed"),  # 350 ms past the limit: more than the harness was late
    (0.5, ((0.51, 0.3),), 0.0, "failed"),  # early is never the harness's lateness
])
def test_a_late_report_is_inconclusive_only_within_the_harness_lateness(latency, wakes, rx_late, expected) -> None:
    v = _judge(_timeout_obs(latency, wakes, rx_late))
    assert v.verdict == expected, v
    if expected != "failed" or latency > 1:
        assert {"harness_late_s", "harness_wake_late_s", "harness_rx_late_s"} <= set(v.measurements)
    if expected == "inconclusive":
        assert "too busy to judge" in v.detail and v.measurements["harness_late_s"] >= 0.2


def test_inconclusive_ranks_between_acceptable_and_failed_and_is_not_failing() -> None:
    from conformance.checks.verdict import FAILING, Verdict, worse

    inc = Verdict.INCONCLUSIVE
    assert inc not in FAILING and not inc.failing
    assert worse(Verdict.PASSED, inc) is inc and worse(inc, Verdict.ACCEPTABLE) is inc
    assert worse(inc, Verdict.SKIPPED) is inc and worse(inc, Verdict.FAILED) is Verdict.FAILED


class _Hand:
    """An adapter whose observations of hand-timeout are ``latencies`` in turn (the harness 300 ms late)."""

    roles = frozenset({"hand"})

    def __init__(self, *latencies: float) -> None:
        self.latencies, self.plans = list(latencies), []

    def observe(self, plan):
        self.plans.append(plan.name)
        if plan.name != "hand-timeout":
            return _timeout_obs(1.0)
        return _timeout_obs(self.latencies.pop(0), ((1.41, 0.3),))


def _report(hand: _Hand):
    from conformance.checks.catalogue import select
    from conformance.suite.results import RunSettings
    from conformance.suite.runner import run_suite

    return run_suite(hand, select(ids=["STATE-005"]), RunSettings(iut="sim"))


def test_the_suite_repeats_an_inconclusive_observation_once_and_exits_5_if_it_stays(tmp_path: Path) -> None:
    import xml.etree.ElementTree as ET

    import jsonschema

    from conformance.cli import EXIT_INCONCLUSIVE
    from conformance.report import html, json_report, junit
    from conformance.report.terminal import render

    hand = _Hand(1.4, 1.0)  # inconclusive, then judged on the repeat: passed
    report = _report(hand)
    [r] = report.results
    assert hand.plans == ["hand-timeout", "hand-clear", "hand-timeout"]  # the timeout cleared before the repeat
    assert r.verdict.value == "passed" and "repeated once" in r.message
    assert r.measurements["first_attempt"]["harness_late_s"] == 0.3
    assert report.exit_code() == 0

    hand = _Hand(1.4, 1.45)  # inconclusive twice: no verdict, exit 5, in every report
    report = _report(hand)
    [r] = report.results
    assert r.verdict.value == "inconclusive" and "still inconclusive" in r.message
    assert report.exit_code() == EXIT_INCONCLUSIVE == 5 and not report.conformant
    text = render(report, verbose=True)
    assert "INCONCLUSIVE STATE-005" in text and "harness late up to 0.300 s" in text
    assert "no verdict (exit 5)" in text.splitlines()[-1]
    doc = json_report.to_json(report)
    jsonschema.validate(doc, json.loads((ROOT / "docs" / "report-schema.json").read_text()))
    assert doc["exit_code"] == 5 and doc["counts"]["inconclusive"] == 1
    assert doc["results"][0]["measurements"]["harness_late_s"] == 0.3
    suite = ET.fromstring(junit.to_xml(report))
    assert suite.get("failures") == "0" and suite.get("skipped") == "1"
    assert suite.find("testcase/skipped").get("message").startswith("inconclusive: ")
    page = html.render(report)
    assert 'class="banner inconclusive">INCONCLUSIVE' in page and "<th>inconclusive</th>" in page

    hand = _Hand(1.6)  # beyond the harness's lateness: failed at once, no repeat
    report = _report(hand)
    assert report.results[0].verdict.value == "failed" and hand.plans == ["hand-timeout"]
    assert report.exit_code() == 1
