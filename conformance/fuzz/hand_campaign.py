"""A ``--target hand`` campaign: the stateful hand machine against a hand over DDS, in short
Hypothesis runs, each finding shrunk by deleting steps (bounded in time) and saved.

Why not Hypothesis' own shrinker: every example takes real time (a silence across the timeout is
1.1-1.3 s) and Hypothesis may try hundreds of them. Instead a run stops at the first violation
(``Phase.shrink`` off), and the program that failed is shrunk here, one step deleted at a time,
keeping a deletion when the program still fails with the same signature, for at most
``shrink_s`` seconds (``finding.shrunk`` says whether the pass finished). Runs are seeded
``seed + run`` (``ci`` mode, or ``--seed``), so a campaign is repeatable; ``nightly`` explores and
keeps failing examples in the example database like the other targets.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from hypothesis import Phase, seed, settings
from hypothesis.errors import Flaky
from hypothesis.stateful import get_state_machine_test

from conformance.fuzz.findings import Finding
from conformance.fuzz.hand import Violation
from conformance.fuzz.hand_target import HandTarget
from conformance.fuzz.oracles import FindingClass, Flag
from conformance.fuzz.profiles import profile as settings_profile
from conformance.fuzz.stateful import HandViolation, hand_machine
from conformance.strategies.cases import Case

EXAMPLES_PER_RUN = 20
DEFAULT_STEPS = 8  # steps per example (Hypothesis' stateful_step_count)
DEFAULT_HAND_CASES = 200  # steps, when neither a time nor a case budget is given
EXPECTED = {"model": "docs/dds.md 'The simulated hand'; P-BRIDGE-2, P-STATE-3, P-TIMEOUT-1 (report in [1.0, 1.25] s)"}


def program_case(steps: list[dict[str, Any]], side: str) -> dict[str, Any]:
    return Case("hand.program", {"side": side, "steps": steps}, ("stateful",)).to_json()


def flag_of(v: Violation) -> Flag:
    return Flag(FindingClass(v.cls), v.signature, v.detail, EXPECTED,
                {"what": v.what, "evidence": v.evidence, "detail": v.detail})


def shrink(target: HandTarget, steps: list[dict[str, Any]], signature: str, budget_s: float
           ) -> tuple[list[dict[str, Any]], Violation | None, bool]:
    """Delete steps while the program still fails with ``signature``; (steps, its violation,
    finished). Bursts are also tried as their first command alone."""
    deadline = time.monotonic() + budget_s
    counted = target.step_count  # shrinking replays are not the campaign's cases
    try:
        return _shrink(target, steps, signature, deadline)
    finally:
        target.step_count = counted


def _shrink(target: HandTarget, steps: list[dict[str, Any]], signature: str, deadline: float
            ) -> tuple[list[dict[str, Any]], Violation | None, bool]:
    """Delete blocks of steps, halves first, then single steps (a coarse ddmin), then try each
    burst as its first command alone; a change is kept when the same signature still fails."""
    best: Violation | None = None

    def fails(cand: list[dict[str, Any]]) -> bool:
        nonlocal best
        v = target.run(cand)
        if v is not None and v.signature == signature:
            best = v
            return True
        return False

    size = max(1, len(steps) // 2)
    while True:
        k, changed = 0, False
        while k < len(steps):
            if time.monotonic() >= deadline:
                return steps, best, False
            cand = steps[:k] + steps[k + size:]
            if cand and fails(cand):
                steps, changed = cand, True
            else:
                k += size
        if size == 1 and not changed:
            break
        size = max(1, size // 2) if not changed or size > 1 else 1
    for k, st in enumerate(steps):
        if st["do"] == "burst":
            if time.monotonic() >= deadline:
                return steps, best, False
            cand = steps[:k] + [{"do": "command", "cmd": st["cmds"][0], "why": "valid"}] + steps[k + 1:]
            if fails(cand):
                steps = cand
    return steps, best, True


class HandCampaign:
    """Runs inside :class:`conformance.fuzz.campaign.Campaign` (which owns the budget, the store,
    the database and the progress line)."""

    def __init__(self, camp: Any) -> None:
        self.camp = camp
        self.cfg = camp.cfg
        self.target: HandTarget | None = None
        self.behaviours: set[str] = set()
        self.flaky: list[Violation] = []  # violations whose program did not fail again

    def _over(self) -> bool:
        c, t = self.cfg, self.target
        steps = t.step_count if t is not None else 0
        if c.cases is not None and steps >= c.cases:
            return True
        if c.budget_s is not None and time.monotonic() - self.camp._t0 >= c.budget_s:
            return True
        return c.cases is None and c.budget_s is None and steps >= DEFAULT_HAND_CASES

    def _tick(self) -> bool:
        over = self._over()
        t = self.target
        if t is not None:
            for s in t.steps[-1:]:
                self.behaviours.add(s.get("why", s["do"]))
            if t.judge.reports:
                self.behaviours.add("timeout-reported")
            if t.judge.inconclusive:  # the harness too late to judge a timeout: never a finding
                self.behaviours.add("timeout-inconclusive")
            self.camp.progress.show(t.step_count, time.monotonic() - self.camp._t0, len(self.camp.findings),
                                    len(self.behaviours), self.camp._budget_text())
        return over

    def run(self) -> int:
        """Run the campaign; returns the number of steps executed (the campaign's cases)."""
        cfg = self.cfg
        self.target = HandTarget(cfg.iut, cfg.iut_options, side=cfg.side)
        self.camp.iut = self.target  # closed by Campaign.close
        known: set[str] = set()
        runs = 0
        while runs == 0 or not self._over():
            seen: list[tuple[Violation, list[dict[str, Any]]]] = []
            machine = hand_machine(self.target, should_stop=self._tick, side=cfg.side, known=known, seen=seen)
            base = settings_profile(cfg.mode)
            phases = (Phase.reuse,) if cfg.replay_database_only else \
                tuple(p for p in base.phases if p is not Phase.shrink)
            s = settings(base, max_examples=EXAMPLES_PER_RUN, stateful_step_count=cfg.steps or DEFAULT_STEPS,
                         database=self.camp.database, phases=phases)
            test = get_state_machine_test(machine, settings=s)
            test.hypothesis.inner_test._hypothesis_internal_add_digest = (  # type: ignore[attr-defined]
                f"dex3-fuzz|hand|{cfg.side}".encode())
            if cfg.seed is not None or cfg.mode == "ci":
                test = seed((cfg.seed or 0) + runs)(test)
            try:
                test()
            except (HandViolation, Flaky, BaseExceptionGroup):
                pass  # the violation is in ``seen`` (Flaky: its final replay did not fail again)
            except Exception:
                if not seen:
                    raise
            if seen and self._found(*seen[0], runs):
                known.add(seen[0][0].signature)
            runs += 1
            if cfg.replay_database_only:
                break
        return self.target.step_count

    def _found(self, v: Violation, steps: list[dict[str, Any]], run: int) -> bool:
        """Shrink and save a violation; False (nothing saved) if its program does not fail the same
        way again on replay: timing noise of a loaded machine is not a finding."""
        cfg = self.cfg
        assert self.target is not None
        shrunk, better = False, None
        if cfg.shrink_s:
            steps, better, shrunk = shrink(self.target, steps, v.signature, cfg.shrink_s)
        if better is None:  # no shrinking replay failed: confirm the program itself once
            counted = self.target.step_count
            again = self.target.run(steps)
            self.target.step_count = counted
            if again is None or again.signature != v.signature:
                self.flaky.append(v)
                print(f"fuzz hand: {v.signature} did not reproduce on replay (timing noise?); not saved",
                      file=sys.stderr)
                return False
            better = again
        v = better
        flag = flag_of(v)
        from conformance.fuzz.campaign_base import _jsonable

        f = Finding(cls=flag.cls.value, signature=flag.signature, detail=flag.detail, target="hand", iut=cfg.iut,
                    case=program_case(steps, cfg.side), expected=flag.expected, got=flag.got, profile=cfg.profile,
                    iut_options=_jsonable(cfg.iut_options),
                    seed=(cfg.seed or 0) + run if cfg.seed is not None or cfg.mode == "ci" else None,
                    mode=cfg.mode, shrunk=shrunk)
        if cfg.save:
            self.camp.store.save(f)
        self.camp.findings.append(f)
        return True


def replay_program(finding: Finding, iut: str | None = None, allow_hardware: bool = False) -> Flag | None:
    """Run a hand finding's program again (on ``iut`` if given); the flag it raises now, or None."""
    from conformance.adapters.spec import split_spec
    from conformance.fuzz.campaign_base import replay_options

    args = finding.case["args"]
    # the finding's adapter options belong to its transport (a launch= command...): not to another
    same = iut is None or split_spec(iut)[0] == split_spec(finding.iut)[0]
    options = replay_options(finding, allow_hardware) if same else {}
    with HandTarget(iut or finding.iut, options, side=args.get("side", "left")) as t:
        v = t.run(args["steps"])
    return flag_of(v) if v is not None else None
