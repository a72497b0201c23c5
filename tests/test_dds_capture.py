"""DDS traffic judged offline, from recorded samples. Capture channels (docs/capture.md): every
recorded sample must decode strictly as its topic's type; what the IUT sent and does not decode, or
sent in the legacy layout, is a problem; what the harness sent is only a note. Observations:
samples that decode only with the legacy layout are a type mismatch. Pure: the data is made by
hand."""

from __future__ import annotations

from conformance.adapters.capture import CaptureWriter
from conformance.capture.format import read_capture
from conformance.capture.validate import validate_capture
from conformance.idl.cdr import encode_hand_cmd, encode_hand_state
from conformance.idl.legacy import encode_legacy_hand_state, make_legacy_hand_state
from conformance.idl.types import make_hand_cmd, make_hand_state


def test_dds_channels_are_decoded_offline(tmp_path):
    path = tmp_path / "dds.jsonl"
    cap = CaptureWriter(path, iut="dds:role=hand,side=left,domain=9", adapter="dds")
    good_cmd, good_state = encode_hand_cmd(make_hand_cmd(q=0.1)), encode_hand_state(make_hand_state(press_sensors=9))
    cap.bytes("tx", "dds:rt/dex3/left/cmd", good_cmd)
    cap.bytes("rx", "dds:rt/dex3/left/state", good_state)
    cap.bytes("rx", "dds:rt/dex3/left/state", good_state[:-3])  # truncated: a problem
    cap.bytes("rx", "dds:rt/dex3/left/state", encode_legacy_hand_state(make_legacy_hand_state()), layout="legacy")
    cap.bytes("tx", "dds:rt/dex3/left/cmd", good_cmd + b"\x00" * 4)  # trailing bytes, sent by us: a note
    cap.event("dds", "failure", verdict="type-mismatch", message="wrong peer")
    cap.close()
    report = validate_capture(*read_capture(path))
    problems = [(p.line, p.message) for p in report.problems]
    assert [line for line, _ in problems] == [4, 5, 7], problems
    assert "not a valid HandState_" in problems[0][1] and "legacy" in problems[1][1] and "type-mismatch" in problems[2][1]
    assert [n.line for n in report.notes] == [6]
    assert report.counts["dds_rx_samples"] == 3 and report.counts["dds_tx_samples"] == 2


def test_samples_that_decode_only_as_legacy_are_a_type_mismatch():
    # A peer without type information (idlc -t) on the legacy layout matches by name alone: its
    # samples reach both readers, and only the legacy one decodes them.
    from conformance.adapters.dds_link import DdsSample
    from conformance.adapters.dds_observe import legacy_evidence
    from conformance.idl.legacy import make_legacy_hand_state

    old = encode_legacy_hand_state(make_legacy_hand_state())
    new = encode_hand_state(make_hand_state(press_sensors=7))
    both = [DdsSample(1, "rx", "rt/dex3/left/state", "HandState_", "current", old),
            DdsSample(1, "rx", "rt/dex3/left/state", "HandState_", "legacy", old)]
    assert "legacy (pre-2025) layout" in legacy_evidence(both)
    fine = [DdsSample(1, "rx", "rt/dex3/left/state", "HandState_", "current", new)]
    assert legacy_evidence(fine) is None
    assert legacy_evidence(fine + both[1:]) is None  # reference samples decode too: not a legacy peer
