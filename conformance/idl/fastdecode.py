"""HandCmd_/HandState_ CDR -> the checks' JSON mapping, fast. Pure.

The strict reference is ``conformance.idl.cdr`` (decode) + ``conformance.idl.jsonmap`` (the JSON
mapping the checks read): about 0.8 ms per HandState_. This module adds a fast path for the
layouts real traffic carries: little- or big-endian XCDR1 (encapsulation CDR_LE/CDR_BE, options
0), a HandCmd_ with any number of motors, a HandState_ with any number of motor states and
pressure sensors, no trailing bytes. It reads them with one precompiled ``struct`` format per
(kind, endianness, sequence lengths) and maps the values exactly as ``jsonmap`` does (float32
values as Python floats; NaN as ``"f32:HHHHHHHH"``, infinities as ``"inf"``/``"-inf"``). Every
other payload (another encapsulation, padding options, a length that does not add up) takes the
strict path, so what is malformed is said in the reference's words. ``tests/test_capture_pcap.py``
proves the fast path equal to the strict one on every vector and on Hypothesis-drawn messages
(signalling NaNs, infinities, odd sequence lengths included).

:func:`to_json_cached` keeps one message object per distinct payload (a hand at rest repeats its
bytes), as the live adapter does (``conformance.adapters.dds_observe.to_samples``): treat the
messages as read-only.
"""

from __future__ import annotations

import gc
import math
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache
from typing import Any

_HDR = {b"\x00\x01\x00\x00": "<", b"\x00\x00\x00\x00": ">"}  # CDR_LE, CDR_BE with options 0

# MotorCmd_: mode octet, pad 3, 5 x float32, uint32 reserve = 28 bytes (offsets from the stream
# start after the header; every member is 4-aligned after the octet's padding).
_CMD_MOTOR = "B3x5fI"
_CMD_MOTOR_FIELDS = ("mode", "q", "dq", "tau", "kp", "kd", "reserve")
# MotorState_: mode, pad 3, q dq ddq tau_est, temperature int16[2], vol, sensor uint32[2],
# motorstate, reserve uint32[4] = 4 + 16 + 4 + 4 + 8 + 4 + 16 = 56 bytes.
_STATE_MOTOR = "B3x4f2hf2II4I"
# PressSensorState_: pressure float32[12], temperature float32[12], lost, reserve = 104 bytes.
_PRESS = "12f12fII"
# IMUState_: quaternion[4], gyroscope[3], accelerometer[3], rpy[3] float32, temperature int16 (+2 pad
# before the next float32 of HandState_).
_IMU = "4f3f3f3fh"


_TAIL = 13 * 4 + 2 + 2 + 4 * 4 + 8 + 8  # IMU, its padding, power_v..device_v, error, reserve


def _plain(v: float, words: Any, i: int) -> float:
    return v


def _f(v: float, words: tuple[int, ...], i: int) -> Any:
    """One float32 in the JSON mapping: NaN by its bits (``words[i]``), infinities by name."""
    if v != v:
        return f"f32:{words[i]:08x}"
    if v in (float("inf"), float("-inf")):
        return "inf" if v > 0 else "-inf"
    return v


@lru_cache(maxsize=64)
def _cmd_format(e: str, n: int) -> struct.Struct:
    return struct.Struct(e + "I" + _CMD_MOTOR * n + "4I")


@lru_cache(maxsize=64)
def _state_format(e: str, n: int, p: int) -> tuple[struct.Struct, struct.Struct]:
    # (motor part incl. the first length), (pressure part incl. its length); then the IMU and tail
    head = struct.Struct(e + "I" + _STATE_MOTOR * n + "I")
    rest = struct.Struct(e + _PRESS * p + _IMU + "2x4f2I2I")
    return head, rest


def fast_hand_cmd(data: bytes) -> dict[str, Any] | None:
    """The JSON mapping of a HandCmd_ payload, or None when it is not a layout the fast path reads."""
    e = _HDR.get(data[:4])
    if e is None or len(data) < 8:
        return None
    body = data[4:]
    (n,) = struct.unpack_from(e + "I", body, 0)
    if 4 + 28 * n + 16 != len(body):
        return None
    vals = _cmd_format(e, n).unpack(body)
    if _finite(vals):
        f, words = _plain, None
    else:
        f, words = _f, struct.unpack(e + f"{len(body) // 4}I", body)
    motors = []
    for i in range(n):
        b = 1 + 7 * i
        w = 1 + 7 * i + 1  # word index of q: the length word, then mode+pad word
        motors.append({"mode": vals[b], "q": f(vals[b + 1], words, w), "dq": f(vals[b + 2], words, w + 1),
                       "tau": f(vals[b + 3], words, w + 2), "kp": f(vals[b + 4], words, w + 3),
                       "kd": f(vals[b + 5], words, w + 4), "reserve": vals[b + 6]})
    return {"motor_cmd": motors, "reserve": list(vals[1 + 7 * n:])}


