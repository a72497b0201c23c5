"""Offline serial dumps: the batch validator (conformance.codec.batch) beside the stream reader,
both over the same generated dump in the same run.

    .venv/bin/python bench/serial_dump.py [--frames 2000000] [--repeat 3] [--pcapng-frames 100000]

The dump: frames for motors 0..6 in turn with random field values (CRC sealed by the batch CRC
tables), a run of noise every 1 000 frames and one frame in 5 000 with a flipped bit. Prints
frames/s (best of --repeat runs) for the batch validator, for the stream reader fed 64 KiB
chunks (the baseline), and for ``capture validate --serial``'s whole analysis
(conformance.capture.serial_dump). Then, on a smaller dump (--pcapng-frames), the pcapng path:
``capture export-pcapng`` (one packet per frame) and ``capture validate --serial`` of that file
(dpkt reads it packet by packet), beside validating the same frames as a raw file, same run.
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
    ap.add_argument("--pcapng-frames", type=int, default=100_000, help="0: skip the pcapng rows")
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
    if args.pcapng_frames:
        pcapng_rows(args.pcapng_frames)


def pcapng_rows(frames: int) -> None:
    import tempfile
    from pathlib import Path

    from conformance.capture.pcapng_export import export_pcapng
    from conformance.capture.serial_dump import validate_serial_file

    with tempfile.TemporaryDirectory() as tmp:
        raw, ng = Path(tmp) / "dump.bin", Path(tmp) / "dump.pcapng"
        raw.write_bytes(make_dump(frames))
        t = time.perf_counter()
        packets = export_pcapng(raw, ng)
        t_export = time.perf_counter() - t
        t = time.perf_counter()
        validate_serial_file(ng)
        t_ng = time.perf_counter() - t
        t = time.perf_counter()
        rep = validate_serial_file(raw)
        t_raw = time.perf_counter() - t
    n = rep.counts["frames"]
    print(f"\n{frames:,}-frame dump, one packet per reader event ({packets:,} packets):")
    print(f"{'what':42} {'per s':>14} {'seconds':>9}")
    print(f"{'capture export-pcapng (packets/s)':42} {packets / t_export:14,.0f} {t_export:9.3f}")
    print(f"{'validate --serial, the pcapng (frames/s)':42} {n / t_ng:14,.0f} {t_ng:9.3f}")
    print(f"{'validate --serial, raw (frames/s, baseline)':42} {n / t_raw:14,.0f} {t_raw:9.3f}")


if __name__ == "__main__":
    main()
