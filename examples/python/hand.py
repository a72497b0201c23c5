#!/usr/bin/env python3
"""An example Dex3-1 hand (a simulator) on Cyclone DDS (cyclonedds-python), written from Unitree's
developer page: it takes HandCmd_ on rt/dex3/<side>/cmd and publishes HandState_ on
rt/dex3/<side>/state at --rate Hz. Each joint in FOC with kp > 0 moves toward its commanded
position (first order, time constant 0.05 s, clamped to the joint limits); a motor whose last
command had the timeout bit (7) set and gets no command for 1 s stops and reports bit 7.

    examples/python/hand.py --domain {domain} [--side {side}] [--cyclone {config}] [--rate 500] [--duration S]

Run it by the suite:

    dex3-conformance run --iut 'dds:role=hand,side=left,domain=42,launch=examples/python/hand.py \\
        --domain {domain} --side {side} --cyclone {config}'   (one line)
"""

import argparse
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass

# Joint limits in rad, IDL order (Unitree's maxTorqueLimits_* / minTorqueLimits_*, which are positions).
LIMITS = {
    "left": ([-1.05, -0.724, 0.0, -1.57, -1.75, -1.57, -1.75], [1.05, 1.05, 1.75, 0.0, 0.0, 0.0, 0.0]),
    "right": ([-1.05, -1.05, -1.75, 0.0, 0.0, 0.0, 0.0], [1.05, 0.742, 0.0, 1.57, 1.75, 1.57, 1.75]),
}
MOTORS, SENSORS, CELLS = 7, 9, 12
TIME_CONSTANT_S, TIMEOUT_S = 0.05, 1.0
LOCK, FOC = 0, 1


class Joint:
    def __init__(self, index: int, lo: float, hi: float) -> None:
        self.index, self.lo, self.hi = index, lo, hi
        self.q = (lo + hi) / 2
        self.dq = 0.0
        self.target: float | None = None  # None: not driven (holds where it is)
        self.status = LOCK
        self.armed_at: float | None = None  # time of the last command with the timeout bit set
        self.timed_out = False

    def command(self, now: float, mode: int, q: float, kp: float) -> None:
        timeout_bit = mode >> 7 & 1
        if self.timed_out and timeout_bit:
            return  # "needs control bit 0 to clear": a command with bit 7 set is ignored
        self.timed_out = False
        self.status = mode >> 4 & 0x07
        self.armed_at = now if timeout_bit else None
        driven = self.status == FOC and kp > 0
        self.target = min(max(q, self.lo), self.hi) if driven else None

    def advance(self, now: float, dt: float) -> None:
        if self.armed_at is not None and now - self.armed_at >= TIMEOUT_S:
            self.timed_out, self.armed_at, self.target = True, None, None
        if self.target is None:
            self.dq = 0.0
            return
        q = self.target + (self.q - self.target) * math.exp(-dt / TIME_CONSTANT_S)
        self.q = min(max(q, self.lo), self.hi)
        self.dq = (self.target - self.q) / TIME_CONSTANT_S

    def mode_byte(self) -> int:
        return self.index | self.status << 4 | int(self.timed_out) << 7