def _finite(values: tuple[Any, ...]) -> bool:
    """No NaN or infinity among ``values`` (float32 and small integers: their sum cannot overflow a
    double, so it is finite exactly when every value is)."""
    return math.isfinite(sum(values))


def fast_hand_state(data: bytes) -> dict[str, Any] | None:
    """The JSON mapping of a HandState_ payload, or None (see :func:`fast_hand_cmd`)."""
    e = _HDR.get(data[:4])
    if e is None or len(data) < 8:
        return None
    body = data[4:]
    (n,) = struct.unpack_from(e + "I", body, 0)
    pos = 4 + 56 * n
    if pos + 4 > len(body):
        return None
    (p,) = struct.unpack_from(e + "I", body, pos)
    if pos + 4 + 104 * p + _TAIL != len(body):  # sizes first: a length word may be anything
        return None
    head, rest = _state_format(e, n, p)
    hv = head.unpack_from(body, 0)
    rv = rest.unpack_from(body, head.size)
    if _finite(hv) and _finite(rv):  # the common case: no float needs its bits
        return _plain_state(hv, rv, n, p)
    f = _f  # a NaN or an infinity somewhere: every float by its bits
    words = struct.unpack(e + f"{len(body) // 4}I", body)
    motors = []
    for i in range(n):
        b = 1 + 15 * i
        w = 1 + 14 * i + 1
        motors.append({"mode": hv[b], "q": f(hv[b + 1], words, w), "dq": f(hv[b + 2], words, w + 1),
                       "ddq": f(hv[b + 3], words, w + 2), "tau_est": f(hv[b + 4], words, w + 3),
                       "temperature": [hv[b + 5], hv[b + 6]], "vol": f(hv[b + 7], words, w + 5),
                       "sensor": [hv[b + 8], hv[b + 9]], "motorstate": hv[b + 10],
                       "reserve": [hv[b + 11], hv[b + 12], hv[b + 13], hv[b + 14]]})
    w0 = head.size // 4
    press = []
    for j in range(p):
        b = 26 * j
        w = w0 + 26 * j
        pressure = [_f(rv[b + k], words, w + k) for k in range(12)]
        temperature = [_f(rv[b + 12 + k], words, w + 12 + k) for k in range(12)]
        press.append({"pressure": pressure, "temperature": temperature, "lost": rv[b + 24], "reserve": rv[b + 25]})
    b, w = 26 * p, w0 + 26 * p
    imu = {"quaternion": [f(rv[b + k], words, w + k) for k in range(4)],
           "gyroscope": [f(rv[b + 4 + k], words, w + 4 + k) for k in range(3)],
           "accelerometer": [f(rv[b + 7 + k], words, w + 7 + k) for k in range(3)],
           "rpy": [f(rv[b + 10 + k], words, w + 10 + k) for k in range(3)],
           "temperature": rv[b + 13]}
    t = b + 14
    wt = w + 14  # the int16 and its padding fill one word
    return {"motor_state": motors, "press_sensor_state": press, "imu_state": imu,
            "power_v": f(rv[t], words, wt), "power_a": f(rv[t + 1], words, wt + 1),
            "system_v": f(rv[t + 2], words, wt + 2), "device_v": f(rv[t + 3], words, wt + 3),
            "error": [rv[t + 4], rv[t + 5]], "reserve": [rv[t + 6], rv[t + 7]]}


