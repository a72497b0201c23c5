"""The ``fuzz`` verb: campaigns, ``fuzz replay ID``, ``fuzz list``; and ``vectors promote ID``.

Exit codes: 0 no finding (replay: the finding no longer reproduces), 1 findings (replay: it still
reproduces), 2 usage or configuration error, 3 IUT unreachable, 4 a bug in the harness.
"""

from __future__ import annotations

import argparse
import json
import sys

from conformance.cli import EXIT_NONCONFORMANT, EXIT_OK, EXIT_USAGE, add_sandbox_arguments


def parse_budget(text: str) -> float:
    """``--budget``/``--shrink-budget``: :func:`conformance.fuzz.inputs.parse_budget`, its error as argparse's."""
    from conformance.fuzz.inputs import FuzzUsageError
    from conformance.fuzz.inputs import parse_budget as parse

    try:
        return parse(text)
    except FuzzUsageError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fuzz", help="fuzz a codec, bridge or stream reader; replay findings",
                       description="Fuzz an IUT. Findings are saved with a one-line replay command.")
    p.add_argument("--iut", default=None, help="IUT spec (default: the in-process reference handler)")
    p.add_argument("--iut-opt", action="append", default=[], metavar="KEY=VALUE", help="adapter option")
    p.add_argument("--target", choices=["codec", "bridge", "reader", "hand"], default="codec",
                   help="hand: the stateful hand model against a hand over DDS (default IUT: sim)")
    p.add_argument("--engine", choices=["hypothesis", "atheris", "hypofuzz"], default="hypothesis")
    p.add_argument("--budget", type=parse_budget, default=None, help="time budget: 30s, 5m, 2h")
    p.add_argument("--cases", type=int, default=None, help="case budget")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--mode", choices=["ci", "nightly"], default="ci",
                   help="ci: derandomised, deterministic; nightly: exploration with the example database")
    p.add_argument("--findings", default=None, help="findings directory (default $DEX3_FINDINGS or .dex3-findings)")
    p.add_argument("--db", default=None, help="example database: a directory, redis://HOST:PORT/N, or none")
    p.add_argument("--profile", default="dex3")
    p.add_argument("--batch", type=int, default=64, help="cases run per drawn example")
    p.add_argument("--timeout", type=float, default=2.0, help="seconds before a silent IUT is a hang")
    p.add_argument("--replay-db", action="store_true", help="only replay the example database (no generation)")
    p.add_argument("--allow-hardware", action="store_true",
                   help="the IUT drives real motors: keep every command inside the safety envelope")
    add_sandbox_arguments(p)
    from conformance.cli._hypofuzz import add_arguments as add_hypofuzz_arguments

    add_hypofuzz_arguments(p)  # --workers, --dashboard-port/-host, --no-dashboard, --op
    p.add_argument("--side", choices=["left", "right"], default="left",
                   help="hand side (hardware envelope; the hand --target hand drives)")
    p.add_argument("--steps", type=int, default=None, help="--target hand: steps per example (default 8)")
    p.add_argument("--shrink-budget", type=parse_budget, default=30.0,
                   help="--target hand, and bridge programs: time to shrink a finding by deleting steps or commands "
                        "(default 30s; 0 none)")
    p.add_argument("--accept", action="append", default=[], metavar="VARIANT",
                   help="a declared variant, as for run (rounding=nearest-even, ...): its answers are no finding "
                        "(bridge programs: its frames are accepted too; repeatable)")
    p.add_argument("--pace", type=float, default=None, metavar="HZ",
                   help="--target bridge on a bridge program: send at most HZ commands per second (default: lockstep)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--report-html", metavar="PATH", default=None,
                   help="write an HTML summary: cases/s, distinct behaviours and findings over time, every "
                        "finding with its replay command (one offline file)")
    p.set_defaults(func=_campaign, error_prefix="dex3-conformance fuzz")
    fsub = p.add_subparsers(dest="fuzz_verb", metavar="ACTION")
    r = fsub.add_parser("replay", help="replay one finding over the same transport")
    r.add_argument("id")
    r.add_argument("--iut-override", default=None, help="replay against another IUT (e.g. the fixed build)")
    r.add_argument("--allow-hardware", action="store_true",
                   help="the finding was made on hardware: replay it there (a findings file alone never can)")
    add_sandbox_arguments(r)
    r.set_defaults(func=_replay, error_prefix="dex3-conformance fuzz replay")
    ls = fsub.add_parser("list", help="list the saved findings")
    ls.set_defaults(func=_list, error_prefix="dex3-conformance fuzz list")


