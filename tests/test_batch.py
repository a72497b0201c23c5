"""The batch validator (conformance.codec.batch, issue 11 item 4): the stream reader's verdict over a
whole buffer, proved equal to FrameReader on every stream vector, on the frame vectors and on fuzzed
streams (random frames, flipped bits, truncations, header-like noise, FE EE inside frames)."""

import json
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from conformance.codec import FrameReader, MotorCmdFrame, RisMode
from conformance.codec.batch import FRAME_DTYPE, AffineCrc, events, frame_records, validate_buffer
from conformance.codec.crc import crc32_bytes
from tests.test_reader_fast import streams

VECTORS = Path(__file__).resolve().parents[1] / "vectors"


def _reader(stream: bytes) -> list:
    r = FrameReader()
    return r.feed(stream) + r.close()


def _same(stream: bytes) -> None:
    assert events(stream, validate_buffer(stream)) == _reader(stream)


def test_every_stream_vector():
    tests = [t for g in json.loads((VECTORS / "stream.json").read_text())["testGroups"] for t in g["tests"]]
    assert len(tests) > 20
    for t in tests:
        _same(bytes.fromhex(t["stream"]))


def test_every_frame_vector_alone_and_all_in_a_row():
    frames = [bytes.fromhex(t["frame"]) for g in json.loads((VECTORS / "frame.json").read_text())["testGroups"]
              for t in g["tests"] if "frame" in t]
    assert len(frames) > 20
    for f in frames:
        _same(f)
    _same(b"".join(frames))
    _same(b"\x00".join(frames))


@settings(max_examples=1000, deadline=None)  # the machine is shared: no per-example time limit
@given(streams, st.binary(max_size=3), st.binary(max_size=3))
def test_fuzzed_streams(stream, head, tail):
    _same(head + stream + tail)


@settings(max_examples=200, deadline=None)  # the machine is shared: no per-example time limit
@given(st.lists(st.integers(0, 255), min_size=0, max_size=64), st.integers(1, 30))
def test_headers_at_every_alignment_and_split(noise, copies):
    good = MotorCmdFrame(RisMode(1, 1, 0), 1, 2, 0xEEFE, 4, 5).encode()  # FE EE inside the frame
    stream = bytes(noise) + good * (copies % 4) + bytes(noise[::-1]) + good[: copies % 20]
    _same(stream)


def test_large_buffers_cross_the_block_size():
    from conformance.codec import batch

    rng = np.random.default_rng(1)
    frames = [MotorCmdFrame(RisMode(i % 7, 1, 0), int(v), 0, int(v) * 3, 0, 0).encode()
              for i, v in enumerate(rng.integers(-30000, 30000, 3000))]
    stream = bytearray(b"".join(frames))
    for pos in rng.integers(0, len(stream), 40):  # some damage
        stream[int(pos)] ^= 0x5A
    old = batch.BLOCK
    try:
        batch.BLOCK = 4096  # many blocks, candidates straddling their edges
        _same(bytes(stream))
    finally:
        batch.BLOCK = old


def test_the_affine_tables_evaluate_the_scalar_crc():
    crc = AffineCrc(crc32_bytes, 16)
    rows = np.random.default_rng(2).integers(0, 256, (500, 16), np.uint8)
    assert crc(rows).tolist() == [crc32_bytes(r.tobytes()) for r in rows]


def test_a_function_that_is_not_affine_is_refused():
    try:
        AffineCrc(lambda b: sum(b) & 0xFFFFFFFF, 4)
    except ValueError:
        return
    raise AssertionError("a non-affine function got tables")


def test_frame_records_read_the_fields():
    f = MotorCmdFrame(RisMode(5, 1, 1), -3, 4, -500000, 7, 8)
    stream = b"\x00" + f.encode()
    recs = frame_records(stream, validate_buffer(stream).frame_offsets)
    assert recs.dtype == FRAME_DTYPE and len(recs) == 1
    assert (int(recs["mode"][0]), int(recs["tor_des"][0]), int(recs["pos_des"][0])) == (f.mode.byte, -3, -500000)


def test_a_generated_dump_of_many_frames():
    from conformance.codec.batch import frame_crc_tables

    rng = np.random.default_rng(3)
    rows = rng.integers(0, 256, (20000, 20), np.uint8)
    rows[:, :2] = (0xFE, 0xEE)
    crc, _ = frame_crc_tables()
    rows[:, 16:20] = crc(rows).astype("<u4").view(np.uint8).reshape(-1, 4)
    rows[::97, 5] ^= 0x10
    stream = bytearray(rows.tobytes())
    stream[1000:1000] = b"\xfe\xee\x00"
    _same(bytes(stream))
    assert validate_buffer(bytes(stream)).frames == 20000 - len(range(0, 20000, 97))


@settings(max_examples=300, deadline=None)  # the machine is shared: no per-example time limit
@given(streams, st.data())
def test_the_reader_fed_in_any_chunks_agrees_with_the_batch(stream, data):
    """The batch sees the whole buffer; the reader's answer must not depend on where reads split it."""
    cuts = sorted(set(data.draw(st.lists(st.integers(0, len(stream)), max_size=12))))
    r, got, last = FrameReader(), [], 0
    for c in cuts + [len(stream)]:
        got += r.feed(stream[last:c])
        last = c
    assert got + r.close() == events(stream, validate_buffer(stream))