def _plain_state(hv: tuple[Any, ...], rv: tuple[Any, ...], n: int, p: int) -> dict[str, Any]:
    """fast_hand_state's mapping when every float is finite (the values are the JSON values)."""
    motors = [{"mode": hv[b], "q": hv[b + 1], "dq": hv[b + 2], "ddq": hv[b + 3], "tau_est": hv[b + 4],
               "temperature": [hv[b + 5], hv[b + 6]], "vol": hv[b + 7], "sensor": [hv[b + 8], hv[b + 9]],
               "motorstate": hv[b + 10], "reserve": list(hv[b + 11:b + 15])}
              for b in range(1, 1 + 15 * n, 15)]
    press = [{"pressure": list(rv[b:b + 12]), "temperature": list(rv[b + 12:b + 24]), "lost": rv[b + 24],
              "reserve": rv[b + 25]} for b in range(0, 26 * p, 26)]
    b = 26 * p
    t = b + 14
    return {"motor_state": motors, "press_sensor_state": press,
            "imu_state": {"quaternion": list(rv[b:b + 4]), "gyroscope": list(rv[b + 4:b + 7]),
                          "accelerometer": list(rv[b + 7:b + 10]), "rpy": list(rv[b + 10:b + 13]),
                          "temperature": rv[b + 13]},
            "power_v": rv[t], "power_a": rv[t + 1], "system_v": rv[t + 2], "device_v": rv[t + 3],
            "error": [rv[t + 4], rv[t + 5]], "reserve": [rv[t + 6], rv[t + 7]]}


def strict_json(kind: str, data: bytes) -> dict[str, Any]:
    """The reference: strict decode + JSON mapping (``CdrError`` for malformed bytes)."""
    from conformance.idl import cdr, jsonmap

    if kind == "HandCmd_":
        return jsonmap.hand_cmd_to_json(cdr.decode_hand_cmd(data))
    return jsonmap.hand_state_to_json(cdr.decode_hand_state(data))


FAST = {"HandCmd_": fast_hand_cmd, "HandState_": fast_hand_state}


def to_json(kind: str, data: bytes | None) -> dict[str, Any]:
    """The message the checks read: the fast path where it applies, else the strict decoder's, and
    ``{"malformed": REASON, "cdr": HEX}`` for bytes that do not decode (as live)."""
    from conformance.idl.cdr import CdrError

    if data is None:
        return {"malformed": "no serialized payload (a dispose, unregister or key-only sample)", "cdr": ""}
    got = FAST[kind](data)
    if got is not None:
        return got
    try:
        return strict_json(kind, data)
    except CdrError as exc:
        return {"malformed": str(exc), "cdr": data.hex()}


@contextmanager
def gc_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off for a while (restored after): decoding keeps hundreds
    of thousands of acyclic dicts and lists alive, and every collection would walk them all again
    (4x the decoding time for a burst of 20 000 states, bench/capture.py)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def to_json_cached(kind: str, data: bytes | None, cache: dict[tuple[str, bytes], dict[str, Any]]) -> dict[str, Any]:
    key = (kind, data or b"")
    msg = cache.get(key)
    if msg is None:
        msg = cache[key] = to_json(kind, data)
    return msg


def hand_cmd_columns(payloads: list[bytes | None], motors: int) -> tuple[Any, Any]:
    """HandCmd_ payloads as numpy columns, for screens over many samples at once: ``(ok, rows)``
    where ``ok`` (bool, one per payload) marks the payloads of the common layout (CDR_LE, options
    0, ``motors`` motor commands, no trailing bytes) and ``rows`` is a structured array of those
    alone, in order, with the fields of the JSON mapping (``motor["mode"|"q"|"dq"|"tau"|"kp"|"kd"|
    "reserve"]`` of shape (rows, motors), ``reserve`` of shape (rows, 4)): the values
    :func:`fast_hand_cmd` maps, read by numpy from the same bytes."""
    import numpy as np

    motor = np.dtype([("mode", "u1"), ("pad", "V3"), ("q", "<f4"), ("dq", "<f4"), ("tau", "<f4"), ("kp", "<f4"),
                      ("kd", "<f4"), ("reserve", "<u4")])
    row = np.dtype([("hdr", "V4"), ("n", "<u4"), ("motor", motor, (motors,)), ("reserve", "<u4", (4,))])
    head = b"\x00\x01\x00\x00" + struct.pack("<I", motors)
    block = payload_block(payloads)
    if block is not None and block.shape[1] == row.itemsize:  # every payload that long: all at once
        ok = (block[:, :8] == np.frombuffer(head, np.uint8)).all(axis=1)
        return ok, block[ok].view(row).reshape(-1)
    return _hand_cmd_columns_each(payloads, row, head)


