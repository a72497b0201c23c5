"""``stream.json``: a byte stream in, the frames and discarded runs a stream reader gives out (issue 17.9).

Each test is a byte stream (what an RS485 reader receives), several ways of splitting it into the
chunks a reader is fed (``chunkings``: chunk lengths), and the events every one of them must give:
each intact frame once, and every other byte in a discarded run with its reason (``noise``,
``crc``, ``truncated``), in stream order (docs/protocol.md P-FRAME-6). The reference is
:class:`conformance.codec.reader.FrameReader`. No shim operation reads streams: a Python reader
class is checked with :func:`reader_problems` (``vectors verify --reader python:MODULE:CLASS``),
a C one with the C runner, anything else with its own consumer.
"""

from __future__ import annotations

from typing import Any

from conformance.codec.crc import crc32_bytes
from conformance.codec.frame import MotorCmdFrame
from conformance.codec.layout import FRAME_LENGTH, HEADER
from conformance.codec.mode import RisMode
from conformance.codec.reader import Discarded, FrameEvent, FrameReader
from conformance.hand.model import HAND
from conformance.vectors import schemas as S
from conformance.vectors.cases import IutCase, Mismatch, Problem, problems_per_test
from conformance.vectors.frame_file import BURST_BASE, BURSTS
from conformance.vectors.spec import FileSpec, GroupSpec, Note, TestSpec

NAME = "stream.json"
ALGORITHM = "dex3-frame-stream"
SCHEMA = "stream_schema.json"
REASONS = ("noise", "crc", "truncated")

NOTES = {
    "UnitreeCommand": Note("Functionality", "Frames as Unitree's examples send them (mode 0x10 + motor index, "
                           "values zero), back to back as a bridge sends one HandCmd_."),
    "Noise": Note("Functionality", "Bytes that cannot start a header (anything but FE, or FE not followed by EE) "
                  "before, between or after frames: one 'noise' run."),
    "BrokenCandidate": Note("MissingCheck", "A header whose 20 bytes fail the CRC: a 'crc' run, never a frame."),
    "FrameInsideCandidate": Note("EdgeCase", "A frame starts inside a broken candidate: the 'crc' run ends where "
                                 "that frame's FE EE starts, and the frame is found.",
                                 "A reader that skips the whole 20 bytes of a broken candidate loses the frame."),
    "HeaderAtCandidateEnd": Note("EdgeCase", "The broken candidate's last byte is FE and the next byte EE: the "
                                 "header straddles the candidate's end and still starts the next candidate. The "
                                 "reader must wait for the byte after the candidate before ending the 'crc' run.",
                                 "Split byte by byte, a reader that decides early loses the frame."),
    "Truncated": Note("EdgeCase", "The stream ends inside a candidate (a header and fewer than 18 bytes): one "
                      "'truncated' run from the header to the end. A lone FE at the end is noise."),
    "HeaderInFrame": Note("EdgeCase", "FE EE inside an intact frame's bytes is data, not a new header: the reader "
                          "goes on after the frame."),
    "MergedRuns": Note("Functionality", "Adjacent discarded bytes with the same reason are one run, whatever the "
                       "chunking."),
    "ReservedNonZero": Note("Ambiguous", "A CRC-valid frame with a non-zero reserved byte: the stream reader emits "
                            "it (judging the byte is the frame decoder's business, see frame.json)."),
    "UndetectedBurst": Note("EdgeCase", "A burst error the CRC does not detect (see frame.json): the reader emits "
                            "the corrupted frame, as any CRC-checking reader must."),
    "Empty": Note("EdgeCase", "No bytes at all: no event."),
}


def _frame(i: int, **fields: int) -> bytes:
    values = {"tor_des": 0, "spd_des": 0, "pos_des": 0, "k_pos": 0, "k_spd": 0, **fields}
    return MotorCmdFrame(RisMode(i, 1, 0), **values).encode()


def _broken(data: bytes, byte: int = 5) -> bytes:
    out = bytearray(data)
    out[byte] ^= 0x01
    return bytes(out)


