"""An independent codec shim, written from docs/iut-protocol.md only (no conformance imports).

Usage: codec_shim.py [--flush drain|reply] [--ops OP,OP,...] [misbehaviour options]

It implements hello, shutdown, mode.pack, mode.unpack, crc32, frame.encode, frame.decode,
scale.to_raw, scale.from_raw, hand_cmd.encode, hand_cmd.decode and bridge.cmd_to_frames the way
the protocol page specifies them, and is strict where the page lets a shim choose (A24: non-zero
CDR padding, a big-endian or optioned encapsulation header are refused as ``invalid``).

Flushing (docs section 3): ``drain`` (the default) holds replies until no complete request is
left in its input, as the C shim does; ``reply`` writes each reply at once.

Misbehaviour, each taking ``OP`` or ``OP:JSON`` (JSON: an object whose members must all equal the
request's args, e.g. ``mode.pack:{"motor_id":5}``), repeatable:
  --crash SEL      exit 3 (replies not yet written are lost, as with abort())
  --hang SEL       stop answering (sleep 60 s)
  --deep SEL       answer with a reply nested 200 000 arrays deep
  --long SEL:N     (``--long OP=BYTES``) write BYTES bytes without a newline, then sleep
  --reply OP=TEXT  answer every OP request with ``{"id":..,"ok":true,"result":TEXT}``, TEXT verbatim
  --no-overrides   answer ``unsupported`` whenever ``rounding`` or ``saturation`` is given (allowed)
  --crash-overflow exit 3 when a finite scale.to_raw input times its factor overflows a double
  --dodge-nan      answer ``unsupported`` to scale.to_raw with a non-finite input
  --crash-rate R   exit 3 on a fraction R of requests, chosen by a hash of op and args (so a
                   request crashes every fresh shim, or none)
Deliberately standalone so it starts in milliseconds.
"""

from __future__ import annotations

import json
import math
import os
import struct
import sys
import time
import zlib
from typing import Any

ALL_OPS = ["hello", "shutdown", "mode.pack", "mode.unpack", "crc32", "frame.encode", "frame.decode",
           "scale.to_raw", "scale.from_raw", "hand_cmd.encode", "hand_cmd.decode", "bridge.cmd_to_frames"]
# docs/iut-protocol.md, profile dex3: (raw field, SI arg, counts per SI unit, bits)
DEX3 = [("tor_des", "tau", 256000.0, 16), ("spd_des", "dq", 0.4074366543152521, 16),
        ("pos_des", "q", 5215.189175235227, 32), ("k_pos", "kp", 1280000.0, 16),
        ("k_spd", "kd", 128000000.0, 16)]
ROUNDINGS = ("truncate", "nearest-even", "nearest-away")
SATURATIONS = ("clamp", "strict")
MAX_SEQ = 64
CRASH_ON_OVERFLOW = False


class Fail(Exception):
    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind, self.message = kind, message


# -- values (docs section 4) ---------------------------------------------------------------------
def get(a: dict, name: str) -> Any:
    if name not in a:
        raise Fail("invalid", f"missing argument {name}")
    return a[name]


def integer(a: dict, name: str, lo: int, hi: int) -> int:
    v = get(a, name)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise Fail("invalid", f"{name} must be an integer")
    if isinstance(v, float):
        if not v.is_integer():
            raise Fail("invalid", f"{name} has a fraction")
        v = int(v)
    if not lo <= v <= hi:
        raise Fail("range", f"{name} out of range")
    return v


def double(v: Any, name: str) -> float:
    if isinstance(v, bool):
        raise Fail("invalid", f"{name} must be a number")
    if isinstance(v, (int, float)):
        try:
            return float(v)
        except OverflowError:  # beyond the double range: what strtod gives
            return math.inf if v > 0 else -math.inf
    if isinstance(v, str):
        if v in ("nan", "inf", "-inf"):
            return float(v)
        if v.startswith("f32:") and len(v) == 12:
            try:
                return struct.unpack(">f", bytes.fromhex(v[4:]))[0]
            except ValueError:
                pass
    raise Fail("invalid", f"{name} must be a number")


