"""The independent C codec and its shim (fixtures/c): build, unit tests, and the shim protocol.

Expected values are literals worked out from the seed and docs/iut-protocol.md (CRC check
values, frames whose CRC was computed bit by bit, scaling arithmetic written in the comments),
not taken from the Python reference: the C codec exists to cross-check that reference, so these
tests must not lean on it. The one oracle used besides literals is crcmod's CRC-32/MPEG-2, which
equals Unitree's word CRC once each 4-byte word is byte-reversed.
"""

from __future__ import annotations

import json
import os
import random
import re
import select
import struct
import subprocess
import threading
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.cpeer

ROOT = Path(__file__).resolve().parents[1]
CDIR = ROOT / "fixtures" / "c"
SHIM = CDIR / "build" / "dex3_shim"

ALL_OPS = {
    "hello", "shutdown", "mode.pack", "mode.unpack", "crc32", "frame.encode", "frame.decode",
    "scale.to_raw", "scale.from_raw", "hand_cmd.encode", "hand_cmd.decode",
    "hand_state.encode", "hand_state.decode", "bridge.cmd_to_frames",
}

# Frames worked out by hand (CRC by a bit-at-a-time routine over the 4 little-endian words).
FRAME_M0 = "feee1000000000005f140000ff7fff7f1a318e9e"  # mode 0x10, q 1 rad, gains at +max
FRAME_NEG = "feee930000ff2800a1ebffff0005ffff007b943c"  # 0x93, -256, 40, -5215, 1280, -1
FRAME_STOP0 = "feee9000000000000000000000000000ee08c88f"  # stop frame of motor 0
FRAME_RES5 = "feee10050100020003000000040005007cec4bc2"  # res = 5, raw fields 1..5


# --------------------------------------------------------------------------- build


