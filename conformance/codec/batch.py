"""The stream reader's verdict over a whole buffer at once, vectorised with numpy. No I/O inside.

:func:`validate_buffer` gives, for a buffer held in memory (the bytes of a dump), exactly
what :class:`~conformance.codec.reader.FrameReader` gives when fed the same bytes (in any chunks)
and closed: the offsets of every intact frame and every discarded run with its reason. The
reader's rules (see its docstring) are applied to arrays:

1. every ``FE EE`` header position ``H`` (two vector compares);
2. the CRC of every candidate ``H[k]`` with 20 bytes after it, by tables: Unitree's CRC over the
   16 bytes is an affine function of them over GF(2), so it is a constant XOR one table entry per
   16-bit word (:class:`AffineCrc`, tables built from the scalar ``crc32_bytes`` itself);
3. the reader's walk from header to header: after a broken candidate it always resumes at the
   next header ``H[k + 1]`` (the ``crc`` run ends there or 20 bytes on, noise follows); after an
   intact frame at the next header at least 20 bytes on, which is ``H[k + 1]`` unless a header
   lies inside the frame's bytes. Only those frames ("jumps", about one in 4 000 in random data)
   are walked one by one in Python;
4. the discarded runs: ``crc`` runs of the broken candidates visited, ``noise`` for the gaps,
   ``truncated`` for a header visited with fewer than 20 bytes left; adjacent same-reason runs
   merged, as the reader does.

:func:`events` turns a result into the reader's own event objects (tests compare them with the
reader's on every stream vector and on fuzzed streams, tests/test_batch.py).

Where it is exact: over a whole buffer, always (the reader's verdict does not depend on how the
bytes were split, so the whole file is one split as good as any). It does not replace the reader
where bytes arrive over time (a live port, a pty): there the reader decides as they come, and
``capture validate --serial`` keeps the reader as ``--engine reader``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from conformance.codec.crc import crc32_bytes
from conformance.codec.layout import CRC_SPAN, FIELDS, FRAME_LENGTH, HEADER, STRUCT
from conformance.codec.reader import Discarded, Event, FrameEvent

REASONS = ("noise", "crc", "truncated")  # run reason codes: the index in this tuple
_N = FRAME_LENGTH
_CRC_START, _CRC_END = CRC_SPAN
_CRC_FIELD = FIELDS[-1]
assert _CRC_START == 0 and _CRC_FIELD.offset == _CRC_END and _CRC_END + 4 == _N, \
    "the batch CRC expects frame.toml's CRC word right after the bytes it covers"
BLOCK = 1 << 20  # bytes per vectorised step: keeps the temporaries in the CPU's cache

# The frame as a numpy record (frame.toml's fields, little endian, packed).
_NP_TYPES = {"u8x2": ("u1", (2,)), "u8": "u1", "i16": "<i2", "i32": "<i4", "u32": "<u4"}
FRAME_DTYPE = np.dtype({"names": [f.name for f in FIELDS],
                        "formats": [_NP_TYPES[f.type] for f in FIELDS],
                        "offsets": [f.offset for f in FIELDS], "itemsize": _N})
assert FRAME_DTYPE.itemsize == STRUCT.size


class AffineCrc:
    """A CRC-like function of ``length`` bytes evaluated over many inputs at once by tables.

    ``fn`` must be affine over GF(2) (every CRC is: ``fn(a ^ b) == fn(a) ^ fn(b) ^ fn(0)``); the
    tables hold ``fn`` of each 16-bit word value alone, so ``fn(x)`` is ``fn(0)`` XOR one entry per
    word. Construction checks the law on a few inputs and raises ``ValueError`` if ``fn`` breaks it.
    """

    def __init__(self, fn: Callable[[bytes], int], length: int) -> None:
        if length % 2:
            raise ValueError("AffineCrc takes whole 16-bit words")
        self.length = length
        zero = bytes(length)
        self.const = np.uint32(fn(zero))
        per_byte = np.empty((length, 256), np.uint32)
        for i in range(length):
            for v in range(256):
                x = bytearray(length)
                x[i] = v
                per_byte[i, v] = fn(bytes(x)) ^ int(self.const)
        # word k's table, indexed by its little-endian value lo | hi << 8
        self.tables = [(per_byte[2 * k][None, :] ^ per_byte[2 * k + 1][:, None]).ravel()
                       for k in range(length // 2)]
        rng = np.random.default_rng(0)
        for _ in range(8):
            x = rng.integers(0, 256, length, np.uint8)
            if int(self(x[None, :])[0]) != fn(x.tobytes()):
                raise ValueError("the function is not affine over GF(2): no table evaluates it")

    def __call__(self, rows: np.ndarray, skip: Sequence[int] = (), const: int | None = None) -> np.ndarray:
        """``fn`` of each row of ``rows`` (uint8, shape (m, >= length), C-contiguous rows). Words
        in ``skip`` are left out and ``const`` used instead of ``fn(0)`` (for words every row has)."""
        if not (rows.flags.c_contiguous and rows.shape[1] % 2 == 0):
            rows = np.ascontiguousarray(rows[:, :self.length])
        words = rows.view("<u2")
        out = np.full(len(rows), self.const if const is None else const, np.uint32)
        use = [k for k in range(len(self.tables)) if k not in skip]
        if not use:
            return out
        # one word per row of a contiguous copy: a gather from contiguous indices is twice as fast
        if use == list(range(use[0], use[-1] + 1)):
            by_word = np.ascontiguousarray(words[:, use[0]:use[-1] + 1].T)
        else:
            by_word = np.ascontiguousarray(words[:, use].T)
        for i, k in enumerate(use):
            out ^= self.tables[k].take(by_word[i])
        return out


@lru_cache(maxsize=1)
def frame_crc_tables() -> tuple[AffineCrc, np.uint32]:
    crc = AffineCrc(crc32_bytes, _CRC_END)
    # the header word is FE EE in every candidate: fold it into the constant
    header_word = int.from_bytes(HEADER, "little")
    return crc, np.uint32(int(crc.const) ^ int(crc.tables[0][header_word]))


@dataclass(frozen=True)
class BatchResult:
    """What the reader finds in a buffer of ``length`` bytes, as arrays in stream order."""

    length: int
    frame_offsets: np.ndarray  # int64: the first byte of every intact frame
    run_offsets: np.ndarray  # int64: the first byte of every discarded run
    run_lengths: np.ndarray  # int64
    run_reasons: np.ndarray  # uint8: index into REASONS
    crc_candidates: np.ndarray  # int64: every header whose candidate failed its CRC (inside the crc runs)

    @property
    def frames(self) -> int:
        return len(self.frame_offsets)

    def reason_bytes(self) -> dict[str, int]:
        return {r: int(self.run_lengths[self.run_reasons == i].sum()) for i, r in enumerate(REASONS)}


def _headers(a: np.ndarray) -> np.ndarray:
    """Positions of every FE EE, ascending (int64), a block at a time: the bytes read as 16-bit
    words at even and at odd offsets, each compared with the header word once."""
    n = len(a)
    out = []
    word = int.from_bytes(HEADER, "little")
    for s in range(0, max(n - 1, 0), BLOCK):
        e = min(s + BLOCK, n - 1)  # headers starting in [s, e)
        even = a[s:e + 1 - (e + 1 - s) % 2].view("<u2")  # s is even (BLOCK is)
        odd = a[s + 1:e + 1 - (e - s) % 2].view("<u2") if e > s else a[:0].view("<u2")
        hits = np.concatenate((np.flatnonzero(even == word) * 2, np.flatnonzero(odd == word) * 2 + 1))
        if len(hits):
            hits.sort(kind="stable")  # two ascending runs: a merge
            out.append(hits + s)
    return np.concatenate(out) if out else np.zeros(0, np.int64)


def _scan(a: np.ndarray, heads: np.ndarray, kt: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For the candidates ``heads[:kt]`` (each with 20 bytes in ``a``), a block at a time: which
    pass the CRC (``ok``), and the "odd" ones, every candidate but an intact frame with the next
    header right after it, with their distance to the next header (the end of ``a`` if none)."""
    crc, const = frame_crc_tables()
    n = len(a)
    ok = np.empty(kt, bool)
    window = np.lib.stride_tricks.sliding_window_view(a, _N) if n >= _N else None
    odd, dist = [], []
    step = BLOCK // _N
    for s in range(0, kt, step):
        e = min(s + step, kt)
        starts = heads[s:e]
        rows = window[starts]  # type: ignore[index]  # a copy, (m, 20)
        ok_b = ok[s:e]
        np.equal(crc(rows, skip=(0,), const=const), rows.view("<u4")[:, _CRC_END // 4], out=ok_b)
        nxt = heads[s + 1:e + 1] if e < len(heads) else np.append(heads[s + 1:e], n)
        d_b = nxt - starts
        o = np.flatnonzero(~ok_b | (d_b != _N))
        odd.append(o + s)
        dist.append(d_b[o])
    if not odd:
        return ok, np.zeros(0, np.int64), np.zeros(0, np.int64)
    return ok, np.concatenate(odd), np.concatenate(dist)


def validate_buffer(data: bytes | bytearray | memoryview | np.ndarray) -> BatchResult:
    """The reader's frames and discarded runs for ``data`` fed whole and closed (module docstring)."""
    a = np.frombuffer(data, np.uint8) if not isinstance(data, np.ndarray) else data.astype(np.uint8, copy=False)
    n = len(a)
    heads = _headers(a)
    kt = int(np.searchsorted(heads, n - _N, side="right"))  # heads[:kt] have a whole candidate
    full = heads[:kt]
    ok, odd, d_odd = _scan(a, heads, kt)
    ok_odd = ok[odd]
    jumps = odd[ok_odd & (d_odd < _N)]  # intact frames with a header inside: the walk skips it
    skip_lo: list[int] = []
    skip_hi: list[int] = []
    end_node = kt  # the header the walk reaches after the last whole candidate
    if len(jumps):
        targets = np.searchsorted(heads, full[jumps] + _N)
        cur = 0
        for j, t in zip(jumps.tolist(), targets.tolist()):
            if j < cur:  # inside a stretch an earlier jump skipped: never reached
                continue
            skip_lo.append(j + 1)
            skip_hi.append(t)
            cur = t
        end_node = max(end_node, cur)
    lo, hi = np.array(skip_lo, np.int64), np.array(skip_hi, np.int64)

    def reached(nodes: np.ndarray) -> np.ndarray:
        if not len(lo):
            return np.ones(len(nodes), bool)
        i = np.searchsorted(lo, nodes, side="right") - 1
        return ~((i >= 0) & (nodes < hi[np.maximum(i, 0)]))

    trunc = int(heads[end_node]) if end_node < len(heads) else None
    r = reached(odd)
    odd, d_odd, ok_odd = odd[r], d_odd[r], ok_odd[r]
    bad = odd[~ok_odd]
    bad_start = full[bad]
    bad_end = bad_start + np.minimum(d_odd[~ok_odd], _N)  # the next header, if inside the candidate
    # noise gaps: after a visited frame or crc run, up to the next header when it is further on
    g = d_odd > _N
    gap_nodes = odd[g]
    gap_lo, gap_hi = full[gap_nodes] + _N, full[gap_nodes] + d_odd[g]
    if len(jumps):  # after a jump the walk goes on at the header it found
        j = np.array([x - 1 for x in skip_lo], np.int64)
        after = np.array([int(heads[t]) if t < len(heads) else n for t in skip_hi], np.int64)
        g = after > full[j] + _N
        gap_lo = np.concatenate((gap_lo, full[j][g] + _N))
        gap_hi = np.concatenate((gap_hi, after[g]))
    first = int(heads[0]) if len(heads) else n
    if first > 0:
        gap_lo, gap_hi = np.append(gap_lo, 0), np.append(gap_hi, first)
    tr = (np.array([trunc], np.int64), np.array([n], np.int64)) if trunc is not None else (np.zeros(0, np.int64),) * 2
    if len(lo):
        visited = np.ones(kt, bool)
        for x, y in zip(skip_lo, skip_hi):
            visited[x:min(y, kt)] = False
        frame_offsets = full[visited & ok]
    else:
        frame_offsets = full if len(bad) == 0 else full[ok]
    piece_start = np.concatenate((bad_start, gap_lo, tr[0]))
    piece_end = np.concatenate((bad_end, gap_hi, tr[1]))
    piece_reason = np.concatenate((np.full(len(bad_start), 1, np.uint8), np.zeros(len(gap_lo), np.uint8),
                                   np.full(len(tr[0]), 2, np.uint8)))
    order = np.argsort(piece_start, kind="stable")
    ps, pe, pr = piece_start[order], piece_end[order], piece_reason[order]
    if len(ps):
        new = np.ones(len(ps), bool)
        new[1:] = (pr[1:] != pr[:-1]) | (ps[1:] != pe[:-1])
        firsts = np.flatnonzero(new)
        lasts = np.append(firsts[1:] - 1, len(ps) - 1)
        run_offsets, run_lengths, run_reasons = ps[firsts], pe[lasts] - ps[firsts], pr[firsts]
    else:
        run_offsets = run_lengths = np.zeros(0, np.int64)
        run_reasons = np.zeros(0, np.uint8)
    return BatchResult(n, frame_offsets, run_offsets, run_lengths, run_reasons, bad_start)


def frame_records(data: bytes | bytearray | memoryview | np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """The frames at ``offsets`` as a FRAME_DTYPE record array (a copy)."""
    a = np.frombuffer(data, np.uint8) if not isinstance(data, np.ndarray) else data
    if not len(offsets):
        return np.zeros(0, FRAME_DTYPE)
    window = np.lib.stride_tricks.sliding_window_view(a, _N)
    return np.ascontiguousarray(window[offsets]).view(FRAME_DTYPE).reshape(-1)


def events(data: bytes | bytearray | memoryview, result: BatchResult) -> list[Event]:
    """``result`` as the reader's events (FrameEvent / Discarded), in stream order."""
    raw = bytes(data)
    out: list[tuple[int, Event]] = []
    for off in result.frame_offsets.tolist():
        chunk = raw[off:off + _N]
        out.append((off, FrameEvent(off, chunk)))
    for off, length, reason in zip(result.run_offsets.tolist(), result.run_lengths.tolist(),
                                   result.run_reasons.tolist()):
        out.append((off, Discarded(off, raw[off:off + length], REASONS[reason])))
    out.sort(key=lambda p: p[0])
    return [e for _, e in out]
