"""Issue 3: `vectors verify --iut` runs every vector against an implementation under test.

Each broken handler below has one bug; the vectors must fail exactly the file about that bug.
"""

from pathlib import Path
from typing import Any

import pytest

from conformance.adapters.inprocess import InProcessIut
from conformance.cli import main
from conformance.codec.crc import crc32_mpeg2
from conformance.codec.frame import MotorCmdFrame
from conformance.codec.mode import RisMode
from conformance.shim.reference import ReferenceHandler, _hex
from conformance.vectors.verify import vector_files, verify_iut

VECTORS = Path(__file__).resolve().parent.parent / "vectors"


class CrcRawByteOrder(ReferenceHandler):
    """crc32 over the raw byte stream (big-endian words); frames still right."""

    def _crc32(self, a: dict[str, Any]) -> dict[str, Any]:
        return {"crc": crc32_mpeg2(_hex(a, "data"))}


class HeaderUnchecked(ReferenceHandler):
    """frame.decode forgets to check FE EE."""

    def _frame_decode(self, a: dict[str, Any]) -> dict[str, Any]:
        data = bytearray(_hex(a, "frame"))
        if len(data) == 20:
            data[:2] = b"\xfe\xee"
        return super()._frame_decode({"frame": data.hex()})


class RoundsNearest(ReferenceHandler):
    """scale.to_raw rounds half to even although the dex3 profile truncates."""

    def _to_raw(self, a: dict[str, Any]) -> dict[str, Any]:
        p = self.profile(a.get("profile", "dex3")).with_options(rounding="nearest-even")
        return p.to_raw(**{k: float(a[k]) for k in ("tau", "dq", "q", "kp", "kd")})


class TimeoutBitDropped(ReferenceHandler):
    """mode.unpack reads the timeout from bit 6."""

    def _mode_unpack(self, a: dict[str, Any]) -> dict[str, Any]:
        r = super()._mode_unpack(a)
        r["timeout"] = (a["mode"] >> 6) & 1
        return r


class ReservedRejectedAsCrc(ReferenceHandler):
    """A non-zero reserved byte is reported as a CRC error (acceptable allows 'reserved', not 'crc')."""

    def _frame_decode(self, a: dict[str, Any]) -> dict[str, Any]:
        from conformance.iut import IutError

        r = super()._frame_decode(a)
        if r["res"]:
            raise IutError("crc", "reserved byte set")
        return r


class ReservedRejected(ReferenceHandler):
    """Strict about the reserved byte, with the right kind: allowed by 'acceptable'."""

    def _frame_decode(self, a: dict[str, Any]) -> dict[str, Any]:
        from conformance.iut import IutError

        r = super()._frame_decode(a)
        if r["res"]:
            raise IutError("reserved", "reserved byte set")
        return r


class NanQuieted(ReferenceHandler):
    """hand_cmd.decode sets the quiet bit of every NaN (what a float32 -> double -> float32 trip does)."""

    def _hand_cmd_decode(self, a: dict[str, Any]) -> dict[str, Any]:
        def quiet(v: Any) -> Any:
            if isinstance(v, dict):
                return {k: quiet(x) for k, x in v.items()}
            if isinstance(v, list):
                return [quiet(x) for x in v]
            if isinstance(v, str) and v.startswith("f32:") and (int(v[4:], 16) & 0x7F800000) == 0x7F800000 \
                    and int(v[4:], 16) & 0x7FFFFF:
                return f"f32:{int(v[4:], 16) | 0x00400000:08x}"
            return v
        return quiet(super()._hand_cmd_decode(a))


class NoScaling(ReferenceHandler):
    """Says `unsupported` for the scaling ops and leaves them out of hello: skipped, not failed."""

    def _to_raw(self, a: dict[str, Any]) -> dict[str, Any]:
        from conformance.iut import IutError

        raise IutError("unsupported", "no scaling here")

    _from_raw = _to_raw

    @property
    def ops(self) -> list[str]:
        return [op for op in super().ops if not op.startswith("scale.")]


class DodgesScaling(NoScaling):
    """Lists the scaling ops in hello but answers `unsupported` to them: dodging fails (issue 17.3)."""

    ops = ReferenceHandler.ops


def _failing(handler: type) -> dict[str, int]:
    iut = InProcessIut(handler)
    ops = iut.hello().ops
    reports = [verify_iut(p, iut, ops) for p in vector_files(VECTORS)]
    return {r.file: r.failed for r in reports if not r.ok}


def test_the_reference_passes_every_file():
    assert _failing(ReferenceHandler) == {}


@pytest.mark.parametrize("handler, file", [
    (CrcRawByteOrder, "crc.json"), (HeaderUnchecked, "frame.json"), (RoundsNearest, "scaling_dex3.json"),
    (TimeoutBitDropped, "mode.json"), (ReservedRejectedAsCrc, "frame.json"), (NanQuieted, "hand_cmd.json")])
