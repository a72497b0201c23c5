"""The ``capture`` verbs for serial dumps, as functions the CLI calls with its parsed options:
``capture validate --serial FILE`` and ``capture export-pcapng``. They print and return the exit
code (0 no problems, 1 problems, 2 the file cannot be read)."""

from __future__ import annotations

import argparse
import json
import sys

EXIT_OK, EXIT_PROBLEMS, EXIT_USAGE = 0, 1, 2
_FORMATS = ("auto", "raw", "pcap", "jpnevulator")


def register(validate: argparse.ArgumentParser, verbs: argparse._SubParsersAction) -> None:
    """Add ``--serial`` and its options to ``capture validate``, and the verbs ``export-pcapng``
    and ``dissector`` (the CLI's capture verbs call this; the logic stays here)."""
    validate.add_argument("--serial", action="store_true", help="FILE is a raw RS485 dump (or a pcap/pcapng with a "
                          "DLT_USER link type): frames, discarded runs, statuses, gaps and rates per motor")
    validate.add_argument("--serial-format", choices=_FORMATS, default="auto",
                          help="with --serial: how to read FILE (auto: pcap/pcapng by its magic number, jpnevulator "
                          "--timing-print text by its first line, else raw)")
    validate.add_argument("--engine", choices=("batch", "reader"), default="batch",
                          help="with --serial: the batch validator (default) or the stream reader itself")
    e = verbs.add_parser("export-pcapng", help="write a serial dump or capture as pcapng (DLT_USER) for Wireshark")
    e.add_argument("file")
    e.add_argument("-o", "--output", required=True)
    e.add_argument("--linktype", type=int, default=147, help="DLT_USER0..15 = 147..162 (default 147)")
    e.add_argument("--serial-format", choices=_FORMATS, default="auto")
    e.add_argument("--direction", choices=("rx", "tx"), default="rx", help="a JSON-lines capture's direction")
    e.add_argument("--channel", help="a JSON-lines capture's serial channel, if it has several")
    e.set_defaults(func=lambda a: export_pcapng(a.file, a.output, linktype=a.linktype, fmt=a.serial_format,
                                                direction=a.direction, channel=a.channel))
    d = verbs.add_parser("dissector", help="the Wireshark Lua dissector for the motor frame (generated)")
    d.add_argument("-o", "--output", help="write it here (default: print it)")
    d.set_defaults(func=lambda a: dissector(a.output))


def validate_from_args(args: argparse.Namespace) -> int:
    return validate_serial(args.file, as_json=args.json, max_problems=args.max_problems, fmt=args.serial_format,
                           engine=args.engine)


def validate_serial(path: str, *, as_json: bool = False, max_problems: int = 50, fmt: str = "auto",
                    engine: str = "batch") -> int:
    from conformance.capture.serial_dump import SerialDumpError, validate_serial_file

    try:
        report = validate_serial_file(path, fmt, engine, max_listed=max(max_problems, 1))
    except SerialDumpError as exc:
        print(f"capture: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if as_json:
        print(json.dumps({"file": path, **report.to_json()}, indent=2))
    else:
        print(f"capture {path}:")
        print("\n".join(report.lines(max_problems)))
    return EXIT_OK if report.ok else EXIT_PROBLEMS


def export_pcapng(path: str, output: str, *, linktype: int = 147, fmt: str = "auto", direction: str = "rx",
                  channel: str | None = None) -> int:
    from conformance.capture.pcapng_export import export_pcapng as export
    from conformance.capture.serial_dump import SerialDumpError

    try:
        n = export(path, output, linktype=linktype, fmt=fmt, direction=direction, channel=channel)
    except (SerialDumpError, OSError) as exc:
        print(f"capture export-pcapng: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(f"{output}: {n} packets, link type {linktype} (DLT_USER{linktype - 147}); open it with the dissector "
          f"from 'dex3-conformance capture dissector' (docs/capture.md)")
    return EXIT_OK


def dissector(output: str | None) -> int:
    from conformance.capture.wireshark import generate

    text = generate()
    if output is None:
        sys.stdout.write(text)
        return EXIT_OK
    try:
        with open(output, "w", encoding="utf-8") as fh:
            fh.write(text)
    except OSError as exc:
        print(f"capture dissector: {output}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    print(f"{output}: Wireshark Lua dissector for the motor frame (protocol 'dex3')")
    return EXIT_OK
