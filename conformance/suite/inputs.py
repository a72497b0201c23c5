"""From what the user gave to a run's settings: one path, taken by ``dex3-conformance run`` and by
the pytest plugin (``pytest --dex3-iut``), so both judge an IUT under the same rules.

:class:`RunInputs` is what the user gave (``None``: not given); :func:`run_settings` merges it over
the ``[tool.dex3-conformance]`` table (``run`` passes the table, the plugin an empty one: its
options are its only input) and applies the rules:

- the IUT defaults to ``sim``, the profile to ``dex3``;
- ``--allow-hardware`` becomes the ``allow_hardware`` option of the transports that take it
  (``dds:``, ``serial:``); the other schemes reach no hardware;
- every ``--accept`` must name a known variant;
- a bridge program the adapter launches (``sim:bridge``, ``dds:role=bridge``) gets the run's
  profile as its ``{profile}`` (the ``profile`` option), so the bridge and the checks use one;
- the side is the one given, else the ``dds:`` spec's ``side=``, else left; a given side that
  contradicts the spec's is the user's mistake; ``both`` only for a ``dds:role=controller`` IUT.

Every refusal is a :class:`~conformance.errors.UserError` (exit 2).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

HARDWARE_SCHEMES = ("dds", "serial")  # the adapters that take allow_hardware (docs/dds.md, docs/adapters.md)


@dataclass(frozen=True)
class RunInputs:
    """What the user gave for a run (``None``/empty: not given, the configuration or default applies)."""

    iut: str | None = None
    iut_opt: Sequence[str] = ()  # KEY=VALUE
    allow_hardware: bool = False
    role: Sequence[str] | None = None  # each may be comma-separated
    side: str | None = None
    profile: str | None = None
    accept: Sequence[str] | None = None
    keyword: str | None = None
    check: Sequence[str] | None = None
    case: str | None = None
    report_json: str | None = None
    report_junit: str | None = None
    report_html: str | None = None
    vectors: str | None = None
    max_examples: int | None = None
    seed: int | None = None
    shrink: bool = True
    color: str | None = None


def split_list(values: Sequence[str] | None) -> list[str]:
    """``["codec,bridge", "hand"]`` -> ``["codec", "bridge", "hand"]``."""
    return [x.strip() for v in values or [] for x in v.split(",") if x.strip()]


def _side(iut: str, side: str | None) -> str:
    """The run's hand: ``side`` (given or the config's), else the ``dds:`` spec's ``side=``, else left.
    A side that contradicts the spec's ``side=`` is the user's mistake (exit 2)."""
    from conformance.suite.results import SuiteUsageError

    spec_side = role = None
    scheme, _, body = iut.partition(":")
    if scheme == "dds":
        from conformance.adapters.dds_config import parse_body

        items = parse_body(body)
        spec_side, role = items.get("side"), items.get("role")
    if side is not None and spec_side is not None and side != spec_side:
        raise SuiteUsageError(f"--side {side} contradicts the IUT spec's side={spec_side} (drop --side: the run "
                              "takes its side from the spec)")
    chosen = side or spec_side or "left"
    if chosen == "both" and role != "controller":
        raise SuiteUsageError("--side both judges a driver's commands for both hands: it needs a "
                              "dds:role=controller,side=both,... IUT (run a hand or a bridge once per side)")
    return chosen


def run_settings(given: RunInputs, config: Mapping[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
    """``given`` over ``config`` (a ``[tool.dex3-conformance]`` table, keys as written there):
    ``(RunSettings, extras)``, extras being the selection and output choices (``keyword``,
    ``checks``, ``report_json``, ``report_junit``, ``report_html``, ``color``)."""
    from conformance.adapters.spec import is_bridge_program, parse_options
    from conformance.shim.reference import parse_variant
    from conformance.suite.results import RunSettings

    cfg = config or {}

    def pick(value: Any, key: str, default: Any) -> Any:
        return value if value not in (None, [], ()) else cfg.get(key, default)

    opts = dict(cfg.get("iut-options", {}))
    opts.update(parse_options(given.iut_opt or []))
    iut = pick(given.iut, "iut", "sim")
    if given.allow_hardware and iut.split(":", 1)[0] in HARDWARE_SCHEMES:
        opts["allow_hardware"] = True  # the transport's own opt-in; the other schemes reach no hardware
    accepts = tuple(pick(given.accept, "accept", []))
    for a in accepts:
        parse_variant(a)
    profile = pick(given.profile, "profile", "dex3")
    if profile != "dex3" and "profile" not in opts and is_bridge_program(iut):
        opts["profile"] = profile  # the launched bridge's {profile}: the one the checks judge it by
    settings = RunSettings(
        iut=iut, iut_options=opts, profile=profile, side=_side(iut, pick(given.side, "side", None)),
        accepts=accepts, roles=tuple(split_list(pick(given.role, "role", []))),
        max_examples=pick(given.max_examples, "max-examples", None), seed=pick(given.seed, "seed", None),
        case=given.case, vectors=pick(given.vectors, "vectors", None), shrink=given.shrink)
    extras = {"keyword": pick(given.keyword, "k", None), "checks": split_list(pick(given.check, "check", [])),
              "report_json": pick(given.report_json, "report-json", None),
              "report_junit": pick(given.report_junit, "report-junit", None),
              "report_html": pick(given.report_html, "report-html", None),
              "color": pick(given.color, "color", "auto")}
    return settings, extras
