"""``dex3-conformance fuzz --engine hypofuzz``: the verb's options and its run (the fuzz verb,
``conformance.cli.fuzz``, hands over here); the engine itself is ``conformance.fuzz.hypofuzz_engine``
(docs/fuzzing.md, "Continuous campaigns on HypoFuzz")."""

from __future__ import annotations

import argparse
import ipaddress
import json
import sys
from typing import Any

from conformance.fuzz import hypofuzz_engine as engine


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``fuzz`` verb's options for ``--engine hypofuzz``."""
    g = p.add_argument_group("--engine hypofuzz")
    g.add_argument("--workers", type=int, default=1, metavar="N", help="HypoFuzz worker processes (default 1)")
    g.add_argument("--dashboard-port", type=int, default=engine.DEFAULT_PORT, metavar="PORT",
                   help=f"the live dashboard's port (default {engine.DEFAULT_PORT}; 0: any free port, printed)")
    g.add_argument("--dashboard-host", default=engine.DEFAULT_HOST, metavar="ADDR",
                   help="the dashboard's address: loopback only (default 127.0.0.1; it has no authentication)")
    g.add_argument("--no-dashboard", action="store_true", help="run without the dashboard")
    g.add_argument("--op", action="append", default=[], metavar="OP",
                   help="--target codec: fuzz only these ops (repeatable; default all)")


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _usage(msg: str) -> int:
    from conformance.cli import EXIT_USAGE

    print(f"dex3-conformance fuzz --engine hypofuzz: {msg}", file=sys.stderr)
    return EXIT_USAGE


def _refused_options(args: argparse.Namespace) -> list[str]:
    given = {"--cases": args.cases is not None, "--seed": args.seed is not None, "--replay-db": args.replay_db,
             "--allow-hardware": args.allow_hardware, "--report-html": args.report_html is not None,
             "--steps": args.steps is not None, "--pace": args.pace is not None}
    return [k for k, v in given.items() if v]


def _check_database(spec: str) -> str | None:
    """Why the database cannot be used, or None."""
    if spec == "none":
        return "HypoFuzz keeps its corpus in the example database: --db none is not possible"
    if spec.startswith("redis://"):
        try:
            import redis
        except ImportError:
            return "--db redis://... needs the Python package redis (pip install 'dex3-conformance[fuzz]')"
        try:
            redis.Redis.from_url(spec, socket_timeout=5, socket_connect_timeout=5).ping()
        except Exception as exc:  # noqa: BLE001 - any client error: the database named cannot be used
            return f"cannot reach the example database {spec}: {exc}"
    return None


def run(args: argparse.Namespace, iut: str, iut_options: dict[str, Any]) -> int:
    """``dex3-conformance fuzz --engine hypofuzz ...`` (the ``fuzz`` verb's parsed arguments)."""
    from conformance.adapters.spec import IutSpecError
    from conformance.cli import EXIT_NONCONFORMANT, EXIT_OK, error_exit
    from conformance.errors import UserError
    from conformance.fuzz.findings import FindingStore
    from conformance.iut import IutUnreachable

    if args.target not in engine.ENGINE_TARGETS:
        why = ("each step of a hand program takes real time over DDS and HypoFuzz's shrinker re-runs "
               "hundreds of them: use --engine hypothesis (its own shrinker deletes steps)")
        return _usage(f"--target {args.target} is not fuzzed by HypoFuzz ({why})")
    refused = _refused_options(args)
    if refused:
        return _usage(f"{', '.join(refused)} do(es) not apply: HypoFuzz explores at random until --budget or "
                      "until stopped, and resumes from the database")
    if args.op and args.target != "codec":
        return _usage("--op selects codec ops: it needs --target codec")
    from conformance.strategies.requests import TARGET_OPS

    unknown = [o for o in args.op if o not in TARGET_OPS["codec"]]
    if unknown:
        return _usage(f"unknown codec op {unknown[0]!r} (known: {', '.join(TARGET_OPS['codec'])})")
    if args.workers < 1:
        return _usage("--workers must be at least 1")
    if not _loopback(args.dashboard_host):
        return _usage(f"--dashboard-host {args.dashboard_host}: the dashboard has no authentication, so it "
                      "listens on loopback only (view it from elsewhere through an ssh tunnel: ssh -L 9999:127.0.0.1:9999)")
    try:  # HypoFuzz is part of Hypothesis (hypothesis.extra.hypofuzz); its extra brings the packages it imports
        import hypothesis.extra.hypofuzz.entrypoint  # noqa: F401
        import hypothesis.extra.hypofuzz.hypofuzz  # noqa: F401
        if not args.no_dashboard:
            import hypothesis.extra.hypofuzz.dashboard.dashboard  # noqa: F401
    except ImportError as exc:
        return _usage(f"HypoFuzz needs the package {exc.name!r}: pip install 'dex3-conformance[fuzz]' "
                      "(or 'hypothesis[fuzz]')")
    store = FindingStore(args.findings)
    cfg = engine.HypofuzzConfig(iut=iut if args.target != "reader" else "",
                                reader=iut if args.target == "reader" else "",
                         iut_options=iut_options if args.target != "reader" else {},
                         database=args.db or "", profile=args.profile, accepts=list(args.accept), batch=args.batch,
                         timeout=args.timeout, findings=str(store.root.resolve()))
    problem = _check_database(cfg.resolved_database())
    if problem:
        return _usage(problem)
    try:  # the IUT once, here: unreachable is exit 3 before any worker starts
        engine.Harness(args.target, cfg).camp.close()
    except (IutSpecError, IutUnreachable) as exc:
        return error_exit(exc, "dex3-conformance fuzz")
    except UserError as exc:  # a bad option pairing; any other error is a harness bug (main: exit 4)
        return _usage(str(exc))
    result = engine.launch(cfg, args.target, args.op, args.workers, args.dashboard_host, args.dashboard_port,
                    not args.no_dashboard, args.budget)
    findings = result["findings"]
    if args.json:
        print(json.dumps(result))
    else:
        for f in findings:
            print(f["summary"])
            print(f"    replay: {f['replay']}")
        print(f"{result['cases']} cases in {result['seconds']:.1f} s on {args.workers} HypoFuzz worker(s) "
              f"({result['cases_per_s_per_worker']:,.0f}/s per worker), {len(findings)} finding(s)")
    return EXIT_NONCONFORMANT if findings else EXIT_OK
