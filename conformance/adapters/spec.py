"""Open an implementation under test (IUT) from one spec string, pyserial-style.

Grammar (``SCHEME`` alone, or ``SCHEME:BODY``; only the first colon separates them)::

    sim                                   the project's simulated hand (default; adapter pluggable)
    python:MODULE:OBJECT                  in-process object with handle(op, args)   (inprocess.py)
    process:CMD                           child process speaking the shim protocol   (process.py)
    serial:PATH | serial:pty              RS485 frames over a serial device or a pty (serial.py)
    dds:role=...,side=...,domain=N        Cyclone DDS participants (adapter pluggable)

Options (timeouts, baud rate, capture file, ``allow_hardware``...) are keyword arguments of
:func:`open_iut`; each scheme's factory documents the ones it accepts and rejects the others with
:class:`IutSpecError`. On the command line they are ``--iut-opt KEY=VALUE``
(:func:`parse_options` turns those into keyword arguments).

Adding a scheme takes one entry: ``register_scheme("name", factory)`` at run time, or one line in
``_SCHEMES`` below naming ``"module:function"`` (imported only when the scheme is opened, so the
registry costs nothing for adapters that are not used). A factory is called as
``factory(body, **options)`` and returns an adapter (see ``conformance.iut``).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Iterable
from typing import Any

from conformance.iut import AnswersShimOps, IutUnreachable

Factory = Callable[..., Any]

DEFAULT_SPEC = "sim"

# scheme -> factory, or "module:function" resolved on first use.
_SCHEMES: dict[str, Factory | str] = {
    "python": "conformance.adapters.inprocess:open_python",
    "process": "conformance.adapters.process:open_process",
    "serial": "conformance.adapters.serial:open_serial",
    # Pluggable: the DDS engineer provides conformance.adapters.dds:open_dds.
    "dds": "conformance.adapters.dds:open_dds",
    # Pluggable: the simulated hand's adapter, conformance.sim.adapter:open_sim.
    "sim": "conformance.sim.adapter:open_sim",
}


class IutSpecError(ValueError):
    """The spec string or its options are wrong: a configuration error (CLI exit code 2)."""


def register_scheme(name: str, factory: Factory | str, *, replace: bool = False) -> None:
    """Make ``name:...`` open with ``factory`` (a callable, or ``"module:function"``).

    Re-registering an existing scheme needs ``replace=True`` so two adapters never silently
    fight over one name."""
    if not name or not name.isidentifier():
        raise ValueError(f"scheme name must be an identifier, not {name!r}")
    if name in _SCHEMES and not replace:
        raise ValueError(f"scheme {name!r} is already registered")
    _SCHEMES[name] = factory


def schemes() -> list[str]:
    """The registered scheme names, in registration order."""
    return list(_SCHEMES)


def split_spec(spec: str) -> tuple[str, str]:
    """``"process:./shim --x"`` -> ``("process", "./shim --x")``; ``"sim"`` -> ``("sim", "")``."""
    spec = spec.strip()
    scheme, _, body = spec.partition(":")
    if not scheme:
        raise IutSpecError(f"empty IUT spec {spec!r}; expected one of {', '.join(_SCHEMES)}")
    return scheme, body


def _resolve(scheme: str) -> Factory:
    try:
        target = _SCHEMES[scheme]
    except KeyError:
        raise IutSpecError(f"unknown IUT scheme {scheme!r}; known: {', '.join(_SCHEMES)}") from None
    if callable(target):
        return target
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            raise IutSpecError(f"IUT scheme {scheme!r} is registered but its adapter {target} is not "
                               "available yet") from None
        raise
    factory = getattr(module, attr)
    _SCHEMES[scheme] = factory
    return factory


def open_iut(spec: str = DEFAULT_SPEC, **options: Any) -> AnswersShimOps:
    """Open the IUT ``spec`` names, with the scheme's ``options``.

    Raises :class:`IutSpecError` for a bad spec or option (nothing was started), and
    :class:`~conformance.iut.IutUnreachable` if the IUT could not be started or reached.
    The caller owns the adapter and must ``close()`` it (adapters are also context managers)."""
    scheme, body = split_spec(spec)
    return _resolve(scheme)(body, **options)


def parse_options(pairs: Iterable[str]) -> dict[str, Any]:
    """``["baud=115200", "capture=run.jsonl"]`` -> keyword arguments.

    Values that read as an int, a float or true/false become those; everything else stays text.
    ``allow_hardware`` is refused: only the ``--allow-hardware`` flag itself aims at hardware."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or not key.isidentifier():
            raise IutSpecError(f"IUT option {pair!r} is not KEY=VALUE")
        if key == "allow_hardware":
            raise IutSpecError("allow_hardware is not an adapter option: pass --allow-hardware on the command line")
        out[key] = _option_value(text.strip())
    return out


def _option_value(text: str) -> Any:
    low = text.lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def reject_unknown(scheme: str, options: dict[str, Any], known: Iterable[str]) -> None:
    """For factories: raise IutSpecError naming any option the scheme does not take."""
    extra = sorted(set(options) - set(known))
    if extra:
        raise IutSpecError(f"IUT scheme {scheme!r} does not take option(s) {', '.join(extra)}; "
                           f"it takes {', '.join(sorted(known)) or 'none'}")


def add_iut_arguments(parser: Any, *, default: str | None = DEFAULT_SPEC) -> None:
    """Add ``--iut SPEC``, ``--iut-opt KEY=VALUE`` (repeatable) and ``--allow-hardware`` to an
    argparse parser; :func:`open_iut_from_args` then opens what they name."""
    parser.add_argument("--iut", default=default, required=default is None, metavar="SPEC",
                        help=f"implementation under test: {', '.join(s + ':...' for s in _SCHEMES)}"
                             + (f" (default {default})" if default else ""))
    parser.add_argument("--iut-opt", action="append", default=[], metavar="KEY=VALUE",
                        help="an adapter option, e.g. timeout=0.5, baud=115200, launch='peer {tty}'")
    parser.add_argument("--allow-hardware", action="store_true",
                        help="allow real devices and networks (serial devices, DDS domain 0, non-loopback)")
    from conformance.adapters.sandbox import add_arguments

    add_arguments(parser)


def open_iut_from_args(args: Any, **extra: Any) -> AnswersShimOps:
    """open_iut from the arguments :func:`add_iut_arguments` added (``extra`` options win)."""
    options = parse_options(args.iut_opt)
    if args.allow_hardware:
        options["allow_hardware"] = True
    options.update(extra)
    return open_iut(args.iut, **options)


def iut_error_exit(exc: Exception, prefix: str) -> int:
    """What a verb does when its IUT cannot be opened or reached: print ``PREFIX: IUT unreachable:
    ...`` and return 3 for an :class:`~conformance.iut.IutUnreachable`, else (an
    :class:`IutSpecError`) print ``PREFIX: ...`` and return 2 (the usage exit code)."""
    from conformance.cli import EXIT_UNREACHABLE, EXIT_USAGE

    if isinstance(exc, IutUnreachable):
        print(f"{prefix}: IUT unreachable: {exc}", file=sys.stderr)
        return EXIT_UNREACHABLE
    print(f"{prefix}: {exc}", file=sys.stderr)
    return EXIT_USAGE
