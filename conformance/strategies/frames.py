"""Hypothesis strategies for RS485 motor frames: valid ones (the reference encoder's CRC) and
structurally invalid ones, each with the rule it breaks. Read from ``conformance.codec.layout``."""

from __future__ import annotations

from hypothesis import strategies as st

from conformance.codec.frame import MotorCmdFrame, encode_frame, frame_crc
from conformance.codec.layout import CRC_SPAN, FIELD_BY_NAME, FRAME_LENGTH, HEADER, RAW_FIELDS
from conformance.strategies.values import raw_values, ris_modes

SearchStrategy = st.SearchStrategy


# -- frames -------------------------------------------------------------------------------------
def frame_values(res: SearchStrategy[int] | None = None) -> SearchStrategy[MotorCmdFrame]:
    res_lo, res_hi = FIELD_BY_NAME["res"].range or (0, 0)
    return st.builds(MotorCmdFrame, ris_modes(), *(raw_values(f) for f in RAW_FIELDS),
                     res=res if res is not None else st.just(0) | st.integers(res_lo, res_hi))


def frames() -> SearchStrategy[bytes]:
    """Valid 20-byte frames (CRC computed by the reference encoder)."""
    return frame_values().map(encode_frame)


def _with_crc(body: bytes) -> bytes:
    return body[:CRC_SPAN[1]] + frame_crc(body).to_bytes(4, "little") + body[CRC_SPAN[1] + 4:]


def frames_invalid() -> SearchStrategy[tuple[bytes, str]]:
    """Structurally invalid frames, each with the rule it breaks: ``length``, ``header`` (CRC
    recomputed over the damaged header, so only the header is wrong) or ``crc``."""
    wrong_length = st.one_of(
        st.binary(max_size=FRAME_LENGTH - 1),
        st.tuples(frames(), st.binary(min_size=1, max_size=FRAME_LENGTH)).map(lambda t: t[0] + t[1]),
        st.tuples(frames(), st.integers(0, FRAME_LENGTH - 1)).map(lambda t: t[0][: t[1]]),
    ).map(lambda b: (b, "length"))
    bad_header = st.tuples(frames(), st.binary(min_size=len(HEADER), max_size=len(HEADER))
                           .filter(lambda h: h != HEADER)).map(lambda t: (_with_crc(t[1] + t[0][len(HEADER):]), "header"))
    bad_crc = st.tuples(frames(), st.integers(1, 0xFFFFFFFF)).map(
        lambda t: (t[0][:CRC_SPAN[1]] + (int.from_bytes(t[0][CRC_SPAN[1]:], "little") ^ t[1]).to_bytes(4, "little"), "crc"))
    return wrong_length | bad_header | bad_crc
