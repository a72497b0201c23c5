"""The ``run`` verb (the main job) and the ``checks`` verb (list the catalogue).

``dex3-conformance run`` with no arguments runs the suite against ``sim``: the built-in
simulated hands (``conformance.sim``: over DDS, with the reference codec). Exit codes: 0
conformant, 1 not conformant, 2 usage or configuration error, 3 IUT unreachable, 4 a bug in the harness
(conformance.cli.FAULTS), 5 inconclusive (a MUST timing the harness was too busy to judge).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from conformance.cli import EXIT_USAGE, add_sandbox_arguments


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
    p.add_argument("--side", choices=["left", "right", "both"], default=None,
                   help="hand side (default left; both: a driver's commands for both hands, dds:role=controller)")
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


def _fail(msg: str, code: int = EXIT_USAGE) -> int:
    print(f"dex3-conformance: {msg}", file=sys.stderr)
    return code


def _checks(args: argparse.Namespace) -> int:
    from conformance.checks.catalogue import CatalogueError, select
    from conformance.suite.inputs import split_list

    try:
        specs = select(keyword=args.keyword, roles=split_list(args.role))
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


def settings_from(args: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    """The run's settings from its options over [tool.dex3-conformance] (conformance.suite.inputs,
    the one path the pytest plugin takes too); returns (RunSettings, extras)."""
    from conformance.suite.config import load_config
    from conformance.suite.inputs import RunInputs, run_settings

    cfg, _ = load_config()
    given = RunInputs(iut=args.iut, iut_opt=args.iut_opt or [], allow_hardware=args.allow_hardware,
                      role=args.role, side=args.side, profile=args.profile, accept=args.accept,
                      keyword=args.keyword, check=args.check, case=args.case, report_json=args.report_json,
                      report_junit=args.report_junit, report_html=args.report_html, vectors=args.vectors,
                      max_examples=args.max_examples, seed=args.seed, shrink=not args.no_shrink, color=args.color)
    return run_settings(given, cfg)


def _run(args: argparse.Namespace) -> int:
    """The suite against the IUT. A user's error (a bad option, spec, profile, --case or selection)
    and an unreachable IUT are raised to ``main``, which reports each by whose fault it is."""
    from conformance.adapters.spec import open_iut
    from conformance.suite.select import choose_checks

    settings, extras = settings_from(args)
    settings.context()  # the profile must load before anything is started
    if settings.case is not None and len(extras["checks"]) != 1:
        return _fail("--case replays one case: give exactly one --check")
    if settings.iut_options.get("allow_hardware"):
        from conformance.safety import ENVELOPE

        print(ENVELOPE.describe(), file=sys.stderr)
    iut = open_iut(settings.iut, **settings.iut_options)
    try:
        specs = choose_checks(iut, settings, extras["checks"], extras["keyword"])
        return _run_selected(iut, specs, settings, extras, args)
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
