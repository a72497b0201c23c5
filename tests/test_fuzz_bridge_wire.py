"""``fuzz --target bridge`` on bridge programs: HandCmd_ over real DDS in, frames from a real pty out.

Pure part: what each command must produce (the strict reference CDR decoding, then the reference
bridge under the profile and declared variants) and the judge of one command's window, with the
frames of a command that must not actuate arriving early (ahead of the next answer), late (in the
quiet window) or not at all. Programs part: the reference bridge program and a bridge whose
frames come from the independent C implementation give no finding; each bridge wire mutant
(fixtures/mutants/bridge_wire_*.py, real programs launched by the dds:role=bridge adapter on a
pty it makes) is found within a case budget, shrunk, replayed through the same launch, and the
promotion of a bridge finding is refused with the reason. Every wait is bounded.
"""

from __future__ import annotations

import json
import os
import random
import select
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from conformance.adapters.spec import is_bridge_program
from conformance.bridge import cmd_to_frames
from conformance.cli import main
from conformance.codec.crc import crc32_bytes
from conformance.codec.scaling import load_profile
from conformance.fuzz.bridge_campaign import Shrinker, malformed_cdr, simplifications
from conformance.fuzz.bridge_wire import (
    CDR_HOWS,
    CMD_OP,
    Window,
    expected_for,
    judge_quiet,
    judge_window,
    program_case,
    vector_request,
)
from conformance.fuzz.findings import FindingStore
from conformance.idl import hand_cmd_from_json
from conformance.idl.jsonmap import hand_cmd_to_json
from conformance.idl.types import make_hand_cmd
from conformance.strategies.cases import Case

ROOT = Path(__file__).resolve().parents[1]
DEX3 = load_profile("dex3")


def _cmd(**kw: object) -> Case:
    return Case(CMD_OP, {"profile": "dex3", "hand_cmd": hand_cmd_to_json(make_hand_cmd(**kw))})


def _ref(case: Case) -> list[str]:
    return [f.hex() for f in cmd_to_frames(hand_cmd_from_json(case.args["hand_cmd"]), DEX3)]


def _with_mode(case: Case, motor: int, mode: int) -> Case:
    cmd = json.loads(json.dumps(case.args["hand_cmd"]))
    cmd["motor_cmd"][motor]["mode"] = mode
    return Case(CMD_OP, {**case.args, "hand_cmd": cmd})


# --------------------------------------------------------------------------- the reference rule


def test_expected_frames_are_the_reference_bridges_and_invalid_commands_say_why() -> None:
    valid = _cmd(q=0.3, kp=0.5)
    assert expected_for(valid, DEX3).frames == _ref(valid)
    assert expected_for(_cmd(motors=6), DEX3).why == "count"
    assert expected_for(_with_mode(valid, 3, 0x15), DEX3).why == "mode"  # id 5 at index 3
    assert expected_for(_cmd(q=float("nan")), DEX3).why == "nan"
    rng = random.Random(3)
    legacy = malformed_cdr(valid, "legacy", rng)
    assert expected_for(legacy, DEX3).frames is None and expected_for(legacy, DEX3).why == "cdr-legacy"
    for how in ("length-long", "length-short", "truncated", "trailing", "header"):
        exp = expected_for(malformed_cdr(valid, how, rng), DEX3)
        assert exp.frames is None and exp.why == "cdr", how


def test_a_declared_rounding_variant_adds_its_frames() -> None:
    # q whose raw value sits between two integers: truncation and nearest-even differ
    case = _cmd(q=0.50003, kp=0.01)
    exp = expected_for(case, DEX3, ("rounding=nearest-even",))
    assert exp.frames == _ref(case)
    alt = exp.variants["rounding=nearest-even"]
    assert alt != exp.frames
    assert judge_window(case, exp, Window(frames=alt)) is None
    assert judge_window(case, expected_for(case, DEX3), Window(frames=alt)).signature == \
        "differential:bridge.wire:field-pos_des"