def _with_crc(body16: bytes) -> bytes:
    return body16 + crc32_bytes(body16).to_bytes(4, "little")


def _streams() -> list[tuple[str, str, bytes, list[str]]]:
    f = [_frame(i) for i in range(HAND.motors)]
    sample = _frame(2, tor_des=1234, spd_des=-77, pos_des=5215, k_pos=640, k_spd=-3)
    bad19 = bytearray(_broken(f[0]))
    bad19[19] = 0xFE
    header_in_frame = _with_crc(HEADER + b"\x12\x00" + HEADER * 6)
    res = bytearray(sample)
    res[3] = 0x5A
    res = _with_crc(bytes(res[:16]))
    bursts = [bytes(a ^ b for a, b in zip(BURST_BASE, p)) for _, p in BURSTS]
    return [
        ("empty", "no bytes", b"", ["Empty"]),
        ("one frame", "one Unitree command frame", f[0], ["UnitreeCommand"]),
        ("seven frames", "the seven frames of one HandCmd_, back to back", b"".join(f), ["UnitreeCommand"]),
        ("noise before", "five noise bytes, then a frame", bytes([0, 1, 0xEE, 0xFE, 0x55]) + sample, ["Noise"]),
        ("noise after", "a frame, then three noise bytes", sample + b"\x00\xee\x11", ["Noise"]),
        ("noise between", "a frame, 0xEE 0xFE (the header backwards), a frame", f[1] + b"\xee\xfe" + f[2], ["Noise"]),
        ("long noise", "100 zero bytes, then a frame", bytes(100) + f[3], ["Noise"]),
        ("fe fe ee", "FE, then a frame (FE EE ...): the first FE is noise", b"\xfe" + f[4], ["Noise"]),
        ("broken then good", "a frame with a flipped bit, then a good frame", _broken(sample) + f[5],
         ["BrokenCandidate"]),
        ("broken crc field", "a frame whose CRC's last byte is wrong, then a good frame",
         _broken(f[0], 19) + f[1], ["BrokenCandidate"]),
        ("good broken good", "three frames, the middle one with a flipped bit", f[0] + _broken(f[1], 9) + f[2],
         ["BrokenCandidate"]),
        ("two broken", "two broken candidates back to back, then a frame: one merged crc run",
         _broken(f[0]) + _broken(f[1], 12) + f[2], ["BrokenCandidate", "MergedRuns"]),
        ("frame at 5 in broken", "a broken candidate whose bytes 5.. are a whole frame",
         _broken(f[0])[:5] + sample, ["BrokenCandidate", "FrameInsideCandidate"]),
        ("frame at 18 in broken", "a broken candidate whose bytes 18.. start a frame",
         _broken(f[0])[:18] + f[6], ["BrokenCandidate", "FrameInsideCandidate"]),
        ("header at candidate end", "a broken candidate ending in FE, then EE and the rest of a frame",
         bytes(bad19) + f[0][1:], ["BrokenCandidate", "HeaderAtCandidateEnd"]),
        ("fe at candidate end", "a broken candidate ending in FE, then a noise byte",
         bytes(bad19) + b"\x00", ["BrokenCandidate", "Noise"]),
        ("fe ends stream", "a broken candidate ending in FE at the end of the stream", bytes(bad19),
         ["BrokenCandidate"]),
        ("truncated", "a frame, then the first 12 bytes of another", f[0] + f[1][:12], ["Truncated"]),
        ("truncated header", "a frame, then FE EE at the end", f[0] + HEADER, ["Truncated"]),
        ("lone fe", "a frame, then one FE at the end: noise", f[0] + b"\xfe", ["Truncated", "Noise"]),
        ("truncated with header inside", "FE EE, 5 bytes, FE EE, 3 bytes: all one truncated run",
         HEADER + bytes(5) + HEADER + bytes(3), ["Truncated"]),
        ("header in frame", "an intact frame whose bytes hold FE EE, then a frame", header_in_frame + f[0],
         ["HeaderInFrame"]),
        ("headers only", "FE EE repeated 15 times (30 bytes), then a frame", HEADER * 15 + f[1],
         ["BrokenCandidate", "MergedRuns"]),
        ("reserved byte", "a CRC-valid frame with res 0x5a", res, ["ReservedNonZero"]),
        ("bursts", "the two frames with CRC-undetected bursts (frame.json), back to back", b"".join(bursts),
         ["UndetectedBurst"]),
        ("noise broken noise", "noise, a broken candidate, noise, a frame: runs of different reasons stay apart",
         b"\x01\x02" + _broken(f[2]) + b"\x03" + f[3], ["Noise", "BrokenCandidate"]),
    ]


