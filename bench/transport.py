"""Transport throughput: the shim (Python and C, pipelined and lock-step) and frames over a pty.

    .venv/bin/python bench/transport.py [--requests 20000] [--frames 20000] [--skip-c]

Prints, per adapter, requests per second and round-trip latency percentiles (p50, p99) for
lock-step calls; requests per second for pipelined batches; and for ``serial:pty`` the baud rates
a pty accepts and frames per second one way (peer -> harness, framed by FrameReader) and round
trip (harness -> echoing peer -> harness) at the highest standard rate (4 Mbaud, the Unitree bus
rate) and at the highest rate the pty accepts. A pty ignores the baud rate; the 8N1 wire limit at
4 Mbaud (20 000 frames/s) is printed for comparison. The DDS figures (HandCmd_ round trips and
two hands at 1 kHz, Python and C peers) come from ``bench/dds_transport.py``.

``bench/transport.py --pty-peer TTY BAUD MODE N`` is the peer process this script starts itself.
"""

from __future__ import annotations

import argparse
import shlex
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
C_SHIM = ROOT / "fixtures" / "c" / "build" / "dex3_shim"
WIRE_BITS_PER_BYTE = 10  # 8N1: start + 8 data + stop


def _frames(n: int) -> list[bytes]:
    from conformance.codec.frame import MotorCmdFrame
    from conformance.codec.mode import RisMode

    return [MotorCmdFrame(RisMode(i % 7, 1, 0), i % 1000, -(i % 500), 5215 * (i % 100), 1280, 128).encode()
            for i in range(n)]


def pty_peer(tty: str, baud: int, mode: str, n: int) -> int:
    """The peer: 'burst' writes n frames and waits; 'echo' writes back every byte it reads."""
    import serial

    data = b"".join(_frames(n))  # made before opening: the harness's clock starts at our open()
    port = serial.Serial(tty, baud, timeout=0.2)
    if mode == "burst":
        port.write(data)
        port.flush()
        time.sleep(30)
    else:
        end = time.monotonic() + 60
        while time.monotonic() < end:
            data = port.read(max(1, port.in_waiting))
            if data:
                port.write(data)
    return 0


# ------------------------------------------------------------------------------ shim


def shim_figures(label: str, spec: str, n: int) -> None:
    from conformance.adapters.spec import open_iut

    frames = _frames(64)
    batch = [("frame.decode", {"frame": frames[i % 64].hex()}) if i % 2 else ("mode.unpack", {"mode": i % 256})
             for i in range(n)]
    with open_iut(spec) as iut:
        iut.call_many(batch[:500])  # warm up (imports, page cache)
        t = time.perf_counter()
        replies = iut.call_many(batch)
        dt = time.perf_counter() - t
        assert all(r.ok for r in replies), "a benchmark request failed"
        pipelined = n / dt
        lat = []
        m = max(200, n // 10)
        t = time.perf_counter()
        for op, args in batch[:m]:
            t0 = time.perf_counter_ns()
            iut.call(op, args)
            lat.append(time.perf_counter_ns() - t0)
        lockstep = m / (time.perf_counter() - t)
    q = statistics.quantiles(lat, n=100)
    print(f"  {label:<38} pipelined {pipelined:>9,.0f} req/s   lock-step {lockstep:>8,.0f} req/s   "
          f"p50 {q[49] / 1000:>6.1f} us  p99 {q[98] / 1000:>7.1f} us")


# ------------------------------------------------------------------------------ pty


def pty_figures(baud: int, n: int) -> None:
    from conformance.adapters.spec import open_iut

    me = f"{shlex.quote(sys.executable)} {shlex.quote(str(Path(__file__).resolve()))} --pty-peer {{tty}} {{baud}}"
    with open_iut("serial:pty", baud=baud, launch=f"{me} burst {n}", timeout=30.0) as iut:
        t = time.perf_counter()
        got = iut.expect_frames(n, timeout=30.0)
        dt = time.perf_counter() - t
        one_way = len(got.frames) / dt
        chunks = got.chunks
    frames = _frames(n)
    with open_iut("serial:pty", baud=baud, launch=f"{me} echo 0", timeout=30.0) as iut:
        window = 64  # frames in flight: a pty's buffer is a few KiB
        t = time.perf_counter()
        sent = received = 0
        while received < n:
            k = min(window - (sent - received), n - sent)
            if k > 0:
                iut.write(b"".join(frames[sent: sent + k]))
                sent += k
            received += len(iut.read(frames=1, timeout=5.0).frames)
        dt = time.perf_counter() - t
        round_trip = n / dt
        split = iut.stats["split_frames"]
    print(f"  serial:pty at {baud:>13,} baud   one way {one_way:>9,.0f} frames/s ({chunks} reads)   "
          f"round trip {round_trip:>8,.0f} frames/s ({split} frames split across reads)")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--pty-peer"]:
        return pty_peer(argv[1], int(argv[2]), argv[3], int(argv[4]))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=20000)
    parser.add_argument("--frames", type=int, default=20000)
    parser.add_argument("--skip-c", action="store_true", help="do not run the C shim")
    args = parser.parse_args(argv)

    py = shlex.quote(sys.executable)
    print("Shim protocol (mode.unpack / frame.decode alternating)")
    shim_figures("python: ReferenceHandler (in-process)", "python:conformance.shim.reference:ReferenceHandler",
                 args.requests)
    shim_figures("process: Python shim", f"process:{py} -m conformance.shim_server", args.requests)
    if args.skip_c:
        print(f"  {'process: C shim':<38} skipped (--skip-c)")
    elif C_SHIM.exists():
        shim_figures("process: C shim", f"process:{shlex.quote(str(C_SHIM))}", args.requests)
    else:
        print(f"  {'process: C shim':<38} not built ({C_SHIM}; run make -C fixtures/c)")

    from conformance.adapters.pty import probe_pty_baud

    probe = probe_pty_baud()
    print(f"\nSerial over a pty (20-byte frames; 8N1 wire limit at 4 Mbaud: {4_000_000 // (20 * WIRE_BITS_PER_BYTE):,} "
          f"frames/s)")
    print(f"  baud rates the pty accepts (set by pyserial, read back by TCGETS2): {len(probe['accepted'])} of "
          f"{len(probe['accepted']) + len(probe['rejected'])} tried; highest standard {probe['highest_standard']:,}, "
          f"highest {probe['highest']:,}")
    for baud in dict.fromkeys((probe["highest_standard"], probe["highest"])):
        pty_figures(baud, args.frames)

    print("\nDDS (Cyclone, loopback)")
    # bench/dds_transport.py: HandCmd_ round trips and two hands at 1 kHz
    from dds_transport import figures

    figures(skip_c=args.skip_c)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
