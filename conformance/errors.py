"""Errors by whose fault (layer 0: imports nothing of the project's).

Every error the harness raises on purpose says whose fault it is, so the command line (one
mapping, in ``conformance.cli.main``) never reports one party's fault as another's:

- :class:`UserError`: the user's own input is wrong (an option, an IUT spec, the
  ``[tool.dex3-conformance]`` table, a profile, a ``--case`` token, a check selection, a vector
  directory, a capture file): nothing is judged, exit 2. A ``ValueError`` too, for callers that
  catch that.
- :class:`SafetyRefusal`: the harness refused something that could reach a robot (DDS domain 0, a
  non-loopback network, a serial line it did not make, a command outside the safety envelope
  towards hardware) because ``--allow-hardware`` was not given or does not cover it: exit 2,
  nothing was started. A ``ValueError`` too.
- :class:`HarnessBug`: the harness found itself inconsistent (its own reference, data or
  bookkeeping): exit 4 with the traceback, never the user's mistake and never a verdict on the IUT.
  Any other exception that reaches ``main`` is treated the same way.

The IUT's faults are not here: ``IutUnreachable`` (exit 3) and the verdicts (exit 1) live with the
IUT interface.
"""

from __future__ import annotations


class UserError(ValueError):
    """The user's own input is wrong: a configuration or usage error (CLI exit 2)."""


class SafetyRefusal(ValueError):
    """Refused because it could reach real hardware without ``--allow-hardware`` (CLI exit 2)."""


class HarnessBug(RuntimeError):
    """The harness contradicts itself: a bug to report, not the user's or the IUT's fault (exit 4)."""
