"""Byte-level mutation of frames and streams, in two CRC classes.

A :class:`Mutation` is data (a name and integer parameters), so a finding can say exactly what
was done to which frame. The operators: ``bitflip``, ``insert``, ``delete``, ``truncate``,
``header`` (damage a header byte), ``concat`` (append a second frame), ``set`` (overwrite a byte),
``crcxor`` (damage the CRC word by a bit, a byte or a half).
Positions are taken modulo the current length, so every mutation applies to every input.

The CRC class decides what happens to the CRC word after the mutations:

- ``recomputed``: bytes ``CRC_SPAN`` are re-covered and the CRC rewritten (when the result is long
  enough to hold one): tests the parser *behind* the integrity gate;
- ``stale``: the CRC is left as it was: tests the integrity gate itself.

Findings from the two classes are reported apart (the oracle puts the class in the signature).
Two generators share these operators: Hypothesis strategies (:func:`mutated_frame_cases`,
:func:`mutated_streams`) and the fast seeded expansion :func:`expand_frame` the campaign uses
to turn one drawn frame into a batch of variants.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

from hypothesis import strategies as st

from conformance.codec.frame import frame_crc
from conformance.codec.layout import CRC_SPAN, FIELDS, FRAME_LENGTH, HEADER
from conformance.strategies.cases import Case, StreamCase
from conformance.strategies.frames import frames

CRC_CLASSES = ("recomputed", "stale")
OPERATORS = ("bitflip", "insert", "delete", "truncate", "header", "concat", "set", "crcxor")
_CRC_AT = CRC_SPAN[1]


@dataclass(frozen=True)
class Mutation:
    """One operator with its parameters (``a``: a position or length, ``b``: a value)."""

    op: str
    a: int = 0
    b: int = 0

    def apply(self, data: bytes, other: bytes = b"") -> bytes:
        n = len(data)
        if self.op == "bitflip":
            if not n:
                return data
            i = self.a % n
            return data[:i] + bytes([data[i] ^ (1 << (self.b % 8))]) + data[i + 1:]
        if self.op == "insert":
            i = self.a % (n + 1)
            return data[:i] + bytes([self.b & 0xFF]) + data[i:]
        if self.op == "delete":
            if not n:
                return data
            i = self.a % n
            return data[:i] + data[i + 1 + self.b % 4:]
        if self.op == "truncate":
            return data[: self.a % (n + 1)]
        if self.op == "header":
            if not n:
                return data
            i = self.a % min(n, len(HEADER))
            v = self.b & 0xFF
            if v == data[i]:
                v ^= 0xFF  # damage must change the byte
            return data[:i] + bytes([v]) + data[i + 1:]
        if self.op == "concat":
            return data + other
        if self.op == "crcxor":  # damage the CRC word: one bit, one byte, one half
            if n < _CRC_AT + 4:
                return data
            masks = (1 << (self.b % 32), 0xFF << (8 * (self.b % 4)), 0xFFFF0000, 0x0000FFFF)
            crc = int.from_bytes(data[_CRC_AT:_CRC_AT + 4], "little") ^ masks[self.a % 4]
            return data[:_CRC_AT] + crc.to_bytes(4, "little") + data[_CRC_AT + 4:]
        if self.op == "set":
            if not n:
                return data
            i = self.a % n
            return data[:i] + bytes([self.b & 0xFF]) + data[i + 1:]
        raise ValueError(f"unknown mutation {self.op!r}")

    def describe(self) -> str:
        return f"{self.op}({self.a},{self.b})"

    def to_json(self) -> list:
        return [self.op, self.a, self.b]

    @classmethod
    def from_json(cls, v: list) -> Mutation:
        return cls(str(v[0]), int(v[1]), int(v[2]))


def recompute_crc(data: bytes) -> bytes:
    """``data`` with the CRC word rewritten over ``CRC_SPAN`` (unchanged if too short to hold one)."""
    if len(data) < _CRC_AT + 4:
        return data
    return data[:_CRC_AT] + frame_crc(data).to_bytes(4, "little") + data[_CRC_AT + 4:]


def apply_all(frame: bytes, mutations: list[Mutation] | tuple[Mutation, ...], crc_class: str,
              other: bytes = b"") -> bytes:
    """Apply ``mutations`` in order, then the CRC class."""
    if crc_class not in CRC_CLASSES:
        raise ValueError(f"crc_class must be one of {CRC_CLASSES}, not {crc_class!r}")
    data = frame
    for m in mutations:
        data = m.apply(data, other)
    return recompute_crc(data) if crc_class == "recomputed" else data


def mutation_case(frame: bytes, mutations: list[Mutation] | tuple[Mutation, ...], crc_class: str,
                  other: bytes = b"") -> Case:
    """A ``frame.decode`` request for the mutated frame, tagged with what was done."""
    data = apply_all(frame, mutations, crc_class, other)
    tags = ("crc:" + crc_class, "mutation:" + "+".join(m.describe() for m in mutations),
            "base:" + frame.hex(), *(("other:" + other.hex(),) if other else ()))
    return Case("frame.decode", {"frame": data.hex()}, tags)


# -- Hypothesis strategies -----------------------------------------------------------------------
def mutations_st(max_size: int = 3) -> st.SearchStrategy[list[Mutation]]:
    one = st.builds(Mutation, st.sampled_from(OPERATORS), st.integers(0, 2 * FRAME_LENGTH), st.integers(0, 255))
    return st.lists(one, min_size=1, max_size=max_size)


def mutated_frame_cases(crc_class: str | None = None) -> st.SearchStrategy[Case]:
    """``frame.decode`` requests for mutated valid frames, in one CRC class (or either)."""
    classes = st.sampled_from(CRC_CLASSES) if crc_class is None else st.just(crc_class)
    return st.builds(mutation_case, frames(), mutations_st(), classes, frames())


def split(data: bytes, cuts: list[int]) -> tuple[bytes, ...]:
    """``data`` cut at the given offsets (as successive reads would deliver it)."""
    points = sorted({c % (len(data) + 1) for c in cuts})
    out, last = [], 0
    for p in points + [len(data)]:
        out.append(data[last:p])
        last = p
    return tuple(out)


def mutated_streams(max_frames: int = 6) -> st.SearchStrategy[StreamCase]:
    """Streams of valid and mutated frames with noise between them, split across reads."""
    piece = st.one_of(
        frames().map(lambda f: (f, "frame")),
        st.builds(lambda f, ms, c: (apply_all(f, ms, c), f"mut:{c}"), frames(), mutations_st(), st.sampled_from(CRC_CLASSES)),
        st.binary(max_size=8).map(lambda b: (b, "noise")),
        st.just((HEADER, "header")),
    )

    @st.composite
    def build(draw: st.DrawFn) -> StreamCase:
        parts = draw(st.lists(piece, max_size=max_frames))
        data = b"".join(p for p, _ in parts)
        cuts = draw(st.lists(st.integers(0, max(len(data), 1)), max_size=8))
        return StreamCase(split(data, cuts), tuple(sorted({t for _, t in parts})))
    return build()


# -- fast seeded expansion -----------------------------------------------------------------------
# First and last byte of every declared field: where off-by-one parsers break.
_FIELD_EDGES = sorted({f.offset for f in FIELDS} | {f.offset + f.size - 1 for f in FIELDS})


def random_mutations(rng: random.Random, max_size: int = 3) -> list[Mutation]:
    """1..max_size mutations; half of the positions fall on a declared field's first or last byte."""
    return [Mutation(rng.choice(OPERATORS),
                     rng.choice(_FIELD_EDGES) if rng.random() < 0.5 else rng.randrange(2 * FRAME_LENGTH),
                     rng.randrange(256))
            for _ in range(rng.randint(1, max_size))]


def expand_frame(frame: bytes, seed: int, n: int, other: bytes = b"") -> list[Case]:
    """``n`` mutated variants of ``frame`` from ``seed`` (deterministic), CRC classes alternating."""
    rng = random.Random(seed)
    return [mutation_case(frame, random_mutations(rng), CRC_CLASSES[i % 2], other) for i in range(n)]
