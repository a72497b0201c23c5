"""A fuzz campaign: a budget of time or cases, run as a series of short Hypothesis runs.

:class:`Campaign` is the entry point for every target: it runs the campaign loop
(:class:`~conformance.fuzz.campaign_base.CampaignBase`, where the generation, the judging and the
bookkeeping are described) for ``codec``, ``reader`` and ``bridge`` over shim ops, the
bridge-program campaign (:class:`~conformance.fuzz.bridge_campaign.BridgeWireCampaign`: HandCmd_
over DDS in, frames on a pty out) for ``--target bridge`` on a bridge program, and the stateful
hand campaign (:class:`~conformance.fuzz.hand_campaign.HandCampaign`) for ``--target hand``.
:func:`replay` runs a stored finding again the same way.
"""

from __future__ import annotations

import time

from conformance.fuzz.bridge_campaign import BridgeWireCampaign
from conformance.fuzz.bridge_campaign import replay_program as replay_wire
from conformance.fuzz.campaign_base import CampaignBase, CampaignConfig, CampaignResult, _bridge_program, replay_options
from conformance.fuzz.findings import Finding
from conformance.fuzz.hand_campaign import HandCampaign, replay_program
from conformance.fuzz.targets import Observation
from conformance.strategies.cases import Case, StreamCase


class Campaign(CampaignBase):
    """The campaign ``cfg.target`` needs (see the module doc)."""

    def run(self) -> CampaignResult:
        if self.cfg.target == "hand":
            self._t0 = time.monotonic()
            return self._run_hand()
        if self.cfg.target == "bridge" and _bridge_program(self.cfg.iut):
            return BridgeWireCampaign(self.cfg).run()  # HandCmd_ over DDS in, frames on a pty out
        return super().run()

    def _run_hand(self) -> CampaignResult:
        hc = HandCampaign(self)
        try:
            self.cases = hc.run()
        finally:
            self.close()
            self.progress.show(self.cases, time.monotonic() - self._t0, len(self.findings), len(hc.behaviours),
                               self._budget_text(), force=True)
            self.progress.done()
        return CampaignResult(self.cases, time.monotonic() - self._t0, 1, self.findings, len(hc.behaviours),
                              timeline=self.progress.timeline)


def replay(finding: Finding, iut: str | None = None, allow_hardware: bool = False) -> Observation:
    """Run the finding's case again over the same transport (or ``iut``); the new observation."""
    if finding.target == "hand":
        return Observation(Case.from_json(finding.case), replay_program(finding, iut, allow_hardware), "hand.program")
    if finding.case.get("op") == "bridge.wire":
        return Observation(Case.from_json(finding.case), replay_wire(finding, iut, allow_hardware), "bridge.wire")
    cfg = CampaignConfig(iut=iut or finding.iut, iut_options=replay_options(finding, allow_hardware),
                         target=finding.target, hardware=allow_hardware and finding.target == "bridge",
                         profile=finding.profile, save=False, progress=False, accepts=tuple(finding.accepts))
    c = Campaign(cfg)
    c.open()
    try:
        case = StreamCase.from_json(finding.case) if finding.target == "reader" else Case.from_json(finding.case)
        return c.target.run([case])[0]
    finally:
        c.close()
