"""A launched "IUT" that looks at the network it was given, and nothing else (tests/test_sandbox.py).

Usage: net_probe.py OUT.json [ANY...]

It lists the interfaces the kernel shows it. If any is not loopback it writes that down and
exits 3 at once, having sent nothing. Only when loopback is all it can see does it try one UDP
datagram to Cyclone DDS's default discovery multicast group (239.255.0.1:7400), which inside a
namespace holding only ``lo`` must fail with "network unreachable". Standalone (no conformance
imports) so it starts in milliseconds.
"""

from __future__ import annotations

import json
import socket
import sys


def main() -> int:
    out = sys.argv[1]
    names = [name for _, name in socket.if_nameindex()]
    result: dict[str, object] = {"interfaces": names}
    if any(n != "lo" for n in names):
        result["refused"] = "an interface other than loopback is visible: sent nothing"
        with open(out, "w") as fh:
            json.dump(result, fh)
        return 3
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.sendto(b"probe", ("239.255.0.1", 7400))
            result["multicast"] = "sent"
        except OSError as exc:
            result["multicast"] = exc.strerror
            result["errno"] = exc.errno
    with open(out, "w") as fh:
        json.dump(result, fh)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
