"""Mutations: deterministic, data-described, and the two CRC classes test different gates."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from conformance.codec import FrameCrcError, FrameError, decode_frame
from conformance.strategies import mutators as M
from conformance.strategies.frames import frames


@given(frames(), M.mutations_st())
def test_recomputed_class_never_fails_on_the_crc(frame, muts):
    data = M.apply_all(frame, muts, "recomputed")
    try:
        decode_frame(data)
    except FrameCrcError:
        pytest.fail("a recomputed CRC was rejected as a CRC error")
    except FrameError:
        pass  # length or header: the parser behind the gate said no


@given(frames(), st.integers(0, 20 * 8 - 1))
def test_stale_class_single_bit_flips_are_caught_by_the_gate(frame, bit):
    data = M.apply_all(frame, [M.Mutation("bitflip", bit // 8, bit % 8)], "stale")
    with pytest.raises(FrameError) as exc:
        decode_frame(data)
    assert exc.value.kind in ("crc", "header")


@given(frames(), M.mutations_st(), frames())
def test_mutations_are_data_and_replay_exactly(frame, muts, other):
    again = [M.Mutation.from_json(m.to_json()) for m in muts]
    assert M.apply_all(frame, again, "stale", other) == M.apply_all(frame, muts, "stale", other)


def test_each_operator_does_what_it_says():
    f = bytes(range(20))
    assert M.Mutation("bitflip", 3, 1).apply(f)[3] == 3 ^ 2
    assert M.Mutation("insert", 0, 0xAA).apply(f) == b"\xaa" + f
    assert M.Mutation("delete", 0, 0).apply(f) == f[1:]
    assert M.Mutation("truncate", 7).apply(f) == f[:7]
    assert M.Mutation("header", 1, 1).apply(f)[1] != 1
    assert M.Mutation("concat").apply(f, b"xy") == f + b"xy"
    assert len(M.Mutation("truncate", 0).apply(b"")) == 0


def test_expansion_is_deterministic_and_alternates_crc_classes():
    f = next(iter([bytes.fromhex("feee1100" + "00" * 12)]))
    a, b = M.expand_frame(f, 7, 10), M.expand_frame(f, 7, 10)
    assert a == b and a != M.expand_frame(f, 8, 10)
    assert {c.tag("crc") for c in a} == {"recomputed", "stale"}


@given(st.binary(max_size=60), st.lists(st.integers(0, 100), max_size=6))
def test_split_keeps_every_byte_in_order(data, cuts):
    assert b"".join(M.split(data, cuts)) == data


@given(M.mutated_streams())
def test_mutated_streams_are_chunked_streams(sc):
    assert b"".join(sc.chunks) == sc.data
