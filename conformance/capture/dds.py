"""Offline check of one ``dds:<topic>`` capture channel: every recorded sample decodes.

Records written by ``conformance.adapters.dds_link`` carry the CDR bytes (header included) in
``hex`` and ``layout: "legacy"`` for samples taken with the legacy layout. A sample on a topic
ending in ``/cmd`` must decode strictly as a HandCmd_, on ``/state`` as a HandState_ (the
reference codec, ``conformance.idl.cdr``). What the IUT sent (rx) and fails to decode, or arrived
only with the legacy layout, is a problem; what the harness sent (tx) is a note (malformed samples
may be sent on purpose). ``failure`` events on the ``dds`` channel are problems, as for the shim.
"""

from __future__ import annotations

from typing import Any

from conformance.capture.format import Record


class DdsCheck:
    """Decodes one DDS channel's samples (``StreamCheck`` of ``conformance.capture.validate``)."""

    def __init__(self, channel: str) -> None:
        self.channel = channel
        topic = channel.partition(":")[2]
        self.kind = "HandCmd_" if topic.endswith("/cmd") else "HandState_" if topic.endswith("/state") else None

    def feed(self, rec: Record, report: Any) -> None:
        from conformance.idl import cdr, legacy

        if rec.dir == "event":
            report.counts[f"dds_event_{rec.event}"] += 1
            if rec.event == "failure":
                report.problem(rec.line, rec.ch, f"{rec.raw.get('verdict', 'failure')}: {rec.raw.get('message', '')}")
            return
        data = rec.data
        if data is None:
            report.problem(rec.line, rec.ch, "DDS record without 'hex' CDR bytes")
            return
        report.counts[f"dds_{rec.dir}_samples"] += 1
        say = report.problem if rec.dir == "rx" else report.note
        if self.kind is None:
            report.note(rec.line, rec.ch, "not a Dex3 topic (neither .../cmd nor .../state): not decoded")
            return
        layout = rec.raw.get("layout", "current")
        if layout == "legacy":
            report.counts[f"dds_{rec.dir}_legacy"] += 1
            say(rec.line, rec.ch, f"{rec.dir} {self.kind} in the legacy (pre-2025) layout: a type mismatch")
            decoders = {"HandCmd_": legacy.decode_legacy_hand_cmd, "HandState_": legacy.decode_legacy_hand_state}
        else:
            decoders = {"HandCmd_": cdr.decode_hand_cmd, "HandState_": cdr.decode_hand_state}
        try:
            decoders[self.kind](data)
        except cdr.CdrError as exc:
            say(rec.line, rec.ch, f"{rec.dir} sample ({len(data)} bytes) is not a valid {self.kind}: {exc}")

    def finish(self, report: Any) -> None:
        return None
