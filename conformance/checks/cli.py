"""The `run` verb: the main job.

Until the conformance suite lands (issue 5), `run` runs the reference codec's self-check; it is
already the command the README gives for the main job, so nothing a user types will change.
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run the conformance suite (default: against the built-in simulated hand)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from conformance.codec.cli import _selfcheck

    return _selfcheck(args)
