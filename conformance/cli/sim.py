"""The ``sim`` verb: run the simulated hands on a DDS domain until stopped.

    dex3-conformance sim --domain 42 --side both --rate 500 [--state-topic seed|sdk|both]
                         [--time-constant 0.05] [--timeout 1.0] [--press-sensors 9] [--duration S]

Prints one JSON line when the participant is up (``{"event": "ready", ...}``) and one with the
counters when it stops (SIGTERM, SIGINT, or after ``--duration`` seconds); on stderr, the one
``export CYCLONEDDS_URI=...`` line a driver in another shell needs to join it. Domain 0 and
non-loopback interfaces need ``--allow-hardware`` (the network safety envelope, docs/dds.md).

    dex3-conformance cyclone-config --domain 42 [--interface lo] [--export]

prints the Cyclone XML the harness's own participants use on that domain (loopback, unicast
discovery), or with ``--export`` the shell line that puts it into ``CYCLONEDDS_URI``.
"""

from __future__ import annotations

import argparse
import json
import shlex
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any

from conformance.cli import EXIT_OK, EXIT_USAGE


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="run the simulated Dex3-1 hands on DDS (the reference IUT)",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--domain", type=int, required=True, help="DDS domain id (1..232; 0 needs --allow-hardware)")
    p.add_argument("--side", choices=["left", "right", "both"], default="both")
    p.add_argument("--rate", type=float, default=500.0, help="HandState_ rate per hand, Hz (default 500)")
    p.add_argument("--state-topic", default="seed",
                   help="seed (rt/dex3/<side>/state, default), sdk (rt/lf/dex3/<side>/state), both, or a {side} template")
    p.add_argument("--time-constant", type=float, default=0.05, help="first-order joint time constant, s (0.05)")
    p.add_argument("--timeout", type=float, default=1.0, help="timeout protection delay, s (1.0, the seed's)")
    p.add_argument("--press-sensors", type=int, default=None, help="pressure sensors per hand (default 9, A14)")
    p.add_argument("--interface", default="lo")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds (default: run until killed)")
    p.add_argument("--allow-hardware", action="store_true", help="allow domain 0 and non-loopback interfaces")
    p.set_defaults(func=_run, error_prefix="dex3-conformance sim")

    c = sub.add_parser("cyclone-config", help="print the loopback Cyclone DDS config a standalone driver or peer needs",
                       description="Print the Cyclone DDS XML the harness uses on a domain (loopback, unicast "
                                   "discovery to 127.0.0.1, multicast off), for CYCLONEDDS_URI.")
    c.add_argument("--domain", type=int, required=True, help="DDS domain id (1..232; 0 needs --allow-hardware)")
    c.add_argument("--interface", default="lo")
    c.add_argument("--export", action="store_true", help="print `export CYCLONEDDS_URI='<CycloneDDS>...'` instead")
    c.add_argument("--allow-hardware", action="store_true", help="allow domain 0 and non-loopback interfaces")
    c.set_defaults(func=_cyclone_config, error_prefix="dex3-conformance cyclone-config")


def export_line(config: str) -> str:
    """The shell line that puts ``config`` (inline XML) into ``CYCLONEDDS_URI``."""
    return f"export CYCLONEDDS_URI={shlex.quote(config)}"


def _cyclone_config(args: argparse.Namespace) -> int:
    from conformance.adapters.dds_config import check_network_envelope
    from conformance.errors import SafetyRefusal, UserError
    from conformance.idl.cyclone_config import loopback_config

    peers = ("127.0.0.1",)
    try:
        check_network_envelope(args.domain, args.interface, peers, allow_hardware=args.allow_hardware)
    except (UserError, SafetyRefusal) as exc:
        print(f"dex3-conformance cyclone-config: {exc}", file=sys.stderr)
        return EXIT_USAGE
    config = loopback_config(args.domain, args.interface, peers)
    print(export_line(config) if args.export else config)
    return EXIT_OK


def _run(args: argparse.Namespace) -> int:
    from conformance.errors import SafetyRefusal, UserError
    from conformance.sim.node import SimNode

    sides = ("left", "right") if args.side == "both" else (args.side,)
    try:
        node = SimNode(args.domain, sides=sides, rate_hz=args.rate, state_topic=args.state_topic,
                       time_constant_s=args.time_constant, timeout_s=args.timeout, press_sensors=args.press_sensors,
                       interface=args.interface, allow_hardware=args.allow_hardware)
    except (UserError, SafetyRefusal) as exc:  # a bad setting, or a network outside the envelope
        print(f"dex3-conformance sim: {exc}", file=sys.stderr)
        return EXIT_USAGE
    from conformance.idl.cyclone_config import loopback_config

    def ready() -> dict[str, Any]:
        print(f"dex3-conformance sim: a driver joins with: {export_line(loopback_config(args.domain, args.interface))}",
              file=sys.stderr, flush=True)
        return {"domain": args.domain, "rate_hz": args.rate,
                "hands": {h.params.side: {"cmd": h.cmd_topic, "state": list(h.state_topics)} for h in node.hands}}

    return serve_until_stopped(node, ready, args.duration)


def serve_until_stopped(node: Any, ready: Callable[[], dict[str, Any]], duration: float | None) -> int:
    """Print ``{"event": "ready", **ready()}``, run until SIGTERM, SIGINT or ``duration`` seconds,
    then close ``node`` and print ``{"event": "stopped", **node.stats()}`` (the sim and bridge verbs)."""
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    try:
        print(json.dumps({"event": "ready", **ready()}), flush=True)
        stop.wait(duration)
    finally:
        stats = node.stats()
        node.close()
    print(json.dumps({"event": "stopped", **stats}), flush=True)
    return EXIT_OK