def f32_bits(v: Any, name: str) -> bytes:
    """A binary32 field's 4 bytes, little endian."""
    if isinstance(v, str) and v.startswith("f32:") and len(v) == 12:
        try:
            return bytes.fromhex(v[4:])[::-1]
        except ValueError:
            raise Fail("invalid", f"{name} is not f32 hex") from None
    d = double(v, name)
    if math.isfinite(d) and abs(d) >= 2.0 ** 128 - 2.0 ** 103:
        raise Fail("range", f"{name} too large for binary32")
    try:
        return struct.pack("<f", d)
    except OverflowError:
        raise Fail("range", f"{name} too large for binary32") from None


def f32_out(b: bytes) -> Any:
    (x,) = struct.unpack("<f", b)
    if math.isnan(x):
        return "f32:" + b[::-1].hex()
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def hexarg(a: dict, name: str) -> bytes:
    v = get(a, name)
    if not isinstance(v, str) or len(v) % 2 or v.strip("0123456789abcdefABCDEF"):
        raise Fail("invalid", f"{name} must be an even number of hex digits")
    return bytes.fromhex(v)


# -- CRC (docs: crc32 op) ------------------------------------------------------------------------
def _table() -> list[int]:
    out = []
    for i in range(256):
        c = i << 24
        for _ in range(8):
            c = ((c << 1) ^ 0x04C11DB7) if c & 0x80000000 else (c << 1)
        out.append(c & 0xFFFFFFFF)
    return out


TABLE = _table()


def crc32(data: bytes) -> int:
    crc = 0xFFFFFFFF
    for w in range(0, len(data), 4):
        for byte in data[w:w + 4][::-1]:  # a little-endian word, fed most significant bit first
            crc = ((crc << 8) & 0xFFFFFFFF) ^ TABLE[(crc >> 24) ^ byte]
    return crc


# -- ops -----------------------------------------------------------------------------------------
def mode_fields(a: dict) -> tuple[int, int, int]:
    return integer(a, "motor_id", 0, 15), integer(a, "status", 0, 7), integer(a, "timeout", 0, 1)


def op_mode_pack(a: dict) -> dict:
    m, s, t = mode_fields(a)
    return {"mode": m | s << 4 | t << 7}


def op_mode_unpack(a: dict) -> dict:
    m = integer(a, "mode", 0, 255)
    return {"motor_id": m & 15, "status": (m >> 4) & 7, "timeout": m >> 7}


def op_crc32(a: dict) -> dict:
    data = hexarg(a, "data")
    if len(data) % 4:
        raise Fail("length", "not a multiple of 4 bytes")
    return {"crc": crc32(data)}


def frame_bytes(mode: int, res: int, raw: dict) -> bytes:
    body = struct.pack("<BBBBhhihh", 0xFE, 0xEE, mode, res, raw["tor_des"], raw["spd_des"], raw["pos_des"],
                       raw["k_pos"], raw["k_spd"])
    return body + struct.pack("<I", crc32(body))


def op_frame_encode(a: dict) -> dict:
    m, s, t = mode_fields(a)
    raw = {}
    for field, _si, _c, bits in DEX3:
        raw[field] = integer(a, field, -(1 << (bits - 1)), (1 << (bits - 1)) - 1)
    res = integer(a, "res", 0, 255) if "res" in a else 0
    return {"frame": frame_bytes(m | s << 4 | t << 7, res, raw).hex()}


def op_frame_decode(a: dict) -> dict:
    f = hexarg(a, "frame")
    if len(f) != 20:
        raise Fail("length", f"{len(f)} bytes")
    if f[:2] != b"\xfe\xee":
        raise Fail("header", "bad header")
    if struct.unpack("<I", f[16:])[0] != crc32(f[:16]):
        raise Fail("crc", "bad crc")
    _h1, _h2, mode, res, tor, spd, pos, kp, kd = struct.unpack("<BBBBhhihh", f[:16])
    return {"motor_id": mode & 15, "status": (mode >> 4) & 7, "timeout": mode >> 7, "tor_des": tor,
            "spd_des": spd, "pos_des": pos, "k_pos": kp, "k_spd": kd, "res": res}