def test_one_bug_fails_exactly_its_file(handler, file):
    failing = _failing(handler)
    assert list(failing) == [file], failing


def test_the_failures_name_the_bug():
    iut = InProcessIut(HeaderUnchecked)
    r = verify_iut(VECTORS / "frame.json", iut, iut.hello().ops)
    assert r.failed == len([p for p in r.problems]) > 0
    assert all("header" in p.message for p in r.problems)
    iut = InProcessIut(CrcRawByteOrder)
    r = verify_iut(VECTORS / "crc.json", iut, iut.hello().ops)
    assert any("mpeg2RawBytes" in p.message for p in r.problems)


def test_strict_reserved_byte_with_the_right_kind_is_acceptable():
    assert _failing(ReservedRejected) == {}


def test_unsupported_ops_are_skipped_not_failed():
    iut = InProcessIut(NoScaling)
    r = verify_iut(VECTORS / "scaling_dex3.json", iut, iut.hello().ops)
    assert r.ok and r.skipped == r.tests > 0 and r.passed == 0


def test_an_op_listed_in_hello_that_answers_unsupported_fails():
    iut = InProcessIut(DodgesScaling)
    r = verify_iut(VECTORS / "scaling_dex3.json", iut, iut.hello().ops)
    assert not r.ok and r.failed > 0 and "listed in hello" in r.problems[0].message
    assert r.skipped > 0  # the vectors with an override: a shim may refuse those


def test_the_cli_exit_codes(capsys):
    assert main(["vectors", "verify", "--dir", str(VECTORS), "--iut",
                 "python:conformance.shim.reference:ReferenceHandler"]) == 0
    assert main(["vectors", "verify", "--dir", str(VECTORS), "--iut", "python:test_vectors_iut:HeaderUnchecked"]) == 1
    out = capsys.readouterr().out
    assert "frame.json" in out and "FAIL" in out
    assert main(["vectors", "verify", "--dir", str(VECTORS), "--iut", "python:no_such_module_xyz:X"]) == 3
    assert main(["vectors", "verify", "--dir", str(VECTORS), "--iut", "nosuchscheme:x"]) == 2


def test_the_header_bug_is_real():
    bad = b"\x00\x00" + MotorCmdFrame(RisMode(1, 1, 0), 0, 0, 0, 0, 0).encode()[2:]
    assert HeaderUnchecked().handle("frame.decode", {"frame": bad.hex()})["motor_id"] == 1


class DecodeWrongEncodeCrashes(ReferenceHandler):
    """frame.decode gets every number one too high; frame.encode crashes (any exception: `crashed`)."""

    def _frame_decode(self, a: dict[str, Any]) -> dict[str, Any]:
        r = super()._frame_decode(a)
        return {k: v + 1 if type(v) is int else v for k, v in r.items()}

    def _frame_encode(self, a: dict[str, Any]) -> dict[str, Any]:
        raise RuntimeError("segfault in encode")


def test_the_suite_and_verify_judge_a_crashing_reply_alike():
    """One vector-judging loop (conformance.vectors.cases.judge_vectors) for `vectors verify --iut`
    and the suite's VEC checks: a vector one of whose replies is a transport failure fails with
    that failure's verdict, in both, whatever the vector's judge would have said of the other
    replies (here: a wrong decode, which `verify` used to report instead of the crash)."""
    import json

    from conformance.checks.catalogue import select
    from conformance.suite.results import RunSettings
    from conformance.suite.runner import run_suite
    from conformance.vectors.cases import BROKEN, judge_vectors
    from conformance.vectors.kinds import BY_ALGORITHM

    doc = json.loads((VECTORS / "frame.json").read_text())
    cases = BY_ALGORITHM[doc["algorithm"]].iut_cases(doc)
    two = [c for c in cases if [op for op, _ in c.requests] == ["frame.decode", "frame.encode"]]
    assert two  # the valid frames: decode, then encode back
    iut = InProcessIut(DecodeWrongEncodeCrashes, max_restarts=10**6)
    judged = list(judge_vectors(iut, two, 64))
    assert [j.status for j in judged] == [BROKEN] * len(two)
    assert all(j.detail.startswith("crashed: ") and "segfault in encode" in j.detail for j in judged)
    r = verify_iut(VECTORS / "frame.json", iut, iut.hello().ops)
    assert r.failed == len(two) and all(p.message.startswith("crashed: ") for p in r.problems)
    report = run_suite(iut, select(ids=["VEC-003"]), RunSettings(iut="python:test_vectors_iut:DecodeWrongEncodeCrashes"))
    (res,) = report.results
    assert res.verdict.value == "crashed" and res.failed_cases == len(two), res.message
