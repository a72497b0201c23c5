"""XTypes type identifiers: cyclonedds-python's equal Cyclone DDS 0.10.2 idlc's, computed in this
test run from the project's IDL files; wrong layouts give different identifiers.

idlc is required: without it these tests FAIL (the bootstrap installs cyclonedds-tools).
"""

from pathlib import Path

import pytest

from conformance.idl import gen_reference_ids, legacy, types, variants
from conformance.idl.idlc import EXPECTED_IDLC_VERSION, IdlcError, find_idlc, idlc_version, run_idlc
from conformance.idl.reference_ids import (
    TypeInfoParseError,
    extract_idlc_type_data,
    load_reference_ids,
    parse_type_information,
    reference_ids_from_idlc_source,
)
from conformance.idl.typeids import (
    python_reference_ids,
    python_type_ids,
    python_type_information,
    python_type_mapping,
)

ROOT = Path(__file__).resolve().parents[1]
IDL = ROOT / "conformance" / "idl"
FIXTURES = ROOT / "fixtures" / "idl"
N = "unitree_hg::msg::dds_::"
CURRENT_NAMES = [types.wire_type_name(c) for c in types.ALL_TYPES]


@pytest.fixture(scope="module")
def idlc() -> str:
    try:
        exe = find_idlc()
    except IdlcError as e:
        pytest.fail(f"{e} -- these tests need the 0.10.2 idlc; run the bootstrap script")
    return exe


@pytest.fixture(scope="module")
def c_sources(idlc) -> dict[str, str]:
    files = {"current": IDL / "unitree_hg.idl", "legacy": IDL / "unitree_hg_legacy.idl",
             "uint8": FIXTURES / "unitree_hg_motorcmd_uint8.idl",
             "char": FIXTURES / "unitree_hg_motorcmd_char.idl",
             "swapped": FIXTURES / "unitree_hg_motorcmd_swapped.idl"}
    return {k: run_idlc(p, idlc) for k, p in files.items()}


@pytest.fixture(scope="module")
def ref(c_sources):
    return {k: reference_ids_from_idlc_source(src) for k, src in c_sources.items()}


def test_idlc_is_the_robots_version(idlc):
    assert idlc_version(idlc) == EXPECTED_IDLC_VERSION


def test_idlc_output_lists_every_struct(ref):
    assert sorted(ref["current"]) == sorted(CURRENT_NAMES)


@pytest.mark.parametrize("cls", types.ALL_TYPES, ids=lambda c: c.__name__)
def test_python_ids_equal_idlc_ids_current(ref, cls):
    py = python_type_ids(cls)
    assert py.minimal.startswith("f1") and py.complete.startswith("f2") and len(py.minimal) == 30
    assert py == ref["current"][py.type_name]


@pytest.mark.parametrize("cls", types.ALL_TYPES, ids=lambda c: c.__name__)
def test_type_information_and_mapping_bytes_identical(c_sources, cls):
    # Stronger than the identifiers: what goes out in discovery and what type lookup serves.
    data = extract_idlc_type_data(c_sources["current"])[types.wire_type_name(cls)]
    assert python_type_information(cls) == data.type_information
    assert python_type_mapping(cls) == data.type_mapping


def test_hand_types_depend_on_the_nested_types(ref):
    cur = ref["current"]
    assert cur[N + "HandCmd_"].minimal_dependencies == (cur[N + "MotorCmd_"].minimal,)
    assert cur[N + "HandCmd_"].complete_dependencies == (cur[N + "MotorCmd_"].complete,)
    assert set(cur[N + "HandState_"].complete_dependencies) == {
        cur[N + n].complete for n in ("MotorState_", "PressSensorState_", "IMUState_")}