# --------------------------------------------------------------------------- the judge


def test_the_judge_names_each_wrong_answer_to_a_valid_command() -> None:
    case = _cmd(q=0.2, kp=0.5, kd=0.1)
    exp = expected_for(case, DEX3)
    want = exp.frames
    assert judge_window(case, exp, Window(frames=want)) is None
    urdf = [want[i] for i in (0, 1, 2, 5, 6, 3, 4)]
    f = judge_window(case, exp, Window(frames=urdf))
    assert f.signature == "differential:bridge.wire:motor-order" and "URDF" in f.detail
    assert judge_window(case, exp, Window(frames=want[:6])).signature == "differential:bridge.wire:frame-count"
    assert judge_window(case, exp, Window()).signature == "hang:bridge.wire:no-frames"
    other = bytearray(bytes.fromhex(want[2]))
    other[8] ^= 1
    other[16:] = crc32_bytes(bytes(other[:16])).to_bytes(4, "little")
    bad = want[:2] + [bytes(other).hex()] + want[3:]
    assert judge_window(case, exp, Window(frames=bad)).signature == "differential:bridge.wire:field-pos_des"


def test_the_judge_names_what_the_stream_reader_discards() -> None:
    case = _cmd(q=0.2, kp=0.5)
    exp = expected_for(case, DEX3)
    stale = "".join(f[:32] + "00000000" for f in exp.frames)
    assert judge_window(case, exp, Window(discarded=[(stale, "crc")])).signature == \
        "protocol-error:bridge.wire:stale-crc"
    garbage = "feee" + "11" * 18
    assert judge_window(case, exp, Window(discarded=[(garbage, "crc")])).signature == \
        "protocol-error:bridge.wire:bad-crc"
    assert judge_window(case, exp, Window(frames=exp.frames, discarded=[("0102", "noise")])).signature == \
        "protocol-error:bridge.wire:bad-header"
    assert judge_window(case, exp, Window(discarded=[("feee0102", "truncated")])).signature == \
        "protocol-error:bridge.wire:partial"


def test_actuation_on_an_invalid_command_is_found_early_late_and_not_at_all() -> None:
    bad, good = _cmd(motors=6), _cmd(q=0.1, kp=0.5)
    before = [expected_for(bad, DEX3)]
    exp = expected_for(good, DEX3)
    acted = [f.hex() for f in cmd_to_frames(hand_cmd_from_json(_cmd().args["hand_cmd"]), DEX3)][:6]
    # early: the invalid command's frames ahead of the next valid command's answer
    early = judge_window(good, exp, Window(frames=acted + exp.frames), before=before)
    assert early.signature == "actuation-on-invalid:bridge.wire:accepted-count"
    # late: after the last command, in the quiet window
    late = judge_quiet(Window(frames=acted), "after the last command's answer", before)
    assert late.signature == "actuation-on-invalid:bridge.wire:accepted-count"
    # not at all: nothing ahead, nothing late
    assert judge_window(good, exp, Window(frames=exp.frames), before=before) is None
    assert judge_quiet(Window(), "after the last command's answer", before) is None
    # frames with no command pending are unsolicited
    assert judge_quiet(Window(frames=exp.frames), "before the first command").signature == \
        "unsolicited:bridge.wire:frames-while-idle"
    assert judge_window(good, exp, Window(frames=exp.frames + exp.frames)).signature == \
        "unsolicited:bridge.wire:frames-while-idle"


def test_malformed_cdr_never_decodes_as_a_current_hand_cmd() -> None:
    from conformance.idl import cdr

    base = _cmd(q=0.4)
    rng = random.Random(0)
    for how in CDR_HOWS:
        if how == "bytes":
            continue  # flipped bits may still decode: the reference rule judges them either way
        for _ in range(20):
            raw = bytes.fromhex(malformed_cdr(base, how, rng).args["cdr"])
            with pytest.raises(cdr.CdrError):
                cdr.decode_hand_cmd(raw)