def profile(a: dict) -> None:
    name = a.get("profile", "dex3")
    if not isinstance(name, str):
        raise Fail("invalid", "profile must be a string")
    if name != "dex3":
        raise Fail("unsupported", f"unknown profile {name}")


def policies(a: dict) -> tuple[str, str]:
    out = []
    for key, allowed, default in (("rounding", ROUNDINGS, "truncate"), ("saturation", SATURATIONS, "clamp")):
        v = a.get(key, default)
        if not isinstance(v, str):
            raise Fail("invalid", f"{key} must be a string")
        if v not in allowed:
            raise Fail("unsupported", f"unknown {key} {v}")
        out.append(v)
    return out[0], out[1]


def to_raw(values: dict, rounding: str, saturation: str) -> dict:
    out = {}
    for field, si, c, bits in DEX3:
        v = values[si]
        if not math.isfinite(v):
            raise Fail("nan", f"{si} is not finite")
        lo, hi = -(1 << (bits - 1)), (1 << (bits - 1)) - 1
        x = v * c
        if math.isinf(x):
            if CRASH_ON_OVERFLOW:
                os.write(2, b"codec_shim: the scaled value overflowed\n")
                os._exit(3)
            r = x
        elif rounding == "truncate":
            r = math.trunc(x)
        elif rounding == "nearest-even":
            r = round(x)
        else:
            whole = math.floor(abs(x))  # abs(x) + 0.5 would round up values just below a half
            r = int(math.copysign(whole + (abs(x) - whole >= 0.5), x))
        if r < lo or r > hi:
            if saturation == "strict":
                raise Fail("range", f"{si} out of the raw range")
            r = lo if r < lo else hi
        out[field] = int(r)
    return out


def op_to_raw(a: dict, dodge: bool) -> dict:
    profile(a)
    rounding, saturation = policies(a)
    values = {si: double(get(a, si), si) for _f, si, _c, _b in DEX3}
    if dodge and not all(math.isfinite(v) for v in values.values()):
        raise Fail("unsupported", "non-finite input not supported")
    return to_raw(values, rounding, saturation)


def op_from_raw(a: dict) -> dict:
    profile(a)
    policies(a)  # checked as for scale.to_raw, then without effect
    out = {}
    for field, si, c, bits in DEX3:
        out[si] = integer(a, field, -(1 << (bits - 1)), (1 << (bits - 1)) - 1) / c
    return out


MOTOR_FLOATS = ("q", "dq", "tau", "kp", "kd")


def hand_cmd_in(a: dict) -> tuple[list[tuple[int, list[bytes], int]], list[int]]:
    msg = get(a, "hand_cmd")
    if not isinstance(msg, dict) or not isinstance(msg.get("motor_cmd"), list):
        raise Fail("invalid", "hand_cmd needs a motor_cmd list")
    motors = []
    for m in msg["motor_cmd"]:
        if not isinstance(m, dict):
            raise Fail("invalid", "motor_cmd element is not an object")
        motors.append((integer(m, "mode", 0, 255), [f32_bits(get(m, k), k) for k in MOTOR_FLOATS],
                       integer(m, "reserve", 0, 0xFFFFFFFF)))
    res = msg.get("reserve")
    if not isinstance(res, list) or len(res) != 4:
        raise Fail("invalid", "reserve must be 4 integers")
    reserve = [integer({"r": r}, "r", 0, 0xFFFFFFFF) for r in res]
    if len(motors) > MAX_SEQ:
        raise Fail("unsupported", f"more than {MAX_SEQ} motors")
    return motors, reserve


def op_hand_cmd_encode(a: dict) -> dict:
    motors, reserve = hand_cmd_in(a)
    out = bytearray(b"\x00\x01\x00\x00") + struct.pack("<I", len(motors))
    for mode, floats, res in motors:
        out += bytes([mode, 0, 0, 0]) + b"".join(floats) + struct.pack("<I", res)
    out += struct.pack("<4I", *reserve)
    return {"cdr": out.hex()}


