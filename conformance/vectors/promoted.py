"""Promoted fuzz findings (``vectors/meta/promoted.json``): data the generator merges into the vector files.

``dex3-conformance vectors promote ID`` appends one entry per finding: the finding's id, its op and
exact arguments, a comment, and where it came from. The file holds inputs only. Every time the
vectors are generated, :func:`vector_for` turns each entry into a test of the file its op belongs
to, with the expected values computed by the reference codec (never taken from what the IUT
answered), in the group of that file whose test type fits, flagged ``FuzzFinding``; :func:`merge`
adds them to the generator's :class:`~conformance.vectors.spec.FileSpec` objects, so the tcId
registry gives each a new id like any other new test.

Callers may rely on: :func:`vector_for` is pure (a function of the entry and the reference code);
it raises :class:`Unsupported` with a sentence naming what is missing when an op or an outcome has
no test type in any vector file (a ``mode.unpack`` or ``frame.encode`` the reference refuses,
malformed requests, a ``hand.program``...). Bridge findings (``bridge.cmd_to_frames``) become tests
of ``bridge_<profile>.json`` through :func:`bridge_vector`, which takes one HandCmd_ sample, so any
source of single commands (the bridge fuzzer over DDS too) can use it; stream-reader findings
(``reader.feed``: byte chunks) become tests of ``stream.json`` through :func:`stream_vector`. A test's key names it by its
inputs: ``fuzz <op> <inputs>`` (a digest of them when long), so two findings with the same inputs
are one test.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from conformance.errors import UserError
from conformance.iut import IutError
from conformance.vectors import bridge_file, crc_file, dds_file, frame_file, mode_file, scaling_file, stream_file
from conformance.vectors.fmt import dumps, f64_bits
from conformance.vectors.spec import FileSpec, Note, TestSpec

#: Path inside the vector directory, next to the tcId registry.
FILE_NAME = "meta/promoted.json"
FLAG = "FuzzFinding"
NOTE = Note("EdgeCase", "An input the fuzzer (dex3-conformance fuzz) found an implementation under test getting wrong, "
            "kept as a golden vector with 'vectors promote' (vectors/meta/promoted.json holds the finding's id and "
            "exact request). The expected values are the reference codec's, computed when the file is generated, "
            "never the implementation's answer; the comment names the finding, its class and the implementation.")
_COMMENT = ("Fuzz findings promoted to golden vectors (dex3-conformance vectors promote ID). Inputs only: the "
            "generator computes every expected value with the reference codec and merges one test per entry into "
            "the vector file of its op, flagged FuzzFinding. Append-only, like the tcId registry. See docs/vectors.md.")
#: Longest inputs text written into a key as it is; longer ones are named by a digest.
_KEY_TEXT_MAX = 120
#: Sequences in the DDS vectors hold at most this many elements (the C codec's capacity).
SEQ_MAX = 64


class Unsupported(UserError):
    """The entry (or finding) has no place in any vector file; the message says why."""


@dataclass
class PromotedVector:
    """Where an entry goes and the test it becomes."""

    file: str
    group: str  # the test group's ``type``
    match: dict[str, Any]  # group parameters that must also match (a scaling group's field)
    test: TestSpec
    profile: Any = None  # the ScalingProfile of a profile-dependent file (bridge), else None

    def fits(self, group_type: str, params: dict[str, Any]) -> bool:
        return group_type == self.group and all(params.get(k) == v for k, v in self.match.items())


# -- the data file --------------------------------------------------------------------------

def load(directory: Path) -> list[dict[str, Any]]:
    """The entries of ``directory/meta/promoted.json`` in file order (none if it does not exist)."""
    path = directory / FILE_NAME
    if not path.is_file():
        return []
    doc = json.loads(path.read_text("utf-8"))
    return [dict(e) for e in doc.get("promoted", [])]


def dumps_entries(entries: list[dict[str, Any]]) -> str:
    return dumps({"comment": _COMMENT, "promoted": [_canonical(e) for e in entries]})


def _canonical(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _canonical(value[k]) for k in sorted(value)}
    if isinstance(value, list):
        return [_canonical(v) for v in value]
    return value


# -- entry -> test --------------------------------------------------------------------------

def _key(op: str, inputs: dict[str, Any]) -> str:
    """``fuzz OP k=v ...`` (inputs sorted by name), or ``fuzz OP sha256:...`` of their canonical JSON
    when they are long or structured (a DDS message)."""
    inputs = _canonical(inputs)
    text = " ".join(f"{k}={v}" for k, v in inputs.items())
    if len(text) > _KEY_TEXT_MAX or any(isinstance(v, (dict, list)) for v in inputs.values()):
        blob = json.dumps(inputs, separators=(",", ":"), allow_nan=False).encode()
        text = "sha256:" + hashlib.sha256(blob).hexdigest()[:16]
    return f"fuzz {op} {text}"


def _reference(op: str, args: Any) -> tuple[dict[str, Any] | None, IutError | None]:
    from conformance.shim.reference import ReferenceHandler

    try:
        return ReferenceHandler().handle(op, args), None
    except IutError as exc:
        return None, exc


def _hex(args: dict[str, Any], name: str, op: str) -> bytes:
    v = args.get(name)
    try:
        return bytes.fromhex(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise Unsupported(f"{op}: argument {name!r} is not a hex string ({v!r:.60}); a golden vector holds "
                          "well-formed requests only") from None


def _flags(test: TestSpec) -> TestSpec:
    flags = sorted({*test.flags, FLAG})
    return TestSpec(test.key, test.comment, test.result, test.data, flags)


def _refused(file: str, op: str, err: IutError, what: str) -> Unsupported:
    return Unsupported(f"{op}: the reference refuses this request ({err.kind}: {err.message}) and {file} has no "
                       f"test type for {what}")


def vector_for(entry: dict[str, Any]) -> PromotedVector:
    """The test ``entry`` becomes, expected values from the reference (see the module docstring)."""
    op = entry.get("op")
    args = entry.get("args")
    comment = str(entry.get("comment") or f"fuzz finding {entry.get('finding', '?')}")
    if not isinstance(op, str):
        raise Unsupported("the entry names no op")
    if not isinstance(args, dict):
        raise Unsupported(f"{op}: the request's arguments are not a JSON object")
    builder = _BUILDERS.get(op)
    if builder is None:
        if op == "hand.program":
            raise Unsupported("hand.program: a timed program of commands and silences sent to a hand over DDS "
                              "(--target hand) is no golden vector; the finding stays replayable with 'fuzz replay'")
        raise Unsupported(f"op {op!r} has no vector file")
    pv = builder(op, args, entry, comment)
    pv.test = _flags(pv.test)
    return pv


def _frame(op: str, args: dict[str, Any], entry: dict[str, Any], comment: str) -> PromotedVector:
    from conformance.codec.errors import FrameError
    from conformance.codec.frame import decode_frame

    res, err = _reference(op, args)
    if op == "frame.decode":
        data = _hex(args, "frame", op)
        key = _key(op, {"frame": data.hex()})
        if err is None:
            return PromotedVector(frame_file.NAME, "FrameTest", {}, frame_file._valid(key, decode_frame(data),
                                                                                      comment, []))
        try:
            decode_frame(data)
        except FrameError as exc:
            if exc.kind in ("length", "header", "crc"):
                return PromotedVector(frame_file.NAME, "FrameInvalidTest", {},
                                      frame_file._invalid(key, data, exc.kind, comment, []))
        raise _refused(frame_file.NAME, op, err, f"error kind {err.kind!r}")
    if err is not None:
        raise _refused(frame_file.NAME, op, err, "a frame.encode that must fail")
    f = decode_frame(bytes.fromhex(res["frame"]))  # type: ignore[index]
    return PromotedVector(frame_file.NAME, "FrameTest", {}, frame_file._valid(_key(op, f.to_dict()), f, comment, []))


def _crc(op: str, args: dict[str, Any], entry: dict[str, Any], comment: str) -> PromotedVector:
    data = _hex(args, "data", op)
    key = _key(op, {"data": data.hex()})
    _, err = _reference(op, args)
    if err is None:
        return PromotedVector(crc_file.NAME, "CrcTest", {}, crc_file._valid(key, data, comment, []))
    if err.kind == "length":
        return PromotedVector(crc_file.NAME, "CrcInvalidLengthTest", {},
                              TestSpec(key, comment, "invalid", {"data": data.hex(), "error": "length"}))
    raise _refused(crc_file.NAME, op, err, f"error kind {err.kind!r}")


def _mode(op: str, args: dict[str, Any], entry: dict[str, Any], comment: str) -> PromotedVector:
    res, err = _reference(op, args)
    names = ("mode",) if op == "mode.unpack" else ("motor_id", "status", "timeout")
    if err is not None and err.kind != "range":
        raise _refused(mode_file.NAME, op, err, f"error kind {err.kind!r}")
    inputs = {n: int(args[n]) for n in names}  # the reference read them as integers (3.0 is 3)
    key = _key(op, inputs)
    if err is None:
        byte = inputs["mode"] if op == "mode.unpack" else res["mode"]  # type: ignore[index]
        t = mode_file._mode_test(byte)
        return PromotedVector(mode_file.NAME, "RisModeUnpackTest", {},
                              TestSpec(key, comment, t.result, t.data, t.flags))
    if op == "mode.unpack":
        raise _refused(mode_file.NAME, op, err, "a mode.unpack that must fail (its tests are the 256 bytes)")
    data = {"motorId": inputs["motor_id"], "status": inputs["status"], "timeout": inputs["timeout"], "error": "range"}
    return PromotedVector(mode_file.NAME, "RisModePackTest", {}, TestSpec(key, comment, "invalid", data,
                                                                          ["FieldOutOfRange"]))


def scale_field(op: str, args: dict[str, Any], expected: dict[str, Any] | None = None,
                got: dict[str, Any] | None = None) -> str:
    """The one raw field a scaling test of this request is about (scaling tests vary one field,
    the others zero): the only non-zero input; else the first field whose answer differed between
    the reference (``expected``) and the IUT (``got``); else the first non-finite or non-zero input."""
    from conformance.codec.layout import RAW_FIELDS
    from conformance.codec.scaling import PHYSICAL_NAMES
    from conformance.shim.reference import float_from_json

    def name(field: str) -> str:
        return PHYSICAL_NAMES[field] if op == "scale.to_raw" else field

    values: dict[str, Any] = {}
    for f in RAW_FIELDS:
        try:
            values[f] = float_from_json(args.get(name(f), 0.0), name(f)) if op == "scale.to_raw" else args.get(f, 0)
        except IutError:
            values[f] = math.nan
    nonzero = [f for f in RAW_FIELDS if (f64_bits(values[f]) != f64_bits(0.0) if op == "scale.to_raw"
                                         else values[f] != 0)]
    if len(nonzero) == 1:
        return nonzero[0]
    exp = (expected or {}).get("result") or {}
    res = (got or {}).get("result") or {}
    out_name = (lambda f: f) if op == "scale.to_raw" else (lambda f: PHYSICAL_NAMES[f])
    differing = [f for f in RAW_FIELDS if isinstance(res, dict) and out_name(f) in exp
                 and json.dumps(exp.get(out_name(f))) != json.dumps(res.get(out_name(f)))]
    candidates = [f for f in differing if f in nonzero] or differing
    if not candidates and op == "scale.to_raw":
        candidates = [f for f in nonzero if not math.isfinite(values[f])]
    return (candidates or nonzero or list(RAW_FIELDS))[0]


def _scale(op: str, args: dict[str, Any], entry: dict[str, Any], comment: str) -> PromotedVector:
    from conformance.codec.layout import RAW_FIELDS
    from conformance.codec.scaling import PHYSICAL_NAMES, builtin_profiles, load_profile
    from conformance.shim.reference import float_from_json

    _, err = _reference(op, args)
    profile = args.get("profile", "dex3")
    if not isinstance(profile, str) or profile not in builtin_profiles():
        raise Unsupported(f"{op}: profile {profile!r} is not a shipped profile, so it has no vector file "
                          f"(shipped: {', '.join(builtin_profiles())})")
    name = scaling_file.file_name(profile)
    field = entry.get("field") or scale_field(op, args)
    if field not in RAW_FIELDS:
        raise Unsupported(f"{op}: field {field!r} is not one of {', '.join(RAW_FIELDS)}")
    p = load_profile(profile)
    phys = PHYSICAL_NAMES[field]
    if op == "scale.from_raw":
        if err is not None:
            raise _refused(name, op, err, "a scale.from_raw that must fail")
        raw = int(args[field])
        x = p.field_to_physical(field, raw)
        return PromotedVector(name, "ScaleFromRawTest", {"field": field}, TestSpec(
            _key(op, {"profile": profile, "field": field, "raw": raw}), comment, "valid",
            {"raw": raw, **scaling_file._value(x)}))
    if err is not None and err.kind not in ("nan", "range"):
        raise _refused(name, op, err, f"error kind {err.kind!r}")
    try:
        x = float_from_json(args.get(phys, 0.0), phys)
    except IutError as exc:
        raise Unsupported(f"{op}: {exc.message}") from None
    saturation = args.get("saturation", p.saturation)
    inputs = {"profile": profile, "field": field, "valueBits": f64_bits(x)}
    if saturation != p.saturation:
        if saturation != "strict":
            raise Unsupported(f"{op}: {name} has no test type for saturation {saturation!r} on profile {profile!r}")
        inputs["saturation"] = saturation
    key = _key(op, inputs)
    if not math.isfinite(x):
        return PromotedVector(name, "ScaleToRawInvalidTest", {"field": field},
                              TestSpec(key, comment, "invalid", {**scaling_file._value(x), "error": "nan"},
                                       ["NonFinite"]))
    if "saturation" in inputs:
        t = scaling_file.strict_test(p, field, x, key, comment)
        return PromotedVector(name, "ScaleToRawStrictTest", {"field": field},
                              TestSpec(key, comment, t.result, t.data, t.flags))
    return PromotedVector(name, "ScaleToRawTest", {"field": field},
                          scaling_file.to_raw_test(p, field, x, key, comment, []))


def _cdr(op: str, args: dict[str, Any], entry: dict[str, Any], comment: str) -> PromotedVector:
    msg = op.split(".", 1)[0]
    kind = dds_file.HAND_CMD if msg == "hand_cmd" else dds_file.HAND_STATE
    res, err = _reference(op, args)
    if op.endswith(".decode"):
        data = _hex(args, "cdr", op)
        key = _key(op, {"cdr": data.hex()})
        if err is not None:
            if err.kind != "invalid":
                raise _refused(kind.NAME, op, err, f"error kind {err.kind!r}")
            return PromotedVector(kind.NAME, "CdrInvalidTest", {},
                                  TestSpec(key, comment, "invalid", {"cdr": data.hex(), "error": "invalid"}))
        message = res[msg]  # type: ignore[index]
    else:
        if err is not None:
            raise _refused(kind.NAME, op, err, f"a {op} that must fail")
        message = kind.canonical(args[msg])
        data = bytes.fromhex(res["cdr"])  # type: ignore[index]
        key = _key(op, {msg: message})
    for name, value in message.items():
        if isinstance(value, list) and len(value) > SEQ_MAX:
            raise Unsupported(f"{op}: {name} holds {len(value)} elements; the vectors' sequences hold at most "
                              f"{SEQ_MAX} (the C codec's capacity)")
    if kind._bytes(message) == data:
        return PromotedVector(kind.NAME, "CdrTest", {}, TestSpec(key, comment, "valid",
                                                                 {"message": message, "cdr": data.hex()}))
    # The reference decodes bytes it would not write: one of the readings the file marks acceptable.
    if data[:2] == b"\x00\x00":
        flag = "BigEndian"
    elif len(data) > 3 and data[3] & 3:
        flag = "EncapsulationPadding"
    else:
        flag = "NonZeroPadding"
    return PromotedVector(kind.NAME, "CdrTest", {}, TestSpec(key, comment, "acceptable",
                                                             {"message": message, "cdr": data.hex()}, [flag]))


def bridge_vector(hand_cmd: Any, profile: Any = "dex3", overrides: dict[str, str] | None = None,
                  expected_frames: list[str] | None = None, comment: str = "",
                  key_op: str = "bridge.cmd_to_frames") -> PromotedVector:
    """The test of ``bridge_<profile>.json`` one HandCmd_ sample becomes (reusable by any source of
    single commands: a ``bridge.cmd_to_frames`` finding, a DDS bridge-program finding).

    ``hand_cmd``: the command in the shim protocol's JSON mapping; ``profile``: a shipped name, a
    TOML path or a ScalingProfile; ``overrides``: the ``rounding``/``saturation`` the command was
    sent with (every test holds every policy's answer, so they only pick what ``expected_frames``
    is compared with); ``expected_frames``: the frames the finding's oracle expected (hex), or None
    for "must send nothing". The test's expected values are the reference's, computed now; if
    ``expected_frames`` is given and the reference now answers otherwise, :class:`Unsupported`."""
    from conformance.codec.scaling import ScalingProfile, load_profile

    try:
        p = profile if isinstance(profile, ScalingProfile) else load_profile(profile)
    except ValueError as exc:
        raise Unsupported(f"{key_op}: profile {profile!r}: {exc}") from None
    try:
        message = bridge_file.canonical(hand_cmd)
    except (ValueError, TypeError, KeyError, OverflowError) as exc:
        raise Unsupported(f"{key_op}: the HandCmd_ is not well formed ({exc}); a golden vector holds "
                          "well-formed commands only") from None
    n = len(message.get("motor_cmd", []))
    if n > SEQ_MAX:
        raise Unsupported(f"{key_op}: motor_cmd holds {n} elements; the vectors' sequences hold at most {SEQ_MAX} "
                          "(the C codec's capacity)")
    overrides = dict(overrides or {})
    unknown = set(overrides) - {"rounding", "saturation"}
    if unknown:
        raise Unsupported(f"{key_op}: unknown overrides {sorted(unknown)}")
    try:
        now = bridge_file.outcome(message, p, overrides.get("rounding"), overrides.get("saturation"))
    except ValueError as exc:
        raise Unsupported(f"{key_op}: {exc}") from None
    if expected_frames is not None and now["frames"] != [str(f).lower() for f in expected_frames]:
        raise Unsupported(f"{key_op}: the reference now gives {now} for this command, not the frames the finding "
                          "expected: replay the finding ('fuzz replay') before promoting it")
    key = _key(key_op, {"profile": p.name, "hand_cmd": message})
    name = bridge_file.file_name(p.name)
    if bridge_file.rejection(message, p) is not None:
        return PromotedVector(name, "BridgeInvalidTest", {}, bridge_file.invalid_test(key, comment, message, p, []),
                              p)
    return PromotedVector(name, "BridgeTest", {}, bridge_file.valid_test(key, comment, message, p, []), p)


def _bridge(op: str, args: dict[str, Any], entry: dict[str, Any], comment: str) -> PromotedVector:
    expected = entry.get("expectedFrames")
    return bridge_vector(args.get("hand_cmd"), args.get("profile", "dex3"),
                         {k: args[k] for k in ("rounding", "saturation") if k in args},
                         expected if isinstance(expected, list) else None, comment, op)


def stream_vector(chunks: list[str], comment: str = "") -> PromotedVector:
    """The test of ``stream.json`` a byte stream (hex chunks, as a reader finding holds them)
    becomes: the stream with the standard chunkings and its own, events from the reference reader."""
    try:
        parts = [bytes.fromhex(c) for c in chunks]
    except (TypeError, ValueError):
        raise Unsupported("reader.feed: the chunks are not hex strings") from None
    data = b"".join(parts)
    own = [len(c) for c in parts if c]
    try:
        test = stream_file.stream_test(_key("reader.feed", {"stream": data.hex()}), comment, data, [], [own] if own
                                       else None)
    except ValueError as exc:
        raise Unsupported(f"reader.feed: {exc} (a reference bug: report it)") from None
    return PromotedVector(stream_file.NAME, "StreamTest", {}, test)


def _stream(op: str, args: dict[str, Any], entry: dict[str, Any], comment: str) -> PromotedVector:
    chunks = args.get("chunks")
    if not isinstance(chunks, list):
        raise Unsupported("reader.feed: the entry holds no chunks")
    return stream_vector(chunks, comment)


_BUILDERS = {
    "frame.decode": _frame, "frame.encode": _frame, "crc32": _crc, "mode.pack": _mode, "mode.unpack": _mode,
    "scale.to_raw": _scale, "scale.from_raw": _scale,
    "hand_cmd.decode": _cdr, "hand_cmd.encode": _cdr, "hand_state.decode": _cdr, "hand_state.encode": _cdr,
    "bridge.cmd_to_frames": _bridge, "reader.feed": _stream,
}
#: Each vector file's notes, for flags a promoted test brings into a file whose built tests lack them.
_NOTES = {crc_file.NAME: crc_file.NOTES, frame_file.NAME: frame_file.NOTES, mode_file.NAME: mode_file.NOTES,
          dds_file.HAND_CMD.NAME: dds_file.NOTES, dds_file.HAND_STATE.NAME: dds_file.NOTES,
          stream_file.NAME: stream_file.NOTES}


def notes_of(file: str) -> dict[str, Note]:
    if file.startswith("bridge_"):
        return bridge_file.NOTES
    return _NOTES.get(file, scaling_file.NOTES if file.startswith("scaling_") else {})


# -- merging into the generator's specs -------------------------------------------------------

def merge(specs: list[FileSpec], entries: list[dict[str, Any]]) -> None:
    """Add one test per entry to the spec of its file (in place). A test whose key the file already
    has is left out (the same inputs, already a test). ``ValueError`` when an entry cannot be
    placed: generation must not silently drop a published vector."""
    by_name = {s.name: s for s in specs}
    for e in entries:
        try:
            pv = vector_for(e)
        except Unsupported as exc:
            raise ValueError(f"{FILE_NAME}: finding {e.get('finding')!r}: {exc}") from None
        spec = by_name.get(pv.file)
        if spec is None:
            raise ValueError(f"{FILE_NAME}: finding {e.get('finding')!r} belongs in {pv.file}, which is not generated")
        if pv.test.key in set(spec.keys()):
            continue
        group = next((g for g in spec.groups if pv.fits(g.type, g.params)), None)
        if group is None:
            raise ValueError(f"{FILE_NAME}: finding {e.get('finding')!r}: {pv.file} has no {pv.group} group "
                             f"matching {pv.match}")
        group.tests = [*group.tests, pv.test]
        missing = {f for f in pv.test.flags if f not in spec.notes and f != FLAG}
        spec.notes = {**spec.notes, FLAG: NOTE, **{f: notes_of(pv.file)[f] for f in sorted(missing)}}
