"""The body of ``capture validate FILE.pcap[ng]``: read, judge, print, exit code (docs/capture.md).

A helper of ``conformance.cli.capture`` (whose verb only dispatches on the file type). Exit codes: 0 every
judged check passed and nothing was malformed; 1 a check failed or a frame is malformed (the
traffic is wrong); 2 the file cannot be read, or samples come from writers no SEDP announcement
names and no ``--writer``/``--topic`` says which topic they are on (the message lists them), or
the capture holds no Dex3 traffic to judge at all.
"""

from __future__ import annotations

import json
import sys
from typing import Any

EXIT_OK, EXIT_NONCONFORMANT, EXIT_USAGE = 0, 1, 2


def add_arguments(p: Any) -> None:
    p.add_argument("--writer", action="append", default=[], metavar="GUID=TOPIC",
                   help="pcap/pcapng without SEDP: the topic of a writer (its 32-hex-digit GUID)")
    p.add_argument("--topic", action="append", default=[], metavar="TOPIC",
                   help="pcap/pcapng without SEDP: a topic unannounced writers are matched to by their samples' type")


def _writers(items: list[str]) -> dict[str, str] | str:
    out = {}
    for item in items:
        guid, sep, topic = item.partition("=")
        guid = guid.strip().lower().replace(":", "").replace(".", "")
        if not sep or len(guid) != 32 or any(c not in "0123456789abcdef" for c in guid) or not topic:
            return f"--writer {item!r}: expected GUID=TOPIC with a 32-hex-digit GUID"
        out[guid] = topic
    return out


def main(args: Any) -> int:
    from conformance.capture.pcap import PcapFormatError, read_pcap
    from conformance.capture.pcap_validate import (
        MissingDiscovery,
        NothingToJudge,
        kind_of,
        render_text,
        validate_traffic,
    )

    writers = _writers(getattr(args, "writer", []) or [])
    if isinstance(writers, str):
        print(f"capture: {writers}", file=sys.stderr)
        return EXIT_USAGE
    topics = tuple(getattr(args, "topic", []) or [])
    bad = [t for t in (*topics, *writers.values()) if kind_of(t) is None]
    if bad:
        print(f"capture: {', '.join(bad)}: not a Dex3 command or state topic", file=sys.stderr)
        return EXIT_USAGE
    from conformance.idl.fastdecode import gc_paused

    with gc_paused():  # millions of acyclic objects: see gc_paused
        try:
            traffic = read_pcap(args.file)
        except (OSError, PcapFormatError) as exc:
            print(f"capture: {args.file}: {exc}", file=sys.stderr)
            return EXIT_USAGE
        try:
            report = validate_traffic(traffic, writers=writers, topics=topics)
        except (MissingDiscovery, NothingToJudge) as exc:
            print(f"capture: {args.file}: {exc}", file=sys.stderr)
            return EXIT_USAGE
    if getattr(args, "json", False):
        print(json.dumps(report.to_json(), indent=2))
    else:
        print(render_text(report, max_problems=getattr(args, "max_problems", 50)))
    return EXIT_OK if report.ok else EXIT_NONCONFORMANT
