"""Kind ``observation``: each observation plan runs once over DDS, when its first check comes
up; each of its checks then judges the recorded ``Observation`` (a pure function of data). A
failure of the plan itself (the IUT silent, a type mismatch...) is every such check's verdict, one
cause shared by all the checks it affects.

``side=both`` (a driver's commands for both hands, one observation): each check judges each
hand's view of it (``observation.hand_view``) as a one-hand run would, and reports ONE result:
the worse of the two verdicts, the message ``left: ...; right: ...``, the measurements by hand
(``{"hands": {"left": {...}, "right": {...}}}``) and the failure (with its evidence) of the worse
hand, whose side its ``input`` names. TYPE-001/002 judge the endpoints, not a hand's commands: they
judge the whole observation once. One result per check keeps every report's ids, counts and
MUST verdicts those of the catalogue (docs/suite.md).

A check ``inconclusive`` on the observation (a timing the harness was too busy to judge:
docs/suite.md) is judged once more on a fresh run of its plan; what it says then is its verdict,
with the first attempt's figures under ``measurements["first_attempt"]``. The other checks of the
plan keep the first observation."""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

from conformance.checks.catalogue import CheckSpec
from conformance.checks.observation import BOTH, ObservationVerdict, hand_view, plan_for
from conformance.checks.registry import observation_impl
from conformance.checks.verdict import CaseFailure, CheckResult, Verdict, worse
from conformance.hand.model import SIDES
from conformance.iut import IutFailure, IutUnreachable, ObservableOverDds
from conformance.suite.kinds import Job

_STRUCTURED = frozenset({Verdict.TYPE_MISMATCH, Verdict.PROTOCOL_ERROR, Verdict.TIMEOUT})


def relative_times(evidence: Any, t0: float) -> Any:
    """An observation check's evidence with its monotonic ``t`` as seconds since the window opened
    (``t_s``), the time base every message uses."""
    if not isinstance(evidence, dict) or not isinstance(evidence.get("t"), (int, float)):
        return evidence
    out = {k: v for k, v in evidence.items() if k != "t"}
    return {"t_s": round(evidence["t"] - t0, 6), **out}


class ObservationKind:
    """Runs each observation plan once, when its first check comes up, and judges its checks."""

    def __init__(self, job: Job) -> None:
        self.iut, self.ctx, self.settings = job.iut, job.ctx, job.settings
        self.cache: dict[str, Any] = {}
        self.causes: dict[tuple[str, str], dict[str, Any]] = {}

    def result(self, spec: CheckSpec) -> CheckResult:
        plan_name = spec.observation or ""
        role = plan_name.split("-")[0]
        if not isinstance(self.iut, ObservableOverDds) or role not in self.iut.roles:
            return CheckResult(spec.id, Verdict.SKIPPED, f"the IUT adapter records no {role!r} observations "
                               "(needs a DDS adapter: --iut sim or dds:...)")
        t0 = time.perf_counter()
        if plan_name not in self.cache:
            try:
                plan = plan_for(plan_name, self.settings.side, hardware=bool(getattr(self.iut, "allow_hardware", False)))
                self.cache[plan_name] = self.iut.observe(plan)
            except IutUnreachable:
                raise
            except IutFailure as exc:
                self.cache[plan_name] = exc
        obs = self.cache[plan_name]
        if isinstance(obs, IutFailure):
            # one cause for every check it fails (across plans: the same failure seen again by a
            # later plan is the same cause): they share one details dict listing them all
            key = (obs.verdict, str(obs))
            details = self.causes.get(key)
            if details is None:
                details = self.causes[key] = {"cause": obs.verdict, "plan": plan_name, "plans": [],
                                              "message": str(obs), **(obs.details or {}), "affects": []}
            if plan_name not in details["plans"]:
                details["plans"].append(plan_name)
            details["affects"].append(spec.id)
            return CheckResult(spec.id, Verdict(obs.verdict), f"observation {plan_name!r}: {obs}", details=details)
        side, v = self._judge(spec, obs)
        if v.verdict == Verdict.INCONCLUSIVE.value:
            side, v, obs = self._repeat(spec, plan_name, v, obs)
        verdict = Verdict(v.verdict)
        failure = None
        if verdict.failing:
            token = f"observe:{plan_name}"
            failure = CaseFailure(case=token, input={"plan": plan_name, "side": side},
                                  expected=spec.title, got=relative_times(v.evidence, obs.window[0]), detail=v.detail,
                                  diagnosis=v.diagnosis, replay=self.settings.replay_command(spec.id, token))
        return CheckResult(spec.id, verdict, v.detail, failed_cases=int(verdict.failing), failure=failure,
                           measurements=v.measurements, duration_s=time.perf_counter() - t0,
                           details=v.evidence if verdict in _STRUCTURED else None)

    def _judge(self, spec: CheckSpec, obs: Any) -> tuple[str, ObservationVerdict]:
        """(the side named in a failure, the verdict) of ``spec`` on ``obs``: per hand for ``side=both``."""
        if self.settings.side == BOTH and spec.area != "TYPE":
            return self._per_hand(spec.id, obs)
        return self.settings.side, observation_impl(spec.id)(obs, self.ctx)

    def _per_hand(self, check_id: str, obs: Any) -> tuple[str, ObservationVerdict]:
        """(the worse hand, the one verdict for both) of a ``side=both`` observation (module doc)."""
        judged = {hand: observation_impl(check_id)(hand_view(obs, hand), replace(self.ctx, side=hand)) for hand in SIDES}
        worst = SIDES[0]
        for hand in SIDES[1:]:
            if worse(Verdict(judged[worst].verdict), Verdict(judged[hand].verdict)) != Verdict(judged[worst].verdict):
                worst = hand
        w = judged[worst]
        detail = "; ".join(f"{hand}: {judged[hand].detail}" for hand in SIDES)
        return worst, ObservationVerdict(w.verdict, detail, f"{worst}: {w.diagnosis}" if w.diagnosis else None,
                                         {"hands": {hand: judged[hand].measurements for hand in SIDES}}, w.evidence)

    def _repeat(self, spec: CheckSpec, plan_name: str, first: ObservationVerdict,
                obs: Any) -> tuple[str, ObservationVerdict, Any]:
        """``spec`` judged on a second run of its plan, its first (inconclusive) figures kept; a
        second run the IUT fails keeps the first verdict, with why the repeat could not judge."""
        hardware = bool(getattr(self.iut, "allow_hardware", False))
        plan = plan_for(plan_name, self.settings.side, hardware=hardware)
        try:
            if plan.before_repeat:
                self.iut.observe(plan_for(plan.before_repeat, self.settings.side, hardware=hardware))
            again = self.iut.observe(plan)
        except IutUnreachable:
            raise
        except IutFailure as exc:
            return (self.settings.side, replace(first, detail=f"{first.detail} (the repeat failed: {exc.verdict}: "
                                                f"{exc})"), obs)
        side, v = self._judge(spec, again)
        said = "still inconclusive" if v.verdict == Verdict.INCONCLUSIVE.value else "judged"
        return side, replace(v, detail=f"{v.detail} (repeated once, {said}; the first attempt was inconclusive)",
                             measurements={**v.measurements, "first_attempt": first.measurements}), again
