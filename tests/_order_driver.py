"""An independent hand driver, written from docs/dds.md and conformance/idl/unitree_hg.idl only
(its own declarations; nothing imported from the harness), for the type-verdict timing tests.

    python tests/_order_driver.py --domain N --side left --order writer-first|reader-first
        --delay S --state DECL [--cmd DECL] [--lifetime S] [--role driver|hand]

It publishes the seed's grip command (every joint mid-range, kp 1.5, kd 0.1, mode 0x10 + i) at
100 Hz on rt/dex3/<side>/cmd and has a HandState_ reader on rt/dex3/<side>/state. ``--order`` says
which endpoint it creates first and ``--delay`` how long it waits before creating the second.
Declarations (``--state`` for the reader, ``--cmd`` for the writer): ``ok`` (the robot's IDL),
``uint8`` (``types.uint8`` for ``octet``: TK_UINT8 on cyclonedds-python 0.11+), ``renamed`` (the
nested struct under another type name: only the complete identifier differs). With ``--role hand``
it is a hand instead: a HandCmd_ reader (``--cmd``) and a HandState_ writer (``--state``) that
publishes a resting state at 100 Hz. The Cyclone configuration comes from CYCLONEDDS_URI.
"""

# no `from __future__ import annotations`: cyclonedds-python resolves the field types at run time
import argparse
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct, types
from cyclonedds.idl import annotations as annotate
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

NS = "unitree_hg::msg::dds_::"
# joint limits (rad, IDL order) from the seed's example (maxTorqueLimits_* / minTorqueLimits_*)
LIMITS = {"left": ([-1.05, -0.724, 0.0, -1.57, -1.75, -1.57, -1.75], [1.05, 1.05, 1.75, 0.0, 0.0, 0.0, 0.0]),
          "right": ([-1.05, -1.05, -1.75, 0.0, 0.0, 0.0, 0.0], [1.05, 0.742, 0.0, 1.57, 1.75, 1.57, 1.75])}


def _motor_cmd(octet: object, name: str) -> type:
    @dataclass
    @annotate.final
    class M(IdlStruct, typename=name):
        mode: octet  # type: ignore[valid-type]
        q: types.float32
        dq: types.float32
        tau: types.float32
        kp: types.float32
        kd: types.float32
        reserve: types.uint32
    return M


def _hand_cmd(motor: type, name: str = NS + "HandCmd_") -> type:
    @dataclass
    @annotate.final
    class H(IdlStruct, typename=name):
        motor_cmd: types.sequence[motor]  # type: ignore[valid-type]
        reserve: types.array[types.uint32, 4]
    return H


def _hand_state(octet: object, motor_name: str) -> type:
    @dataclass
    @annotate.final
    class MotorState(IdlStruct, typename=motor_name):
        mode: octet  # type: ignore[valid-type]
        q: types.float32
        dq: types.float32
        ddq: types.float32
        tau_est: types.float32
        temperature: types.array[types.int16, 2]
        vol: types.float32
        sensor: types.array[types.uint32, 2]
        motorstate: types.uint32
        reserve: types.array[types.uint32, 4]

    @dataclass
    @annotate.final
    class Press(IdlStruct, typename=NS + "PressSensorState_"):
        pressure: types.array[types.float32, 12]
        temperature: types.array[types.float32, 12]
        lost: types.uint32
        reserve: types.uint32

    @dataclass
    @annotate.final
    class Imu(IdlStruct, typename=NS + "IMUState_"):
        quaternion: types.array[types.float32, 4]
        gyroscope: types.array[types.float32, 3]
        accelerometer: types.array[types.float32, 3]
        rpy: types.array[types.float32, 3]
        temperature: types.int16

    @dataclass
    @annotate.final
    class HandState(IdlStruct, typename=NS + "HandState_"):
        motor_state: types.sequence[MotorState]  # type: ignore[valid-type]
        press_sensor_state: types.sequence[Press]  # type: ignore[valid-type]
        imu_state: Imu  # type: ignore[valid-type]
        power_v: types.float32
        power_a: types.float32
        system_v: types.float32
        device_v: types.float32
        error: types.array[types.uint32, 2]
        reserve: types.array[types.uint32, 2]
    _PARTS[HandState] = (MotorState, Press, Imu)
    return HandState


