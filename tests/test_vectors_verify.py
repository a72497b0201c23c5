"""Issue 3: the vector files against their schemas and the reference codec; what they must contain."""

import json
import shutil
from pathlib import Path

import pytest

from conformance.cli import main
from conformance.codec.frame import decode_frame
from conformance.vectors.verify import vector_files, verify_reference

VECTORS = Path(__file__).resolve().parent.parent / "vectors"


def _doc(name: str) -> dict:
    return json.loads((VECTORS / name).read_text("utf-8"))


def _tests(doc: dict, group_type: str | None = None) -> list[dict]:
    return [t for g in doc["testGroups"] if group_type in (None, g["type"]) for t in g["tests"]]


@pytest.mark.parametrize("path", vector_files(VECTORS), ids=lambda p: p.name)
def test_each_committed_file_passes_schema_structure_and_reference(path):
    report = verify_reference(path)
    assert report.ok, [str(p) for p in report.problems[:5]]
    assert report.tests == report.passed > 0


def test_the_verify_verb_prints_a_table_and_exits_0(capsys):
    assert main(["vectors", "verify", "--dir", str(VECTORS)]) == 0
    out = capsys.readouterr().out
    assert "frame.json" in out and "PASS" in out and "FAIL" not in out


def test_every_object_in_every_schema_is_closed():
    def walk(node, where):
        if isinstance(node, dict):
            if "properties" in node:
                assert node.get("additionalProperties") is False, where
            for k, v in node.items():
                if k != "if":  # the conditions choosing a group's schema by its type are not objects
                    walk(v, f"{where}/{k}")
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, f"{where}/{i}")

    schemas = list((VECTORS / "schema").glob("*.json"))
    assert len(schemas) >= 5
    for s in schemas:
        walk(json.loads(s.read_text("utf-8")), s.name)


# -- tampering: the verifier must be able to fail --------------------------------------------

@pytest.fixture
def copy(tmp_path):
    shutil.copytree(VECTORS, tmp_path / "v")
    return tmp_path / "v"


def _edit(directory: Path, name: str, fn) -> Path:
    p = directory / name
    doc = json.loads(p.read_text("utf-8"))
    fn(doc)
    p.write_text(json.dumps(doc), "utf-8")
    return p


def test_an_unknown_property_fails_the_schema(copy):
    p = _edit(copy, "mode.json", lambda d: d["testGroups"][0]["tests"][0].update(extra=1))
    r = verify_reference(p)
    assert not r.ok and any("schema" in x.message and "extra" in x.message for x in r.problems)


def test_a_wrong_expected_frame_field_fails_that_tcid(copy):
    def bump(d):
        t = d["testGroups"][0]["tests"][3]
        t["fields"]["k_spd"] += 1
        bump.tc = t["tcId"]
    p = _edit(copy, "frame.json", bump)
    r = verify_reference(p)
    assert [x.tc_id for x in r.problems] == [bump.tc] and r.failed == 1


def test_a_wrong_rounding_answer_fails(copy):
    def swap(d):
        t = next(t for t in _tests(d, "ScaleToRawTest") if "HalfCount" in t["flags"])
        t["rawByRounding"]["nearest-even"] += 1
    assert not verify_reference(_edit(copy, "scaling_dex3.json", swap)).ok


def test_a_wrong_count_or_an_unexplained_flag_fails(copy):
    assert not verify_reference(_edit(copy, "crc.json", lambda d: d.update(numberOfTests=1))).ok
    assert not verify_reference(_edit(copy, "hand.json", lambda d: d["notes"].pop("Clamped"))).ok


def test_value_and_its_bits_must_agree(copy):
    def off(d):
        t = next(t for t in _tests(d, "ScaleToRawTest") if t["value"] == 1.5)
        t["value"] = 1.5000000000000002
    assert not verify_reference(_edit(copy, "scaling_dex3.json", off)).ok


# -- what issue 3 asks the files to hold ------------------------------------------------------

def test_mode_file_has_all_256_bytes():
    tests = _tests(_doc("mode.json"), "RisModeUnpackTest")
    assert sorted(int(t["mode"], 16) for t in tests) == list(range(256))
    assert {t["result"] for t in tests} == {"valid", "acceptable", "invalid"}


def test_crc_file_covers_lengths_4_to_64_and_lists_the_wrong_crcs():
    d = _doc("crc.json")
    valid = _tests(d, "CrcTest")
    lengths = {len(t["data"]) // 2 for t in valid} | {len(t["data"]) // 2 for t in _tests(d, "CrcInvalidLengthTest")}
    assert set(range(4, 65)) <= lengths
    assert {"c704dd7b", "955ae3fd"} <= {t["crc"] for t in valid if "CheckValue" in t["flags"]}
    distinguishing = [t for t in valid if "WordOrderBlind" not in t["flags"]]
    assert distinguishing and all(t["crc"] not in t["wrongCrcs"].values() for t in distinguishing)


def test_frame_file_has_every_bit_flip_the_reserved_byte_and_the_burst_trap():
    d = _doc("frame.json")
    flips = [t for t in _tests(d) if "BitFlip" in t["flags"]]
    assert len(flips) == 160 and all(t["result"] == "invalid" for t in flips)
    reserved = [t for t in _tests(d) if "ReservedNonZero" in t["flags"]]
    assert reserved and all(t["result"] == "acceptable" for t in reserved)
    trap = next(t for t in _tests(d) if t["frame"] == "feeeac5fa3160100000000000000000073d71398")
    assert "UndetectedBurst" in trap["flags"] and trap["result"] != "invalid"
    decode_frame(bytes.fromhex(trap["frame"]))  # CRC-valid: the decoder must accept it
    kinds = {t["error"] for t in _tests(d, "FrameInvalidTest")}
    assert kinds == {"length", "header", "crc"}
    flags = {f for t in _tests(d) for f in t["flags"]}
    assert {"StaleCrc", "Truncated", "OverLong", "BadHeader", "Extreme", "SignBoundary"} <= flags


def test_scaling_file_marks_the_profiles_rounding_and_covers_the_edges():
    d = _doc("scaling_dex3.json")
    halves = [t for t in _tests(d, "ScaleToRawTest") if "HalfCount" in t["flags"]]
    assert halves and all(len(set(t["rawByRounding"].values())) > 1 for t in halves)
    for g in d["testGroups"]:
        for t in g["tests"]:
            if g["type"] == "ScaleToRawTest":
                assert t["raw"] == t["rawByRounding"][g["rounding"]]
    flags = {f for t in _tests(d) for f in t["flags"]}
    assert {"ExactCount", "Limit", "JustBeyond", "NegativeZero", "NonFinite", "ProductOverflows"} <= flags
    assert all(t["result"] == "invalid" for t in _tests(d, "ScaleToRawInvalidTest"))
