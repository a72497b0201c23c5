#!/usr/bin/env python3
"""An example Dex3-1 hand driver on Cyclone DDS (cyclonedds-python), written from Unitree's
developer page: it holds every joint of one hand at mid-range (kp 1.5, kd 0.1, FOC, timeout
protection off) by publishing HandCmd_ on rt/dex3/<side>/cmd at --rate Hz.

    examples/python/driver.py --domain {domain} [--side {side}] [--cyclone {config}] [--rate 100] [--duration S]

`--cyclone` names the Cyclone XML to use (the harness's {config}); without it CYCLONEDDS_URI is
used as set (`dex3-conformance cyclone-config --domain N --export` prints the loopback one).
Run it by the suite:

    dex3-conformance run --side left --iut 'dds:role=controller,side=left,domain=42,launch=examples/python/driver.py \
        --domain {domain} --side {side} --cyclone {config}'   (one line)
"""

import argparse
import os
import signal
import sys
import time
from dataclasses import dataclass

# Joint limits in rad, IDL order (Unitree's maxTorqueLimits_* / minTorqueLimits_*, which are positions).
LIMITS = {
    "left": ([-1.05, -0.724, 0.0, -1.57, -1.75, -1.57, -1.75], [1.05, 1.05, 1.75, 0.0, 0.0, 0.0, 0.0]),
    "right": ([-1.05, -1.05, -1.75, 0.0, 0.0, 0.0, 0.0], [1.05, 0.742, 0.0, 1.57, 1.75, 1.57, 1.75]),
}
FOC = 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--side", choices=sorted(LIMITS), default="left")
    ap.add_argument("--cyclone", help="path of the Cyclone DDS XML config")
    ap.add_argument("--rate", type=float, default=100.0, help="commands per second (default 100)")
    ap.add_argument("--duration", type=float, default=None, help="stop after S seconds (default: until SIGTERM)")
    args = ap.parse_args()
    if args.domain == 0:
        ap.error("domain 0 is the robot's: this example never talks to a robot")
    if args.cyclone:
        os.environ["CYCLONEDDS_URI"] = "file://" + os.path.abspath(args.cyclone)

    # Imported after CYCLONEDDS_URI is settled: Cyclone reads it when the first participant is made.
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct, types
    from cyclonedds.idl import annotations as annotate
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    # The types of unitree_hg's IDL (unitree_sdk2): `octet` is types.byte, the structs are final.
    @dataclass
    @annotate.final
    class MotorCmd_(IdlStruct, typename="unitree_hg.msg.dds_.MotorCmd_"):
        mode: types.byte
        q: types.float32
        dq: types.float32
        tau: types.float32
        kp: types.float32
        kd: types.float32
        reserve: types.uint32

    @dataclass
    @annotate.final
    class HandCmd_(IdlStruct, typename="unitree_hg.msg.dds_.HandCmd_"):
        motor_cmd: types.sequence[MotorCmd_]
        reserve: types.array[types.uint32, 4]

    lo, hi = LIMITS[args.side]
    cmd = HandCmd_(motor_cmd=[MotorCmd_(mode=i | FOC << 4, q=(lo[i] + hi[i]) / 2, dq=0.0, tau=0.0, kp=1.5, kd=0.1,
                                        reserve=0) for i in range(7)], reserve=[0, 0, 0, 0])
    dp = DomainParticipant(args.domain)
    topic = Topic(dp, f"rt/dex3/{args.side}/cmd", HandCmd_)
    writer = DataWriter(dp, topic, qos=Qos(Policy.Reliability.Reliable(100_000_000), Policy.History.KeepLast(8)))

    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    period, t = 1.0 / args.rate, time.monotonic()
    end = None if args.duration is None else t + args.duration
    while not stop and (end is None or time.monotonic() < end):
        writer.write(cmd)
        t += period
        time.sleep(max(0.0, t - time.monotonic()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
