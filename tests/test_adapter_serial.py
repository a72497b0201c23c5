"""The serial adapter over REAL pseudo-terminals, with a peer process using pyserial."""

from __future__ import annotations

import json
import shlex
import sys
import time
from pathlib import Path

import pytest
import serial as pyserial

from conformance.adapters.pty import PtyPair, probe_pty_baud, read_speed
from conformance.adapters.serial import SerialIut
from conformance.adapters.spec import IutSpecError, open_iut
from conformance.codec.frame import MotorCmdFrame
from conformance.codec.mode import RisMode
from conformance.iut import IutCrashed, IutTimeout, IutUnreachable

PEER = Path(__file__).parent / "shims" / "serial_peer.py"


def frame(i: int) -> bytes:
    return MotorCmdFrame(RisMode(i % 7, 1, i & 1), 10 * i, -i, 5215 * i, 1280, 128).encode()


def launch(tmp_path: Path, chunks: list[tuple[bytes, float]], then: str = "exit") -> str:
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps({"chunks": [[c.hex(), d] for c, d in chunks], "then": then}))
    return f"{shlex.quote(sys.executable)} {shlex.quote(str(PEER))} {{tty}} {{baud}} {shlex.quote(str(plan))}"


def odd_chunks(stream: bytes, sizes: tuple[int, ...] = (1, 7, 13, 3, 29, 2)) -> list[tuple[bytes, float]]:
    out, pos, k = [], 0, 0
    while pos < len(stream):
        n = sizes[k % len(sizes)]
        out.append((stream[pos: pos + n], 0.01))
        pos, k = pos + n, k + 1
    return out


def test_frames_in_odd_chunks_with_noise_arrive_as_frames_and_discarded_runs(tmp_path: Path) -> None:
    frames = [frame(i) for i in range(6)]
    noise = [b"", b"\x00\x01", b"\xfe", b"garbage!", b"\xee\xfe\x00", b""]
    stream = b"".join(n + f for n, f in zip(noise, frames, strict=True)) + b"tail"
    with open_iut("serial:pty", launch=launch(tmp_path, odd_chunks(stream)), timeout=5.0) as iut:
        assert isinstance(iut, SerialIut)
        got = iut.read(frames=6, timeout=5.0)
        rest = iut.read(idle=0.2, timeout=2.0)
        assert [f.raw for f in got.frames] == frames
        runs = got.discarded + rest.discarded
        assert [(d.data, d.reason) for d in runs] == [(n, "noise") for n in noise if n] + [(b"tail", "noise")]
        # Every byte is accounted for exactly once, at its stream offset.
        pieces = sorted([(f.offset, f.raw) for f in got.frames] + [(d.offset, d.data) for d in runs])
        assert b"".join(p for _, p in pieces) == stream
        assert iut.stats["split_frames"] >= 3 and iut.stats["chunks"] > 6


def test_corrupt_frame_is_a_crc_run_and_the_next_frame_survives(tmp_path: Path) -> None:
    bad = bytearray(frame(1))
    bad[9] ^= 0x40
    stream = frame(0) + bytes(bad) + frame(2)
    with open_iut("serial:pty", launch=launch(tmp_path, [(stream, 0)])) as iut:
        got = iut.read(frames=2, timeout=5.0)
        assert [f.raw for f in got.frames] == [frame(0), frame(2)]
        assert [(d.data, d.reason) for d in got.discarded] == [(bytes(bad), "crc")]


def test_partial_frame_from_a_peer_that_stops_is_reported_in_bounded_time(tmp_path: Path) -> None:
    stream = frame(0) + frame(1)[:11]
    with open_iut("serial:pty", launch=launch(tmp_path, [(stream, 0)], then="hold"), frame_timeout=0.05) as iut:
        t = time.monotonic()
        with pytest.raises(IutTimeout, match="1 of 2 frames") as exc:
            iut.expect_frames(2, timeout=0.5)
        assert time.monotonic() - t < 3.0
        partial = exc.value.partial
        assert [f.raw for f in partial.frames] == [frame(0)]
        assert [(d.data, d.reason) for d in partial.discarded] == [(frame(1)[:11], "truncated")]
        assert partial.discarded[0].offset == 20
        # A silent peer: the wait is bounded by the timeout and says so.
        t = time.monotonic()
        quiet = iut.read(frames=1, timeout=0.2)
        assert quiet.timed_out and not quiet.frames and 0.15 < time.monotonic() - t < 1.0


