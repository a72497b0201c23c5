"""Which types remote endpoints announce: type name and XTypes identifiers from discovery.

What cyclonedds-python 11.0.1 offers (docs/dds-notes.md has the details): a
``BuiltinDataReader`` on ``BuiltinTopicDcpsPublication`` / ``BuiltinTopicDcpsSubscription``
yields ``DcpsEndpoint`` samples with ``topic_name``, ``type_name`` and ``type_id``, where
``type_id`` is only the COMPLETE identifier (and silently ``None`` when it cannot be decoded).
The minimal identifier, which is what decides matching for a minimal-only peer, is not exposed.
So this module reads the same builtin reader through libddsc (the copy cyclonedds-python
loaded) with ``dds_read`` on loaned samples and asks Cyclone for each endpoint's TypeInformation
(``dds_builtintopic_get_endpoint_type_info``), from which it takes both identifiers
(``ddsi_typeinfo_{minimal,complete}_typeid`` + ``ddsi_typeid_ser``). These functions are exported
by libddsc 0.10 and 11 with the same signatures.

Callers may rely on: ``announced_types`` returns one ``AnnouncedType`` per alive endpoint
(local ones included, flagged by participant), identifiers in the hex form of
``conformance.idl.typeids`` (``None`` when the peer announced no type information, e.g. a C peer
built with ``idlc -t``); it waits at most ``timeout`` seconds. :class:`Announcements` keeps its
builtin readers for the life of a participant, so it also remembers the endpoints that have gone
since it was created (a peer that announced, ran and exited before anyone asked): a reader
created after an endpoint left never sees it. This module does I/O (DDS).
"""

from __future__ import annotations

import ctypes as ct
import time
import uuid
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription
from cyclonedds.core import InstanceState
from cyclonedds.domain import DomainParticipant
from cyclonedds.internal import DDS, dds_c_t

Kind = Literal["publication", "subscription"]
_BATCH = 64
_POLL_S = 0.05
# sample_info.instance_state holds the mask bit (DDS_IST_ALIVE == DDS_ALIVE_INSTANCE_STATE == 16).
_IST_ALIVE = InstanceState.Alive


@dataclass(frozen=True)
class AnnouncedType:
    """One endpoint as discovery describes it."""

    kind: Kind
    endpoint_key: uuid.UUID
    participant_key: uuid.UUID
    topic_name: str
    type_name: str
    minimal: str | None
    complete: str | None
    reliability: str | None = None  # "reliable" | "best-effort" (None: not announced)
    durability: str | None = None  # "volatile" | "transient-local" | "transient" | "persistent"


class _Endpoint(ct.Structure):
    # dds_builtintopic_endpoint_t (dds.h), unchanged from 0.10 to 11.
    _fields_ = [
        ("key", ct.c_uint8 * 16),
        ("participant_key", ct.c_uint8 * 16),
        ("participant_instance_handle", ct.c_uint64),
        ("topic_name", ct.c_char_p),
        ("type_name", ct.c_char_p),
        ("qos", ct.c_void_p),
    ]


