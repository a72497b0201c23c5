"""Offline serial dumps: the batch validator (conformance.codec.batch) beside the stream reader,
both over the same generated dump in the same run.

    .venv/bin/python bench/serial_dump.py [--frames 2000000] [--repeat 3]

The dump: frames for motors 0..6 in turn with random field values (CRC sealed by the batch CRC
tables), a run of noise every 1 000 frames and one frame in 5 000 with a flipped bit. Prints
frames/s (best of --repeat runs) for the batch validator, for the stream reader fed 64 KiB
chunks (the baseline), and for ``capture validate --serial``'s whole analysis
(conformance.capture.serial_dump) when it is there.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from conformance.codec import FrameReader
from conformance.codec.batch import frame_crc_tables, validate_buffer


def make_dump(frames: int, seed: int = 0) -> bytes:
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, 256, (frames, 20), np.uint8)
    rows[:, 0], rows[:, 1] = 0xFE, 0xEE
    rows[:, 2] = 0x10 | (np.arange(frames) % 7)
    rows[:, 3] = 0
    crc, _ = frame_crc_tables()
    rows[:, 16:20] = crc(rows).astype("<u4").view(np.uint8).reshape(-1, 4)
    rows[::5000, 9] ^= 0x01  # broken CRCs
    out = bytearray()
    for k in range(0, frames, 1000):
        out += rows[k:k + 1000].tobytes() + b"\x00\x11\xfe"
    return bytes(out)


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=2_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    dump = make_dump(args.frames)
    result = validate_buffer(dump)

    def reader() -> int:
        r = FrameReader()
        for k in range(0, len(dump), 65536):
            r.feed(dump[k:k + 65536])
        r.close()
        return r.frames

    n = result.frames
    rows = [("batch validator (numpy)", best(lambda: validate_buffer(dump), args.repeat)),
            ("stream reader, 64 KiB chunks (baseline)", best(reader, max(1, args.repeat - 1)))]
    try:
        from conformance.capture.serial_dump import analyse_dump
        rows.append(("capture validate --serial analysis", best(lambda: analyse_dump(dump), args.repeat)))
    except ImportError:
        pass
    print(f"dump: {len(dump):,} bytes, {n:,} intact frames, {len(result.run_offsets)} discarded runs")
    print(f"{'what':42} {'frames/s':>14} {'seconds':>9}")
    for name, secs in rows:
        print(f"{name:42} {n / secs:14,.0f} {secs:9.3f}")
    print(f"batch / reader: {rows[1][1] / rows[0][1]:.1f}x")


if __name__ == "__main__":
    main()