def command_ok(msg) -> bool:
    """Whole commands only: 7 motors, mode id == index, LOCK or FOC, finite values, kp and kd >= 0."""
    if len(msg.motor_cmd) != MOTORS:
        return False
    for i, m in enumerate(msg.motor_cmd):
        values = (m.q, m.dq, m.tau, m.kp, m.kd)
        if m.mode & 0x0F != i or (m.mode >> 4 & 0x07) not in (LOCK, FOC):
            return False
        if not all(math.isfinite(v) for v in values) or m.kp < 0 or m.kd < 0:
            return False
    return True


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--side", choices=sorted(LIMITS), default="left")
    ap.add_argument("--cyclone", help="path of the Cyclone DDS XML config")
    ap.add_argument("--rate", type=float, default=500.0, help="HandState_ per second (default 500)")
    ap.add_argument("--duration", type=float, default=None, help="stop after S seconds (default: until SIGTERM)")
    args = ap.parse_args()
    if args.domain == 0:
        ap.error("domain 0 is the robot's: this example never talks to a robot")
    if args.cyclone:
        os.environ["CYCLONEDDS_URI"] = "file://" + os.path.abspath(args.cyclone)

    from cyclonedds.core import Listener, Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct, types
    from cyclonedds.idl import annotations as annotate
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    p = "unitree_hg.msg.dds_."  # the types of unitree_hg's IDL (unitree_sdk2); `octet` is types.byte

    @dataclass
    @annotate.final
    class MotorCmd_(IdlStruct, typename=p + "MotorCmd_"):
        mode: types.byte
        q: types.float32
        dq: types.float32
        tau: types.float32
        kp: types.float32
        kd: types.float32
        reserve: types.uint32

    @dataclass
    @annotate.final
    class HandCmd_(IdlStruct, typename=p + "HandCmd_"):
        motor_cmd: types.sequence[MotorCmd_]
        reserve: types.array[types.uint32, 4]

    @dataclass
    @annotate.final
    class MotorState_(IdlStruct, typename=p + "MotorState_"):
        mode: types.byte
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
    class PressSensorState_(IdlStruct, typename=p + "PressSensorState_"):
        pressure: types.array[types.float32, 12]
        temperature: types.array[types.float32, 12]
        lost: types.uint32
        reserve: types.uint32

    @dataclass
    @annotate.final
    class IMUState_(IdlStruct, typename=p + "IMUState_"):
        quaternion: types.array[types.float32, 4]
        gyroscope: types.array[types.float32, 3]
        accelerometer: types.array[types.float32, 3]
        rpy: types.array[types.float32, 3]
        temperature: types.int16

    @dataclass
    @annotate.final
    class HandState_(IdlStruct, typename=p + "HandState_"):
        motor_state: types.sequence[MotorState_]
        press_sensor_state: types.sequence[PressSensorState_]
        imu_state: IMUState_
        power_v: types.float32
        power_a: types.float32
        system_v: types.float32
        device_v: types.float32
        error: types.array[types.uint32, 2]
        reserve: types.array[types.uint32, 2]

    lo, hi = LIMITS[args.side]
    joints = [Joint(i, lo[i], hi[i]) for i in range(MOTORS)]
    lock = threading.Lock()

    def on_commands(reader) -> None:
        for msg in reader.take(N=64):
            if isinstance(msg, HandCmd_) and command_ok(msg):
                now = time.monotonic()
                with lock:
                    for j, m in zip(joints, msg.motor_cmd):
                        j.command(now, m.mode, m.q, m.kp)

    reliable = Qos(Policy.Reliability.Reliable(100_000_000), Policy.History.KeepLast(64))
    dp = DomainParticipant(args.domain)
    reader = DataReader(dp, Topic(dp, f"rt/dex3/{args.side}/cmd", HandCmd_), qos=reliable,  # noqa: F841 (kept alive)
                        listener=Listener(on_data_available=on_commands))
    writer = DataWriter(dp, Topic(dp, f"rt/dex3/{args.side}/state", HandState_), qos=reliable)

    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    period = 1.0 / args.rate
    t = last = time.monotonic()
    end = None if args.duration is None else t + args.duration
    while not stop and (end is None or time.monotonic() < end):
        now = time.monotonic()
        with lock:
            for j in joints:
                j.advance(now, now - last)
            motors = [MotorState_(mode=j.mode_byte(), q=j.q, dq=j.dq, ddq=0.0, tau_est=0.0, temperature=[30, 30],
                                  vol=24.0, sensor=[0, 0], motorstate=0, reserve=[0, 0, 0, 0]) for j in joints]
        last = now
        # Pressure: every cell a valid reading (>= 100000, Unitree's "valid values" floor).
        press = [PressSensorState_(pressure=[120000.0] * CELLS, temperature=[30.0] * CELLS, lost=0, reserve=0)
                 for _ in range(SENSORS)]
        imu = IMUState_(quaternion=[1.0, 0.0, 0.0, 0.0], gyroscope=[0.0] * 3, accelerometer=[0.0, 0.0, 9.81],
                        rpy=[0.0] * 3, temperature=30)
        writer.write(HandState_(motor_state=motors, press_sensor_state=press, imu_state=imu, power_v=24.0,
                                power_a=0.3, system_v=24.0, device_v=5.0, error=[0, 0], reserve=[0, 0]))
        t += period
        if t < time.monotonic() - 5 * period:
            t = time.monotonic()  # far behind: skip ticks rather than bunch them
        time.sleep(max(0.0, t - time.monotonic()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