def _campaign(args: argparse.Namespace) -> int:
    """A campaign. The user's errors (a bad option, spec, variant, profile or pairing of options)
    and an unreachable IUT are raised to ``main``, which reports each by whose fault it is."""
    from conformance.adapters.spec import parse_options
    from conformance.fuzz.campaign import Campaign, CampaignConfig
    from conformance.fuzz.campaign_base import DEFAULT_IUT
    from conformance.fuzz.inputs import TARGET_IUTS

    opts = parse_options(args.iut_opt)
    iut = args.iut or TARGET_IUTS.get(args.target, DEFAULT_IUT)
    if args.engine == "atheris":
        from conformance.fuzz.engine_atheris import run_atheris

        return run_atheris(args.target, iut=args.iut, budget_s=args.budget, runs=args.cases, seed=args.seed,
                           findings=args.findings)
    if args.engine == "hypofuzz":
        from conformance.cli._hypofuzz import run as run_hypofuzz

        return run_hypofuzz(args, iut, opts)
    if args.allow_hardware:
        from conformance.safety import ENVELOPE

        print(ENVELOPE.describe(), file=sys.stderr)
        from conformance.suite.inputs import HARDWARE_SCHEMES

        if args.iut and args.iut.split(":", 1)[0] in HARDWARE_SCHEMES:
            opts["allow_hardware"] = True  # the transport's own opt-in (domain 0, a real device)
    cfg = CampaignConfig(iut=iut, iut_options=opts, target=args.target, budget_s=args.budget, cases=args.cases,
                         seed=args.seed, mode=args.mode, findings=args.findings, database=args.db,
                         profile=args.profile, batch=args.batch, timeout=args.timeout,
                         replay_database_only=args.replay_db, hardware=args.allow_hardware,
                         side=args.side, steps=args.steps, shrink_s=args.shrink_budget,
                         accepts=tuple(args.accept), pace_hz=args.pace)
    camp = Campaign(cfg)
    result = camp.run()
    if args.report_html:
        from conformance.report import fuzz_html

        meta = {"iut": cfg.iut, "target": cfg.target, "engine": args.engine, "mode": cfg.mode, "seed": cfg.seed,
                "profile": cfg.profile, "budget": args.budget if args.budget is not None else args.cases,
                "cases": result.cases, "seconds": round(result.seconds, 2), "cases/s": round(result.cases_per_s),
                "behaviours": result.behaviours,
                "first finding after (s)": None if result.first_finding_s is None else round(result.first_finding_s, 2)}
        try:
            fuzz_html.write(args.report_html, meta, result.timeline, result.findings,
                            {f.id: f.replay_command(camp.store.root) for f in result.findings})
        except OSError as exc:
            print(f"dex3-conformance fuzz: cannot write {args.report_html}: {exc.strerror}", file=sys.stderr)
            return EXIT_USAGE
    if args.json:
        print(json.dumps({"cases": result.cases, "seconds": round(result.seconds, 3),
                          "cases_per_s": round(result.cases_per_s), "runs": result.runs,
                          "behaviours": result.behaviours,
                          "first_finding_s": None if result.first_finding_s is None
                          else round(result.first_finding_s, 3),
                          "findings": [{"id": f.id, "class": f.cls, "signature": f.signature,
                                        "replay": f.replay_command(camp.store.root)} for f in result.findings]}))
    else:
        for f in result.findings:
            print(f.summary())
            print(f"    replay: {f.replay_command(camp.store.root)}")
        first = "" if result.first_finding_s is None else f", the first after {result.first_finding_s:.2f} s"
        print(f"{result.cases} cases in {result.seconds:.1f} s ({result.cases_per_s:,.0f}/s), "
              f"{len(result.findings)} finding(s){first}, {result.behaviours} behaviours")
    return EXIT_NONCONFORMANT if result.findings else EXIT_OK


def _replay(args: argparse.Namespace) -> int:
    from conformance.cli import error_exit
    from conformance.fuzz.campaign import replay
    from conformance.fuzz.findings import FindingStore
    from conformance.iut import IutUnreachable

    store = FindingStore(args.findings)
    try:
        finding = store.load(args.id)
    except KeyError as exc:
        print(f"dex3-conformance fuzz replay: {exc.args[0]}", file=sys.stderr)
        return EXIT_USAGE
    try:
        obs = replay(finding, args.iut_override, allow_hardware=args.allow_hardware)
    except IutUnreachable as exc:
        return error_exit(exc, "dex3-conformance fuzz replay")
    print(finding.summary())
    if obs.flag is None:
        print(f"does not reproduce on {args.iut_override or finding.iut}: the IUT now agrees with the reference")
        return EXIT_OK
    same = obs.flag.signature == finding.signature
    print(f"{'reproduces' if same else 'fails differently'}: [{obs.flag.cls.value}] {obs.flag.signature}")
    print(f"    {obs.flag.detail}")
    return EXIT_NONCONFORMANT


def _list(args: argparse.Namespace) -> int:
    from conformance.fuzz.findings import FindingStore

    store = FindingStore(args.findings)
    for f in store.all():
        print(f"{f.id}  {f.iut}  {f.summary()}")
    return EXIT_OK
