"""The ``dex3-conformance`` command line.

Each area of the product owns its verbs: a module listed in ``_VERB_MODULES`` exposes
``register(subparsers)``, which adds its sub-commands and sets ``func`` on each parser.
``func(args)`` returns the process exit code.

Exit codes: 0 conformant / success, 1 not conformant / check failed, 2 usage or configuration
error, 3 implementation under test unreachable.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

EXIT_OK = 0
EXIT_NONCONFORMANT = 1
EXIT_USAGE = 2
EXIT_UNREACHABLE = 3

# Modules that add verbs. Order is the order of `--help`.
_VERB_MODULES = [
    "conformance.checks.cli",
    "conformance.fuzz.cli",
    "conformance.codec.cli",
    "conformance.vectors.cli",
    "conformance.adapters.cli",
    "conformance.sim.cli",
    "conformance.sim.bridge_cli",
]


def build_parser() -> argparse.ArgumentParser:
    from conformance import __version__

    parser = argparse.ArgumentParser(
        prog="dex3-conformance",
        description="Conformance, fuzzing and golden vectors for the Unitree Dex3-1 hand.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    for name in _VERB_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        return 130