def _run(cmd: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def built() -> Path:
    proc = _run(["make", "-C", str(CDIR)], timeout=300)
    if proc.returncode != 0 or not SHIM.exists():
        pytest.fail(
            f"building fixtures/c failed (make -C fixtures/c, exit {proc.returncode}); "
            f"is libcjson-dev installed?\n--- stdout\n{proc.stdout[-3000:]}\n"
            f"--- stderr\n{proc.stderr[-3000:]}"
        )
    return SHIM


# --------------------------------------------------------------------------- driver


class Shim:
    """A dex3_shim child. Every read is bounded by a deadline."""

    def __init__(self, path: Path) -> None:
        self.proc = subprocess.Popen(
            [str(path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        self._buf = b""
        self._next_id = 1

    def send_raw(self, data: bytes) -> None:
        """Write in a thread so a large pipelined batch cannot deadlock against our reads."""
        assert self.proc.stdin is not None
        stdin = self.proc.stdin

        def write() -> None:
            try:
                stdin.write(data)
                stdin.flush()
            except BrokenPipeError:
                pass

        t = threading.Thread(target=write, daemon=True)
        t.start()
        self._writer = t

    def readline(self, timeout: float = 5.0) -> bytes:
        assert self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        deadline = time.monotonic() + timeout
        while b"\n" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no reply line within {timeout}s (have {self._buf[:200]!r})")
            ready, _, _ = select.select([fd], [], [], left)
            if ready:
                chunk = os.read(fd, 1 << 16)
                if not chunk:
                    raise AssertionError(f"shim closed stdout (have {self._buf[:200]!r})")
                self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return line

    def pending(self, wait: float) -> bytes:
        """Whatever arrives within `wait` seconds (used to show that nothing does)."""
        assert self.proc.stdout is not None
        fd = self.proc.stdout.fileno()
        ready, _, _ = select.select([fd], [], [], wait)
        if ready:
            self._buf += os.read(fd, 1 << 16)
        return self._buf

    def batch(self, requests: list[tuple[str, dict]], timeout: float = 10.0) -> list[dict]:
        """Send all requests at once (pipelined), then read one reply each, in order."""
        ids, lines = [], []
        for op, args in requests:
            ids.append(self._next_id)
            lines.append(json.dumps({"id": self._next_id, "op": op, "args": args}))
            self._next_id += 1
        self.send_raw(("\n".join(lines) + "\n").encode())
        replies = []
        deadline = time.monotonic() + timeout
        for rid in ids:
            reply = json.loads(self.readline(max(0.1, deadline - time.monotonic())))
            assert reply["id"] == rid, reply
            replies.append(reply)
        return replies

    def call(self, op: str, args: dict | None = None) -> dict:
        return self.batch([(op, args or {})])[0]

    def close(self) -> int:
        assert self.proc.stdin is not None
        try:
            self.proc.stdin.close()
        except BrokenPipeError:
            pass
        try:
            return self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=5)
            raise AssertionError("shim did not exit at end of input") from None


@pytest.fixture
def shim(built: Path):
    s = Shim(built)
    yield s
    if s.proc.poll() is None:
        s.close()
    for stream in (s.proc.stdout, s.proc.stderr):
        if stream:
            stream.close()


def ok(reply: dict) -> dict:
    assert reply.get("ok") is True, reply
    return reply["result"]


def kind(reply: dict) -> str:
    assert reply.get("ok") is False, reply
    assert isinstance(reply["error"]["message"], str)
    return reply["error"]["kind"]


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def motor(i: int, **over) -> dict:
    m = {"mode": 0x10 + i, "q": 1.0, "dq": 0.0, "tau": 0.0, "kp": 1.5, "kd": 0.1, "reserve": 0}
    m.update(over)
    return m


def grip() -> dict:
    return {"motor_cmd": [motor(i) for i in range(7)], "reserve": [0, 0, 0, 0]}


# --------------------------------------------------------------------------- build + unit


def test_make_check_passes(built: Path) -> None:
    # --no-print-directory: otherwise GNU make's "Leaving directory" line comes last
    proc = _run(["make", "--no-print-directory", "-C", str(CDIR), "check"], timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    last = proc.stdout.strip().splitlines()[-1]
    m = re.fullmatch(r"(\d+) passed, 0 failed", last)
    assert m, f"unexpected last line of make check: {last!r}"
    assert int(m.group(1)) >= 300


# --------------------------------------------------------------------------- ops


def test_hello_lists_exactly_the_ops(shim: Shim) -> None:
    r = ok(shim.call("hello"))
    assert r["name"] == "dex3-c-shim" and isinstance(r["version"], str)
    assert set(r["ops"]) == ALL_OPS and len(r["ops"]) == len(ALL_OPS)


def test_mode_pack_unpack(shim: Shim) -> None:
    reqs = [("mode.pack", {"motor_id": 3, "status": 1, "timeout": 1})]
    reqs += [("mode.pack", {"motor_id": i, "status": 1, "timeout": 0}) for i in range(7)]
    reqs += [("mode.pack", {"motor_id": i, "status": 1, "timeout": 1}) for i in range(7)]
    reqs += [
        ("mode.pack", {"motor_id": 15, "status": 7, "timeout": 1}),
        ("mode.pack", {"motor_id": 16, "status": 0, "timeout": 0}),
        ("mode.pack", {"motor_id": 0, "status": 8, "timeout": 0}),
        ("mode.pack", {"motor_id": 0, "status": 0, "timeout": 2}),
        ("mode.pack", {"motor_id": 1.5, "status": 0, "timeout": 0}),
        ("mode.pack", {"motor_id": "1", "status": 0, "timeout": 0}),
        ("mode.pack", {"status": 0, "timeout": 0}),
        ("mode.unpack", {"mode": 0x93}),
        ("mode.unpack", {"mode": 0x60}),
        ("mode.unpack", {"mode": 256}),
    ]
    r = shim.batch(reqs)
    assert ok(r[0]) == {"mode": 0x93}
    assert [ok(x)["mode"] for x in r[1:8]] == [0x10 + i for i in range(7)]
    assert [ok(x)["mode"] for x in r[8:15]] == [0x90 + i for i in range(7)]
    assert ok(r[15]) == {"mode": 0xFF}
    assert [kind(x) for x in r[16:19]] == ["range"] * 3
    assert [kind(x) for x in r[19:22]] == ["invalid"] * 3
    assert ok(r[22]) == {"motor_id": 3, "status": 1, "timeout": 1}
    assert ok(r[23]) == {"motor_id": 0, "status": 6, "timeout": 0}
    assert kind(r[24]) == "range"


def test_crc32(shim: Shim) -> None:
    r = shim.batch([
        ("crc32", {"data": "00000000"}),
        ("crc32", {"data": "01000000020000000300000004000000"}),
        ("crc32", {"data": ""}),
        ("crc32", {"data": "000000"}),
        ("crc32", {"data": "0000000000"}),
        ("crc32", {"data": "zz000000"}),
        ("crc32", {"data": "0"}),
        ("crc32", {"data": "01000000020000000300000004000000".upper()}),
    ])
    assert ok(r[0]) == {"crc": 0xC704DD7B}
    assert ok(r[1]) == {"crc": 0x955AE3FD}
    assert ok(r[2]) == {"crc": 0xFFFFFFFF}
    assert kind(r[3]) == "length" and kind(r[4]) == "length"
    assert kind(r[5]) == "invalid" and kind(r[6]) == "invalid"
    assert ok(r[7]) == {"crc": 0x955AE3FD}


def test_crc32_agrees_with_mpeg2_over_byte_reversed_words(shim: Shim) -> None:
    import crcmod.predefined as crcmod  # crcmod-plus is a dependency (pyproject.toml): missing = failure
    mpeg2 = crcmod.mkCrcFun("crc-32-mpeg")
    rng = random.Random(20240611)
    blobs = [bytes(rng.randrange(256) for _ in range(4 * rng.randrange(0, 40))) for _ in range(200)]
    replies = shim.batch([("crc32", {"data": b.hex()}) for b in blobs])
    for blob, reply in zip(blobs, replies):
        swapped = b"".join(blob[i:i + 4][::-1] for i in range(0, len(blob), 4))
        assert ok(reply)["crc"] == mpeg2(swapped), blob.hex()


def test_frame_encode_decode(shim: Shim) -> None:
    enc = {"motor_id": 0, "status": 1, "timeout": 0, "tor_des": 0, "spd_des": 0,
           "pos_des": 5215, "k_pos": 32767, "k_spd": 32767}
    neg = {"motor_id": 3, "status": 1, "timeout": 1, "tor_des": -256, "spd_des": 40,
           "pos_des": -5215, "k_pos": 1280, "k_spd": -1}
    bad_crc = FRAME_M0[:-2] + "9f"
    bad_head = "feef" + FRAME_M0[4:]
    r = shim.batch([
        ("frame.encode", enc),
        ("frame.encode", neg),
        ("frame.encode", dict(enc, pos_des=0, k_pos=0, k_spd=0, timeout=1)),
        ("frame.encode", dict(enc, res=5, tor_des=1, spd_des=2, pos_des=3, k_pos=4, k_spd=5)),
        ("frame.encode", dict(enc, k_pos=32768)),
        ("frame.encode", dict(enc, pos_des=2**31)),
        ("frame.decode", {"frame": FRAME_NEG}),
        ("frame.decode", {"frame": FRAME_RES5}),
        ("frame.decode", {"frame": FRAME_M0[:-2]}),          # 19 bytes
        ("frame.decode", {"frame": FRAME_M0 + "00"}),        # 21 bytes
        ("frame.decode", {"frame": bad_head}),
        ("frame.decode", {"frame": bad_crc}),
        ("frame.decode", {"frame": bad_head[:-2] + "9f"}),   # header and CRC bad: header first
        ("frame.decode", {"frame": bad_head[:-2]}),          # and short: length first
        ("frame.decode", {"frame": "xyz"}),
    ])
    assert ok(r[0]) == {"frame": FRAME_M0}
    assert ok(r[1]) == {"frame": FRAME_NEG}
    assert ok(r[2]) == {"frame": FRAME_STOP0}
    assert ok(r[3]) == {"frame": FRAME_RES5}
    assert kind(r[4]) == "range" and kind(r[5]) == "range"
    assert ok(r[6]) == dict(neg, res=0)
    assert ok(r[7]) == {"motor_id": 0, "status": 1, "timeout": 0, "tor_des": 1, "spd_des": 2,
                        "pos_des": 3, "k_pos": 4, "k_spd": 5, "res": 5}
    assert kind(r[8]) == "length" and kind(r[9]) == "length"
    assert kind(r[10]) == "header"
    assert r[10]["error"]["detail"] == {"found": "feef"}
    assert kind(r[11]) == "crc"
    assert r[11]["error"]["detail"] == {"expected": 0x9E8E311A, "found": 0x9F8E311A}
    assert kind(r[12]) == "header"
    assert kind(r[13]) == "length"
    assert kind(r[14]) == "invalid"


def test_every_bit_flip_of_a_frame_is_caught(shim: Shim) -> None:
    frame = bytes.fromhex(FRAME_M0)
    flips = []
    for bit in range(160):
        b = bytearray(frame)
        b[bit // 8] ^= 1 << (bit % 8)
        flips.append(("frame.decode", {"frame": b.hex()}))
    kinds = [kind(x) for x in shim.batch(flips)]
    assert kinds[:16] == ["header"] * 16
    assert kinds[16:] == ["crc"] * 144


def test_scale(shim: Shim) -> None:
    base = {"profile": "dex3", "tau": 0.0, "dq": 0.0, "q": 1.0, "kp": 1.5, "kd": 0.1}
    r = shim.batch([
        ("scale.to_raw", base),
        # -1 rad -> -5215.19 -> -5215 (toward zero); 1 mN.m -> 256; 100 rad/s -> 40.74 -> 40
        ("scale.to_raw", dict(base, q=-1.0, tau=0.001, dq=100.0, kp=-1.5, kd=0.0)),
        ("scale.to_raw", dict(base, q=1e6)),                 # -> int32 max
        ("scale.to_raw", dict(base, tau="nan")),
        ("scale.to_raw", dict(base, q="inf")),
        ("scale.to_raw", dict(base, kd="-inf")),
        ("scale.to_raw", dict(base, kd=1e308)),              # product overflows: out of range, clamped
        ("scale.to_raw", dict(base, profile="rotor-r10")),
        ("scale.to_raw", dict(base, q="one")),
        # 9.765625e-06 N.m * 256000 = 2.5 exactly: truncate 2, nearest-even 2, nearest-away 3
        ("scale.to_raw", dict(base, tau=9.765625e-06, rounding="truncate")),
        ("scale.to_raw", dict(base, tau=9.765625e-06, rounding="nearest-even")),
        ("scale.to_raw", dict(base, tau=9.765625e-06, rounding="nearest-away")),
        ("scale.to_raw", dict(base, tau=-9.765625e-06, rounding="nearest_away")),  # "_" alias
        # 1.3671875e-05 * 256000 = 3.5: nearest-even 4
        ("scale.to_raw", dict(base, tau=1.3671875e-05, rounding="nearest-even")),
        # strict: kp = 1.5 -> 1 920 000 does not fit
        ("scale.to_raw", dict(base, saturation="strict")),
        ("scale.to_raw", dict(base, kp=0.0, kd=0.0, saturation="strict")),
        # 0.127998046875 * 256000 = 32767.5: truncates into range, rounds out of it
        ("scale.to_raw", dict(base, kp=0.0, kd=0.0, tau=0.127998046875, saturation="strict")),
        ("scale.to_raw", dict(base, kp=0.0, kd=0.0, tau=0.127998046875, saturation="strict",
                              rounding="nearest-even")),
        ("scale.to_raw", dict(base, rounding="sideways")),
        ("scale.from_raw", {"profile": "dex3", "tor_des": 256, "spd_des": 0, "pos_des": 5215,
                            "k_pos": 0, "k_spd": -1}),
        ("scale.from_raw", {"profile": "dex3", "tor_des": 32768, "spd_des": 0, "pos_des": 0,
                            "k_pos": 0, "k_spd": 0}),
        ("scale.from_raw", {"profile": "nope", "tor_des": 0, "spd_des": 0, "pos_des": 0,
                            "k_pos": 0, "k_spd": 0}),
    ])
    assert ok(r[0]) == {"tor_des": 0, "spd_des": 0, "pos_des": 5215, "k_pos": 32767, "k_spd": 32767}
    assert ok(r[1]) == {"tor_des": 256, "spd_des": 40, "pos_des": -5215, "k_pos": -32768, "k_spd": 0}
    assert ok(r[2])["pos_des"] == 2**31 - 1
    assert [kind(x) for x in r[3:6]] == ["nan"] * 3
    assert ok(r[6])["k_spd"] == 32767
    assert r[3]["error"]["detail"] == {"field": "tau"}
    assert kind(r[7]) == "unsupported"
    assert kind(r[8]) == "invalid"
    assert [ok(x)["tor_des"] for x in r[9:14]] == [2, 2, 3, -3, 4]
    assert kind(r[14]) == "range"
    assert ok(r[15])["pos_des"] == 5215
    assert ok(r[16])["tor_des"] == 32767
    assert kind(r[17]) == "range"
    assert kind(r[18]) == "unsupported"
    back = ok(r[19])
    assert back == {"tau": 0.001, "dq": 0.0, "q": 5215 / 5215.189175235227, "kp": 0.0,
                    "kd": -1 / 128000000.0}
    assert back["q"] == 0.9999637261029524
    assert kind(r[20]) == "range"
    assert kind(r[21]) == "unsupported"


def test_hand_cmd_cdr(shim: Shim) -> None:
    cmd = grip()
    cmd["motor_cmd"][2]["q"] = "f32:7fc00123"
    cmd["motor_cmd"][3]["dq"] = -0.0
    cmd["motor_cmd"][6]["reserve"] = 0xDEADBEEF
    cmd["reserve"] = [1, 0, 0, 0xFFFFFFFF]
    cdr = ok(shim.call("hand_cmd.encode", {"hand_cmd": cmd}))["cdr"]
    assert len(cdr) == 2 * 220
    assert cdr.startswith("00010000" "07000000" "10000000" "0000803f")  # header, n=7, mode, q=1.0
    assert cdr[2 * 8 + 2 * 28 * 2 + 8:][:8] == "2301c07f"  # motor 2's q keeps its NaN payload
    assert cdr.endswith("01000000" "00000000" "00000000" "ffffffff")
    r = shim.batch([
        ("hand_cmd.decode", {"cdr": cdr}),
        ("hand_cmd.decode", {"cdr": cdr[:-2]}),                  # truncated
        ("hand_cmd.decode", {"cdr": cdr + "00"}),                # trailing byte
        ("hand_cmd.decode", {"cdr": cdr + "00000000"}),          # trailing word
        ("hand_cmd.decode", {"cdr": "0000" + cdr[4:]}),          # CDR_BE header
        ("hand_cmd.decode", {"cdr": cdr[:8] + "08" + cdr[10:]}),  # count 8 > data
        ("hand_cmd.decode", {"cdr": cdr[:18] + "01" + cdr[20:]}),  # non-zero padding
        ("hand_cmd.decode", {"cdr": "000100"}),
        ("hand_cmd.encode", {"hand_cmd": {"motor_cmd": [], "reserve": [0, 0, 0, 0]}}),
        ("hand_cmd.encode", {"hand_cmd": {"motor_cmd": [motor(0)], "reserve": [0, 0, 0]}}),
        ("hand_cmd.encode", {"hand_cmd": {"motor_cmd": [motor(0, mode=256)], "reserve": [0] * 4}}),
        ("hand_cmd.encode", {"hand_cmd": {"motor_cmd": [motor(0, q=1e39)], "reserve": [0] * 4}}),
        ("hand_cmd.encode", {"hand_cmd": {"motor_cmd": [motor(0, kd=None)], "reserve": [0] * 4}}),
    ])
    back = ok(r[0])["hand_cmd"]
    assert back["reserve"] == [1, 0, 0, 0xFFFFFFFF]
    assert back["motor_cmd"][2]["q"] == "f32:7fc00123"
    assert back["motor_cmd"][6]["reserve"] == 0xDEADBEEF
    assert back["motor_cmd"][0] == {"mode": 16, "q": 1.0, "dq": 0.0, "tau": 0.0, "kp": 1.5,
                                    "kd": f32(0.1), "reserve": 0}
    assert back["motor_cmd"][0]["kd"] == 0.10000000149011612
    dq3 = back["motor_cmd"][3]["dq"]
    assert dq3 == 0.0 and str(dq3) == "-0.0"
    assert [kind(x) for x in r[1:8]] == ["invalid"] * 7
    assert ok(r[8]) == {"cdr": "00010000" "00000000" + "00" * 16}
    assert kind(r[9]) == "invalid"
    assert kind(r[10]) == "range"
    assert kind(r[11]) == "range"
    assert kind(r[12]) == "invalid"


def _hand_state(n_sensors: int = 7) -> dict:
    ms = [{"mode": 0x10 + i, "q": 0.25 * i, "dq": "nan", "ddq": "f32:ffc00001", "tau_est": "-inf",
           "temperature": [30 + i, -5], "vol": 24.0, "sensor": [100 + i, 200 + i],
           "motorstate": 0x80000000, "reserve": [0, 0, 0, 9]} for i in range(7)]
    ps = [{"pressure": [100000.0 + k for k in range(12)], "temperature": [25.5] * 12, "lost": i,
           "reserve": 0xFFFFFFFF} for i in range(n_sensors)]
    return {"motor_state": ms, "press_sensor_state": ps,
            "imu_state": {"quaternion": [1.0, 0.0, 0.0, 0.0], "gyroscope": [0.0, 0.0, 0.5],
                          "accelerometer": [0.0, 0.0, 9.81], "rpy": [-0.0, 0.0, 0.0],
                          "temperature": -1},
            "power_v": 24.5, "power_a": 1.25, "system_v": 12.0, "device_v": 5.0,
            "error": [1, 2], "reserve": [3, 4]}


def test_hand_state_cdr(shim: Shim) -> None:
    r = shim.batch([
        ("hand_state.encode", {"hand_state": _hand_state(7)}),
        ("hand_state.encode", {"hand_state": _hand_state(9)}),
    ])
    cdr7, cdr9 = ok(r[0])["cdr"], ok(r[1])["cdr"]
    assert len(cdr7) == 2 * 1220 and len(cdr9) == 2 * 1428
    b = bytes.fromhex(cdr7)
    assert b[:8] == bytes.fromhex("0001000007000000")
    assert b[8:12] == bytes([0x10, 0, 0, 0])
    assert b[400:404] == bytes.fromhex("07000000")      # press_sensor_state length
    assert b[1184:1188] == bytes.fromhex("ffff0000")    # IMU temperature -1, 2 zero pad bytes
    assert struct.unpack_from("<f", b, 1188)[0] == 24.5  # power_v
    assert b[-16:] == struct.pack("<4I", 1, 2, 3, 4)
    r = shim.batch([
        ("hand_state.decode", {"cdr": cdr7}),
        ("hand_state.decode", {"cdr": cdr9}),
        ("hand_state.decode", {"cdr": cdr7[:-2]}),
        ("hand_state.decode", {"cdr": cdr7 + "00"}),
        ("hand_state.decode", {"cdr": cdr7[:2 * 1186] + "01" + cdr7[2 * 1187:]}),  # padding
        ("hand_state.decode", {"cdr": cdr9[:2 * 1220]}),
    ])
    st = ok(r[0])["hand_state"]
    m6 = st["motor_state"][6]
    assert m6 == {"mode": 0x16, "q": 1.5, "dq": "f32:7fc00000", "ddq": "f32:ffc00001",
                  "tau_est": "-inf", "temperature": [36, -5], "vol": 24.0, "sensor": [106, 206],
                  "motorstate": 0x80000000, "reserve": [0, 0, 0, 9]}
    assert st["press_sensor_state"][3]["pressure"][11] == 100011.0
    assert st["press_sensor_state"][3]["lost"] == 3
    assert st["imu_state"]["accelerometer"][2] == f32(9.81)
    assert str(st["imu_state"]["rpy"][0]) == "-0.0"
    assert st["imu_state"]["temperature"] == -1
    assert (st["power_v"], st["power_a"], st["error"], st["reserve"]) == (24.5, 1.25, [1, 2], [3, 4])
    assert len(ok(r[1])["hand_state"]["press_sensor_state"]) == 9
    assert [kind(x) for x in r[2:6]] == ["invalid"] * 4
    # decode -> encode reproduces the bytes, NaN payloads included
    again = ok(shim.call("hand_state.encode", {"hand_state": st}))["cdr"]
    assert again == cdr7


def test_bridge(shim: Shim) -> None:
    def with_motor(i: int, **over) -> dict:
        cmd = grip()
        cmd["motor_cmd"][i] = motor(i, **over)
        return cmd

    stop = {"motor_cmd": [{"mode": 0x90 + i, "q": 0.0, "dq": 0.0, "tau": 0.0, "kp": 0.0,
                           "kd": 0.0, "reserve": 0} for i in range(7)], "reserve": [0] * 4}
    six = grip()
    six["motor_cmd"].pop()
    nan_and_bad_id = with_motor(1, q="nan")
    nan_and_bad_id["motor_cmd"][6]["mode"] = 0x10
    r = shim.batch([
        ("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": grip()}),
        ("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": stop}),
        ("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": six}),
        ("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": with_motor(4, mode=0x15)}),
        ("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": with_motor(2, mode=0x62)}),
        ("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": with_motor(5, kd="nan")}),
        ("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": with_motor(1, tau="-inf")}),
        ("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": nan_and_bad_id}),
        ("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": with_motor(0, mode=0x80, q=3e38)}),
        ("bridge.cmd_to_frames", {"profile": "other", "hand_cmd": grip()}),
    ])
    frames = ok(r[0])["frames"]
    assert len(frames) == 7 and frames[0] == FRAME_M0
    assert [bytes.fromhex(f)[2] for f in frames] == [0x10 + i for i in range(7)]
    assert ok(r[1])["frames"][0] == FRAME_STOP0
    assert [kind(x) for x in r[2:5]] == ["invalid"] * 3
    assert r[3]["error"]["detail"]["motor"] == 4
    assert kind(r[5]) == "nan" and r[5]["error"]["detail"] == {"motor": 5, "field": "kd"}
    assert kind(r[6]) == "nan"
    assert kind(r[7]) == "invalid"  # an invalid mode anywhere wins over a NaN anywhere
    f0 = bytes.fromhex(ok(r[8])["frames"][0])
    assert f0[2] == 0x80 and struct.unpack_from("<i", f0, 8)[0] == 2**31 - 1  # clamped
    assert kind(r[9]) == "unsupported"