def test_legacy_python_ids_equal_idlc_and_differ_from_current(ref):
    old, cur = ref["legacy"], ref["current"]
    for cls in legacy.LEGACY_TYPES:
        py = python_type_ids(cls)
        assert py == old[py.type_name]
        assert py.minimal != cur[py.type_name].minimal and py.complete != cur[py.type_name].complete
    for name in ("MotorCmd_", "MotorState_", "IMUState_"):  # unchanged between the layouts
        assert old[N + name] == cur[N + name]


def test_swapped_fields_give_different_ids_python_and_idlc_agree(ref):
    cur, bad = ref["current"], ref["swapped"]
    for cls in (variants.SwappedMotorCmd_, variants.SwappedHandCmd_):
        py = python_type_ids(cls)
        assert py == bad[py.type_name]
        assert py.minimal != cur[py.type_name].minimal and py.complete != cur[py.type_name].complete
    assert bad[N + "HandState_"] == cur[N + "HandState_"]  # untouched types stay equal


def test_python_uint8_gives_different_ids(ref):
    cur = ref["current"]
    for cls in (variants.Uint8MotorCmd_, variants.Uint8HandCmd_):
        py = python_type_ids(cls)
        assert py.minimal != cur[py.type_name].minimal and py.complete != cur[py.type_name].complete


def test_idl_uint8_is_still_octet_for_idlc_0_10_2(ref):
    # Finding pinned on purpose: 0.10.2 has no TK_UINT8 and maps IDL uint8 to TK_BYTE, so only
    # cyclonedds-python's types.uint8 (TK_UINT8) falls into the octet trap, not an IDL uint8.
    assert ref["uint8"][N + "MotorCmd_"] == ref["current"][N + "MotorCmd_"]
    assert python_type_ids(variants.Uint8MotorCmd_) != ref["uint8"][N + "MotorCmd_"]


def test_idl_char_gives_different_ids(ref):
    for name in ("MotorCmd_", "HandCmd_"):
        assert ref["char"][N + name].minimal != ref["current"][N + name].minimal
        assert ref["char"][N + name].complete != ref["current"][N + name].complete


def test_reference_ids_json_is_current(idlc):
    recorded = (IDL / "reference_ids.json").read_text()
    assert gen_reference_ids.render(gen_reference_ids.compute(idlc)) == recorded, \
        "stale: run .venv/bin/python -m conformance.idl.gen_reference_ids"
    assert load_reference_ids("current") == python_reference_ids()
    assert load_reference_ids("legacy")[N + "HandCmd_"] == python_type_ids(legacy.LegacyHandCmd_)


# ---------------------------------------------------------------- the pure parser on its own

def test_parser_reads_python_type_information_like_cyclonedds():
    for cls in types.ALL_TYPES + legacy.LEGACY_TYPES:
        info = parse_type_information(python_type_information(cls))
        py = python_type_ids(cls)
        assert (info.minimal.type_id, info.complete.type_id) == (py.minimal, py.complete)
        assert info.minimal.dependencies == py.minimal_dependencies
        assert info.complete.dependent_typeid_count == len(py.complete_dependencies)
        pyinfo = cls.__idl__.get_type_info()
        assert info.minimal.typeobject_size == pyinfo.minimal.typeid_with_size.typeobject_serialized_size
        assert info.complete.typeobject_size == pyinfo.complete.typeid_with_size.typeobject_serialized_size


def test_parser_rejects_truncated_or_garbage_input():
    data = python_type_information(types.HandCmd_)
    for n in (0, 3, 10, len(data) // 2, len(data) - 1):
        with pytest.raises(TypeInfoParseError):
            parse_type_information(data[:n])
    with pytest.raises(TypeInfoParseError):
        parse_type_information(b"\x08\x00\x00\x00\x05\x10\x00\x00\x00\x00\x00\x00")


def test_extract_rejects_sources_without_type_information():
    with pytest.raises(TypeInfoParseError):
        extract_idlc_type_data("int main(void) { return 0; }")


def test_missing_idlc_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv("DEX3_IDLC", "")
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(IdlcError, match="cyclonedds-tools"):
        find_idlc()
