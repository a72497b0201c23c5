"""The ``dex3-conformance`` command line: the wing on top of the library (nothing in the library
imports it).

One module per verb (or family of verbs) under ``conformance/cli/``: each module listed in
``_VERB_MODULES`` exposes ``register(subparsers)``, which adds its sub-commands and sets ``func``
on each parser. ``func(args)`` returns the process exit code. This module holds :func:`main` and
the argument helpers the verbs share (``--iut``/``--iut-opt``/``--allow-hardware``,
``--no-sandbox``).

Exit codes: 0 conformant / success, 1 not conformant / check failed, 2 usage or configuration
error (the user's: ``conformance.errors.UserError``) or a safety refusal
(``conformance.errors.SafetyRefusal``), 3 implementation under test unreachable (an IUT that was
reached and then broke the transport, where no verb turned that into a verdict, is 1), 4 a bug in the
harness itself (``conformance.errors.HarnessBug`` or any other exception: the traceback is
printed), 5 no MUST check failed but one stayed inconclusive: a timing the harness was too busy to
judge, even on the repeat (``conformance.suite.results.SuiteReport.exit_code``; docs/suite.md).
:data:`FAULTS` is the one mapping from error to exit code and message prefix; a verb raises, or
hands what it caught to :func:`error_exit`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback
from collections.abc import Sequence
from typing import Any

from conformance.adapters.spec import DEFAULT_SPEC
from conformance.errors import HarnessBug, SafetyRefusal, UserError
from conformance.iut import IutFailure, IutUnreachable
from conformance.suite.results import EXIT_INCONCLUSIVE  # noqa: F401 (the report decides it; listed here with the others)

EXIT_OK = 0
EXIT_NONCONFORMANT = 1
EXIT_USAGE = 2
EXIT_UNREACHABLE = 3
EXIT_INTERNAL = 4
EXIT_PIPE_CLOSED = 141  # 128 + SIGPIPE: what a shell reports for a command whose reader went away

PROG = "dex3-conformance"
# Whose fault -> (exit code, what the message says before the error's own text), first match wins.
# Anything else (a HarnessBug, or an exception nobody meant to raise) is the harness's: EXIT_INTERNAL.
FAULTS: tuple[tuple[type[BaseException], int, str], ...] = (
    (SafetyRefusal, EXIT_USAGE, ""),
    (UserError, EXIT_USAGE, ""),
    (IutUnreachable, EXIT_UNREACHABLE, "IUT unreachable: "),
    (IutFailure, EXIT_NONCONFORMANT, "the IUT failed: "),  # reached, and broke: a verdict no verb judged
)
INTERNAL = "internal error (a bug in the harness, not in your input or the IUT; please report it with the traceback above): "

# Modules that add verbs. Order is the order of `--help`.
_VERB_MODULES = [
    "conformance.cli.run",
    "conformance.cli.fuzz",
    "conformance.cli.tools",
    "conformance.cli.vectors",
    "conformance.cli.capture",
    "conformance.cli.sim",
    "conformance.cli.bridge",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dex3-conformance",
        description="Conformance, fuzzing and golden vectors for the Unitree Dex3-1 hand.",
    )
    parser.set_defaults(error_prefix=PROG)  # a verb may set its own (e.g. "dex3-conformance fuzz")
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


def error_exit(exc: BaseException, prefix: str = PROG) -> int:
    """Print ``PREFIX: `` and the message :data:`FAULTS` gives ``exc``, and return its exit code.
    An error of no party's fault listed there is the harness's: its traceback, then
    ``PREFIX: internal error (...)``, exit 4 (never 2: a bug is not the user's mistake)."""
    for kind, code, say in FAULTS:
        if isinstance(exc, kind):
            print(f"{prefix}: {say}{exc}", file=sys.stderr)
            return code
    traceback.print_exception(exc, file=sys.stderr)
    name = "" if isinstance(exc, HarnessBug) else f"{type(exc).__name__}: "
    print(f"{prefix}: {INTERNAL}{name}{exc}", file=sys.stderr)
    return EXIT_INTERNAL


def add_sandbox_arguments(parser: Any) -> None:
    """``--no-sandbox`` for a verb that may launch an IUT (see :func:`sandbox_policy`)."""
    parser.add_argument("--no-sandbox", action="store_true",
                        help="launch IUT programs on this machine's own network instead of a private network "
                             "namespace holding only loopback (for machines without namespaces)")


def sandbox_policy(args: Any) -> str:
    """``off`` with ``--allow-hardware`` (hardware runs need the real network) or ``--no-sandbox``,
    else ``on``: the rule the CLI applies to every verb."""
    return "off" if getattr(args, "allow_hardware", False) or getattr(args, "no_sandbox", False) else "on"


def add_iut_arguments(parser: Any, *, default: str | None = DEFAULT_SPEC) -> None:
    """Add ``--iut SPEC``, ``--iut-opt KEY=VALUE`` (repeatable) and ``--allow-hardware`` to an
    argparse parser; :func:`open_iut_from_args` then opens what they name."""
    from conformance.adapters.spec import schemes

    parser.add_argument("--iut", default=default, required=default is None, metavar="SPEC",
                        help=f"implementation under test: {', '.join(s + ':...' for s in schemes())}"
                             + (f" (default {default})" if default else ""))
    parser.add_argument("--iut-opt", action="append", default=[], metavar="KEY=VALUE",
                        help="an adapter option, e.g. timeout=0.5, baud=115200, launch='peer {tty}'")
    parser.add_argument("--allow-hardware", action="store_true",
                        help="allow real devices and networks (serial devices, DDS domain 0, non-loopback)")
    add_sandbox_arguments(parser)


def open_iut_from_args(args: Any, **extra: Any) -> Any:
    """open_iut from the arguments :func:`add_iut_arguments` added (``extra`` options win)."""
    from conformance.adapters.spec import open_iut, parse_options

    options = parse_options(args.iut_opt)
    if args.allow_hardware:
        options["allow_hardware"] = True
    options.update(extra)
    return open_iut(args.iut, **options)


def _stdout_reader_gone() -> bool:
    """Whether standard output is a pipe or socket whose reader has gone (poll reports an error
    or hang-up on it), as opposed to a BrokenPipeError from some other pipe."""
    import select

    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
    except (OSError, ValueError, AttributeError):  # no file descriptor behind stdout
        return False


def _pipe_closed() -> int:
    """Standard output's reader went away (``... | head``): stop quietly, as a command killed by
    SIGPIPE would. Not a harness bug; the output the reader wanted was written. Later writes (the
    interpreter flushes stdout at exit) go to /dev/null instead of raising again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no real file descriptor behind stdout (an in-process caller)
        pass
    return EXIT_PIPE_CLOSED


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    from conformance.adapters import sandbox

    before = sandbox.policy()
    sandbox.set_policy(sandbox_policy(args))
    if getattr(args, "no_sandbox", False):
        print("dex3-conformance: --no-sandbox: launched IUT programs share this machine's network", file=sys.stderr)
    try:
        code = int(args.func(args))
        sys.stdout.flush()  # inside the try: a pipe closed early shows here, not at the interpreter's exit
        return code
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError as exc:
        if _stdout_reader_gone():
            return _pipe_closed()
        return error_exit(exc, args.error_prefix)  # another pipe (an IUT's, say): not ours to hide
    except Exception as exc:  # whose fault it is decides the exit code: FAULTS
        return error_exit(exc, args.error_prefix)
    finally:
        sandbox.set_policy(before)  # in-process callers (tests, the plugin) keep their own policy
