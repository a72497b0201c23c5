"""The capture file format (docs/capture.md): a header line, then one JSON record per line."""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from conformance.adapters.capture import FORMAT
from conformance.errors import UserError

SUPPORTED_VERSIONS = (1,)  # every format_version this reader understands (the writer's among them)
DIRECTIONS = ("tx", "rx", "event")
PAYLOADS = ("hex", "json", "text")


class CaptureFormatError(UserError):
    """The file is not a capture this harness can read (bad header, a line that is not JSON)."""


@dataclass(frozen=True, slots=True)
class Record:
    """One traffic or event record. ``line`` is its 1-based line number in the file."""

    line: int
    t: int
    dir: str
    ch: str
    raw: dict[str, Any]

    @property
    def data(self) -> bytes | None:
        h = self.raw.get("hex")
        return bytes.fromhex(h) if isinstance(h, str) else None

    @property
    def obj(self) -> Any:
        return self.raw.get("json")

    @property
    def text(self) -> str | None:
        return self.raw.get("text")

    @property
    def event(self) -> str | None:
        return self.raw.get("event")


def parse_capture(lines: Iterable[str]) -> tuple[dict[str, Any], list[Record], list[tuple[int, str]]]:
    """(header, records, malformed) from a capture's lines.

    Raises CaptureFormatError if the header is missing or of another format/version; a later
    line that is not a valid record lands in ``malformed`` as (line number, reason)."""
    it = iter(enumerate(lines, 1))
    try:
        _, first = next(it)
        header = json.loads(first)
    except StopIteration:
        raise CaptureFormatError("empty file: no capture header") from None
    except ValueError as exc:
        raise CaptureFormatError(f"line 1 is not a JSON header: {exc}") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise CaptureFormatError(f"line 1 is not a {FORMAT} header")
    if header.get("format_version") not in SUPPORTED_VERSIONS:
        raise CaptureFormatError(f"capture format_version {header.get('format_version')!r} is not supported "
                                 f"(this harness reads {SUPPORTED_VERSIONS})")
    records: list[Record] = []
    malformed: list[tuple[int, str]] = []
    for no, text in it:
        if not text.strip():
            continue
        try:
            raw = json.loads(text)
        except ValueError as exc:
            malformed.append((no, f"not JSON: {exc}"))
            continue
        reason = _record_problem(raw)
        if reason:
            malformed.append((no, reason))
            continue
        records.append(Record(no, raw["t"], raw["dir"], raw["ch"], raw))
    return header, records, malformed


def _record_problem(raw: Any) -> str:
    if not isinstance(raw, dict):
        return "record is not a JSON object"
    if isinstance(raw.get("t"), bool) or not isinstance(raw.get("t"), int):
        return "record has no integer 't'"
    if raw.get("dir") not in DIRECTIONS:
        return f"record 'dir' is {raw.get('dir')!r}, not one of {DIRECTIONS}"
    if not isinstance(raw.get("ch"), str) or not raw["ch"]:
        return "record has no channel 'ch'"
    if raw["dir"] == "event":
        return "" if isinstance(raw.get("event"), str) else "event record has no 'event' name"
    present = [k for k in PAYLOADS if k in raw]
    if len(present) != 1:
        return f"traffic record needs exactly one of {PAYLOADS}, has {present or 'none'}"
    if present == ["hex"]:
        try:
            bytes.fromhex(raw["hex"])
        except (TypeError, ValueError):
            return "'hex' is not a hex string"
    return ""


def read_capture(path: str | Path) -> tuple[dict[str, Any], list[Record], list[tuple[int, str]]]:
    """parse_capture over a file (UTF-8)."""
    with open(path, encoding="utf-8") as fh:
        return parse_capture(fh)