def chunkings(n: int, data: bytes = b"") -> list[list[int]]:
    """The splits every stream is read with: whole, byte by byte, blocks of 3, 7 and 19 bytes, and
    split between the FE and the EE of every header (duplicates dropped, order kept)."""
    if n == 0:
        return [[]]
    out: list[list[int]] = [[n], [1] * n]
    for size in (3, 7, 19):
        out.append([min(size, n - i) for i in range(0, n, size)])
    cuts = [i + 1 for i in range(n - 1) if data[i:i + 2] == HEADER]
    if cuts:
        edges = [0, *cuts, n]
        out.append([b - a for a, b in zip(edges, edges[1:])])
    unique: list[list[int]] = []
    for c in out:
        if c not in unique:
            unique.append(c)
    return unique


def events_of(data: bytes, lengths: list[int]) -> list[dict[str, Any]]:
    """The reference reader's events for ``data`` fed in chunks of ``lengths``."""
    reader, events, pos = FrameReader(), [], 0
    for n in lengths:
        events += reader.feed(data[pos:pos + n])
        pos += n
    events += reader.close()
    out: list[dict[str, Any]] = []
    for e in events:
        if isinstance(e, FrameEvent):
            out.append({"offset": e.offset, "frame": bytes(e.raw).hex()})
        else:
            assert isinstance(e, Discarded)
            out.append({"offset": e.offset, "discarded": bytes(e.data).hex(), "reason": e.reason})
    return out


def stream_test(key: str, comment: str, data: bytes, flags: list[str],
                extra: list[list[int]] | None = None) -> TestSpec:
    """The test of one stream, read with the standard chunkings (and ``extra`` ones, e.g. a fuzz
    finding's own); ``ValueError`` if the reference gives different events for different splits."""
    splits = chunkings(len(data), data)
    for c in extra or []:
        if c not in splits:
            splits.append(list(c))
    events = events_of(data, splits[0])
    for c in splits[1:]:
        if events_of(data, c) != events:
            raise ValueError(f"{key}: the reference reader's events depend on the chunking ({c[:12]}...)")
    return TestSpec(key, comment, "valid", {"stream": data.hex(), "chunkings": splits, "events": events}, flags)


def build() -> list[FileSpec]:
    tests = [stream_test(f"stream {k}", c, d, fl) for k, c, d, fl in _streams()]
    header = [
        "A stream reader for RS485 motor frames (docs/protocol.md P-FRAME-6): 'stream' (hex) is fed to a fresh",
        "reader in the chunks of each entry of 'chunkings' (chunk lengths in bytes), then the stream is closed; every",
        "chunking must give exactly 'events', in order: {'offset', 'frame'} for an intact 20-byte frame (header FE EE,",
        "CRC valid), {'offset', 'discarded', 'reason'} for a run of bytes thrown away. Offsets count from the",
        "stream's first byte; frames and runs together cover every byte once. Reasons: 'noise' (bytes that cannot",
        "start a header), 'crc' (a header whose 20 bytes fail the CRC: the run ends where the next FE EE in the",
        "candidate starts, an FE in its last byte included when the byte after it is EE; else it is the 20 bytes),",
        "'truncated' (the stream ends less than 20 bytes after a header: from the header to the end; a lone FE at",
        "the end is noise). Adjacent runs with the same reason are one run.",
    ]
    used = {f for t in tests for f in t.flags}
    return [FileSpec(NAME, ALGORITHM, SCHEMA, header, {k: v for k, v in NOTES.items() if k in used},
                     [GroupSpec("StreamTest", {"frameLength": FRAME_LENGTH, "header": HEADER.hex()}, tests)])]


