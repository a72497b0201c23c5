"""The stream frame reader: chunks in, frames and discarded runs out."""

from hypothesis import given, settings
from hypothesis import strategies as st

from conformance.codec import Discarded, FrameEvent, FrameReader, MotorCmdFrame, RisMode

I16 = st.integers(-(2**15), 2**15 - 1)
frame_bytes = st.builds(
    MotorCmdFrame, st.builds(RisMode, st.integers(0, 15), st.integers(0, 7), st.integers(0, 1)),
    I16, I16, st.integers(-(2**31), 2**31 - 1), I16, I16,
).map(lambda f: f.encode())
# Noise that likes to look like the start of a frame.
noise = st.lists(st.sampled_from([b"\xfe", b"\xee", b"\xfe\xee", b"\x00", b"\xff"]) | st.binary(max_size=6),
                 max_size=6).map(b"".join)


def _run(stream: bytes, cuts: list[int]):
    r = FrameReader()
    events, last = [], 0
    for c in sorted(set(cuts)) + [len(stream)]:
        events += r.feed(stream[last:c])
        last = c
    return events + r.close()


@settings(max_examples=300)
@given(st.lists(st.tuples(noise, frame_bytes), max_size=8), noise, st.data())
def test_recovers_every_intact_frame_whatever_the_chunking_and_noise(parts, tail, data):
    stream = b"".join(n + f for n, f in parts) + tail
    cuts = data.draw(st.lists(st.integers(0, len(stream)), max_size=12))
    events = _run(stream, cuts)
    frames = [e.raw for e in events if isinstance(e, FrameEvent)]
    expected = [f for _, f in parts]
    # Noise could in principle contain a CRC-valid frame by chance (p ~ 2**-32 per candidate);
    # every frame we put in must come out once and in order.
    it = iter(frames)
    assert all(any(f == g for g in it) for f in expected)
    assert len(frames) == len(expected)


@given(st.lists(st.tuples(noise, frame_bytes), max_size=6), noise, st.data())
def test_every_byte_is_accounted_for_once_in_order(parts, tail, data):
    stream = b"".join(n + f for n, f in parts) + tail
    events = _run(stream, data.draw(st.lists(st.integers(0, len(stream)), max_size=8)))
    offset = 0
    for e in events:
        chunk = e.raw if isinstance(e, FrameEvent) else e.data
        assert e.offset == offset and stream[offset: offset + len(chunk)] == chunk
        offset += len(chunk)
    assert offset == len(stream)
    # adjacent discarded runs never share a reason (they would have been merged)
    for a, b in zip(events, events[1:]):
        assert not (isinstance(a, Discarded) and isinstance(b, Discarded) and a.reason == b.reason)


def test_reasons():
    good = MotorCmdFrame(RisMode(1, 1, 0), 1, 2, 3, 4, 5).encode()
    broken = good[:8] + b"\x07" + good[9:]
    stream = b"abc" + broken + good + good[:7]
    events = _run(stream, [5, 23])
    assert [(type(e).__name__, getattr(e, "reason", None), e.offset) for e in events] == [
        ("Discarded", "noise", 0), ("Discarded", "crc", 3), ("FrameEvent", None, 23), ("Discarded", "truncated", 43)]


def test_frame_starting_inside_a_broken_candidate_is_found():
    good = MotorCmdFrame(RisMode(1, 1, 0), 1, 2, 3, 4, 5).encode()
    stream = b"\xfe\xee\x01\x02" + good  # a false header 4 bytes before a real frame
    events = _run(stream, [])
    assert isinstance(events[0], Discarded) and events[0].data == b"\xfe\xee\x01\x02" and events[0].reason == "crc"
    assert isinstance(events[1], FrameEvent) and events[1].raw == good


def test_byte_at_a_time_and_trailing_header_half():
    good = MotorCmdFrame(RisMode(6, 0, 1), -1, -1, -1, -1, -1).encode()
    r = FrameReader()
    got = [e for b in good + b"\xfe" for e in r.feed(bytes([b]))]
    assert [e.raw for e in got if isinstance(e, FrameEvent)] == [good]
    assert r.buffered == 1
    assert r.close() == [Discarded(20, b"\xfe", "noise")]


def test_a_header_in_the_last_byte_of_a_broken_candidate_is_found_however_the_stream_is_split():
    # A candidate failing its CRC whose 20th byte is FE, and the next byte EE: the reader used to
    # decide before the EE arrived when fed byte by byte, losing the frame that starts there.
    from conformance.codec.reader import FrameReader

    good = bytes.fromhex("feee10" + "00" * 13 + "73d71398")
    bad = bytearray(good)
    bad[5] ^= 1
    bad[19] = 0xFE
    stream = bytes(bad) + good[1:]  # good[1:] starts with EE: FE EE straddles the candidate's end

    def events(chunks):
        r, out = FrameReader(), []
        for c in chunks:
            out += r.feed(c)
        return [(type(e).__name__, e.offset, getattr(e, "reason", None)) for e in out + r.close()]

    whole = events([stream])
    assert whole == [("Discarded", 0, "crc"), ("FrameEvent", 19, None)]
    assert events([stream[i:i + 1] for i in range(len(stream))]) == whole
    assert events([stream[:20], stream[20:]]) == whole
    # and when no EE follows (end of stream, or another byte), the whole candidate is the crc run
    assert events([bytes(bad)]) == [("Discarded", 0, "crc")]
    assert events([bytes(bad), b"\x00"]) == [("Discarded", 0, "crc"), ("Discarded", 20, "noise")]
