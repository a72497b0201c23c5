"""One request for every shim operation, with valid arguments: a smoke round for any IUT.

Used by the adapter tests, the differential test between shims and ``bench/transport.py``.
The values are the examples of docs/iut-protocol.md, so every shim must answer them ``ok``.
"""

from __future__ import annotations

from typing import Any

Request = tuple[str, dict[str, Any]]


def _hand_cmd() -> dict[str, Any]:
    motors = [{"mode": 0x10 + i, "q": 0.25 * i, "dq": 0.0, "tau": 0.0, "kp": 1.5, "kd": 0.1, "reserve": 0}
              for i in range(7)]
    return {"motor_cmd": motors, "reserve": [0, 0, 0, 4294967295]}


def _hand_state() -> dict[str, Any]:
    motor = {"mode": 0x10, "q": 0.5, "dq": 0.0, "ddq": 0.0, "tau_est": 0.0, "temperature": [30, 31],
             "vol": 24.0, "sensor": [0, 0], "motorstate": 0, "reserve": [0, 0, 0, 0]}
    sensor = {"pressure": [100000.0] * 6 + [30000.0] * 6, "temperature": [25.0] * 12, "lost": 0, "reserve": 0}
    imu = {"quaternion": [1.0, 0.0, 0.0, 0.0], "gyroscope": [0.0] * 3, "accelerometer": [0.0, 0.0, 9.8125],
           "rpy": [0.0] * 3, "temperature": 40}
    return {"motor_state": [motor] * 7, "press_sensor_state": [sensor] * 7, "imu_state": imu,
            "power_v": 24.0, "power_a": 0.5, "system_v": 12.0, "device_v": 5.0, "error": [0, 0], "reserve": [0, 0]}


FRAME = "feee1000000000005f140000ff7fff7f1a318e9e"


def every_op_round() -> list[Request]:
    """(op, args) pairs covering every op but ``shutdown``; each must succeed on a full shim.

    The decode requests carry CDR made by the reference encoder from the encode requests' messages."""
    return [
        ("hello", {}),
        ("mode.pack", {"motor_id": 3, "status": 1, "timeout": 1}),
        ("mode.unpack", {"mode": 147}),
        ("crc32", {"data": "01000000020000000300000004000000"}),
        ("frame.encode", {"motor_id": 0, "status": 1, "timeout": 0, "tor_des": 0, "spd_des": 0,
                          "pos_des": 5215, "k_pos": 32767, "k_spd": 32767}),
        ("frame.decode", {"frame": FRAME}),
        ("scale.to_raw", {"profile": "dex3", "tau": 0.0, "dq": 0.0, "q": 1.0, "kp": 1.5, "kd": 0.1}),
        ("scale.from_raw", {"profile": "dex3", "tor_des": 0, "spd_des": 0, "pos_des": 5215, "k_pos": 100,
                            "k_spd": 100}),
        ("hand_cmd.encode", {"hand_cmd": _hand_cmd()}),
        ("hand_state.encode", {"hand_state": _hand_state()}),
        ("bridge.cmd_to_frames", {"profile": "dex3", "hand_cmd": _hand_cmd()}),
        ("hand_cmd.decode", {"cdr": _reference_cdr("hand_cmd", _hand_cmd())}),
        ("hand_state.decode", {"cdr": _reference_cdr("hand_state", _hand_state())}),
    ]


def _reference_cdr(kind: str, msg: dict[str, Any]) -> str:
    # The decode requests need valid CDR; the reference encoder makes it (and differential
    # tests then check another shim decodes what the reference encodes).
    from conformance.shim.reference import ReferenceHandler

    return ReferenceHandler().handle(f"{kind}.encode", {kind: msg})["cdr"]


def error_round() -> list[Request]:
    """Requests every shim must refuse, with the error kind the protocol prescribes."""
    return [
        ("frame.decode", {"frame": "00" * 20}),           # header
        ("frame.decode", {"frame": FRAME[:-2] + "00"}),   # crc
        ("frame.decode", {"frame": FRAME[:-2]}),          # length
        ("crc32", {"data": "000000"}),                    # length
        ("no.such.op", {}),                               # unsupported
        ("mode.pack", {"motor_id": 16, "status": 1, "timeout": 0}),  # range
    ]
