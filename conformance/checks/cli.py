"""The ``run`` verb (the main job) and the ``checks`` verb (list the catalogue).

``dex3-conformance run`` with no arguments runs the suite against ``sim``: the built-in
simulated hand (until the DDS simulator lands, its codec served in-process). Exit codes: 0
conformant, 1 not conformant, 2 usage or configuration error, 3 IUT unreachable.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from conformance.adapters.sandbox import add_arguments as add_sandbox_arguments
from conformance.cli import EXIT_USAGE

HARDWARE_SCHEMES = ("dds", "serial")  # the adapters that take allow_hardware (docs/dds.md, docs/adapters.md)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="run the conformance suite (default: against the built-in simulated hand)",
                       description="Run the conformance suite against an implementation under test. Settings "
                       "may also come from [tool.dex3-conformance] in pyproject.toml (CWD upward).")
    p.add_argument("--iut", metavar="SPEC", help="implementation under test (default: sim); e.g. "
                   "python:MODULE:OBJECT, process:CMD, dds:role=hand,side=left,domain=N")
    p.add_argument("--iut-opt", action="append", default=None, metavar="KEY=VALUE", help="adapter option (repeatable)")
    p.add_argument("--allow-hardware", action="store_true",
                   help="let a dds: or serial: IUT leave the safety envelope (DDS domain 0, non-loopback networks, a "
                        "real serial device); the harness's commands then stay inside conformance.safety's envelope")
    add_sandbox_arguments(p)
    p.add_argument("--role", action="append", default=None, help="codec, bridge, controller, hand (repeatable or "
                   "comma-separated; default: what the IUT's adapter offers)")
    p.add_argument("--side", choices=["left", "right"], default=None, help="hand side (default left)")
    p.add_argument("--profile", default=None, help="scaling profile name or TOML path (default dex3)")
    p.add_argument("--accept", action="append", default=None, metavar="VARIANT",
                   help="a variant the IUT declares, e.g. rounding=nearest-even (repeatable)")
    p.add_argument("-k", dest="keyword", default=None, metavar="EXPR", help="select checks, pytest -k style")
    p.add_argument("--check", action="append", default=None, metavar="ID", help="run only this check (repeatable)")
    p.add_argument("--case", default=None, metavar="TOKEN", help="replay one case of the one --check")
    p.add_argument("--report-json", default=None, metavar="PATH")
    p.add_argument("--report-junit", default=None, metavar="PATH")
    p.add_argument("--report-html", default=None, metavar="PATH")
    p.add_argument("--vectors", default=None, metavar="DIR", help="golden vector directory (default ./vectors)")
    p.add_argument("--max-examples", type=int, default=None, help="Hypothesis examples per property check")
    p.add_argument("--seed", type=int, default=None, help="Hypothesis seed (reproducible generation)")
    p.add_argument("--no-shrink", action="store_true", help="report property failures unshrunk (quick triage)")
    p.add_argument("--color", choices=["auto", "always", "never"], default=None)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("-v", "--verbose", action="store_true", help="one line per check in the summary")
    p.set_defaults(func=_run)

    p = sub.add_parser("checks", help="list the conformance checks (the catalogue)")
    p.add_argument("-k", dest="keyword", default=None, metavar="EXPR")
    p.add_argument("--role", action="append", default=None)
    p.add_argument("--format", choices=["table", "json", "markdown"], default="table")
    p.set_defaults(func=_checks)


def _split(values: list[str] | None) -> list[str]:
    return [x.strip() for v in values or [] for x in v.split(",") if x.strip()]


def _fail(msg: str, code: int = EXIT_USAGE) -> int:
    print(f"dex3-conformance: {msg}", file=sys.stderr)
    return code


def _checks(args: argparse.Namespace) -> int:
    from conformance.checks.catalogue import CatalogueError, select

    try:
        specs = select(keyword=args.keyword, roles=_split(args.role))
    except CatalogueError as exc:
        return _fail(str(exc))
    if args.format == "json":
        print(json.dumps([{"id": s.id, "title": s.title, "area": s.area, "role": s.role, "clause": s.clause,
                           "level": s.level, "needs": list(s.needs), "kind": s.kind} for s in specs], indent=2))
    elif args.format == "markdown":
        from conformance.checks.docs import catalogue_table
        print(catalogue_table(specs))
    else:
        for s in specs:
            print(f"{s.id:<11} {s.level:<6} {s.role:<10} {s.clause:<12} {s.title}")
        print(f"{len(specs)} checks")
    return 0


def _bridge_program(iut: str) -> bool:
    """A bridge program the adapter launches with ``{profile}`` (``sim:bridge``, ``dds:role=bridge``)."""
    scheme, _, body = iut.partition(":")
    return (scheme == "sim" and body == "bridge") or (scheme == "dds" and "role=bridge" in body.split(",launch=")[0])


def _side(iut: str, side: str | None) -> str:
    """The run's hand: ``--side`` (or the config's), else the ``dds:`` spec's ``side=``, else left.
    A ``--side`` that contradicts the spec's ``side=`` is the user's mistake (exit 2)."""
    from conformance.suite.runner import SuiteUsageError

    spec_side = None
    scheme, _, body = iut.partition(":")
    if scheme == "dds":
        from conformance.adapters.dds_config import parse_body

        spec_side = parse_body(body).get("side")
    if side is not None and spec_side is not None and side != spec_side:
        raise SuiteUsageError(f"--side {side} contradicts the IUT spec's side={spec_side} (drop --side: the run "
                              "takes its side from the spec)")
    return side or spec_side or "left"


def settings_from(args: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    """Merge CLI options over [tool.dex3-conformance]; returns (RunSettings, extras)."""
    from conformance.adapters.spec import parse_options
    from conformance.shim.reference import parse_variant
    from conformance.suite.config import load_config
    from conformance.suite.runner import RunSettings

    cfg, _ = load_config()

    def pick(cli: Any, key: str, default: Any) -> Any:
        return cli if cli not in (None, []) else cfg.get(key, default)

    opts = dict(cfg.get("iut-options", {}))
    opts.update(parse_options(args.iut_opt or []))
    iut = pick(args.iut, "iut", "sim")
    if getattr(args, "allow_hardware", False) and iut.split(":", 1)[0] in HARDWARE_SCHEMES:
        opts["allow_hardware"] = True  # the transport's own opt-in; the other schemes reach no hardware
    accepts = tuple(pick(args.accept, "accept", []))
    for a in accepts:
        parse_variant(a)
    profile = pick(args.profile, "profile", "dex3")
    if profile != "dex3" and "profile" not in opts and _bridge_program(iut):
        opts["profile"] = profile  # the launched bridge's {profile}: the one the checks judge it by
    settings = RunSettings(
        iut=iut, iut_options=opts, profile=profile,
        side=_side(iut, pick(args.side, "side", None)), accepts=accepts, roles=tuple(_split(pick(args.role, "role", []))),
        max_examples=pick(args.max_examples, "max-examples", None), seed=pick(args.seed, "seed", None),
        case=args.case, vectors=pick(args.vectors, "vectors", None), shrink=not args.no_shrink)
    extras = {"keyword": pick(args.keyword, "k", None), "checks": _split(pick(args.check, "check", [])),
              "report_json": pick(args.report_json, "report-json", None),
              "report_junit": pick(args.report_junit, "report-junit", None),
              "report_html": pick(args.report_html, "report-html", None),
              "color": pick(args.color, "color", "auto")}
    return settings, extras


def _run(args: argparse.Namespace) -> int:
    from conformance.adapters.spec import IutSpecError, iut_error_exit, open_iut
    from conformance.checks.catalogue import CatalogueError
    from conformance.iut import IutUnreachable
    from conformance.shim.reference import VariantError
    from conformance.suite.cases import CaseTokenError
    from conformance.suite.config import ConfigError
    from conformance.suite.runner import SuiteUsageError
    from conformance.suite.select import SelectionError, choose_checks
    from conformance.suite.sim_fallback import ensure_sim_scheme

    try:
        settings, extras = settings_from(args)
        settings.context()  # the profile must load before anything is started
    except (ConfigError, VariantError, IutSpecError, SuiteUsageError) as exc:
        return _fail(str(exc))
    if settings.case is not None and len(extras["checks"]) != 1:
        return _fail("--case replays one case: give exactly one --check")
    ensure_sim_scheme()
    if settings.iut_options.get("allow_hardware"):
        from conformance.safety import ENVELOPE

        print(ENVELOPE.describe(), file=sys.stderr)
    try:
        iut = open_iut(settings.iut, **settings.iut_options)
    except (IutSpecError, IutUnreachable) as exc:
        return iut_error_exit(exc, "dex3-conformance")
    try:
        try:
            specs = choose_checks(iut, settings, extras["checks"], extras["keyword"])
        except (CatalogueError, SelectionError) as exc:
            return _fail(str(exc))
        return _run_selected(iut, specs, settings, extras, args)
    except (CaseTokenError, SuiteUsageError) as exc:
        return _fail(str(exc))
    except IutUnreachable as exc:
        return iut_error_exit(exc, "dex3-conformance")
    finally:
        iut.close()


def _run_selected(iut: Any, specs: list[Any], settings: Any, extras: dict[str, Any], args: argparse.Namespace) -> int:
    from conformance.report import html, json_report, junit
    from conformance.report.terminal import ProgressBar, render, use_colour
    from conformance.suite.runner import run_suite

    bar = ProgressBar(len(specs), sys.stderr, enabled=False if args.no_progress else None)
    report = run_suite(iut, specs, settings, progress=bar)
    for key, writer in (("report_json", json_report.write), ("report_junit", junit.write), ("report_html", html.write)):
        if extras[key]:
            try:
                writer(report, extras[key])
            except OSError as exc:
                return _fail(f"cannot write {extras[key]}: {exc.strerror}")
    sys.stdout.write(render(report, colour=use_colour(sys.stdout, extras["color"]), verbose=args.verbose))
    return report.exit_code()
