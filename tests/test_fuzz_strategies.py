"""The fuzzer's strategies agree with the reference codec about what is valid and what is not."""

import json
import math

import pytest
from hypothesis import find, given, settings
from hypothesis import strategies as st

from conformance.bridge import BridgeRejected, cmd_to_frames
from conformance.codec import FrameError, decode_frame, load_profile
from conformance.codec.f32 import f32_bits
from conformance.codec.layout import RAW_FIELDS
from conformance.idl.jsonmap import hand_cmd_from_json
from conformance.iut import IutError
from conformance.shim.reference import ReferenceHandler
from conformance.strategies import frames as SF
from conformance.strategies import messages as SM
from conformance.strategies import requests as SR
from conformance.strategies import values as SV

P = load_profile("dex3")
REF = ReferenceHandler()
KIND = {"count": "invalid", "mode": "invalid", "nan": "nan"}


@given(SF.frames())
def test_valid_frames_decode(frame):
    assert decode_frame(frame).encode() == frame


@given(SF.frames_invalid())
def test_invalid_frames_fail_for_the_declared_reason(pair):
    data, reason = pair
    with pytest.raises(FrameError) as exc:
        decode_frame(data)
    assert exc.value.kind == reason


@given(SM.hand_cmds(P, side="left"))
def test_valid_hand_cmds_actuate_seven_motors(cmd):
    assert len(cmd_to_frames(hand_cmd_from_json(cmd), P)) == 7


@given(SM.hand_cmds_invalid(P))
def test_invalid_hand_cmds_are_refused_for_their_reason(pair):
    cmd, reason = pair
    with pytest.raises(BridgeRejected) as exc:
        cmd_to_frames(hand_cmd_from_json(cmd), P)
    assert exc.value.kind == KIND[reason]


@pytest.mark.parametrize("field", RAW_FIELDS)
def test_boundary_values_reach_the_limits_half_counts_and_signs(field):
    lo, hi = P.limits(field)
    half = 0.5 / P.scale(field)
    values = SV.physical_boundary(P, field)
    for target in (lo, hi, hi + half, lo - half):
        assert find(values, lambda x, t=target: x == t) == target
    neg_zero = find(values, lambda x: x == 0 and math.copysign(1, x) < 0)
    assert math.copysign(1, neg_zero) < 0
    assert find(values, lambda x: 0 < abs(x) < 1e-300)  # a denormal


def test_nan_payloads_include_signalling_and_negative_nans():
    sig = find(SV.nan_payloads(), lambda x: not f32_bits(x) & 0x00400000)
    assert math.isnan(sig) and f32_bits(sig) & 0x7FFFFF
    assert f32_bits(find(SV.nan_payloads(), lambda x: f32_bits(x) >> 31)) >> 31


import conformance.idl as _idl  # noqa: E402 - kept beside the tests that use it

# The bridge op goes through conformance.idl's package exports (being written alongside).
_OPS = SR.TARGET_OPS["codec"] + (SR.TARGET_OPS["bridge"] if hasattr(_idl, "hand_cmd_from_json") else ())


@settings(max_examples=300)
@given(st.one_of(*(SR.requests(op, P) for op in _OPS)))
def test_every_request_is_json_and_the_reference_answers_or_refuses(case):
    json.dumps(case.args, allow_nan=False)
    try:
        REF.handle(case.op, case.args)
    except IutError as exc:
        assert exc.kind in {"invalid", "range", "nan", "length", "header", "crc", "unsupported"}
        if "malformed" in case.tags:
            assert exc.kind == "invalid"
    else:
        assert "malformed" not in case.tags and "range" not in case.tags


def test_undefined_statuses_come_from_the_declaration():
    from conformance.codec.layout import MODE_BITS, STATUS_NAMES

    assert SV.undefined_statuses() == [s for s in range(MODE_BITS["status"].max + 1) if s not in STATUS_NAMES.values()]