def op_hand_cmd_decode(a: dict) -> dict:
    b = hexarg(a, "cdr")
    if len(b) < 8 or b[:4] != b"\x00\x01\x00\x00":  # strict: refuses BE and options (A24)
        raise Fail("invalid", "not a little-endian CDR header without options")
    (n,) = struct.unpack_from("<I", b, 4)
    if len(b) != 8 + 28 * n + 16:
        raise Fail("invalid", "length differs from what the counts imply")
    if n > MAX_SEQ:
        raise Fail("unsupported", f"more than {MAX_SEQ} motors")
    motors = []
    for i in range(n):
        e = b[8 + 28 * i: 36 + 28 * i]
        if e[1:4] != b"\x00\x00\x00":  # strict: non-zero padding (A24)
            raise Fail("invalid", "non-zero padding")
        m = {"mode": e[0]}
        for j, k in enumerate(MOTOR_FLOATS):
            m[k] = f32_out(e[4 + 4 * j: 8 + 4 * j])
        m["reserve"] = struct.unpack_from("<I", e, 24)[0]
        motors.append(m)
    return {"hand_cmd": {"motor_cmd": motors, "reserve": list(struct.unpack_from("<4I", b, 8 + 28 * n))}}


def op_cmd_to_frames(a: dict) -> dict:
    profile(a)
    rounding, saturation = policies(a)
    msg = get(a, "hand_cmd")
    if not isinstance(msg, dict) or not isinstance(msg.get("motor_cmd"), list) or len(msg["motor_cmd"]) != 7:
        raise Fail("invalid", "motor_cmd must have 7 elements")
    motors, _reserve = hand_cmd_in(a)
    for i, (mode, _f, _r) in enumerate(motors):
        if mode & 15 != i or (mode >> 4) & 7 not in (0, 1):
            raise Fail("invalid", f"motor {i}: bad mode")
    values = []
    for i, (_mode, floats, _r) in enumerate(motors):
        v = {k: struct.unpack("<f", b)[0] for k, b in zip(MOTOR_FLOATS, floats)}
        for k in MOTOR_FLOATS:
            if not math.isfinite(v[k]):
                raise Fail("nan", f"motor {i} {k}")
        values.append(v)
    frames = [frame_bytes(mode, 0, to_raw(v, rounding, saturation)).hex()
              for (mode, _f, _r), v in zip(motors, values)]
    return {"frames": frames}


