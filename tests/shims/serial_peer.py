"""A serial-line peer for the serial adapter tests: opens a tty path with pyserial and follows a plan.

Usage: serial_peer.py TTY BAUD PLAN.json

PLAN is {"chunks": [[hex, delay_s], ...], "then": "exit" | "hold" | "echo" | "crash"}: each chunk
is written and flushed, then the peer sleeps delay_s (so chunks arrive as separate reads).
Afterwards it exits 0, holds the line open silently, echoes every byte it reads back, or exits 5.
"""

from __future__ import annotations

import json
import sys
import time

import serial


def main() -> int:
    path, baud, plan_path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    with open(plan_path) as fh:
        plan = json.load(fh)
    port = serial.Serial(path, baud, timeout=0.05)
    for hexdata, delay in plan.get("chunks", []):
        port.write(bytes.fromhex(hexdata))
        port.flush()
        if delay:
            time.sleep(delay)
    then = plan.get("then", "exit")
    if then == "hold":
        time.sleep(30)
    elif then == "echo":
        end = time.monotonic() + 30
        while time.monotonic() < end:
            data = port.read(4096)
            if data:
                port.write(data)
    elif then == "crash":
        sys.stderr.write("serial peer: crashing on purpose\n")
        return 5
    port.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
