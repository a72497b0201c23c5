"""TYPE-001/002 on endpoints that announce no type information (docs/protocol.md A27, issue 24
item 3): matched by name only, never passed as having the reference identifiers; *acceptable* by
default with the reason, failed under ``--accept type-info=required``. Pure: the announcements are
made by hand (tests/test_fastdds.py runs a real name-only peer)."""

from __future__ import annotations

import pytest

from conformance.checks.base import CheckContext
from conformance.checks.observation import AnnouncedType
from conformance.checks.registry import observation_impl
from conformance.checks.roles.types import judge_announced
from conformance.idl.type_judge import PREFIX, reference_ids
from conformance.shim.reference import VariantError, parse_variant

CMD, STATE = "rt/dex3/left/cmd", "rt/dex3/left/state"
NAME_ONLY_WRITER = AnnouncedType(CMD, PREFIX + "HandCmd_", None, None, "writer")
NAME_ONLY_READER = AnnouncedType(STATE, PREFIX + "HandState_", None, None, "reader")
REFERENCE_WRITER = AnnouncedType(CMD, PREFIX + "HandCmd_", *reference_ids("HandCmd_"), "writer")
REFERENCE_READER = AnnouncedType(STATE, PREFIX + "HandState_", *reference_ids("HandState_"), "reader")
REASON = ("matched by name only, so its field layout cannot be verified from discovery, and a swapped or re-typed "
          "field would be mis-decoded silently by the robot")


def test_a_name_only_endpoint_is_acceptable_with_the_reason_never_passed():
    v = judge_announced([NAME_ONLY_WRITER, NAME_ONLY_READER])
    assert v.verdict == "acceptable", v.detail
    assert REASON in v.detail and "A27" in v.detail and "--accept type-info=required" in v.detail
    assert "identifiers equal the reference" not in v.detail
    assert "writer on rt/dex3/left/cmd" in v.detail and "reader on rt/dex3/left/state" in v.detail
    assert v.measurements["name_only"] == [CMD, STATE]


def test_type_info_required_turns_it_into_a_failure_on_those_endpoints():
    v = judge_announced([NAME_ONLY_WRITER, REFERENCE_READER], ["type-info=required"])
    assert v.verdict == "failed", v.detail
    assert REASON in v.detail and "type-info=required" in v.detail
    assert [e["endpoint"] + " " + e["topic"] for e in v.evidence["endpoints"]] == ["writer " + CMD]


def test_mixed_endpoints_say_which_were_verified():
    v = judge_announced([NAME_ONLY_WRITER, REFERENCE_READER])
    assert v.verdict == "acceptable"
    assert "the identifiers of the reader on rt/dex3/left/state equal the reference" in v.detail


def test_reference_identifiers_still_pass_and_a_mismatch_still_wins():
    assert judge_announced([REFERENCE_WRITER, REFERENCE_READER], ["type-info=required"]).verdict == "passed"
    wrong = AnnouncedType(CMD, PREFIX + "HandCmd_", "f1" + "00" * 14, "f2" + "00" * 14, "writer")
    assert judge_announced([wrong, NAME_ONLY_READER]).verdict == "type-mismatch"


@pytest.mark.parametrize("check", ["TYPE-001", "TYPE-002"])
def test_both_checks_read_the_runs_accepts(check):
    from types import SimpleNamespace

    obs = SimpleNamespace(announced=[NAME_ONLY_WRITER])
    assert observation_impl(check)(obs, CheckContext(profile=None)).verdict == "acceptable"
    strict = CheckContext(profile=None, accepts=("type-info=required",))
    assert observation_impl(check)(obs, strict).verdict == "failed"


def test_type_info_required_is_a_known_variant():
    assert parse_variant("type-info=required") == ("type-info", "required")
    with pytest.raises(VariantError):
        parse_variant("type-info=optional")
