"""Hypothesis strategies for the Dex3 messages (for tests and the fuzzer).

Callers may rely on: ``messages(cls)`` draws instances of any final ``IdlStruct`` class known to
``conformance.idl.layout`` with in-range integers, float32 values that include every kind of bit
pattern (signalling and quiet NaNs with payloads, infinities, -0.0, subnormals), and sequences
from empty up to ``max_seq`` elements.
"""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st

from conformance.idl.f32 import f32_from_bits
from conformance.idl.layout import Array, Node, Prim, Seq, layout_of

#: Bit patterns worth hitting on purpose: NaNs random bits would rarely produce.
SPECIAL_F32_BITS = (
    0x7F800001,  # smallest signalling NaN
    0x7FBFFFFF,  # largest-payload signalling NaN
    0xFF800001,  # negative signalling NaN
    0x7FC00000,  # the default quiet NaN
    0x7FC00001,  # quiet NaN with payload
    0xFFFFFFFF,  # all ones: negative quiet NaN, full payload
    0x7F800000, 0xFF800000,  # +-inf
    0x80000000,  # -0.0
    0x00000001, 0x807FFFFF,  # subnormals
    0x7F7FFFFF,  # FLT_MAX
)


def _quieten(bits: int) -> int:
    if (bits & 0x7F800000) == 0x7F800000 and bits & 0x7FFFFF:
        return bits | 0x00400000
    return bits


def f32_values(*, signalling_nans: bool = True) -> st.SearchStrategy[float]:
    """float32 values (as Python floats) covering all bit-pattern classes. With
    ``signalling_nans=False`` every NaN has its quiet bit set (what cyclonedds-python can carry)."""
    bits = st.one_of(st.sampled_from(SPECIAL_F32_BITS), st.integers(0, 0xFFFFFFFF))
    if not signalling_nans:
        bits = bits.map(_quieten)
    return st.one_of(bits.map(f32_from_bits), st.floats(width=32))


def _strategy(node: Node, max_seq: int, snan: bool) -> st.SearchStrategy[Any]:
    if isinstance(node, Prim):
        if node.is_float:
            if node.size != 4:
                return st.floats()
            return f32_values(signalling_nans=snan)
        return st.integers(node.lo, node.hi)
    if isinstance(node, Array):
        elem = _strategy(node.elem, max_seq, snan)
        return st.lists(elem, min_size=node.length, max_size=node.length)
    if isinstance(node, Seq):
        hi = max_seq if node.max_length is None else min(max_seq, node.max_length)
        return st.lists(_strategy(node.elem, max_seq, snan), min_size=0, max_size=hi)
    fields = {name: _strategy(sub, max_seq, snan) for name, sub in node.fields}
    return st.builds(node.cls, **fields)


def messages(cls: type, *, max_seq: int = 12, signalling_nans: bool = True) -> st.SearchStrategy[Any]:
    """Instances of ``cls``; every sequence has 0..``max_seq`` elements; see ``f32_values`` for
    ``signalling_nans``."""
    return _strategy(layout_of(cls), max_seq, signalling_nans)
