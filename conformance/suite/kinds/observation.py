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
MUST verdicts those of the catalogue (docs/suite.md)."""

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
        side = self.settings.side
        if side == BOTH and spec.area != "TYPE":
            side, v = self._per_hand(spec.id, obs)
        else:
            v = observation_impl(spec.id)(obs, self.ctx)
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