def test_shrinking_deletes_commands_and_zeroes_values() -> None:
    bad = _with_mode(_cmd(q=0.3, kp=0.7, kd=0.2), 4, 0x74)  # undefined status at motor 4
    cmds = [_cmd(q=0.1 * i) for i in range(9)] + [bad] + [_cmd(q=-0.1)]

    def run(c: list[Case]) -> object:
        from conformance.fuzz.oracles import FindingClass, Flag

        hit = any(expected_for(x, DEX3).why == "mode" for x in c)
        return Flag(FindingClass.ACTUATION, "actuation-on-invalid:bridge.wire:accepted-mode", "", {}, {}) if hit else None

    s = Shrinker(run, "actuation-on-invalid:bridge.wire:accepted-mode", time.monotonic() + 10)
    small, finished = s.shrink(cmds)
    assert finished and len(small) == 1
    motors = small[0].args["hand_cmd"]["motor_cmd"]
    assert motors[4]["mode"] == 0x74 and all(m[k] == 0.0 for m in motors for k in ("q", "kp", "kd"))
    assert list(simplifications(malformed_cdr(bad, "legacy", random.Random(1)))) == []


def test_a_single_json_command_is_a_bridge_vector_request_and_nothing_else_is() -> None:
    c = _cmd(q=0.2)
    prog = program_case([c], side="left", profile="dex3").to_json()
    assert vector_request(prog) == (CMD_OP, {"profile": "dex3", "hand_cmd": c.args["hand_cmd"]})
    with pytest.raises(ValueError, match="sequence of 2"):
        vector_request(program_case([c, c], side="left", profile="dex3").to_json())
    with pytest.raises(ValueError, match="raw CDR"):
        vector_request(program_case([malformed_cdr(c, "trailing", random.Random(0))], side="left",
                                    profile="dex3").to_json())
    with pytest.raises(ValueError, match="nobody asked"):
        vector_request(program_case([c], side="left", profile="dex3", probe=True).to_json())


def test_bridge_programs_are_told_from_shim_iuts() -> None:
    assert is_bridge_program("sim:bridge")
    assert is_bridge_program("dds:role=bridge,side=left,domain=5,launch=x {tty}")
    assert not is_bridge_program("dds:role=hand,side=left,domain=5")
    assert not is_bridge_program("python:conformance.shim.reference:ReferenceHandler")


def test_pace_is_refused_for_other_targets_and_accept_is_checked(capsys: pytest.CaptureFixture[str]) -> None:
    # --accept is for every target (judged as the suite judges); --pace only paces a bridge program
    assert main(["fuzz", "--cases", "1", "--pace", "50"]) == 2
    assert "bridge program" in capsys.readouterr().err
    assert main(["fuzz", "--target", "bridge", "--iut", "sim:bridge", "--accept", "rounding=sideways"]) == 2
    assert "unknown variant" in capsys.readouterr().err


# --------------------------------------------------------------------------- real programs over DDS and a pty

PY = sys.executable


def _spec(module: str, domain: int) -> str:
    return (f"dds:role=bridge,side=left,domain={domain},launch={PY} -m {module} --domain {{domain}} --side {{side}} "
            "--tty {tty} --profile {profile}")


def _fuzz(tmp_path: Path, iut: str, *extra: str) -> tuple[int, dict]:
    out = subprocess.run([PY, "-m", "conformance", "fuzz", "--target", "bridge", "--iut", iut, "--findings",
                          str(tmp_path / "f"), "--seed", "0", "--json", *extra], cwd=ROOT, capture_output=True,
                         text=True, timeout=240)
    assert out.stdout.strip(), out.stderr[-3000:]
    return out.returncode, json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.dds
def test_the_reference_bridge_program_gives_no_finding(tmp_path: Path) -> None:
    code, res = _fuzz(tmp_path, "sim:bridge", "--cases", "600")
    assert (code, res["findings"]) == (0, []), res
    assert res["cases"] >= 600 and res["behaviours"] >= 3