_PARTS: dict[type, tuple[type, type, type]] = {}  # HandState_ -> its MotorState_, PressSensorState_, IMUState_


def _decl(kind: str) -> tuple[object, str]:
    """(octet type, nested struct's type name) of a declaration."""
    if kind == "ok":
        return types.byte, ""
    if kind == "uint8":
        return types.uint8, ""
    if kind == "renamed":
        return types.byte, "driver::"
    raise SystemExit(f"unknown declaration {kind!r}")


def _resting_state(hand_state: type) -> object:
    """A HandState_ at rest: 7 motors at 0 rad (FOC), 7 pressure arrays with the no-value 30000."""
    motor, press, imu = _PARTS[hand_state]
    return hand_state(
        motor_state=[motor(mode=0x10 | i, q=0.0, dq=0.0, ddq=0.0, tau_est=0.0, temperature=[30, 30], vol=24.0,
                           sensor=[0, 0], motorstate=0, reserve=[0, 0, 0, 0]) for i in range(7)],
        press_sensor_state=[press(pressure=[30000.0] * 12, temperature=[30.0] * 12, lost=0, reserve=0)
                            for _ in range(7)],
        imu_state=imu(quaternion=[1.0, 0.0, 0.0, 0.0], gyroscope=[0.0] * 3, accelerometer=[0.0] * 3,
                      rpy=[0.0] * 3, temperature=30),
        power_v=24.0, power_a=0.5, system_v=24.0, device_v=24.0, error=[0, 0], reserve=[0, 0])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--side", default="left")
    ap.add_argument("--order", choices=["writer-first", "reader-first"], default="writer-first")
    ap.add_argument("--delay", type=float, default=0.0)
    ap.add_argument("--cmd", default="ok")
    ap.add_argument("--state", default="ok")
    ap.add_argument("--lifetime", type=float, default=20.0)
    ap.add_argument("--role", choices=["driver", "hand"], default="driver")
    args = ap.parse_args()
    cmd_octet, cmd_prefix = _decl(args.cmd)
    state_octet, state_prefix = _decl(args.state)
    motor = _motor_cmd(cmd_octet, (cmd_prefix or NS) + "MotorCmd_")
    hand_cmd = _hand_cmd(motor)
    hand_state = _hand_state(state_octet, (state_prefix or NS) + "MotorState_")
    qos = Qos(Policy.Reliability.Reliable(100_000_000), Policy.History.KeepLast(8))
    dp = DomainParticipant(args.domain)
    limits = list(zip(*LIMITS[args.side]))
    msg = hand_cmd(motor_cmd=[motor(mode=0x10 | i, q=(lo + hi) / 2, dq=0.0, tau=0.0, kp=1.5, kd=0.1, reserve=0)
                              for i, (lo, hi) in enumerate(limits)], reserve=[0, 0, 0, 0])
    endpoints: list[object] = []

    cmd_topic, state_topic = f"rt/dex3/{args.side}/cmd", f"rt/dex3/{args.side}/state"
    if args.role == "hand":
        msg = _resting_state(hand_state)

    def make_writer() -> DataWriter:
        if args.role == "hand":
            return DataWriter(dp, Topic(dp, state_topic, hand_state), qos=qos)
        return DataWriter(dp, Topic(dp, cmd_topic, hand_cmd), qos=qos)

    def make_reader() -> DataReader:
        if args.role == "hand":
            return DataReader(dp, Topic(dp, cmd_topic, hand_cmd), qos=qos)
        return DataReader(dp, Topic(dp, state_topic, hand_state), qos=qos)

    first, second = (make_writer, make_reader) if args.order == "writer-first" else (make_reader, make_writer)
    endpoints.append(first())
    created_second = args.delay <= 0
    if created_second:
        endpoints.append(second())
    start = time.monotonic()
    end = start + args.lifetime
    while time.monotonic() < end:
        if not created_second and time.monotonic() - start >= args.delay:
            endpoints.append(second())
            created_second = True
        for e in endpoints:
            if isinstance(e, DataWriter):
                e.write(msg)
        time.sleep(0.01)


if __name__ == "__main__":
    main()
