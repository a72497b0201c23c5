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
    parser = argparse.ArgumentParser(
        prog="dex3-conformance",
        description="Conformance, fuzzing and golden vectors for the Unitree Dex3-1 hand.",
    )
    parser.add_argument("--version", action=_Version, nargs=0,
                        help="print the harness version and the versions of its golden vector files, then exit")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    for name in _VERB_MODULES:
        importlib.import_module(name).register(sub)
    return parser


class _Version(argparse.Action):
    """``--version``: the harness and, per shipped vector file, its algorithm, test count and
    content digest (two installations judge alike only when these lines are equal)."""

    def __call__(self, parser: argparse.ArgumentParser, *_: object) -> None:
        from conformance import __version__
        from conformance.vectors.location import VectorsMissing, builtin_vector_dir, file_versions

        lines = [f"dex3-conformance {__version__}"]
        try:
            folder = builtin_vector_dir()
        except VectorsMissing as exc:
            lines.append(f"golden vectors: none ({exc})")
        else:
            lines.append(f"golden vectors ({folder}):")
            lines += [f"  {v['file']:<18} {v['algorithm']:<26} {v['tests']:>4} tests  sha256 {v['sha256']}"
                      for v in file_versions(folder)]
        print("\n".join(lines))
        parser.exit(0)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    from conformance.adapters import sandbox

    before = sandbox.policy()
    sandbox.set_policy(sandbox.policy_from_args(args))
    if getattr(args, "no_sandbox", False):
        print("dex3-conformance: --no-sandbox: launched IUT programs share this machine's network", file=sys.stderr)
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        return 130
    finally:
        sandbox.set_policy(before)  # in-process callers (tests, the plugin) keep their own policy
