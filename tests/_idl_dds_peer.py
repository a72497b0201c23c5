"""A second cyclonedds-python process for tests/test_idl_dds.py (so samples and discovery really
cross loopback instead of staying inside one Cyclone instance).

    python tests/_idl_dds_peer.py DOMAIN write-cmd TOPIC   # HandCmd_ JSON on stdin line 1
    python tests/_idl_dds_peer.py DOMAIN read-cmd TOPIC    # prints one HandCmd_ as JSON
    python tests/_idl_dds_peer.py DOMAIN read-raw TOPIC    # prints one HandCmd_'s CDR as hex
    python tests/_idl_dds_peer.py DOMAIN announce          # writers of every layout, a state reader

CYCLONEDDS_URI must be set by the caller. Every wait is bounded (LIFETIME_S); ``write-cmd`` and
``announce`` exit when stdin reaches EOF, so the test decides how long the peer lives.
"""

import json
import select
import sys
import time

from cyclonedds._clayer import ddspy_take
from cyclonedds.core import InstanceState, Policy, Qos, SampleState, ViewState
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

from conformance.idl import legacy, variants
from conformance.idl.jsonmap import hand_cmd_from_json, hand_cmd_to_json
from conformance.idl.types import HandCmd_, HandState_

LIFETIME_S = 20.0
QOS = Qos(Policy.Reliability.Reliable(1_000_000_000), Policy.Durability.TransientLocal,
          Policy.History.KeepLast(1))
ANNOUNCED = {  # topic -> HandCmd_ declaration the writer uses
    "rt/dex3/left/cmd": HandCmd_,
    "dex3test/legacy/cmd": legacy.LegacyHandCmd_,
    "dex3test/uint8/cmd": variants.Uint8HandCmd_,
    "dex3test/swapped/cmd": variants.SwappedHandCmd_,
}
STATE_TOPIC = "rt/dex3/left/state"


def linger_until_eof(deadline: float) -> None:
    while time.monotonic() < deadline:
        ready, _, _ = select.select([sys.stdin], [], [], 0.1)
        if ready and not sys.stdin.readline():
            return


def main() -> int:
    domain, role = int(sys.argv[1]), sys.argv[2]
    deadline = time.monotonic() + LIFETIME_S
    dp = DomainParticipant(domain)
    if role == "write-cmd":
        msg = hand_cmd_from_json(json.loads(sys.stdin.readline()))
        writer = DataWriter(dp, Topic(dp, sys.argv[3], HandCmd_, qos=QOS), qos=QOS)
        writer.write(msg)
        print("written", flush=True)
        linger_until_eof(deadline)
        return 0
    if role in ("read-cmd", "read-raw"):
        reader = DataReader(dp, Topic(dp, sys.argv[3], HandCmd_, qos=QOS), qos=QOS)
        while time.monotonic() < deadline:
            if role == "read-cmd":
                got = reader.take(1)
                line = json.dumps(hand_cmd_to_json(got[0]), allow_nan=False) if got else None
            else:
                # The serialised sample as Cyclone delivered it, header included, undecoded.
                raw = ddspy_take(reader._ref, SampleState.Any | ViewState.Any | InstanceState.Any, 1)
                line = raw[0][0].hex() if raw and not isinstance(raw, int) else None
            if line:
                print(line, flush=True)
                time.sleep(0.3)  # let the writer see the ack before we disappear
                return 0
            time.sleep(0.02)
        return 3
    if role == "announce":
        keep = [DataWriter(dp, Topic(dp, t, cls, qos=QOS), qos=QOS) for t, cls in ANNOUNCED.items()]
        keep.append(DataReader(dp, Topic(dp, STATE_TOPIC, HandState_, qos=QOS), qos=QOS))
        print(f"guid {dp.guid}", flush=True)
        linger_until_eof(deadline)
        return 0
    print(f"unknown role {role!r}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
