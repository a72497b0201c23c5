"""Codec verbs: selfcheck, mode, frame, crc, profiles."""

from __future__ import annotations

import argparse
import json
import sys

from conformance.cli import EXIT_NONCONFORMANT, EXIT_OK, EXIT_USAGE


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("selfcheck", help="recompute the seed's and Unitree's numbers with the reference codec")
    p.set_defaults(func=_selfcheck, error_prefix="error")

    p = sub.add_parser("mode", help="explain a mode byte (e.g. 0x93)")
    p.add_argument("byte", help="0..255, decimal or 0x-hex")
    p.add_argument("--direction", choices=["master->motor", "motor->master"], default="master->motor")
    p.set_defaults(func=_mode, error_prefix="error")

    p = sub.add_parser("frame", help="decode a 20-byte motor command frame given as hex")
    p.add_argument("hex")
    p.add_argument("--profile", default="dex3", help="scaling profile name or TOML path (default dex3)")
    p.set_defaults(func=_frame, error_prefix="error")

    p = sub.add_parser("crc", help="Unitree crc32_core over hex bytes read as little-endian words")
    p.add_argument("hex")
    p.set_defaults(func=_crc, error_prefix="error")

    p = sub.add_parser("profile", help="show a scaling profile (built-in name or TOML path)")
    p.add_argument("name", nargs="?", default="dex3")
    p.set_defaults(func=_profile, error_prefix="error")


def _selfcheck(args: argparse.Namespace) -> int:
    from conformance.codec.selfcheck import run_selfcheck

    results = run_selfcheck()
    for r in results:
        print(f"{'PASS' if r.ok else 'FAIL'}  {r.name}: {r.detail}")
    failed = sum(not r.ok for r in results)
    print(f"{len(results) - failed} passed, {failed} failed")
    return EXIT_NONCONFORMANT if failed else EXIT_OK


def _mode(args: argparse.Namespace) -> int:
    from conformance.codec.mode import Direction, RisMode

    try:
        value = int(args.byte, 0)
        print(RisMode.from_byte(value).describe(Direction(args.direction)))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_OK


def _hex(text: str) -> bytes:
    return bytes.fromhex(text.replace(" ", "").replace(":", ""))


def _frame(args: argparse.Namespace) -> int:
    from conformance.codec.errors import CodecError
    from conformance.codec.frame import decode_frame
    from conformance.codec.scaling import ProfileError, load_profile

    try:
        data = _hex(args.hex)
    except ValueError as exc:  # bytes.fromhex: not hex
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    try:
        profile = load_profile(args.profile)
    except ProfileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    try:
        f = decode_frame(data)
    except CodecError as exc:
        print(json.dumps({"ok": False, "kind": exc.kind, "message": str(exc)}))
        return EXIT_NONCONFORMANT
    out = {"ok": True, **f.to_dict(), "mode": f.mode.describe(), "physical": profile.to_physical(**f.raw()),
           "profile": profile.name, "reserved_nonzero": f.reserved_nonzero}
    print(json.dumps(out, indent=2))
    return EXIT_OK


def _crc(args: argparse.Namespace) -> int:
    from conformance.codec.crc import crc32_bytes

    try:
        print(f"0x{crc32_bytes(_hex(args.hex)):08x}")
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_OK


def _profile(args: argparse.Namespace) -> int:
    from conformance.codec.scaling import ProfileError, load_profile

    try:
        p = load_profile(args.name)
    except ProfileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    d = p.describe()
    for raw in d["fields"]:
        lo, hi = p.limits(raw)
        d["fields"][raw]["physical_limits"] = [lo, hi]
        d["fields"][raw]["one_count"] = 1.0 / p.scale(raw)
    print(json.dumps(d, indent=2))
    return EXIT_OK
