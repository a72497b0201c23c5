"""Stream-reader fuzzing through a real pty pair (conformance/fuzz/pty_reader.py): the bytes of
every fuzzed stream are written into the slave end and read back from the master before the
reader sees them; the reference reader behind the pty agrees with itself, a one-bug reader
behind it is still found."""

from pathlib import Path

from conformance.codec.reader import FrameReader
from conformance.fuzz.campaign import Campaign, CampaignConfig
from conformance.fuzz.pty_reader import PtyReader
from conformance.fuzz.targets import events_json

ROOT = Path(__file__).resolve().parents[1]


def test_bytes_really_cross_the_pty_and_the_events_are_the_reference_ones():
    from conformance.codec.frame import MotorCmdFrame, encode_frame
    from conformance.codec.mode import RisMode

    frame = encode_frame(MotorCmdFrame(RisMode.from_byte(0x11), 5, -3, 100, 7, 2))
    data = b"\x00\x01" + frame + frame[:9] + b"\xfe\xee" + frame + frame[:5]
    seen: list[bytes] = []

    class Spy(FrameReader):
        def feed(self, chunk):
            seen.append(bytes(chunk))
            return super().feed(chunk)

    r = PtyReader(Spy)
    events = r.feed(data[:7]) + r.feed(data[7:30]) + r.feed(data[30:]) + r.close()
    assert b"".join(seen) == data  # every byte came out of the master, in order, once
    ref = FrameReader()
    assert events_json(events) == events_json(ref.feed(data) + ref.close())


def test_a_reader_campaign_through_the_pty_finds_nothing_against_the_reference(tmp_path):
    r = Campaign(CampaignConfig(iut="python:conformance.fuzz.pty_reader:PtyFrameReader", target="reader", cases=400,
                                seed=0, findings=str(tmp_path), progress=False)).run()
    assert r.cases >= 400 and r.findings == []


def test_a_skipping_reader_behind_the_pty_is_found(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "skips_behind_pty.py").write_text(
        "from conformance.fuzz.pty_reader import PtyReader\n"
        "from fixtures.mutants.fuzz_reader_skips import Reader as Skips\n\n\n"
        "class Reader(PtyReader):\n    def __init__(self):\n        super().__init__(Skips)\n")
    r = Campaign(CampaignConfig(iut="python:skips_behind_pty:Reader", target="reader", cases=400, seed=0,
                                findings=str(tmp_path / "f"), progress=False)).run()
    assert r.findings and r.findings[0].signature.startswith("differential:reader.feed")
