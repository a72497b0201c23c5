"""The safety envelope: no strategy's output, once made safe, leaves it; and it really bounds."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from conformance.codec import load_profile
from conformance.fuzz.expand import perturb, pools
from conformance.safety import ENVELOPE
from conformance.strategies import messages as SM
from conformance.strategies import values as SV
from conformance.strategies.cases import Case

P = load_profile("dex3")
ANY_CMD = st.one_of(SM.hand_cmds(P), SM.hand_cmds(P, value=SV.physical_boundary), SM.hand_cmds(P, value=SV.physical_any),
                    SM.hand_cmds_invalid(P).map(lambda t: t[0]))


@settings(max_examples=150)
@given(ANY_CMD, st.sampled_from(["left", "right"]), st.integers(0, 2**32 - 1))
def test_no_generated_command_leaves_the_envelope_once_made_safe(cmd, side, seed):
    import random

    assert ENVELOPE.violations(ENVELOPE.make_safe(cmd, side), side) == []
    variant = perturb(Case("bridge.cmd_to_frames", {"hand_cmd": cmd}), random.Random(seed), pools(P))
    assert ENVELOPE.violations(ENVELOPE.make_safe(variant.args["hand_cmd"], side), side) == []


def test_the_envelope_refuses_what_it_must():
    from conformance.idl.jsonmap import hand_cmd_to_json
    from conformance.idl.types import make_hand_cmd

    ok = hand_cmd_to_json(make_hand_cmd(q=[0.0, 0.0, 0.5, -0.5, -0.5, -0.5, -0.5], kp=1.5, kd=0.1))
    assert ENVELOPE.violations(ok, "left") == []
    assert ENVELOPE.violations(ok, "right")  # left-hand positions are outside the right hand's limits
    for bad in (dict(kp=ENVELOPE.kp_max * 2), dict(kd=-0.1), dict(tau=math.nan), dict(dq=100.0)):
        cmd = hand_cmd_to_json(make_hand_cmd(q=[0.0, 0.0, 0.5, -0.5, -0.5, -0.5, -0.5], **bad))
        assert ENVELOPE.violations(cmd, "left"), bad
    assert "SAFETY ENVELOPE" in ENVELOPE.describe() and "kp in [0, 5.0]" in ENVELOPE.describe()


def test_a_hardware_campaign_prints_the_envelope_and_sends_only_safe_commands(tmp_path, capsys):
    from conformance.cli import main
    from conformance.fuzz.campaign import Campaign, CampaignConfig

    sent = []
    c = Campaign(CampaignConfig(target="bridge", hardware=True, cases=32, batch=16, findings=str(tmp_path),
                                progress=False))
    run = c.batch

    def record(genome):  # what goes to the IUT
        cases = run(genome)
        sent.extend(cases)
        return cases
    c.batch = record
    c.run()
    assert sent and all(ENVELOPE.violations(x.args["hand_cmd"], "left") == [] for x in sent)
    assert main(["fuzz", "--target", "bridge", "--allow-hardware", "--cases", "16", "--batch", "8",
                 "--findings", str(tmp_path)]) == 0
    assert "SAFETY ENVELOPE" in capsys.readouterr().err