# -- the loop ------------------------------------------------------------------------------------
class Shim:
    def __init__(self, argv: list[str]) -> None:
        self.flush_each = False
        self.ops = list(ALL_OPS)
        self.rules: list[tuple[str, str, dict]] = []  # (action, op, args subset)
        self.long_bytes = 0
        self.reply_text = b"{}"
        self.dodge = False
        self.no_overrides = False
        self.crash_rate = 0.0
        it = iter(argv)
        for arg in it:
            if arg == "--flush":
                self.flush_each = next(it) == "reply"
            elif arg == "--ops":
                self.ops = ["hello", "shutdown"] + [op for op in next(it).split(",") if op]
            elif arg in ("--crash", "--hang", "--deep"):
                op, _, sub = next(it).partition(":")
                self.rules.append((arg[2:], op, json.loads(sub) if sub else {}))
            elif arg == "--long":
                op, _, n = next(it).partition("=")
                self.rules.append(("long", op, {}))
                self.long_bytes = int(n)
            elif arg == "--reply":
                op, _, text = next(it).partition("=")
                self.rules.append(("reply", op, {}))
                self.reply_text = text.encode()
            elif arg == "--crash-overflow":
                global CRASH_ON_OVERFLOW
                CRASH_ON_OVERFLOW = True
            elif arg == "--no-overrides":
                self.no_overrides = True
            elif arg == "--dodge-nan":
                self.dodge = True
            elif arg == "--crash-rate":
                self.crash_rate = float(next(it))
            else:
                raise SystemExit(f"codec_shim: unknown option {arg}")
        self.out: list[bytes] = []

    def write(self, obj: dict) -> None:
        self.out.append((json.dumps(obj, separators=(",", ":"), allow_nan=False) + "\n").encode())
        if self.flush_each:
            self.flush()

    def flush(self) -> None:
        data = b"".join(self.out)
        self.out.clear()
        view = memoryview(data)
        while view:
            view = view[os.write(1, view):]

    def misbehave(self, rid: Any, op: str, args: dict) -> bool:
        for action, rop, sub in self.rules:
            if rop == op and all(args.get(k) == v for k, v in sub.items()):
                if action == "crash":
                    os.write(2, f"codec_shim: crashing on purpose on request {rid} ({op})\n".encode())
                    os._exit(3)
                if action == "hang":
                    self.flush()
                    time.sleep(60)
                if action == "deep":
                    self.out.append(b'{"id":' + json.dumps(rid).encode() + b',"ok":true,"result":{"x":'
                                    + b"[" * 200_000 + b"]" * 200_000 + b"}}\n")
                    return True
                if action == "reply":
                    self.out.append(b'{"id":' + json.dumps(rid).encode() + b',"ok":true,"result":'
                                    + self.reply_text + b"}\n")
                    return True
                if action == "long":
                    self.flush()
                    chunk = b"x" * (1 << 20)
                    left = self.long_bytes
                    while left > 0:
                        os.write(1, chunk[:left])
                        left -= len(chunk)
                    time.sleep(60)
        if self.crash_rate:
            blob = json.dumps([op, args], sort_keys=True).encode()
            if zlib.crc32(blob) % 100_000 < self.crash_rate * 100_000:
                os.write(2, f"codec_shim: crashing on purpose on request {rid} ({op})\n".encode())
                os._exit(3)
        return False

    def handle(self, line: bytes) -> bool:
        try:
            req = json.loads(line)
        except ValueError:
            self.write({"id": None, "ok": False, "error": {"kind": "invalid", "message": "not JSON"}})
            return False
        rid = req.get("id") if isinstance(req, dict) else None
        if not isinstance(req, dict) or isinstance(rid, bool) or not isinstance(rid, (int, str)):
            self.write({"id": None, "ok": False, "error": {"kind": "invalid", "message": "no usable id"}})
            return False
        op, args = req.get("op"), req.get("args", {})
        if not isinstance(op, str) or not isinstance(args, dict):
            self.write({"id": rid, "ok": False, "error": {"kind": "invalid", "message": "bad op or args"}})
            return False
        if self.misbehave(rid, op, args):
            if self.flush_each:
                self.flush()
            return False
        try:
            if op not in self.ops:
                raise Fail("unsupported", f"unknown op {op}")
            if self.no_overrides and ("rounding" in args or "saturation" in args):
                raise Fail("unsupported", "rounding and saturation overrides are not implemented")
            result = self.dispatch(op, args)
        except Fail as f:
            self.write({"id": rid, "ok": False, "error": {"kind": f.kind, "message": f.message}})
            return False
        self.write({"id": rid, "ok": True, "result": result})
        return op == "shutdown"

    def dispatch(self, op: str, a: dict) -> dict:
        if op == "hello":
            return {"name": "codec_shim (tests, from docs/iut-protocol.md)", "version": "1", "ops": self.ops}
        if op == "shutdown":
            return {}
        if op == "scale.to_raw":
            return op_to_raw(a, self.dodge)
        return {"mode.pack": op_mode_pack, "mode.unpack": op_mode_unpack, "crc32": op_crc32,
                "frame.encode": op_frame_encode, "frame.decode": op_frame_decode, "scale.from_raw": op_from_raw,
                "hand_cmd.encode": op_hand_cmd_encode, "hand_cmd.decode": op_hand_cmd_decode,
                "bridge.cmd_to_frames": op_cmd_to_frames}[op](a)

    def serve(self) -> int:
        pending = b""
        while True:
            chunk = os.read(0, 1 << 16)
            if not chunk:
                if pending.strip():
                    self.handle(pending)
                self.flush()
                return 0
            lines = (pending + chunk).split(b"\n")
            pending = lines.pop()
            for line in lines:
                if line.strip() and self.handle(line):
                    self.flush()
                    return 0
            self.flush()  # no complete request left: flush before waiting for more


if __name__ == "__main__":
    raise SystemExit(Shim(sys.argv[1:]).serve())
