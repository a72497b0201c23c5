"""The fuzzer and the suite judge one program alike (issue 24): the same fixture bridge programs
(the reference, which refuses status 6; one that forwards it and reads samples as a typed DDS
reader, trailing bytes unseen; and the two mutants that forward wrong mode ids and undefined
statuses) get the same verdict from ``dex3-conformance run --role bridge`` and from the fuzzer's
bridge target, which applies the suite's acceptability (A3, A24, ``--accept``) and judges a raw
sample by what the DDS stack delivered.

The fuzzer side sends a fixed program through ``BridgeWireTarget`` (the campaign's own judge,
oracles and timing), so every case the issue names is sent on every run: the status-6 command,
HandCmd_ samples with trailing bytes, the rules the mutants break. The suite runs go at once, as
subprocesses; each on its own free domain. Every wait is bounded.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conformance.fuzz.bridge_wire import CDR_OP, CMD_OP, expected_for
from conformance.idl import cdr, hand_cmd_from_json
from conformance.idl.jsonmap import hand_cmd_to_json
from conformance.idl.types import make_hand_cmd
from conformance.strategies.cases import Case

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable

# program -> (the suite's verdict, BRIDGE-005's rule when it fails, the fuzzer's finding signature)
PROGRAMS = {
    "conformance": ("CONFORMANT", None, None),
    "tests._status6_bridge": ("CONFORMANT", None, None),
    "fixtures.mutants.bridge_wire_mode_ids_forwarded": ("NOT CONFORMANT", "mode-id",
                                                        "actuation-on-invalid:bridge.wire:accepted-mode"),
    "fixtures.mutants.bridge_wire_undefined_status": ("NOT CONFORMANT", "mode-status",
                                                      "actuation-on-invalid:bridge.wire:accepted-mode"),
}


def _launch(module: str) -> str:
    verb = " bridge" if module == "conformance" else ""
    return f"{PY} -m {module}{verb} --domain {{domain}} --side {{side}} --tty {{tty}} --profile {{profile}}"


def _spec(module: str, domain: int) -> str:
    return f"dds:role=bridge,side=left,domain={domain},launch={_launch(module)}"


def _cmd(**kw: object) -> Case:
    return Case(CMD_OP, {"profile": "dex3", "hand_cmd": hand_cmd_to_json(make_hand_cmd(**kw))})


def _modes(case: Case, modes: dict[int, int]) -> Case:
    msg = json.loads(json.dumps(case.args["hand_cmd"]))
    for i, m in modes.items():
        msg["motor_cmd"][i]["mode"] = m
    return Case(CMD_OP, {**case.args, "hand_cmd": msg})


def _trailing(case: Case, extra: bytes) -> Case:
    raw = cdr.encode(hand_cmd_from_json(case.args["hand_cmd"])) + extra
    return Case(CDR_OP, {"cdr": raw.hex()}, ("cdr:trailing",))


def _program() -> list[Case]:
    valid = _cmd(q=0.4, kp=0.5, kd=0.1)
    other = _cmd(q=-0.2, kp=0.5, kd=0.1)
    return [valid, _modes(valid, {5: 0x65}),  # status 6 on motor 5: A3, refused or forwarded unchanged
            other, _trailing(valid, bytes(range(1, 9))), other, _trailing(other, b"\xff" * 4),
            valid, _modes(valid, {i: 0x10 for i in range(7)}),  # seven mode bytes addressed to motor 0
            other, _modes(other, {2: 0x32}),  # status 3: undefined
            valid]


def test_the_fuzzer_reads_status6_a24_and_the_stack_as_the_suite_does() -> None:
    """Pure: what each command of the program may be answered with."""
    from conformance.codec.scaling import load_profile

    dex3 = load_profile("dex3")
    valid, six, _, trailing, *_ = _program()
    e6 = expected_for(six, dex3)
    assert e6.frames is None and e6.why == "mode" and list(e6.allowed) == ["status6=forward (A3)"]
    assert expected_for(six, dex3, ("status6=refuse",)).allowed == {}
    assert expected_for(six, dex3, ("status6=forward",)).frames == e6.allowed["status6=forward (A3)"]
    et = expected_for(trailing, dex3)  # the strict codec refuses it; Cyclone delivers the command before the bytes
    assert et.frames is None and et.why == "cdr" and list(et.allowed.values()) == [expected_for(valid, dex3).frames]
    raw = bytearray(cdr.encode(hand_cmd_from_json(valid.args["hand_cmd"])))
    raw[9] = 0xAA  # a padding byte after motor 0's mode (A24: the reference decodes it, a strict decoder refuses)
    ea = expected_for(Case(CDR_OP, {"cdr": bytes(raw).hex()}, ("cdr:bytes",)), dex3)
    assert ea.frames is None and ea.why == "cdr-a24" and list(ea.allowed.values()) == [expected_for(valid, dex3).frames]


@pytest.mark.dds
def test_the_suite_and_the_fuzzer_agree_on_each_bridge_program(tmp_path: Path) -> None:
    from conformance.adapters.dds_domain import free_domain
    from conformance.fuzz.bridge_target import BridgeWireTarget

    runs = {}
    for module in PROGRAMS:
        out = tmp_path / f"{module}.json"
        runs[module] = (out, subprocess.Popen(
            [PY, "-m", "conformance", "run", "--role", "bridge", "--iut", _spec(module, free_domain()),
             "--report-json", str(out)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    fuzzed = {}
    for module in PROGRAMS:
        with BridgeWireTarget(_spec(module, free_domain()), {"cwd": str(ROOT)}) as t:
            obs = t.run(_program())
            fuzzed[module] = ([o.flag.signature for o in obs if o.flag], t.refused, t.unmatched)
    suite = {}
    for module, (out, proc) in runs.items():
        stdout, stderr = proc.communicate(timeout=120)
        assert out.exists(), stderr[-2000:]
        report = json.loads(out.read_text())
        b5 = next(c for c in report["results"] if c["id"] == "BRIDGE-005")
        suite[module] = ("CONFORMANT" if proc.returncode == 0 else "NOT CONFORMANT", b5)
    for module, (verdict, rule, signature) in PROGRAMS.items():
        flags, refused, unmatched = fuzzed[module]
        assert (refused, unmatched) == (0, 0), module  # every command of the program reached the bridge
        got, b5 = suite[module]
        assert got == verdict, (module, b5)
        assert (flags == []) == (verdict == "CONFORMANT"), (module, flags)  # one program, one verdict
        if rule is not None:
            assert b5["verdict"] == "failed" and f"rule {rule} " in b5["message"], (module, b5)
            assert flags[0] == signature, (module, flags)
