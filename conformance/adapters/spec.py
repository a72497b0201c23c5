"""Open an implementation under test (IUT) from one spec string, pyserial-style.

Grammar (``SCHEME`` alone, or ``SCHEME:BODY``; only the first colon separates them)::

    sim                                   the project's simulated hands (default; conformance.sim)
    python:MODULE:OBJECT                  in-process object with handle(op, args)   (inprocess.py)
    process:CMD                           child process speaking the shim protocol   (process.py)
    serial:PATH | serial:pty              RS485 frames over a serial device or a pty (serial.py)
    dds:role=...,side=...,domain=N        Cyclone DDS participants                   (dds.py)

Options (timeouts, baud rate, capture file, ``allow_hardware``...) are keyword arguments of
:func:`open_iut`; each scheme's factory documents the ones it accepts and rejects the others with
:class:`IutSpecError`. On the command line they are ``--iut-opt KEY=VALUE``
(:func:`parse_options` turns those into keyword arguments; the command line adds the arguments
themselves).

Adding a scheme takes one entry: ``register_scheme("name", factory)`` at run time, or one line in
``_SCHEMES`` below naming ``"module:function"`` (imported only when the scheme is opened, so the
registry costs nothing for adapters that are not used). A factory is called as
``factory(body, **options)`` and returns an adapter (see ``conformance.iut``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable
from typing import Any

from conformance.errors import SafetyRefusal, UserError
from conformance.iut import AnswersShimOps

Factory = Callable[..., Any]

DEFAULT_SPEC = "sim"

# scheme -> factory, or "module:function" resolved on first use.
_SCHEMES: dict[str, Factory | str] = {
    "python": "conformance.adapters.inprocess:open_python",
    "process": "conformance.adapters.process:open_process",
    "serial": "conformance.adapters.serial:open_serial",
    # conformance.adapters.dds:open_dds, with the simulated hand the harness plays as role=controller
    "dds": "conformance.sim.adapter:open_dds",
    # the simulated hands (conformance.sim; the adapters never import it)
    "sim": "conformance.sim.adapter:open_sim",
}


class IutSpecError(UserError):
    """The spec string or its options are wrong: a configuration error (CLI exit code 2)."""


class HardwareRefused(IutSpecError, SafetyRefusal):
    """The spec or its options could reach real hardware (a robot's network, a serial line the harness did
    not make) without ``allow_hardware``: refused before anything is started (CLI exit code 2)."""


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


def is_bridge_program(spec: str) -> bool:
    """True for the bridge programs an adapter drives over DDS and a serial line: ``sim:bridge`` and
    ``dds:role=bridge,...`` (the specs whose launched bridge takes ``{profile}``)."""
    scheme, _, body = spec.strip().partition(":")
    if scheme == "sim":
        return body.strip() == "bridge"
    if scheme != "dds":
        return False
    items = body.split("launch=", 1)[0].split(",")  # launch= comes last and may hold anything
    return any(key.strip() == "role" and value.strip() == "bridge"
               for key, _, value in (item.partition("=") for item in items))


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
            raise HardwareRefused("allow_hardware is not an adapter option: pass --allow-hardware on the command line")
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
