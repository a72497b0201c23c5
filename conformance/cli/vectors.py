"""``dex3-conformance vectors generate | verify | history | promote``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from conformance.cli import EXIT_NONCONFORMANT, EXIT_OK, EXIT_UNREACHABLE, EXIT_USAGE, add_sandbox_arguments
from conformance.errors import UserError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("vectors", help="golden test vectors: generate, verify (reference or IUT), history")
    vsub = p.add_subparsers(dest="vectors_verb", metavar="ACTION", required=True)

    g = vsub.add_parser("generate", help="rewrite the vector files, schemas and tcId registry (deterministic)")
    g.add_argument("--out", type=Path, default=None, help="output directory (default: vectors; required with "
                                                          "--profile)")
    g.add_argument("--from", dest="previous", type=Path, default=None,
                   help="directory whose meta/tcids.json gives the existing ids and whose meta/promoted.json the "
                        "promoted fuzz findings (default: vectors if it exists, "
                        "else --out)")
    g.add_argument("--profile", metavar="PROFILE", default=None,
                   help="write the vectors for this scaling profile (a shipped name or a TOML file) into --out "
                        "(required): its profile-dependent files (scaling, bridge) generated with its name, source "
                        "and TOML digest, the other files copied from the project's vectors")
    g.set_defaults(func=_generate, error_prefix="error")

    v = vsub.add_parser("verify", help="check vector files against their schemas and the reference codec, "
                                       "or run them against an IUT")
    v.add_argument("files", nargs="*", type=Path, help="vector files (default: every vector file in --dir)")
    v.add_argument("--dir", type=Path, default=None,
                   help="vector directory (default: the vectors shipped with the harness); a relative FILE is "
                        "read from it when given")
    v.add_argument("--iut", metavar="SPEC", help="run the vectors against this implementation under test "
                                                 "(e.g. python:MODULE:OBJECT, process:CMD)")
    v.add_argument("--iut-opt", action="append", default=[], metavar="KEY=VALUE", help="adapter option")
    add_sandbox_arguments(v)
    v.add_argument("--reader", metavar="python:MODULE:CLASS", default=None,
                   help="run the stream vectors (stream.json) against this Python stream reader class "
                        "(feed(bytes) -> events, close() -> events, as conformance.codec.reader.FrameReader)")
    v.add_argument("--profile", metavar="PROFILE", default=None,
                   help="the scaling profile (shipped name or TOML file) the profile-dependent files were generated "
                        "for; a file generated for another profile is refused (default: the shipped profile each "
                        "file names)")
    v.set_defaults(func=_verify, error_prefix="error")

    h = vsub.add_parser("history", help="hold the vector files against their previous version in git "
                                        "(tcId stability, errata)")
    h.add_argument("--dir", type=Path, default=Path("vectors"))
    h.set_defaults(func=_history, error_prefix="error")

    pr = vsub.add_parser("promote", help="turn a saved fuzz finding into a golden vector with a new tcId",
                         description="Append the finding to meta/promoted.json of your own vector directory "
                                     "(--vectors, made from the built-in vectors if needed) and regenerate it: "
                                     "the finding's request becomes a test of its op's vector file, expected values "
                                     "from the reference codec, flag FuzzFinding. Idempotent. Then: run --vectors DIR.")
    pr.add_argument("id", nargs="?", help="finding id (a unique prefix is enough)")
    pr.add_argument("--list", action="store_true", help="list the saved findings and what promoting each would do")
    pr.add_argument("--findings", default=None, help="findings directory (default $DEX3_FINDINGS or .dex3-findings)")
    pr.add_argument("--vectors", "--dir", dest="vectors", type=Path, default=Path("vectors"),
                    help="your vector directory to promote into, made if needed (default: ./vectors, which "
                         "must not be the harness's own: in its checkout give another)")
    pr.set_defaults(func=_promote, error_prefix="error")


def _load_profile(arg: str | None) -> object:
    """The profile of ``--profile``, or None; a ProfileError (a UserError, exit 2) names what is wrong."""
    if arg is None:
        return None
    from conformance.codec.scaling import load_profile

    return load_profile(arg)


def _generate(args: argparse.Namespace) -> int:
    from conformance.vectors.generate import generate
    from conformance.vectors.registry import FILE_NAME

    if args.profile is not None:
        return _generate_profile(args)
    args.out = args.out or Path("vectors")
    previous = args.previous
    if previous is None:
        previous = Path("vectors") if (Path("vectors") / FILE_NAME).is_file() else args.out
    for path in generate(args.out, previous):
        print(path)
    return EXIT_OK


def _generate_profile(args: argparse.Namespace) -> int:
    from conformance.vectors.generate import generate_profile
    from conformance.vectors.location import VectorsMissing, builtin_vector_dir
    from conformance.vectors.registry import FILE_NAME

    if args.out is None:
        print("error: vectors generate --profile needs --out DIR (the project's own vectors/ holds the shipped "
              "profiles' files only)", file=sys.stderr)
        return EXIT_USAGE
    try:
        profile = _load_profile(args.profile)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    try:
        source = args.previous or builtin_vector_dir()
    except VectorsMissing as exc:
        print(f"error: {exc}; give --from DIR", file=sys.stderr)
        return EXIT_USAGE
    if not (source / FILE_NAME).is_file():
        print(f"error: no project vector directory to copy the profile-independent files from "
              f"({source or 'none found'}); give --from DIR", file=sys.stderr)
        return EXIT_USAGE
    try:
        written = generate_profile(profile, args.out, source)  # type: ignore[arg-type]
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    for path in written:
        print(path)
    return EXIT_OK


def _files(args: argparse.Namespace) -> list[Path] | None:
    from conformance.vectors.location import VectorDirError, vector_dir
    from conformance.vectors.verify import vector_files

    if args.files:
        if args.dir is None:
            return list(args.files)
        return [f if f.is_absolute() else args.dir / f for f in args.files]
    try:
        args.dir = vector_dir(args.dir)
    except VectorDirError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return None
    return vector_files(args.dir)


def _verify(args: argparse.Namespace) -> int:
    from conformance.vectors.verify import format_table, verify_iut, verify_reference

    files = _files(args)
    if not files:
        if files is not None:
            print(f"error: no vector files in {args.dir}", file=sys.stderr)
        return EXIT_USAGE
    try:
        profile = _load_profile(args.profile)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if profile is None:
        from conformance.vectors.verify import user_profile_files

        users = user_profile_files(files)
        if users:
            print(f"error: generated for a profile of your own: {', '.join(users)}; give its TOML with "
                  "--profile PATH", file=sys.stderr)
            return EXIT_USAGE
    if profile is not None:
        from conformance.vectors.verify import ProfileRefused, refuse_other_profiles

        try:
            refuse_other_profiles(files, profile)  # type: ignore[arg-type]
        except ProfileRefused as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_USAGE
    if args.reader:
        if args.iut:
            print("error: give --iut or --reader, not both", file=sys.stderr)
            return EXIT_USAGE
        from conformance.adapters.inprocess import load_object
        from conformance.adapters.spec import IutSpecError, split_spec
        from conformance.iut import IutUnreachable
        from conformance.vectors.verify import verify_reader

        try:
            scheme, body = split_spec(args.reader)
            if scheme != "python":
                raise IutSpecError(f"--reader needs python:MODULE:CLASS, not {args.reader!r}")
            factory = load_object(body)
        except IutSpecError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        except IutUnreachable as exc:
            print(f"error: reader unreachable: {exc}", file=sys.stderr)
            return EXIT_UNREACHABLE
        reports = [verify_reader(p, factory) for p in files]
    elif not args.iut:
        reports = [verify_reference(p, profile) for p in files]  # type: ignore[arg-type]
    else:
        from conformance.adapters.spec import IutSpecError, open_iut, parse_options
        from conformance.cli import error_exit
        from conformance.iut import IutFailure, IutUnreachable

        try:
            iut = open_iut(args.iut, **parse_options(args.iut_opt))
        except (IutSpecError, IutUnreachable) as exc:
            return error_exit(exc, "error")
        try:
            try:
                ops = iut.hello().ops
            except (IutFailure, IutUnreachable) as exc:
                print(f"error: IUT unreachable (hello failed): {exc}", file=sys.stderr)
                return EXIT_UNREACHABLE
            reports = [verify_iut(p, iut, ops, profile, args.profile) for p in files]  # type: ignore[arg-type]
        finally:
            iut.close()
    print(format_table(reports))
    return EXIT_OK if all(r.ok for r in reports) else EXIT_NONCONFORMANT


def _history(args: argparse.Namespace) -> int:
    from conformance.vectors.history import check_history
    from conformance.vectors.verify import vector_files

    names = [p.name for p in vector_files(args.dir)]
    problems, notes = check_history(args.dir, names)
    for n in notes:
        print(f"note: {n}")
    for p in problems:
        print(f"FAIL {p}")
    print(f"{len(names)} files, {len(problems)} problems")
    return EXIT_NONCONFORMANT if problems else EXIT_OK


def _promote(args: argparse.Namespace) -> int:
    from conformance.fuzz.findings import FindingStore
    from conformance.vectors.promote import promote, source_dir, statuses
    from conformance.vectors.registry import FILE_NAME
    from conformance.vectors.verify import format_table, verify_reference

    store = FindingStore(args.findings)
    if not args.list and not args.id:
        print("error: vectors promote needs a finding ID (or --list)", file=sys.stderr)
        return EXIT_USAGE
    if args.vectors.exists() and not (args.vectors / FILE_NAME).is_file() and any(args.vectors.iterdir()):
        print(f"error: {args.vectors} is not a vector directory (no {FILE_NAME}) and not empty", file=sys.stderr)
        return EXIT_USAGE
    if args.list:
        found = store.all()
        if not found:
            print(f"no findings in {store.root}")
            return EXIT_OK
        rows = statuses(found, source_dir(args.vectors))
        for s in rows:
            print(f"{s.finding.id}  {s.state:<11}  {s.where()}  [{s.finding.cls}] {s.finding.signature}")
        count = {k: sum(1 for s in rows if s.state == k) for k in ("new", "promoted", "covered", "unsupported")}
        print(f"{len(rows)} finding{'' if len(rows) == 1 else 's'}: {count['new']} promotable, {count['promoted']} promoted, "
              f"{count['covered']} already covered, {count['unsupported']} not promotable")
        return EXIT_OK
    try:
        finding = store.load(args.id)
    except KeyError as exc:
        print(f"error: {exc.args[0]} (list them with: dex3-conformance vectors promote --list)", file=sys.stderr)
        return EXIT_USAGE
    try:
        st = promote(finding, args.vectors)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if st.state == "unsupported":
        print(f"error: cannot promote finding {finding.id}: {st.reason}", file=sys.stderr)
        return EXIT_USAGE
    if st.state == "covered":
        print(f"nothing promoted: {st.file} tcId {st.tc_id} already makes the same requests as finding {finding.id} "
              f"({args.vectors} holds the vectors that cover it)")
        return EXIT_OK
    if not st.written:
        print(f"finding {finding.id} is already promoted: {st.file} tcId {st.tc_id}")
        return EXIT_OK
    print(f"promoted finding {finding.id} to {st.file} tcId {st.tc_id} ({st.group}); "
          f"entry in {args.vectors / 'meta' / 'promoted.json'}, vectors regenerated")
    report = verify_reference(args.vectors / st.file, st.profile)
    print(format_table([report]))
    return EXIT_OK if report.ok else EXIT_NONCONFORMANT
