"""The stream reader's fast path (issue 11 item 4): the same events as the reader before it, and
its CRC test (zlib's residue over a bit-reversed, word-reversed view) the same as crc32_bytes."""

import zlib

from hypothesis import given, settings
from hypothesis import strategies as st

from conformance.codec import FrameReader, MotorCmdFrame, RisMode, decode_frame
from conformance.codec.crc import crc32_bytes
from conformance.codec.frame import frame_from_fields
from conformance.codec.layout import STRUCT
from conformance.codec.reader import _RESIDUE, Discarded, FrameEvent, _crc_view
from tests import _reader_before as before

I16 = st.integers(-(2**15), 2**15 - 1)
frames = st.builds(
    MotorCmdFrame, st.builds(RisMode, st.integers(0, 15), st.integers(0, 7), st.integers(0, 1)),
    I16, I16, st.sampled_from([0, 0xEEFE, 0xEEFE00, 0xFE, -1]) | st.integers(-(2**31), 2**31 - 1), I16, I16,
).map(lambda f: f.encode())


@st.composite
def pieces(draw: st.DrawFn) -> bytes:
    """A frame, a frame with one bit flipped, a truncated frame, or noise that likes headers."""
    f = draw(frames)
    kind = draw(st.sampled_from(["frame", "flip", "cut", "noise", "fe-last"]))
    if kind == "flip":
        b = bytearray(f)
        b[draw(st.integers(2, 19))] ^= 1 << draw(st.integers(0, 7))
        return bytes(b)
    if kind == "cut":
        return f[:draw(st.integers(0, 19))]
    if kind == "fe-last":  # a broken candidate whose last byte is FE
        return f[:19] + b"\xfe"
    if kind == "noise":
        return b"".join(draw(st.lists(st.sampled_from([b"\xfe", b"\xee", b"\xfe\xee", b"\x00"]) | st.binary(max_size=5),
                                      max_size=5)))
    return f


streams = st.lists(pieces(), max_size=12).map(b"".join)


def _norm(events: list) -> list:
    out = []
    for e in events:
        if type(e).__name__ == "FrameEvent":
            out.append(("frame", e.offset, e.raw, e.frame))
        else:
            out.append(("run", e.offset, e.data, e.reason))
    return out


def _run(cls: type, stream: bytes, cuts: list[int]) -> list:
    r, events, last = cls(), [], 0
    for c in sorted(set(cuts)) + [len(stream)]:
        events += r.feed(stream[last:c])
        last = c
    return events + r.close()


@settings(max_examples=500, deadline=None)  # the machine is shared: no per-example time limit
@given(streams, st.data())
def test_the_same_events_as_the_reader_before_its_fast_path(stream, data):
    cuts = data.draw(st.lists(st.integers(0, len(stream)), max_size=10))
    new = _run(FrameReader, stream, cuts)
    assert _norm(new) == _norm(_run(before.FrameReader, stream, cuts))
    for e in new:  # real instances of the public classes, equal to ones built the usual way
        if isinstance(e, FrameEvent):
            assert type(e) is FrameEvent and type(e.frame) is MotorCmdFrame
            usual = FrameEvent(e.offset, e.raw, decode_frame(e.raw))
            assert e == usual and hash(e) == hash(usual) and repr(e) == repr(usual)
        else:
            assert type(e) is Discarded and e == Discarded(e.offset, e.data, e.reason)


@settings(max_examples=200, deadline=None)  # the machine is shared: no per-example time limit
@given(streams)
def test_the_same_events_fed_a_byte_at_a_time(stream):
    """Every split point at once: a reader that decides before the byte it needs arrives differs."""
    cuts = list(range(len(stream)))
    assert _norm(_run(FrameReader, stream, cuts)) == _norm(_run(before.FrameReader, stream, cuts))


@settings(max_examples=500, deadline=None)  # the machine is shared: no per-example time limit
@given(st.binary(min_size=20, max_size=20), st.booleans(), st.integers(0, 3))
def test_the_crc_view_agrees_with_crc32_bytes(candidate, seal, align):
    if seal:  # half the cases carry the right CRC
        candidate = candidate[:16] + crc32_bytes(candidate[:16]).to_bytes(4, "little")
    expected = crc32_bytes(candidate[:16]) == int.from_bytes(candidate[16:], "little")
    view = _crc_view(bytes(align) + candidate, align)
    assert (zlib.crc32(view[:20]) == _RESIDUE) is expected


def test_frames_built_from_slots_are_frozen_and_equal():
    raw = MotorCmdFrame(RisMode(3, 1, 1), -5, 6, -7, 8, 9, res=2).encode()
    f = frame_from_fields(*STRUCT.unpack(raw))
    assert type(f) is MotorCmdFrame and f == decode_frame(raw) and f.encode() == raw and repr(f) == repr(decode_frame(raw))
    try:
        f.k_pos = 1  # type: ignore[misc]
    except AttributeError:
        pass
    else:
        raise AssertionError("a frame from frame_from_fields is mutable")


@settings(max_examples=60, deadline=None)  # the machine is shared: no per-example time limit
@given(st.integers(0, 700), st.integers(1, 700), st.sampled_from([b"", b"\x00", b"\xfe", b"\x00\xfe\xee"]),
       st.sampled_from([7, 256, 4096, 1 << 20]))
def test_long_runs_beyond_one_pass_and_broken_candidates_among_them(n_good, broken_at, noise, chunk):
    """Runs longer than the reader judges in one pass (``_RUN``), a run of broken candidates with
    good headers (a bridge computing another CRC), and a break anywhere: the same events."""
    from conformance.codec.reader import _RUN

    blobs = [MotorCmdFrame(RisMode(i % 7, 1, i & 1), i, -i, i * 977, i % 300, 3).encode() for i in range(n_good)]
    bad = [b[:16] + bytes(4) for b in blobs[:300]]
    stream = b"".join(blobs[:broken_at]) + noise + b"".join(bad) + b"".join(blobs[broken_at:])
    cuts = list(range(chunk, len(stream), chunk))
    new = _run(FrameReader, stream, cuts)
    assert _norm(new) == _norm(_run(before.FrameReader, stream, cuts))
    assert sum(isinstance(e, FrameEvent) for e in new) == n_good and n_good + 300 > _RUN


def test_a_frame_event_is_a_record_not_a_plain_tuple():
    import pickle

    raw = MotorCmdFrame(RisMode(2, 1, 0), 1, 2, 3, 4, 5).encode()
    (e,) = FrameReader().feed(raw)
    assert (e.offset, e.raw, e.frame) == (0, raw, decode_frame(raw)) and type(e.frame) is MotorCmdFrame
    assert e == FrameEvent(0, raw) == FrameEvent(0, raw, decode_frame(raw))
    assert e != (0, raw, None) and e != FrameEvent(1, raw) and e != Discarded(0, raw, "crc")
    assert pickle.loads(pickle.dumps(e)) == e
    match e:
        case FrameEvent(offset, got, frame):
            assert (offset, got, frame) == (0, raw, decode_frame(raw))
    other = MotorCmdFrame(RisMode(3, 1, 0), 1, 2, 3, 4, 5)  # a frame that is not raw's decode is kept
    kept = FrameEvent(0, raw, other)
    assert kept.frame == other and kept != e and "RisMode" in repr(kept)
    for name in ("offset", "raw", "frame"):
        try:
            setattr(e, name, None)
        except AttributeError:
            continue
        raise AssertionError(f"FrameEvent.{name} is writable")
