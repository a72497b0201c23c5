"""A cyclonedds-python peer with a WRONG (or right) declaration, for tests/test_dds_adapter.py.

    python tests/_dds_variant_peer.py DOMAIN VARIANT

Variants (all on the left hand's topics; CYCLONEDDS_URI must be set by the caller):

- ``legacy``     a hand on the pre-2025 layout (legacy HandCmd_ reader, legacy HandState_ writer);
- ``uint8``      a hand whose HandCmd_ reader declares ``mode`` as ``types.uint8`` (TK_UINT8);
- ``swapped``    a controller whose HandCmd_ has q and dq swapped;
- ``wrongname``  a controller whose HandCmd_ is the reference layout under another type name;
- ``besteffort`` a hand with the reference types whose state writer is BEST_EFFORT.

Writers publish at 50 Hz. The peer prints ``ready`` and exits at stdin EOF or after 30 s.
"""

# no `from __future__ import annotations`: cyclonedds-python resolves the field types at run time
import select
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct, types
from cyclonedds.idl import annotations as annotate
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from conformance.idl import legacy, variants
from conformance.idl.types import (
    HandCmd_,
    HandState_,
    MotorCmd_,
    make_hand_cmd,
    make_hand_state,
)


@dataclass
@annotate.final
class RenamedHandCmd_(IdlStruct, typename="unitree_hg.msg.dds_.HandCommand"):
    motor_cmd: types.sequence[MotorCmd_]
    reserve: types.array[types.uint32, 4]


RELIABLE = Qos(Policy.Reliability.Reliable(1_000_000_000), Policy.Durability.Volatile, Policy.History.KeepLast(8))
BEST_EFFORT = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(8))
CMD, STATE = "rt/dex3/left/cmd", "rt/dex3/left/state"


def main() -> int:
    domain, variant = int(sys.argv[1]), sys.argv[2]
    dp = DomainParticipant(domain)
    keep = []
    if variant == "legacy":
        keep.append(DataReader(dp, Topic(dp, CMD, legacy.LegacyHandCmd_), qos=RELIABLE))
        writer = DataWriter(dp, Topic(dp, STATE, legacy.LegacyHandState_), qos=RELIABLE)
        sample = legacy.make_legacy_hand_state()
    elif variant == "uint8":
        keep.append(DataReader(dp, Topic(dp, CMD, variants.Uint8HandCmd_), qos=RELIABLE))
        writer = DataWriter(dp, Topic(dp, STATE, HandState_), qos=RELIABLE)
        sample = make_hand_state(press_sensors=9)
    elif variant == "besteffort":
        keep.append(DataReader(dp, Topic(dp, CMD, HandCmd_), qos=RELIABLE))
        writer = DataWriter(dp, Topic(dp, STATE, HandState_), qos=BEST_EFFORT)
        sample = make_hand_state(press_sensors=9)
    elif variant == "swapped":
        writer = DataWriter(dp, Topic(dp, CMD, variants.SwappedHandCmd_), qos=RELIABLE)
        c = make_hand_cmd(q=0.1, kp=1.5)
        sample = variants.SwappedHandCmd_(
            motor_cmd=[variants.SwappedMotorCmd_(m.mode, m.dq, m.q, m.tau, m.kp, m.kd, m.reserve) for m in c.motor_cmd],
            reserve=c.reserve)
    elif variant == "wrongname":
        writer = DataWriter(dp, Topic(dp, CMD, RenamedHandCmd_), qos=RELIABLE)
        c = make_hand_cmd(q=0.1, kp=1.5)
        sample = RenamedHandCmd_(motor_cmd=c.motor_cmd, reserve=c.reserve)
    else:
        print(f"unknown variant {variant}", file=sys.stderr)
        return 2
    print("ready", flush=True)
    end = time.monotonic() + 30.0
    while time.monotonic() < end:
        writer.write(sample)
        ready, _, _ = select.select([sys.stdin], [], [], 0.02)
        if ready and not sys.stdin.readline():
            break
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