@pytest.mark.dds
@pytest.mark.cpeer
def test_a_bridge_on_the_c_implementation_gives_no_finding(tmp_path: Path) -> None:
    from conformance.adapters.dds_domain import free_domain

    proc = subprocess.run(["make", "-C", str(ROOT / "fixtures" / "c")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    code, res = _fuzz(tmp_path, _spec("tests._c_bridge", free_domain()), "--cases", "400")
    assert (code, res["findings"]) == (0, []), res


# (mutant, the signature it must give, case budget): docs/fuzzing.md quotes these budgets
MUTANTS = [
    ("bridge_wire_urdf_order", "differential:bridge.wire:motor-order", 200),
    ("bridge_wire_nan_actuates", "actuation-on-invalid:bridge.wire:accepted-nan", 400),
    ("bridge_wire_stale_crc", "protocol-error:bridge.wire:stale-crc", 200),
    ("bridge_wire_six_frames", "differential:bridge.wire:frame-count", 200),
]


@pytest.mark.dds
@pytest.mark.parametrize(("mutant", "signature", "cases"), MUTANTS, ids=[m[0] for m in MUTANTS])
def test_each_bridge_wire_mutant_is_found_within_its_budget(tmp_path: Path, mutant: str, signature: str,
                                                            cases: int) -> None:
    from conformance.adapters.dds_domain import free_domain

    iut = _spec(f"fixtures.mutants.{mutant}", free_domain())
    code, res = _fuzz(tmp_path, iut, "--cases", str(cases), "--shrink-budget", "20s")
    sigs = {f["signature"]: f for f in res["findings"]}
    assert code == 1 and signature in sigs, res
    f = FindingStore(tmp_path / "f").load(sigs[signature]["id"])
    assert f.iut == iut and f.target == "bridge" and f.case["op"] == "bridge.wire"
    assert len(f.case["args"]["commands"]) <= 3, f.case  # shrunk to a few commands
    if mutant == "bridge_wire_stale_crc":
        assert len(f.case["args"]["commands"]) >= 2  # a fresh bridge gets the first command right
    # replayed through the same launch and a new pty
    rep = subprocess.run([PY, "-m", "conformance", "fuzz", "--findings", str(tmp_path / "f"), "replay", f.id],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert rep.returncode == 1 and f"reproduces: [{f.cls}] {signature}" in rep.stdout, rep.stdout + rep.stderr
    # promotion (into a copy of the vectors): a single command maps onto the bridge vector request,
    # which a bridge vector file takes if there is one; several commands are refused as such
    vectors = tmp_path / "vectors"
    shutil.copytree(ROOT / "vectors", vectors)
    pro = subprocess.run([PY, "-m", "conformance", "vectors", "promote", "--findings", str(tmp_path / "f"),
                          "--vectors", str(vectors), f.id], cwd=ROOT, capture_output=True, text=True, timeout=300)
    if len(f.case["args"]["commands"]) > 1:
        assert pro.returncode == 2 and "single-command" in pro.stderr, pro.stderr
    elif list(vectors.glob("bridge*.json")):
        # promoted, or already a test of the shipped bridge vectors (the same request: all-zero command)
        assert pro.returncode == 0 and (f"promoted finding {f.id}" in pro.stdout
                                        or "already makes the same requests" in pro.stdout), pro.stdout + pro.stderr
    else:
        assert pro.returncode == 2 and "no bridge vector file" in pro.stderr, pro.stderr


# The oracles no wire mutant hits, with tests/_bridge_bugs.py: (bug, signature)
BUGS = [
    ("crash", "crash:bridge.wire:exited"),
    ("hang", "hang:bridge.wire:no-frames"),
    ("partial", "protocol-error:bridge.wire:partial"),
    ("header", "protocol-error:bridge.wire:bad-header"),
    ("twice", "unsolicited:bridge.wire:frames-while-idle"),
    ("lenient", "actuation-on-invalid:bridge.wire:accepted-cdr"),
]


@pytest.mark.dds
def test_a_late_answer_inside_the_deadline_is_no_finding(tmp_path: Path) -> None:
    from conformance.adapters.dds_domain import free_domain
    from conformance.fuzz.campaign import Campaign, CampaignConfig

    cfg = CampaignConfig(iut=_spec("tests._bridge_bugs", free_domain()),
                         iut_options={"env": {"DEX3_BRIDGE_BUG": "slow"}, "cwd": str(ROOT)}, target="bridge",
                         cases=64, batch=32, seed=0, findings=str(tmp_path / "f"), progress=False)
    res = Campaign(cfg).run()
    assert res.findings == [] and res.cases >= 64


@pytest.mark.dds
@pytest.mark.parametrize(("bug", "signature"), BUGS, ids=[b[0] for b in BUGS])
def test_each_oracle_has_its_own_signature(tmp_path: Path, bug: str, signature: str) -> None:
    from conformance.adapters.dds_domain import free_domain
    from conformance.fuzz.bridge_campaign import BridgeWireCampaign
    from conformance.fuzz.campaign import CampaignConfig

    iut = _spec("tests._bridge_bugs", free_domain())
    cfg = CampaignConfig(iut=iut, iut_options={"env": {"DEX3_BRIDGE_BUG": bug}, "cwd": str(ROOT)}, target="bridge",
                         cases=400 if bug == "lenient" else 150, seed=0, findings=str(tmp_path / "f"), timeout=0.3,
                         shrink_s=10.0, progress=False)
    camp = BridgeWireCampaign(cfg)
    res = camp.run()
    sigs = {f.signature: f for f in res.findings}
    assert signature in sigs, sorted(sigs)
    f = sigs[signature]
    assert len(f.case["args"]["commands"]) <= 2, f.case
    if bug == "lenient":  # raw CDR went out; what Cyclone cannot deliver is counted, never judged
        assert f.case["args"]["commands"][-1]["op"] == "bridge.cdr", f.case
        assert camp.target.refused > 0
    if bug == "crash":
        assert "bridge bug: crash" in f.detail and "exit" in f.got
    if bug == "hang":
        assert f.got["waited_s"] >= 0.3


def _relay(src: int, dst: int, stop: threading.Event) -> None:
    while not stop.is_set():
        r, _, _ = select.select([src], [], [], 0.05)
        if r:
            try:
                data = os.read(src, 4096)
            except OSError:
                return
            os.write(dst, data)


@pytest.mark.dds
def test_an_external_bridge_on_hardware_gets_only_paced_commands_inside_the_envelope(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The reference bridge started by the test on one pty of a relayed pair (what ``socat pty pty``
    does); the harness reads the other, which it did not create: --allow-hardware, so every command
    sent is a valid one inside conformance.safety's envelope, at most its rate."""
    from conformance.adapters.dds_domain import free_domain
    from conformance.adapters.pty import PtyPair
    from conformance.fuzz import bridge_target
    from conformance.fuzz.campaign import Campaign, CampaignConfig
    from conformance.idl.cyclone_config import loopback_config
    from conformance.safety import ENVELOPE

    sent: list[tuple[float, Case]] = []
    write = bridge_target.BridgeWireTarget._write

    def recording(self: bridge_target.BridgeWireTarget, case: Case) -> float | None:
        t = write(self, case)
        sent.append((time.monotonic(), case))
        return t

    monkeypatch.setattr(bridge_target.BridgeWireTarget, "_write", recording)
    domain = free_domain()
    a, b = PtyPair(), PtyPair()
    stop = threading.Event()
    relay = threading.Thread(target=_relay, args=(a.master_fd, b.master_fd, stop), daemon=True)
    relay.start()
    env = dict(os.environ, CYCLONEDDS_URI=loopback_config(domain))
    proc = subprocess.Popen([PY, "-m", "conformance", "bridge", "--domain", str(domain), "--side", "left", "--tty",
                             a.peer_path], env=env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert proc.stdout is not None and json.loads(proc.stdout.readline())["event"] == "ready"
        cfg = CampaignConfig(iut=f"dds:role=bridge,side=left,domain={domain}",
                             iut_options={"tty": b.peer_path, "allow_hardware": True}, target="bridge", cases=60,
                             batch=30, seed=0, findings=str(tmp_path / "f"), hardware=True, progress=False)
        res = Campaign(cfg).run()
        proc.terminate()
        out, err = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=15)
        stop.set()
        relay.join(2)
        a.close()
        b.close()
    assert res.findings == [] and len(sent) >= 60
    assert all(c.op == CMD_OP and ENVELOPE.violations(c.args["hand_cmd"], "left") == [] for _, c in sent)
    gaps = [t2 - t1 for (t1, _), (t2, _) in zip(sent, sent[1:])]
    assert min(gaps) >= 0.9 / ENVELOPE.rate_hz_max
    stopped = json.loads(out.splitlines()[-1])
    assert stopped["received"] == stopped["actuated"] == len(sent) and stopped["frames"] == 7 * len(sent), err


@pytest.mark.dds
@pytest.mark.parametrize("bug", ["", "lenient"], ids=["reference", "lenient"])
def test_raw_cdr_cyclone_cannot_deliver_is_counted_by_why_and_never_judged(bug: str) -> None:
    """What no Cyclone participant can put in front of a current-type reader (docs/fuzzing.md):
    a legacy-layout sample goes out on a writer of the legacy type, which no reader of the bridge
    matches (``no-matching-reader``); a lying-long length, a truncated sample and an encapsulation
    whose body the current type cannot read are refused by the writer (``refused-by-writer``).
    Neither is a command sent or judged, on the reference bridge program and on a lenient one
    alike; the valid command after them is answered and judged as usual."""
    from conformance.adapters.dds_domain import free_domain
    from conformance.fuzz.bridge_target import BridgeWireTarget
    from conformance.fuzz.bridge_wire import CDR_OP
    from conformance.idl import cdr

    valid = Case(CMD_OP, {"profile": "dex3", "hand_cmd": hand_cmd_to_json(make_hand_cmd(q=0.5))})
    raw = cdr.encode(hand_cmd_from_json(valid.args["hand_cmd"]))
    bad = [malformed_cdr(valid, "legacy", random.Random(0)),
           Case(CDR_OP, {"cdr": (raw[:4] + (8).to_bytes(4, "little") + raw[8:]).hex()}, ("cdr:length-long",)),
           Case(CDR_OP, {"cdr": raw[:-5].hex()}, ("cdr:truncated",)),
           Case(CDR_OP, {"cdr": (b"\x00\x00\x00\x00" + raw[4:]).hex()}, ("cdr:header",))]
    spec = _spec("tests._bridge_bugs" if bug else "conformance bridge", free_domain())
    options = {"env": {"DEX3_BRIDGE_BUG": bug}, "cwd": str(ROOT)} if bug else {"cwd": str(ROOT)}
    with BridgeWireTarget(spec, options) as t:
        obs = t.run([*bad, valid])
        link, topic = t.bridge.link, t.bridge.cmd_topic
        assert (link.writer_matches(topic, "legacy"), link.writer_matches(topic)) == (0, 1)
    assert [o.flag for o in obs] == [None] * 5, [o.flag for o in obs if o.flag]
    assert [o.behaviour for o in obs] == ["bridge.wire:cdr-legacy:no-matching-reader"] + \
        ["bridge.wire:cdr:refused-by-writer"] * 3 + ["bridge.wire:ok:frames"]
    assert (t.unmatched, t.refused, t.commands) == (1, 3, 1)
