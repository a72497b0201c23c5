"""Codec throughput, each figure beside a plain struct + zlib.crc32 baseline from the same run.

    .venv/bin/python bench/codec.py [--seconds 1.0]

Prints frames/s for encode, decode and the stream reader (frame search and CRC check; then again
with the consumer reading every event's ``frame``, which the reader decodes when read), and CRC
throughput in MB/s. The
baseline does the same struct work with zlib's CRC-32 (a C routine), so the ratio shows what the
reference codec's declarations, validation and Unitree word order cost. A second table times the
stream reader against its version before issue 11's fast path (tests/_reader_before.py, kept as
the tests' oracle) in the same run, at 256-byte and 4 KiB chunks, with and without noise: the
fastest single pass over the 1 000-frame stream in the time given (on a shared machine that is
the pass nothing interrupted; the first table's figures are means over the whole time).
"""

from __future__ import annotations

import argparse
import struct
import time
import zlib
from collections.abc import Callable

from conformance.codec import FrameEvent, FrameReader, MotorCmdFrame, RisMode, decode_frame, encode_frame
from conformance.codec.crc import crc32_bytes

FMT = struct.Struct("<2sBBhhihhI")


def rate(fn: Callable[[], int], seconds: float) -> float:
    """Items per second: calls fn (which returns how many items it did) until the time is up."""
    done, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        done += fn()
    return done / elapsed


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=1.0)
    s = ap.parse_args().seconds
    frames = [MotorCmdFrame(RisMode(i % 7, 1, i & 1), i, -i, i * 977, i % 300, 3) for i in range(1000)]
    blobs = [f.encode() for f in frames]
    stream = b"".join(b + (b"\x00\xfe" if i % 10 == 0 else b"") for i, b in enumerate(blobs))
    base_blobs = [b[:16] + zlib.crc32(b[:16]).to_bytes(4, "little") for b in blobs]
    base_stream = b"".join(b + (b"\x00\xfe" if i % 10 == 0 else b"") for i, b in enumerate(base_blobs))
    buf64 = bytes(range(64)) * 16  # 1 KiB

    def enc() -> int:
        for f in frames:
            encode_frame(f)
        return len(frames)

    def enc_base() -> int:
        for f in frames:
            body = FMT.pack(b"\xfe\xee", f.mode.byte, 0, f.tor_des, f.spd_des, f.pos_des, f.k_pos, f.k_spd, 0)
            body[:16] + zlib.crc32(body[:16]).to_bytes(4, "little")
        return len(frames)

    def dec() -> int:
        for b in blobs:
            decode_frame(b)
        return len(blobs)

    def dec_base() -> int:
        for b in base_blobs:
            t = FMT.unpack(b)
            _ = t[-1] == zlib.crc32(b[:16])
        return len(blobs)

    def reader() -> int:
        r = FrameReader()
        for k in range(0, len(stream), 256):
            r.feed(stream[k:k + 256])
        r.close()
        return r.frames

    def reader_frames() -> int:  # a consumer that reads every frame's values (decoded on read)
        r, n = FrameReader(), 0
        for k in range(0, len(stream), 256):
            for e in r.feed(stream[k:k + 256]):
                if type(e) is FrameEvent:
                    n += e.frame is not None
        r.close()
        return n

    def reader_base() -> int:
        n, i, data = 0, 0, base_stream
        while (i := data.find(b"\xfe\xee", i)) >= 0 and i + 20 <= len(data):
            t = FMT.unpack_from(data, i)
            if t[-1] == zlib.crc32(data[i:i + 16]):
                n += 1
                i += 20
            else:
                i += 1
        return n

    def crc() -> int:
        crc32_bytes(buf64)
        return len(buf64)

    def crc_base() -> int:
        zlib.crc32(buf64)
        return len(buf64)

    rows = [("encode (frames/s)", enc, enc_base), ("decode (frames/s)", dec, dec_base),
            ("stream reader (frames/s)", reader, reader_base),
            ("  ... reading every .frame", reader_frames, reader_base), ("CRC over 1 KiB (MB/s)", crc, crc_base)]
    print(f"{'operation':28} {'reference':>14} {'struct+zlib':>14} {'ratio':>7}")
    for name, fn, base in rows:
        a, b = rate(fn, s), rate(base, s)
        if "MB/s" in name:
            a, b = a / 1e6, b / 1e6
        print(f"{name:28} {a:14,.0f} {b:14,.0f} {a / b:7.2f}")

    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from tests._reader_before import FrameReader as ReaderBefore

    clean = b"".join(blobs)

    def best_pass(cls: type, data: bytes, size: int, seconds: float) -> float:
        """Frames/s of the fastest single pass over ``data`` within ``seconds``: on a shared
        machine the fastest pass is the one nothing else interrupted."""
        best, start = 0.0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            t = time.perf_counter()
            r = cls()
            for k in range(0, len(data), size):
                r.feed(data[k:k + size])
            r.close()
            best = max(best, r.frames / (time.perf_counter() - t))
        return best

    print(f"\n{'stream reader (frames/s, fastest pass)':38} {'now':>12} {'before':>12} {'ratio':>7}")
    for label, data in (("noise every 10th frame", stream), ("no noise", clean)):
        for size in (256, 4096):
            a, b = best_pass(FrameReader, data, size, s), best_pass(ReaderBefore, data, size, s)
            print(f"{label + f', {size}-byte chunks':38} {a:12,.0f} {b:12,.0f} {a / b:7.2f}")


if __name__ == "__main__":
    main()