class _Lib:
    """Our own ctypes function objects on the libddsc cyclonedds-python loaded (same entities,
    same heap). ``CDLL[name]`` makes fresh function objects, so setting argtypes here cannot
    change the prototypes cyclonedds-python attached to its own (``CDLL.name`` is shared)."""

    def __init__(self) -> None:
        dll = DDS._dll_handle

        def fn(name: str, restype: object, *argtypes: object):  # noqa: ANN202
            f = dll[name]
            f.restype, f.argtypes = restype, list(argtypes)
            return f

        self.dds_read = fn("dds_read", ct.c_int32, ct.c_int32, ct.POINTER(ct.c_void_p),
                           ct.POINTER(dds_c_t.sample_info), ct.c_size_t, ct.c_uint32)
        self.dds_return_loan = fn("dds_return_loan", ct.c_int32, ct.c_int32, ct.POINTER(ct.c_void_p), ct.c_int32)
        self.dds_builtintopic_get_endpoint_type_info = fn(
            "dds_builtintopic_get_endpoint_type_info", ct.c_int32, ct.c_void_p, ct.POINTER(ct.c_void_p))
        self.ddsi_typeinfo_minimal_typeid = fn("ddsi_typeinfo_minimal_typeid", ct.c_void_p, ct.c_void_p)
        self.ddsi_typeinfo_complete_typeid = fn("ddsi_typeinfo_complete_typeid", ct.c_void_p, ct.c_void_p)
        # void ddsi_typeid_ser (const ddsi_typeid_t *, unsigned char **buf, uint32_t *sz)
        self.ddsi_typeid_ser = fn("ddsi_typeid_ser", None, ct.c_void_p,
                                  ct.POINTER(ct.POINTER(ct.c_ubyte)), ct.POINTER(ct.c_uint32))
        self.dds_free = fn("dds_free", None, ct.c_void_p)
        self.dds_qget_reliability = fn("dds_qget_reliability", ct.c_bool, ct.c_void_p, ct.POINTER(ct.c_int),
                                       ct.POINTER(ct.c_int64))
        self.dds_qget_durability = fn("dds_qget_durability", ct.c_bool, ct.c_void_p, ct.POINTER(ct.c_int))


_RELIABILITY = {0: "best-effort", 1: "reliable"}  # dds_reliability_kind_t
_DURABILITY = {0: "volatile", 1: "transient-local", 2: "transient", 3: "persistent"}  # dds_durability_kind_t


def _qos(lib: _Lib, qos: int | None) -> tuple[str | None, str | None]:
    if not qos:
        return None, None
    kind, blocking, dur = ct.c_int(), ct.c_int64(), ct.c_int()
    rel = _RELIABILITY.get(kind.value) if lib.dds_qget_reliability(qos, ct.byref(kind), ct.byref(blocking)) else None
    durability = _DURABILITY.get(dur.value) if lib.dds_qget_durability(qos, ct.byref(dur)) else None
    return rel, durability


@lru_cache(maxsize=1)
def _lib() -> _Lib:
    return _Lib()


def _typeid_hex(lib: _Lib, typeid: int | None) -> str | None:
    if not typeid:
        return None
    buf = ct.POINTER(ct.c_ubyte)()
    size = ct.c_uint32(0)
    lib.ddsi_typeid_ser(typeid, ct.byref(buf), ct.byref(size))
    if not buf:
        return None
    try:
        return ct.string_at(buf, size.value).hex()
    finally:
        lib.dds_free(buf)


def _snapshot(lib: _Lib, reader: BuiltinDataReader, kind: Kind, include_gone: bool = False) -> list[AnnouncedType]:
    out: list[AnnouncedType] = []
    samples = (ct.c_void_p * _BATCH)()
    infos = (dds_c_t.sample_info * _BATCH)()
    # dds_read (not take): later snapshots still see endpoints already reported, and a disposed
    # endpoint keeps its last announcement in this reader's history
    n = lib.dds_read(reader._ref, samples, infos, _BATCH, _BATCH)
    if n < 0:
        raise RuntimeError(f"dds_read on the {kind} builtin reader failed: {n}")
    try:
        for i in range(n):
            # Only endpoints with data; disposed ones are the peers that left (kept if asked for).
            if not infos[i].valid_data or (infos[i].instance_state != _IST_ALIVE and not include_gone):
                continue
            ep = ct.cast(samples[i], ct.POINTER(_Endpoint)).contents
            info = ct.c_void_p()
            minimal = complete = None
            if lib.dds_builtintopic_get_endpoint_type_info(samples[i], ct.byref(info)) == 0 and info.value:
                minimal = _typeid_hex(lib, lib.ddsi_typeinfo_minimal_typeid(info))
                complete = _typeid_hex(lib, lib.ddsi_typeinfo_complete_typeid(info))
            rel, durability = _qos(lib, ep.qos)
            out.append(AnnouncedType(
                kind=kind,
                endpoint_key=uuid.UUID(bytes=bytes(ep.key)),
                participant_key=uuid.UUID(bytes=bytes(ep.participant_key)),
                topic_name=(ep.topic_name or b"").decode("utf-8", "replace"),
                type_name=(ep.type_name or b"").decode("utf-8", "replace"),
                minimal=minimal,
                complete=complete,
                reliability=rel,
                durability=durability,
            ))
    finally:
        lib.dds_return_loan(reader._ref, samples, n)
    return out