def test_a_peer_that_exits_is_a_crash_not_a_timeout(tmp_path: Path) -> None:
    with open_iut("serial:pty", launch=launch(tmp_path, [(frame(0), 0)], then="crash")) as iut:
        time.sleep(0.3)  # let it write and exit
        with pytest.raises(IutCrashed, match="exited with status 5"):
            iut.expect_frames(2, timeout=0.5)


def test_echo_peer_round_trip_through_the_call_interface(tmp_path: Path) -> None:
    frames = b"".join(frame(i) for i in range(7))
    with open_iut("serial:pty", launch=launch(tmp_path, [], then="echo"), timeout=5.0) as iut:
        assert "serial.exchange" in iut.hello().ops
        got = iut.call("serial.exchange", {"data": "0102" + frames.hex(), "frames": 7, "timeout": 5.0})
        assert got["frames"] == [frame(i).hex() for i in range(7)]
        assert got["discarded"] == [{"offset": 0, "data": "0102", "reason": "noise"}]


def test_pty_peer_path_without_launch_works_with_pyserial_directly() -> None:
    with open_iut("serial:pty", baud=115200) as iut:
        assert iut.peer_path and iut.peer_path.startswith("/dev/")
        with pyserial.Serial(iut.peer_path, 115200, timeout=1) as peer:
            peer.write(frame(3))
            peer.flush()
            assert [f.raw for f in iut.read(frames=1, timeout=2.0).frames] == [frame(3)]
            iut.send_frames([frame(4)])
            assert peer.read(20) == frame(4)


def test_a_peer_that_never_opens_its_end_is_unreachable(tmp_path: Path) -> None:
    with pytest.raises(IutUnreachable, match="exited with status 0 without opening"):
        open_iut("serial:pty", launch=f"{shlex.quote(sys.executable)} -c pass")
    t = time.monotonic()
    with pytest.raises(IutUnreachable, match="did not open"):
        open_iut("serial:pty", launch=f"{shlex.quote(sys.executable)} -c 'import time; time.sleep(5)'",
                 ready_timeout=0.3)
    assert time.monotonic() - t < 2.0


def test_real_device_needs_allow_hardware() -> None:
    with pytest.raises(IutSpecError, match="allow_hardware"):
        open_iut("serial:/dev/ttyUSB0")
    with pytest.raises(IutUnreachable, match="cannot open"):
        open_iut("serial:/dev/does-not-exist-dex3", allow_hardware=True)
    with pytest.raises(IutSpecError):
        open_iut("serial:pty", rs485=True)
    with pytest.raises(IutSpecError):
        open_iut("serial:pty", baud="fast")
    with pytest.raises(IutSpecError, match="placeholder"):
        open_iut("serial:pty", launch="peer {nope}")


def test_rs485_on_a_device_without_it_is_unreachable_with_the_reason() -> None:
    # A pty opened by path is "a device" to the adapter; it has no RS485 ioctl.
    pair = PtyPair()
    try:
        with pytest.raises(IutUnreachable, match="RS485"):
            open_iut(f"serial:{pair.peer_path}", allow_hardware=True, rs485=True)
    finally:
        pair.close()


def test_pty_accepts_4_mbaud_and_reports_the_highest_rate() -> None:
    probe = probe_pty_baud((115200, 4000000, 12000000))
    assert 4000000 in probe["accepted"] and probe["highest_standard"] == 4000000
    pair = PtyPair(4000000)
    try:
        assert read_speed(pair.slave.fileno()) == 4000000
    finally:
        pair.close()
