"""Capture verbs: ``capture validate FILE`` and ``capture replay FILE --iut SPEC``."""

from __future__ import annotations

import argparse
import json
import sys

from conformance.cli import EXIT_NONCONFORMANT, EXIT_OK, EXIT_USAGE


def register(sub: argparse._SubParsersAction) -> None:
    from conformance.cli import _pcap as pcap_cli
    from conformance.cli import add_iut_arguments

    p = sub.add_parser("capture", help="check or replay a capture file (docs/capture.md)")
    verbs = p.add_subparsers(dest="capture_verb", metavar="ACTION", required=True)

    v = verbs.add_parser("validate", help="check a capture offline: framing, CRCs, mode bytes, shim replies")
    v.add_argument("file")
    v.add_argument("--json", action="store_true", help="print the report as JSON")
    v.add_argument("--max-problems", type=int, default=50, help="problems to print (default 50)")
    pcap_cli.add_arguments(v)  # pcap/pcapng: docs/capture.md
    v.set_defaults(func=_validate, error_prefix="capture")
    from conformance.cli import _serial as serial_cli  # --serial on validate, export-pcapng, dissector

    serial_cli.register(v, verbs)

    r = verbs.add_parser("replay", help="send a capture's tx traffic to an IUT and compare the replies")
    r.add_argument("file")
    add_iut_arguments(r, default=None)
    r.add_argument("--max-diffs", type=int, default=20, help="differences to print (default 20)")
    r.set_defaults(func=_replay, error_prefix="capture replay")


def _load(path: str):  # -> (header, records, malformed) or None after printing why
    from conformance.capture import CaptureFormatError, read_capture

    try:
        return read_capture(path)
    except (OSError, CaptureFormatError, UnicodeDecodeError) as exc:
        print(f"capture: {path}: {exc}", file=sys.stderr)
        return None


def _validate(args: argparse.Namespace) -> int:
    from conformance.capture import validate_capture
    from conformance.capture.pcap import is_pcap
    from conformance.capture.serial_dump import is_serial_capture

    if args.serial or is_serial_capture(args.file):  # RS485 bytes: raw, DLT_USER pcap(ng), jpnevulator
        from conformance.cli import _serial as serial_cli

        return serial_cli.validate_from_args(args)
    if is_pcap(args.file):  # RTPS traffic from tcpdump/Wireshark (conformance.cli._pcap)
        from conformance.cli import _pcap as pcap_cli

        return pcap_cli.main(args)
    loaded = _load(args.file)
    if loaded is None:
        return EXIT_USAGE
    report = validate_capture(*loaded)
    if args.json:
        print(json.dumps(report.to_json(), indent=2))
    else:
        header = report.header
        print(f"capture {args.file}: iut {header.get('iut') or '?'} (adapter {header.get('adapter') or '?'}, "
              f"harness {header.get('harness_version', '?')})")
        for name, n in sorted(report.counts.items()):
            print(f"  {name}: {n}")
        _print_listed(report.problems, args.max_problems, "PROBLEM", "problems")
        for n in report.notes[:10]:
            print(f"note    {n}")
        print(f"{'OK' if report.ok else 'FAIL'}: {len(report.problems)} problems, {len(report.notes)} notes")
    return EXIT_OK if report.ok else EXIT_NONCONFORMANT


def _print_listed(items: list[str], limit: int, tag: str, what: str) -> None:
    """The first ``limit`` items, one line each after ``tag``, then how many more there are."""
    for item in items[:limit]:
        print(f"{tag} {item}")
    if len(items) > limit:
        print(f"... and {len(items) - limit} more {what}")


def _replay(args: argparse.Namespace) -> int:
    from conformance.adapters.spec import IutSpecError
    from conformance.capture.replay import replay_capture
    from conformance.cli import error_exit, open_iut_from_args
    from conformance.iut import IutFailure, IutUnreachable

    loaded = _load(args.file)
    if loaded is None:
        return EXIT_USAGE
    header, records, malformed = loaded
    if malformed:
        print(f"capture: {len(malformed)} malformed lines skipped (run 'capture validate')", file=sys.stderr)
    try:
        iut = open_iut_from_args(args)
    except (IutSpecError, IutUnreachable) as exc:
        return error_exit(exc, "capture replay")
    try:
        report = replay_capture(records, iut)
    except IutFailure as exc:
        print(f"capture replay: {exc.verdict}: {exc}", file=sys.stderr)
        return EXIT_NONCONFORMANT
    except IutUnreachable as exc:  # not an IutFailure: exit 3, never a verdict
        return error_exit(exc, "capture replay")
    finally:
        iut.close()
    for name, n in sorted(report.counts.items()):
        print(f"  {name}: {n}")
    _print_listed(report.differences, args.max_diffs, "DIFF", "differences")
    print(f"{'SAME' if report.ok else 'DIFFERENT'}: {len(report.differences)} differences "
          f"(recorded with {header.get('iut') or '?'}, replayed to {args.iut})")
    return EXIT_OK if report.ok else EXIT_NONCONFORMANT
