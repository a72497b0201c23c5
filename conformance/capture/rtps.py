"""RTPS (DDS-RTPS 2.x) messages from UDP payloads, as far as offline checks need them. Pure: bytes in,
events out; no I/O (``conformance.capture.pcap`` reads the files).

What is read: the message header (protocol ``RTPS``, version, vendor, GUID prefix) and the
submessages INFO_SRC and INFO_DST (they change the source/destination GUID prefix of what
follows), INFO_TS (the source timestamp), DATA, DATA_FRAG and GAP. Everything else
(HEARTBEAT, ACKNACK, NACK_FRAG, PAD, vendor submessages) is skipped by its length. A DATA's
serialized payload (its 4-byte encapsulation header included, exactly the ``cdr`` the live adapter
records) is a :class:`Data`; DATA_FRAG pieces go through a :class:`Reassembler` keyed by writer
GUID and sequence number, which yields one :class:`Data` when every byte of the sample is there.

SEDP (the built-in publications and subscriptions writers) carries parameter lists:
:func:`endpoint_of` reads topic name, type name, endpoint and participant GUIDs, reliability,
durability and the raw PID_TYPE_INFORMATION bytes (its identifiers are read by
:func:`type_ids_of`, with cyclonedds-python's own TypeInformation type, not by hand).

Not a full RTPS implementation: no security, no batching (Cyclone's DATA batching is off by
default), no key-hash inline QoS interpretation beyond PID_STATUS_INFO (dispose/unregister).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

PROTOCOL = b"RTPS"
HEADER_LEN = 20

# Submessage ids (DDS-RTPS 2.5, 9.4.5.1.1)
PAD, ACKNACK, HEARTBEAT, GAP, INFO_TS, INFO_SRC, INFO_REPLY_IP4, INFO_DST, INFO_REPLY = (
    0x01, 0x06, 0x07, 0x08, 0x09, 0x0C, 0x0D, 0x0E, 0x0F)
NACK_FRAG, HEARTBEAT_FRAG, DATA, DATA_FRAG = 0x12, 0x13, 0x15, 0x16

# Built-in endpoints (9.3.2): the SEDP writers whose DATA describe the application's endpoints.
SEDP_PUBLICATIONS_WRITER = 0x000003C2
SEDP_SUBSCRIPTIONS_WRITER = 0x000004C2
SPDP_PARTICIPANT_WRITER = 0x000100C2

# Parameter ids (9.6.2.2.2)
PID_SENTINEL, PID_PAD = 0x0001, 0x0000
PID_TOPIC_NAME, PID_TYPE_NAME = 0x0005, 0x0007
PID_RELIABILITY, PID_DURABILITY = 0x001A, 0x001D
PID_PARTICIPANT_GUID, PID_ENDPOINT_GUID = 0x0050, 0x005A
PID_KEY_HASH, PID_STATUS_INFO = 0x0070, 0x0071
PID_TYPE_INFORMATION = 0x0075

# Encapsulation identifiers of a serialized payload (10.2): parameter lists in SEDP.
PL_CDR_BE, PL_CDR_LE = 0x0002, 0x0003


class RtpsError(ValueError):
    """A submessage that does not parse (shorter than its fixed part, a length past the end)."""


def guid_hex(prefix: bytes, entity: int) -> str:
    """A GUID as 32 lowercase hex digits, prefix then entity id (how Wireshark prints rtps.guid)."""
    return prefix.hex() + f"{entity:08x}"


@dataclass(frozen=True, slots=True)
class Data:
    """One sample (a DATA, or a DATA_FRAG sample once reassembled) of ``writer`` (GUID hex)."""

    writer: str
    writer_entity: int
    reader_entity: int
    sn: int
    payload: bytes | None  # serialized payload incl. its 4-byte encapsulation header; None: none sent
    key_only: bool = False  # the K flag: the payload is the key (a dispose/unregister)
    status_info: int = 0  # PID_STATUS_INFO of the inline QoS: 1 disposed, 2 unregistered
    source_ts: float | None = None  # INFO_TS in effect, seconds since the epoch
    fragments: int = 1  # DATA_FRAG submessages it was made of (1: a plain DATA)


@dataclass(frozen=True, slots=True)
class Fragment:
    """One DATA_FRAG submessage: ``count`` fragments of ``size`` bytes starting with fragment
    number ``first`` (1-based) of a sample ``sample_size`` bytes long."""

    writer: str
    writer_entity: int
    reader_entity: int
    sn: int
    first: int
    count: int
    size: int
    sample_size: int
    data: bytes
    key_only: bool = False
    status_info: int = 0
    source_ts: float | None = None


@dataclass(frozen=True, slots=True)
class Gap:
    """A GAP: the writer's sequence numbers [start, base) and ``bits`` (those set in its bitmap)
    are irrelevant to the reader (never sent, or replaced): not lost samples. Kept as a range, never
    expanded (a damaged GAP may claim billions)."""

    writer: str
    start: int
    base: int
    bits: tuple[int, ...] = ()


Event = Data | Fragment | Gap


def _sn(high: int, low: int) -> int:
    return (high << 32) | low


def _status_info(qos: bytes, little: bool) -> int:
    for pid, value in parameters(qos, little):
        if pid == PID_STATUS_INFO and len(value) >= 4:
            return value[3]  # big endian always (9.6.3.4): the flags live in the last octet
    return 0


def _qos_end(body: bytes, start: int, little: bool) -> int:
    """Where an inline QoS parameter list starting at ``start`` ends (after its sentinel)."""
    end = _list_end(body, start, little)
    if end is None:
        raise RtpsError("inline QoS without a sentinel")
    return end


def parse_message(udp_payload: bytes) -> tuple[bytes, list[Event]] | None:
    """(source GUID prefix, events) of one RTPS message; None when the payload is not RTPS.
    Raises RtpsError for a submessage that runs past the message or is shorter than its fixed part."""
    b = udp_payload
    if len(b) < HEADER_LEN or b[:4] != PROTOCOL:
        return None
    prefix = b[8:20]
    src = prefix
    events: list[Event] = []
    ts: float | None = None
    pos, n = HEADER_LEN, len(b)
    while pos + 4 <= n:
        sid, flags = b[pos], b[pos + 1]
        little = bool(flags & 1)
        (length,) = struct.unpack_from("<H" if little else ">H", b, pos + 2)
        body_start = pos + 4
        if length == 0 and sid not in (PAD, INFO_TS):
            body_end = n  # the last submessage extends to the end of the message
        else:
            body_end = body_start + length
        if body_end > n:
            raise RtpsError(f"submessage 0x{sid:02x} at offset {pos} claims {length} bytes, {n - body_start} left")
        e = "<" if little else ">"
        if sid == INFO_TS:
            if flags & 0x02:
                ts = None
            else:
                if length < 8:
                    raise RtpsError("INFO_TS shorter than its timestamp")
                sec, frac = struct.unpack_from(e + "iI", b, body_start)
                ts = sec + frac / 2**32
        elif sid == INFO_SRC:
            if length < 20:
                raise RtpsError("INFO_SRC shorter than 20 bytes")
            src = b[body_start + 8:body_start + 20]
        elif sid == DATA:
            events.append(_data(b, body_start, body_end, flags, e, little, src, ts))
        elif sid == DATA_FRAG:
            events.append(_data_frag(b, body_start, body_end, flags, e, little, src, ts))
        elif sid == GAP:
            events.append(_gap(b, body_start, body_end, e, src))
        pos = body_end
    return prefix, events


def _data(b: bytes, s: int, end: int, flags: int, e: str, little: bool, src: bytes, ts: float | None) -> Data:
    if end - s < 20:
        raise RtpsError("DATA shorter than its 20-byte fixed part")
    (to_qos,) = struct.unpack_from(e + "H", b, s + 2)
    # readerId/writerId are octet arrays on the wire (big-endian whatever the flag says)
    rid, wid = struct.unpack_from(">II", b, s + 4)
    hi, lo = struct.unpack_from(e + "iI", b, s + 12)
    pos = s + 4 + to_qos
    status = 0
    if flags & 0x02:  # Q: inline QoS
        qend = _qos_end(b, pos, little)
        status = _status_info(b[pos:qend], little)
        pos = qend
    payload = b[pos:end] if flags & 0x0C else None  # D or K
    return Data(guid_hex(src, wid), wid, rid, _sn(hi, lo), payload, bool(flags & 0x08) and not flags & 0x04,
                status, ts)


def _data_frag(b: bytes, s: int, end: int, flags: int, e: str, little: bool, src: bytes, ts: float | None) -> Fragment:
    if end - s < 32:
        raise RtpsError("DATA_FRAG shorter than its 32-byte fixed part")
    (to_qos,) = struct.unpack_from(e + "H", b, s + 2)
    rid, wid = struct.unpack_from(">II", b, s + 4)
    hi, lo, first, count, size, sample_size = struct.unpack_from(e + "iIIHHI", b, s + 12)
    pos = s + 4 + to_qos
    status = 0
    if flags & 0x02:
        qend = _qos_end(b, pos, little)
        status = _status_info(b[pos:qend], little)
        pos = qend
    return Fragment(guid_hex(src, wid), wid, rid, _sn(hi, lo), first, count, size, sample_size, b[pos:end],
                    bool(flags & 0x04), status, ts)


def _gap(b: bytes, s: int, end: int, e: str, src: bytes) -> Gap:
    if end - s < 28:
        raise RtpsError("GAP shorter than its fixed part")
    wid = struct.unpack_from(">I", b, s + 4)[0]
    shi, slo, bhi, blo, nbits = struct.unpack_from(e + "iIiII", b, s + 8)
    start, base = _sn(shi, slo), _sn(bhi, blo)
    words = (nbits + 31) // 32
    if end - s < 28 + 4 * words:
        raise RtpsError("GAP bitmap runs past the submessage")
    bitmap = struct.unpack_from(e + f"{words}I", b, s + 28)
    bits = tuple(base + i for i in range(nbits) if bitmap[i // 32] >> (31 - i % 32) & 1)
    return Gap(guid_hex(src, wid), start, base, bits)


class Reassembler:
    """DATA_FRAG pieces -> whole samples. Fragments may come in any order and more than once (a
    reliable writer repeats the ones a reader asked for); a sample is complete when every byte of
    it has arrived. ``pending()`` is what never completed (writer, sn, bytes had, bytes needed)."""

    def __init__(self) -> None:
        self._parts: dict[tuple[str, int], dict[int, bytes]] = {}
        self._meta: dict[tuple[str, int], Fragment] = {}
        self._count: dict[tuple[str, int], int] = {}

    def add(self, f: Fragment) -> Data | None:
        key = (f.writer, f.sn)
        if f.size == 0:
            raise RtpsError("DATA_FRAG with fragment size 0")
        parts = self._parts.setdefault(key, {})
        self._meta.setdefault(key, f)
        self._count[key] = self._count.get(key, 0) + 1
        for k in range(f.count):
            piece = f.data[k * f.size:(k + 1) * f.size]
            if piece:
                parts[f.first + k] = piece
        total = (f.sample_size + f.size - 1) // f.size
        if len(parts) < total or any(i not in parts for i in range(1, total + 1)):
            return None
        data = b"".join(parts[i] for i in range(1, total + 1))[:f.sample_size]
        if len(data) < f.sample_size:
            return None
        first = self._meta.pop(key)
        del self._parts[key]
        n = self._count.pop(key)
        return Data(f.writer, f.writer_entity, f.reader_entity, f.sn, data, first.key_only, first.status_info,
                    first.source_ts, fragments=n)

    def pending(self) -> list[tuple[str, int, int, int]]:
        return [(w, sn, sum(len(p) for p in parts.values()), self._meta[(w, sn)].sample_size)
                for (w, sn), parts in self._parts.items()]


# ------------------------------------------------------------------------------------------- SEDP
def _list_end(b: bytes, pos: int, little: bool) -> int | None:
    e = "<HH" if little else ">HH"
    while pos + 4 <= len(b):
        pid, length = struct.unpack_from(e, b, pos)
        pos += 4
        if pid == PID_SENTINEL:
            return pos
        pos += length
    return None


def parameters(b: bytes, little: bool) -> list[tuple[int, bytes]]:
    """The (pid, value) pairs of a parameter list, up to its sentinel (the must-understand and
    vendor bits kept in ``pid``)."""
    out = []
    e = "<HH" if little else ">HH"
    pos = 0
    while pos + 4 <= len(b):
        pid, length = struct.unpack_from(e, b, pos)
        pos += 4
        if pid == PID_SENTINEL:
            break
        if pos + length > len(b):
            raise RtpsError(f"parameter 0x{pid:04x} runs past the list")
        if pid != PID_PAD:
            out.append((pid, b[pos:pos + length]))
        pos += length
    return out


@dataclass(frozen=True)
class Endpoint:
    """One endpoint as an SEDP announcement describes it (``kind`` of the remote endpoint)."""

    kind: str  # "writer" | "reader"
    guid: str
    participant: str
    topic: str
    type_name: str
    type_information: bytes | None = None
    reliability: str | None = None
    durability: str | None = None
    extra: dict[int, bytes] = field(default_factory=dict, compare=False, repr=False)


_RELIABILITY = {1: "best-effort", 2: "reliable", 3: "reliable"}  # 3: what some vendors write for RELIABLE
_DURABILITY = {0: "volatile", 1: "transient-local", 2: "transient", 3: "persistent"}


def _string(v: bytes, little: bool) -> str:
    (n,) = struct.unpack_from("<I" if little else ">I", v, 0)
    return v[4:4 + n].rstrip(b"\x00").decode("utf-8", "replace")


def endpoint_of(d: Data) -> Endpoint | None:
    """The endpoint an SEDP DATA announces; None for a dispose/unregister or a payload without
    topic and type names. Raises RtpsError for a payload that is not a parameter list."""
    if d.payload is None or len(d.payload) < 4 or d.key_only:
        return None
    (enc,) = struct.unpack_from(">H", d.payload, 0)
    if enc not in (PL_CDR_BE, PL_CDR_LE):
        raise RtpsError(f"SEDP payload with encapsulation 0x{enc:04x}, not a parameter list")
    little = enc == PL_CDR_LE
    params = parameters(d.payload[4:], little)
    values: dict[int, bytes] = {}
    for pid, v in params:
        values.setdefault(pid & 0x3FFF if not pid & 0x8000 else pid, v)
    if PID_TOPIC_NAME not in values or PID_TYPE_NAME not in values:
        return None
    e = "<" if little else ">"
    guid = values.get(PID_ENDPOINT_GUID)
    part = values.get(PID_PARTICIPANT_GUID)
    rel = values.get(PID_RELIABILITY)
    dur = values.get(PID_DURABILITY)
    return Endpoint(
        "writer" if d.writer_entity == SEDP_PUBLICATIONS_WRITER else "reader",
        guid.hex() if guid and len(guid) == 16 else "",
        part.hex() if part and len(part) == 16 else (guid[:12].hex() + "000001c1" if guid and len(guid) == 16 else ""),
        _string(values[PID_TOPIC_NAME], little), _string(values[PID_TYPE_NAME], little),
        values.get(PID_TYPE_INFORMATION),
        _RELIABILITY.get(struct.unpack_from(e + "I", rel)[0]) if rel and len(rel) >= 4 else None,
        _DURABILITY.get(struct.unpack_from(e + "I", dur)[0]) if dur and len(dur) >= 4 else None,
        values)


def type_ids_of(type_information: bytes | None) -> tuple[str | None, str | None]:
    """(minimal, complete) identifiers of a PID_TYPE_INFORMATION value, in the hex form of
    ``conformance.idl.typeids``, read with cyclonedds-python's XTypes ``TypeInformation`` type
    (XCDR2 little endian, the header Cyclone strips put back); (None, None) when absent or
    unreadable."""
    if not type_information:
        return None, None
    from cyclonedds.idl._typesupport.DDS.XTypes import TypeInformation

    from conformance.idl.typeids import type_identifier_hex

    try:
        # PL_CDR2_LE: the header cyclonedds-python writes for this (mutable) type
        info = TypeInformation.deserialize(b"\x00\x0b\x00\x00" + type_information)
    except Exception:  # noqa: BLE001 - a malformed blob from the capture is "no identifiers", said by the caller
        return None, None
    return (type_identifier_hex(info.minimal.typeid_with_size.type_id),
            type_identifier_hex(info.complete.typeid_with_size.type_id))