def payload_block(payloads: list[bytes | None]) -> Any:
    """The payloads as one (payloads, length) uint8 array when they all have one length, else None."""
    import numpy as np

    if not payloads or None in payloads:
        return None
    lens = np.fromiter(map(len, payloads), dtype=np.int64, count=len(payloads))  # type: ignore[arg-type]
    if (lens != lens[0]).any() or not lens[0]:
        return None
    return np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(len(payloads), int(lens[0]))  # type: ignore[arg-type]


def _hand_cmd_columns_each(payloads: list[bytes | None], row: Any, head: bytes) -> tuple[Any, Any]:
    """:func:`hand_cmd_columns` payload by payload (any mix of lengths)."""
    import numpy as np

    ok = np.fromiter((p is not None and len(p) == row.itemsize and p[:8] == head for p in payloads), bool,
                     count=len(payloads))
    data = b"".join(p for p, good in zip(payloads, ok) if good)  # type: ignore[misc]
    return ok, np.frombuffer(data, dtype=row)


_UNREAD = object()


def hand_state_columns(payloads: list[bytes | None], motors: int, block: Any = _UNREAD) -> tuple[Any, Any, Any]:
    """HandState_ payloads as numpy columns (see :func:`hand_cmd_columns`): ``(ok, rows,
    sensors)``, ``ok`` marking the common layout (CDR_LE, options 0, ``motors`` motor states, any
    number of pressure sensors, the length :func:`fast_hand_state` requires), ``rows`` the motor
    states of those (``motor["mode"|"q"]`` of shape (rows, motors)) and ``sensors`` their pressure
    sensor counts."""
    import numpy as np

    motor = np.dtype([("mode", "u1"), ("pad", "V3"), ("q", "<f4"), ("rest", "V48")])
    row = np.dtype([("hdr", "V4"), ("n", "<u4"), ("motor", motor, (motors,)), ("sensors", "<u4")])
    head = b"\x00\x01\x00\x00" + struct.pack("<I", motors)
    k = row.itemsize
    if block is _UNREAD:  # (``block``: the caller's payload_block of the same payloads)
        block = payload_block(payloads)
    if block is not None and block.shape[1] >= k:  # every payload that long: all at once
        length = block.shape[1]
        sensors = np.ascontiguousarray(block[:, k - 4:k]).view("<u4").reshape(-1).astype(np.int64)
        ok = (block[:, :8] == np.frombuffer(head, np.uint8)).all(axis=1) & (k + 104 * sensors + _TAIL == length)
        rows = np.ascontiguousarray(block[ok, :k]).view(row).reshape(-1)
        return ok, rows, rows["sensors"]
    return _hand_state_columns_each(payloads, row, head)


def _hand_state_columns_each(payloads: list[bytes | None], row: Any, head: bytes) -> tuple[Any, Any, Any]:
    """:func:`hand_state_columns` payload by payload (any mix of lengths)."""
    import numpy as np

    k = row.itemsize

    def common(p: bytes | None) -> bool:
        if p is None or len(p) < k or p[:8] != head:
            return False
        (sensors,) = struct.unpack_from("<I", p, k - 4)
        return k + 104 * sensors + _TAIL == len(p)
    ok = np.fromiter((common(p) for p in payloads), bool, count=len(payloads))
    rows = np.frombuffer(b"".join(p[:k] for p, good in zip(payloads, ok) if good), dtype=row)  # type: ignore[index]
    return ok, rows, rows["sensors"]


def hand_state_pressures(payloads: list[bytes], motors: int, sensors: int, block: Any = None, rows: Any = None) -> Any:
    """The ``pressure`` arrays of HandState_ payloads of the common layout with ``sensors``
    pressure sensors (:func:`hand_state_columns`), as float32 of shape (payloads, sensors, 12)."""
    import numpy as np

    press = np.dtype([("pressure", "<f4", (12,)), ("rest", "V56")])
    start = 8 + 56 * motors + 4
    end = start + press.itemsize * sensors
    if block is not None and rows is not None:  # the rows ``rows`` of the caller's payload_block, not payloads
        got = np.ascontiguousarray(block[rows, start:end])
        return got.view(press).reshape(len(rows), sensors)["pressure"]
    block = payload_block(payloads)
    if block is not None and block.shape[1] >= end:  # every payload that long: all at once
        data = np.ascontiguousarray(block[:, start:end]).tobytes()
    else:
        data = b"".join(p[start:end] for p in payloads)
    return np.frombuffer(data, dtype=press).reshape(len(payloads), sensors)["pressure"]
