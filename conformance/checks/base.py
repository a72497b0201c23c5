"""What a check implementation is, and the registry that ties catalogue ids to implementations.

Checks are pure. A *codec* check (kinds ``cases`` and ``property``) turns an input into the args
of one shim request and judges the IUT's :class:`Outcome` against the reference's; the suite
runner does the calling. An *observation* check (kind ``observation``) judges a recorded
:class:`~conformance.checks.observation.Observation`. Neither does I/O.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from conformance.checks.compare import diff
from conformance.checks.verdict import Judgement, Verdict
from conformance.codec.scaling import ScalingProfile
from conformance.shim.outcome import Outcome


@dataclass(frozen=True)
class CheckContext:
    """What a run fixes for every check: the profile (and the name the IUT is told), the hand
    side, the variants the IUT declared acceptable (``rounding=nearest-even``...) and the
    catalogue's parameters (envelope, timing)."""

    profile: ScalingProfile
    profile_arg: str = "dex3"
    side: str = "left"
    accepts: tuple[str, ...] = ()
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Case:
    """One enumerated case: ``id`` is its --case token, ``args`` the request arguments, ``op``
    the shim op when it is not the check's own."""

    id: str
    args: dict[str, Any]
    op: str | None = None


class CodecCheck:
    """Base of codec/bridge checks over one shim op. Subclasses set ``op`` and provide
    ``cases(ctx)`` or ``strategy(ctx)``; they may override ``judge`` and ``diagnose``."""

    op: str = ""
    floats: str = "exact"
    batch: int = 8  # most inputs drawn into one pipelined batch (one Hypothesis example)

    def cases(self, ctx: CheckContext) -> list[Case]:
        # A catalogue entry of kind "cases" needs this; the runner never calls it otherwise.
        raise TypeError(f"{type(self).__name__} enumerates no cases: its catalogue kind must be 'property'")

    def strategy(self, ctx: CheckContext) -> Any:
        raise TypeError(f"{type(self).__name__} has no Hypothesis strategy: its catalogue kind must be 'cases'")

    def judge(self, args: dict[str, Any], expected: Outcome, got: Outcome,
              variants: dict[str, Outcome], ctx: CheckContext) -> Judgement:
        """Default: agree with the reference; else agree with a declared variant (acceptable)."""
        d = diff(expected, got, self.floats)
        if d is None:
            return Judgement.passed()
        for name, alt in variants.items():
            if diff(alt, got, self.floats) is None:
                return Judgement(Verdict.ACCEPTABLE, f"matches declared variant {name}", variant=name)
        return Judgement.failed(d, self.diagnose(args, expected, got, ctx))

    def diagnose(self, args: dict[str, Any], expected: Outcome, got: Outcome, ctx: CheckContext) -> str | None:
        """A known bug this wrong answer matches (``"CRC is zlib's CRC-32"``), if any."""
        return None


ObservationJudge = Callable[[Any, CheckContext], Any]

_CODEC: dict[str, CodecCheck] = {}
_OBSERVATION: dict[str, ObservationJudge] = {}


def codec_check(check_id: str) -> Callable[[type[CodecCheck]], type[CodecCheck]]:
    """Class decorator: register a CodecCheck subclass under a catalogue id."""
    def register(cls: type[CodecCheck]) -> type[CodecCheck]:
        if check_id in _CODEC:
            raise ValueError(f"{check_id} registered twice")
        _CODEC[check_id] = cls()
        return cls
    return register


def observation_check(check_id: str) -> Callable[[ObservationJudge], ObservationJudge]:
    """Function decorator: register ``fn(observation, ctx) -> ObservationVerdict``."""
    def register(fn: ObservationJudge) -> ObservationJudge:
        if check_id in _OBSERVATION:
            raise ValueError(f"{check_id} registered twice")
        _OBSERVATION[check_id] = fn
        return fn
    return register