class Announcements:
    """The builtin readers of one participant, kept open: :meth:`snapshot` sees the endpoints alive
    now and, with ``include_gone``, those that left since this object was created. ``_BATCH``
    endpoints of each kind at most (a Dex3 run has a handful)."""

    def __init__(self, participant: DomainParticipant) -> None:
        self._lib = _lib()
        self._readers = {
            "publication": BuiltinDataReader(participant, BuiltinTopicDcpsPublication),
            "subscription": BuiltinDataReader(participant, BuiltinTopicDcpsSubscription),
        }

    def snapshot(self, topic_name: str | None = None, *, kinds: tuple[Kind, ...] = ("publication", "subscription"),
                 exclude_participant: uuid.UUID | None = None, include_gone: bool = False) -> list[AnnouncedType]:
        """The endpoints known now (see :func:`announced_types` for the filters)."""
        return [a for kind in kinds for a in _snapshot(self._lib, self._readers[kind], kind, include_gone)
                if (topic_name is None or a.topic_name == topic_name)
                and (exclude_participant is None or a.participant_key != exclude_participant)]

    def close(self) -> None:
        for r in self._readers.values():
            # Entity.__del__ is cyclonedds-python's dds_delete (idempotent); do it now, not at GC.
            r.__del__()


def announced_types(
    participant: DomainParticipant,
    topic_name: str | None = None,
    *,
    kinds: tuple[Kind, ...] = ("publication", "subscription"),
    exclude_participant: uuid.UUID | None = None,
    timeout: float = 5.0,
    min_count: int = 1,
) -> list[AnnouncedType]:
    """Endpoints discovery reports on ``participant``'s domain, optionally only on ``topic_name``
    and not from ``exclude_participant`` (pass your own participant's GUID to see remote ones).

    Polls until at least ``min_count`` matching endpoints are known or ``timeout`` seconds have
    passed, then returns what it has (possibly fewer, never waits longer).
    """
    readers = Announcements(participant)
    deadline = time.monotonic() + timeout
    try:
        while True:
            found = readers.snapshot(topic_name, kinds=kinds, exclude_participant=exclude_participant)
            if len(found) >= min_count or time.monotonic() >= deadline:
                return found
            time.sleep(min(_POLL_S, max(0.0, deadline - time.monotonic())))
    finally:
        readers.close()


def fetch_type_objects(participant: DomainParticipant, type_id_hex: str, timeout: float = 1.0) -> dict[str, object]:
    """The complete type objects a remote peer serves for ``type_id_hex`` and every type it uses,
    by type lookup (``ddspy_get_typeobj``): ``{identifier hex: TypeObject}``. Empty when the peer
    does not answer within ``timeout`` seconds per object (never raises for that)."""
    from cyclonedds import _clayer
    from cyclonedds.dynamic import XTTypeIdScanner
    from cyclonedds.idl._typesupport.DDS.XTypes import TypeObject

    from conformance.idl.typeids import type_identifier_hex

    out: dict[str, object] = {}
    todo = [type_id_hex]
    while todo:
        tid = todo.pop()
        if tid in out:
            continue
        raw = _clayer.ddspy_get_typeobj(participant._ref, bytes.fromhex(tid), int(timeout * 1e9))
        if isinstance(raw, int):
            return {}
        try:
            obj = TypeObject.deserialize(raw, has_header=False, use_version_2=True)
        except Exception:  # noqa: BLE001 - a peer's garbage type object: nothing to compare
            return {}
        out[tid] = obj
        todo.extend(type_identifier_hex(d) for d in XTTypeIdScanner.find_all_typeids(obj))
    return out
