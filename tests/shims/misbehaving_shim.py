"""A shim that answers correctly (echo results) until request number --on, then misbehaves.

Usage: misbehaving_shim.py MODE [--on N] [--once MARKER]

MODE: ok | crash | segv | hang | garbage | wrong-id | twice | twice-late | missing-ok | partial |
stderr-flood.
Requests are counted from 1 per process, hello included. With --once, the shim misbehaves only if
MARKER does not exist yet and creates it, so a restarted shim behaves: tests then see exactly one
failure. Deliberately standalone (no conformance imports) so it starts in milliseconds.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time


def reply(obj: dict) -> None:
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def main() -> int:
    mode = sys.argv[1]
    on = int(sys.argv[sys.argv.index("--on") + 1]) if "--on" in sys.argv else 3
    marker = sys.argv[sys.argv.index("--once") + 1] if "--once" in sys.argv else None
    for count, line in enumerate(sys.stdin, 1):
        req = json.loads(line)
        rid, op = req["id"], req["op"]
        good = {"id": rid, "ok": True, "result": (
            {"name": "misbehaving", "version": "0", "ops": ["echo"]} if op == "hello" else {"op": op, "n": count})}
        if op == "shutdown":
            reply(good)
            return 0
        armed = count == on and (marker is None or not os.path.exists(marker))
        if armed and marker is not None:
            open(marker, "w").close()
        if not armed:
            reply(good)
        elif mode == "crash":
            sys.stderr.write("misbehaving shim: exiting on purpose\n")
            sys.stderr.flush()
            return 3
        elif mode == "segv":
            os.kill(os.getpid(), signal.SIGSEGV)
        elif mode == "hang":
            time.sleep(60)
        elif mode == "garbage":
            sys.stdout.write("this is not json\n")
            sys.stdout.flush()
        elif mode == "wrong-id":
            reply({**good, "id": rid + 1000})
        elif mode == "twice":
            sys.stdout.write((json.dumps(good) + "\n") * 2)  # one write: both lines arrive together
            sys.stdout.flush()
        elif mode == "twice-late":
            reply(good)
            time.sleep(0.2)
            reply(good)
        elif mode == "missing-ok":
            reply({"id": rid, "result": {}})
        elif mode == "partial":
            sys.stdout.write(f'{{"id": {rid}, "ok": tr')
            sys.stdout.flush()
            time.sleep(60)
        elif mode == "stderr-flood":
            sys.stderr.write("x" * (1 << 20))  # far more than a pipe buffer
            sys.stderr.flush()
            reply(good)
        else:
            reply(good)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