# --------------------------------------------------------------------------- robustness


def test_garbage_and_protocol_edges(shim: Shim) -> None:
    lines = [
        b"this is not json",
        b'{"id": 1, "op": "mode.unpack", "args": {"mode": 147}}',
        b"[1, 2, 3]",
        b'{"op": "hello"}',
        b'{"id": 2, "op": 5}',
        b'{"id": 3, "op": "mode.unpack", "args": [147]}',
        b'{"id": 4, "op": "no.such.op"}',
        b"",
        b"   ",
        b'{"id": 5, "op": "mode.unpack", "args": {"mode": 147}} trailing',
        b'\xff\xfe{"id": 6}',
        b'{"id": "s-7", "op": "mode.unpack", "args": {"mode": 147, "extra": true}}',
        b'{"id": 8, "op": "hello"}',
    ]
    shim.send_raw(b"\n".join(lines) + b"\n")
    got = [json.loads(shim.readline()) for _ in range(11)]
    assert got[0]["id"] is None and kind(got[0]) == "invalid"
    assert got[1]["id"] == 1 and ok(got[1]) == {"motor_id": 3, "status": 1, "timeout": 1}
    assert got[2]["id"] is None and kind(got[2]) == "invalid"
    assert got[3]["id"] is None and kind(got[3]) == "invalid"
    assert got[4]["id"] == 2 and kind(got[4]) == "invalid"
    assert got[5]["id"] == 3 and kind(got[5]) == "invalid"
    assert got[6]["id"] == 4 and kind(got[6]) == "unsupported"
    assert got[7]["id"] is None and kind(got[7]) == "invalid"  # trailing garbage
    assert got[8]["id"] is None and kind(got[8]) == "invalid"  # not UTF-8
    assert got[9]["id"] == "s-7" and ok(got[9])["motor_id"] == 3
    assert got[10]["id"] == 8 and ok(got[10])["name"] == "dex3-c-shim"
    assert shim.pending(0.2) == b""  # blank lines got no reply
    assert shim.close() == 0  # EOF -> exit 0


