"""The reference IDL held against an independent transcription of Unitree's.

fixtures/idl/unitree_hg_from_sdk_headers.idl is a verbatim copy of the project's
``shared/spec/unitree_hg.idl``, written from Unitree's idlc-generated headers
(unitree_sdk2 ``include/unitree/idl/hg/*.hpp``) by someone other than the author of
conformance/idl/unitree_hg.idl; it is copied here because a user's clone has no ``shared/``.

If conformance/idl/unitree_hg.idl carried a copying error (a member dropped, reordered, retyped,
an array resized), the Python types, the C peer and reference_ids.json would all inherit it and
agree with each other; only a comparison with a second source catches it. Two comparisons:

- member by member, parsed from the IDL text by the small parser below (not by idlc and not from
  the Python types): same structs, same extensibility annotation, same members in the same order
  with the same types and array bounds;
- as idlc 0.10.2's XTypes type identifiers (minimal and complete, with dependencies) for every
  struct, which must also equal the recorded conformance/idl/reference_ids.json.

Where the two files differ, and why that is not a difference of the types: the transcription
declares HandCmd_ right after MotorCmd_ (the order of Unitree's headers), the reference declares
the four member structs first; and the reference has comments and indentation. Declaration order
does not enter a type identifier (each struct's identifier hashes its own members and the
identifiers of the types it names), which the identifier comparison below demonstrates.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from conformance.idl.idlc import IdlcError, find_idlc, idlc_version, run_idlc
from conformance.idl.reference_ids import load_reference_ids, reference_ids_from_idlc_source

ROOT = Path(__file__).resolve().parents[1]
OURS = ROOT / "conformance" / "idl" / "unitree_hg.idl"
THEIRS = ROOT / "fixtures" / "idl" / "unitree_hg_from_sdk_headers.idl"
STRUCTS = {"MotorCmd_", "MotorState_", "PressSensorState_", "IMUState_", "HandCmd_", "HandState_"}

_STRUCT = re.compile(r"((?:@\w+\s*)*)struct\s+(\w+)\s*\{(.*?)\};", re.S)
_MEMBER = re.compile(r"^\s*(.+?)\s+(\w+)((?:\s*\[\s*\d+\s*\])*)\s*;\s*$")


def members(path: Path) -> dict[str, tuple[tuple[str, ...], list[tuple[str, str, tuple[int, ...]]]]]:
    """``{struct: (annotations, [(type, name, array bounds)])}`` of every struct in the file."""
    text = re.sub(r"//[^\n]*", "", path.read_text("utf-8"))
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    out = {}
    for ann, name, body in _STRUCT.findall(text):
        fields = []
        for line in filter(str.strip, body.split("\n")):
            m = _MEMBER.match(line)
            assert m, f"{path.name}: cannot read member line {line!r} of {name}"
            typ = re.sub(r"\s+", " ", m.group(1)).replace("< ", "<").replace(" >", ">")
            bounds = tuple(int(b) for b in re.findall(r"\d+", m.group(3)))
            fields.append((typ, m.group(2), bounds))
        assert name not in out, f"{path.name}: struct {name} declared twice"
        out[name] = (tuple(re.findall(r"@\w+", ann)), fields)
    return out


def test_the_parser_reads_every_struct_of_both_files() -> None:
    for path in (OURS, THEIRS):
        got = members(path)
        assert set(got) == STRUCTS, path.name
        assert all(fields for _, fields in got.values())
    # and it can tell a difference: a resized array and a renamed member are both seen
    ours = members(OURS)
    assert ("unsigned long", "reserve", (4,)) in ours["HandCmd_"][1]
    assert ("float", "q", ()) in ours["MotorCmd_"][1]


@pytest.mark.parametrize("struct", sorted(STRUCTS))
def test_members_equal_unitrees_one_by_one(struct: str) -> None:
    (ann_o, ours), (ann_t, theirs) = members(OURS)[struct], members(THEIRS)[struct]
    assert ann_o == ann_t == ("@final",), (struct, ann_o, ann_t)
    for k, (o, t) in enumerate(zip(ours, theirs)):
        assert o == t, f"{struct} member {k}: ours {o}, Unitree's {t}"
    assert len(ours) == len(theirs), f"{struct}: {len(ours)} members, Unitree's {len(theirs)}"


def test_the_files_differ_only_in_declaration_order_and_layout() -> None:
    """Said in the module docstring; held here so the docstring cannot go stale."""
    order, theirs = list(members(OURS)), list(members(THEIRS))
    assert order == ["MotorCmd_", "MotorState_", "PressSensorState_", "IMUState_", "HandCmd_", "HandState_"]
    assert theirs == ["MotorCmd_", "HandCmd_", "MotorState_", "PressSensorState_", "IMUState_", "HandState_"]


@pytest.fixture(scope="module")
def idlc() -> str:
    try:
        exe = find_idlc()
    except IdlcError as e:
        pytest.fail(f"{e} -- this test needs the 0.10.2 idlc (cyclonedds-tools); run the bootstrap script")
    assert idlc_version(exe) == "0.10.2"
    return exe


def test_idlc_type_identifiers_equal_unitrees_and_the_recorded_ones(idlc: str) -> None:
    ours = reference_ids_from_idlc_source(run_idlc(OURS, idlc))
    theirs = reference_ids_from_idlc_source(run_idlc(THEIRS, idlc))
    assert set(ours) == set(theirs) == {f"unitree_hg::msg::dds_::{s}" for s in STRUCTS}
    for name in sorted(ours):
        assert ours[name] == theirs[name], f"{name}: ours {ours[name]}, from Unitree's IDL {theirs[name]}"
    recorded = load_reference_ids("current")
    for name, ids in recorded.items():
        assert theirs[name] == ids, f"reference_ids.json {name} differs from idlc on Unitree's IDL"
