"""The ``bridge`` verb: the reference firmware bridge (HandCmd_ over DDS in, RS485 frames out).

    dex3-conformance bridge --domain 42 --side left --tty /dev/pts/7 [--profile dex3] [--baud 4000000]
                            [--interface lo] [--duration S] [--allow-hardware]

Prints one JSON line when it is up (``{"event": "ready", ...}``: the tty is open and the DDS
reader exists) and one with its counters when it stops (SIGTERM, SIGINT, or after
``--duration`` seconds). Domain 0, non-loopback interfaces and a tty that is not a
pseudo-terminal (a real RS485 adapter) need ``--allow-hardware``. Exit 2 for a refused or bad
configuration.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any

from conformance.cli import EXIT_UNREACHABLE, EXIT_USAGE

# profile (name or path) -> frames function (conformance.sim.bridge.Frames); imported lazily so
# the CLI does not load Cyclone DDS for other verbs
MakeFrames = Callable[[str], Any]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--domain", type=int, required=True, help="DDS domain id (1..232; 0 needs --allow-hardware)")
    p.add_argument("--side", choices=["left", "right"], default="left")
    p.add_argument("--tty", required=True, help="the serial line to write the frames to (a pty unless --allow-hardware)")
    p.add_argument("--profile", default="dex3", help="scaling profile, name or path (default dex3)")
    p.add_argument("--baud", type=int, default=4_000_000, help="line rate (default 4000000, the Unitree RS485 bus)")
    p.add_argument("--interface", default="lo")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds (default: until killed)")
    p.add_argument("--allow-hardware", action="store_true",
                   help="allow domain 0, non-loopback interfaces and a tty that is not a pseudo-terminal")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bridge", help="run the reference firmware bridge: HandCmd_ over DDS in, RS485 frames out",
                       description=__doc__.split("\n\n")[0])
    add_arguments(p)
    p.set_defaults(func=_run, error_prefix="dex3-conformance bridge")


def _run(args: argparse.Namespace, make_frames: MakeFrames | None = None, name: str = "reference") -> int:
    import serial

    from conformance.cli.sim import serve_until_stopped
    from conformance.errors import SafetyRefusal, UserError
    from conformance.sim.bridge import BridgeNode

    try:
        frames = make_frames(args.profile) if make_frames is not None else None
        node = BridgeNode(args.domain, args.tty, side=args.side, profile=args.profile, baud=args.baud, frames=frames,
                          interface=args.interface, allow_hardware=args.allow_hardware)
    except (UserError, SafetyRefusal) as exc:  # a bad setting or profile, a line or network outside the envelope
        print(f"dex3-conformance bridge: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (OSError, serial.SerialException) as exc:
        print(f"dex3-conformance bridge: cannot open {args.tty}: {exc}", file=sys.stderr)
        return EXIT_UNREACHABLE
    return serve_until_stopped(node, lambda: {"bridge": name, "domain": args.domain, "side": args.side,
                                              "tty": args.tty, "profile": args.profile}, args.duration)


def main(argv: list[str] | None = None, make_frames: MakeFrames | None = None, name: str = "reference") -> int:
    """Run a bridge from command-line arguments with ``make_frames(profile)`` as its frames
    function (default: the reference's); the entry point of the bridge mutants
    (``python -m fixtures.mutants.bridge_wire_X --domain ...``)."""
    p = argparse.ArgumentParser(prog=name)
    add_arguments(p)
    return _run(p.parse_args(argv), make_frames, name)