def schema() -> dict[str, Any]:
    frame = S.obj({"offset": {"type": "integer", "minimum": 0},
                   "frame": {"type": "string", "pattern": "^feee[0-9a-f]{36}$"}})
    run = S.obj({"offset": {"type": "integer", "minimum": 0},
                 "discarded": {"type": "string", "pattern": "^([0-9a-f]{2})+$"}, "reason": S.enum(*REASONS)})
    params = {"frameLength": {"const": FRAME_LENGTH}, "header": {"const": HEADER.hex()}}
    group = S.group_schema("StreamTest", params, S.test_schema(
        {"stream": S.HEX, "chunkings": S.array(S.array({"type": "integer", "minimum": 1}), 1),
         "events": S.array({"oneOf": [frame, run]})}, results=("valid",)))
    return S.file_schema("Stream frame reader vectors", ALGORITHM, [group])


def events_json(events: list[Any]) -> list[dict[str, Any]]:
    """A reader's events in the file's form. Duck-typed: an event with ``raw`` is a frame, one with
    ``data`` and ``reason`` a discarded run (the reference's FrameEvent and Discarded)."""
    out: list[dict[str, Any]] = []
    for e in events:
        if hasattr(e, "raw"):
            out.append({"offset": e.offset, "frame": bytes(e.raw).hex()})
        else:
            out.append({"offset": e.offset, "discarded": bytes(e.data).hex(), "reason": e.reason})
    return out


def reader_problems(doc: dict[str, Any], factory: Any) -> list[Problem]:
    """Every test of ``doc`` against the stream reader ``factory()`` makes (one fresh reader per
    chunking: ``feed(bytes) -> events``, ``close() -> events``). A reader that raises fails the test."""
    def judge(g: dict[str, Any], t: dict[str, Any]) -> None:
        data = bytes.fromhex(t["stream"])
        for i, lengths in enumerate(t["chunkings"]):
            reader, events, pos = factory(), [], 0
            try:
                for n in lengths:
                    events += reader.feed(data[pos:pos + n])
                    pos += n
                events += reader.close()
                got = events_json(events)
            except Exception as exc:  # noqa: BLE001 - the reader under test is untrusted: its failure is a verdict
                raise Mismatch(f"chunking {i}: the reader raised {type(exc).__name__}: {exc}") from None
            if got != t["events"]:
                where = next((k for k, (a, b) in enumerate(zip(got, t["events"])) if a != b), min(len(got),
                                                                                                  len(t["events"])))
                raise Mismatch(f"chunking {i} ({lengths[:8]}{'...' if len(lengths) > 8 else ''}): event {where}: "
                               f"expected {t['events'][where] if where < len(t['events']) else 'none'}, got "
                               f"{got[where] if where < len(got) else 'none'}")
    return problems_per_test(doc, NAME, judge)


def _check_test(g: dict[str, Any], t: dict[str, Any]) -> None:
    data = bytes.fromhex(t["stream"])
    for c in t["chunkings"]:
        if sum(c) != len(data):
            raise Mismatch(f"chunking {c[:12]}... covers {sum(c)} bytes, the stream has {len(data)}")
        got = events_of(data, c)
        if got != t["events"]:
            raise Mismatch(f"the reference reader gives other events with chunking {c[:12]}...")
    covered = sum(20 if "frame" in e else len(e["discarded"]) // 2 for e in t["events"])
    if covered != len(data):
        raise Mismatch(f"the events cover {covered} bytes, the stream has {len(data)}")


def check(doc: dict[str, Any]) -> list[Problem]:
    return problems_per_test(doc, NAME, _check_test, (Mismatch, ValueError))


def iut_cases(doc: dict[str, Any]) -> list[IutCase]:
    return []  # no shim operation reads a stream