def test_shutdown_replies_then_exits(shim: Shim) -> None:
    shim.send_raw(b'{"id": 1, "op": "shutdown"}\n{"id": 2, "op": "hello"}\n')
    assert json.loads(shim.readline()) == {"id": 1, "ok": True, "result": {}}
    assert shim.proc.wait(timeout=5) == 0
    assert shim.pending(0.1) == b""


def test_unterminated_last_line_is_answered(shim: Shim) -> None:
    shim.send_raw(b'{"id": 1, "op": "mode.unpack", "args": {"mode": 16}}')
    time.sleep(0.05)
    shim.proc.stdin.close()  # type: ignore[union-attr]
    assert ok(json.loads(shim.readline()))["motor_id"] == 0
    assert shim.proc.wait(timeout=5) == 0


def test_lock_step_replies_are_flushed(shim: Shim) -> None:
    # one request at a time, stdin left open: each reply must arrive without more input
    for i in range(50):
        assert ok(shim.call("mode.pack", {"motor_id": i % 16, "status": 1, "timeout": 0}))["mode"] == 0x10 + i % 16


def test_pipelined_throughput(shim: Shim) -> None:
    n = 20000
    data = b"".join(
        json.dumps({"id": i, "op": "frame.decode", "args": {"frame": FRAME_M0}}).encode() + b"\n"
        for i in range(n)
    )
    t0 = time.perf_counter()
    shim.send_raw(data)
    count = 0
    deadline = time.monotonic() + 30
    while count < n:
        shim.readline(max(0.1, deadline - time.monotonic()))
        count += 1
    rate = n / (time.perf_counter() - t0)
    print(f"dex3_shim: {rate:.0f} pipelined frame.decode requests/s")
    assert rate > 10000
