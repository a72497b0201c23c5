"""The reference implementation of every shim operation, over the reference codec, and its variants.

``ReferenceHandler().handle(op, args)`` returns the result dict or raises
:class:`~conformance.iut.IutError`. It is what the Python shim serves, what
``python:conformance.shim.reference:ReferenceHandler`` names, and the oracle that
differential checks compare an IUT with. No I/O.

Declared variants: ``--accept rounding=nearest-even`` declares that the IUT rounds to
nearest-even where the profile says otherwise; an answer that differs from the reference but
equals the variant's (:class:`VariantHandler`) is ``acceptable``. Known variants
(:data:`VARIANTS`): ``rounding=truncate|nearest-even|nearest-away``, ``saturation=clamp|strict``,
``reserved=reject`` (decoders refuse a non-zero reserved byte), ``status6=forward|refuse`` (what
the firmware does with a status-6 command, A3: read by the bridge and controller checks through
``conformance.checks.status6``, not by a handler), ``type-info=required`` (an endpoint that
announces no type information fails TYPE-001/002 instead of being acceptable, A27: read by
``conformance.checks.roles.types``, not by a handler).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from conformance import __version__
from conformance.codec.crc import crc32_bytes
from conformance.codec.errors import CodecError
from conformance.codec.frame import MotorCmdFrame, decode_frame
from conformance.codec.layout import RAW_FIELDS
from conformance.codec.mode import RisMode
from conformance.codec.scaling import ROUNDING_MODES, SATURATION_POLICIES, ScalingProfile, load_profile
from conformance.errors import UserError
from conformance.iut import IutError
from conformance.shim.ops import NAMES
from conformance.shim.values import double_from_json, f64_json


def float_from_json(value: Any, name: str) -> float:
    """A shim double field ``name``: a JSON number, or "nan" / "inf" / "-inf" / "f32:HHHHHHHH"
    (:func:`conformance.shim.values.double_from_json`); else IutError ``invalid``."""
    if isinstance(value, bool):
        raise IutError("invalid", f"{name} must be a number, not a boolean")
    try:
        return double_from_json(value)
    except ValueError as exc:
        raise IutError("invalid", f"{name} {exc}") from None


# A shim double on output: one convention, kept in conformance.shim.values.
float_to_json = f64_json


_METHOD = {"scale.to_raw": "_to_raw", "scale.from_raw": "_from_raw", "bridge.cmd_to_frames": "_cmd_to_frames"}


def _int(args: dict[str, Any], name: str) -> int:
    try:
        v = args[name]
    except KeyError:
        raise IutError("invalid", f"missing argument {name!r}") from None
    if isinstance(v, float) and v.is_integer():  # docs/iut-protocol.md: 3.0 is the integer 3
        return int(v)
    if isinstance(v, bool) or not isinstance(v, int):
        raise IutError("invalid", f"{name} must be an integer, not {v!r}")
    return v


def _hex(args: dict[str, Any], name: str) -> bytes:
    v = args.get(name)
    if not isinstance(v, str):
        raise IutError("invalid", f"{name} must be a hex string")
    try:
        return bytes.fromhex(v)
    except ValueError:
        raise IutError("invalid", f"{name} is not valid hex") from None


class ReferenceHandler:
    """Serves the shim operations with the reference codec."""

    name = "dex3-conformance reference"

    def __init__(self) -> None:
        self._profiles: dict[str, ScalingProfile] = {}
        # Every op of the table (conformance.shim.ops), in its order; op "a.b" is method _a_b
        # unless _METHOD names another (subclasses, the mutants among them, override them).
        self._ops: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {
            op: getattr(self, _METHOD.get(op, "_" + op.replace(".", "_"))) for op in NAMES}

    @property
    def ops(self) -> list[str]:
        return list(self._ops)

    def handle(self, op: str, args: dict[str, Any] | None) -> dict[str, Any]:
        fn = self._ops.get(op)
        if fn is None:
            raise IutError("unsupported", f"unknown op {op!r}")
        if not isinstance(args, dict):
            raise IutError("invalid", "args must be a JSON object")
        try:
            return fn(args)
        except CodecError as exc:
            where = getattr(exc, "field", None) or getattr(exc, "path", None) or ""
            raise IutError(exc.kind, str(exc), where if isinstance(where, str) else "") from None
        except (KeyError, TypeError) as exc:
            raise IutError("invalid", f"bad arguments for {op}: {exc}") from None

    # -- ops -------------------------------------------------------------------------------
    def _hello(self, args: dict[str, Any]) -> dict[str, Any]:
        return {"name": self.name, "version": __version__, "ops": self.ops}

    def _shutdown(self, args: dict[str, Any]) -> dict[str, Any]:
        return {}

    def _mode_pack(self, a: dict[str, Any]) -> dict[str, Any]:
        return {"mode": RisMode(_int(a, "motor_id"), _int(a, "status"), _int(a, "timeout")).byte}

    def _mode_unpack(self, a: dict[str, Any]) -> dict[str, Any]:
        m = RisMode.from_byte(_int(a, "mode"))
        return {"motor_id": m.motor_id, "status": m.status, "timeout": m.timeout}

    def _crc32(self, a: dict[str, Any]) -> dict[str, Any]:
        return {"crc": crc32_bytes(_hex(a, "data"))}

    def _frame_encode(self, a: dict[str, Any]) -> dict[str, Any]:
        f = MotorCmdFrame(RisMode(_int(a, "motor_id"), _int(a, "status"), _int(a, "timeout")),
                          *(_int(a, r) for r in RAW_FIELDS), res=_int(a, "res") if "res" in a else 0)
        return {"frame": f.encode().hex()}

    def _frame_decode(self, a: dict[str, Any]) -> dict[str, Any]:
        return decode_frame(_hex(a, "frame")).to_dict()

    def profile(self, name: Any) -> ScalingProfile:
        if not isinstance(name, str):
            raise IutError("invalid", "profile must be a string")
        if name not in self._profiles:
            try:
                self._profiles[name] = load_profile(name)
            except CodecError as exc:
                raise IutError("unsupported", str(exc)) from None
            except OSError as exc:  # a name no file system can look up (found by the atheris request target)
                raise IutError("unsupported", f"unknown profile: {exc.strerror}") from None
        return self._profiles[name]

    @staticmethod
    def overrides(a: dict[str, Any]) -> dict[str, str]:
        """The optional ``rounding`` / ``saturation`` arguments, checked: not a string -> invalid,
        an unknown string -> unsupported (docs/iut-protocol.md, error precedence)."""
        out = {}
        for key, allowed in (("rounding", ROUNDING_MODES), ("saturation", SATURATION_POLICIES)):
            if key in a:
                value = a[key]
                if not isinstance(value, str):
                    raise IutError("invalid", f"{key} must be a string, not {value!r}")
                if value not in allowed:
                    raise IutError("unsupported", f"{key} {value!r} is not one of {', '.join(allowed)}")
                out[key] = value
        return out

    # Error precedence (docs/iut-protocol.md section 5) for the three profile ops: the profile,
    # then the overrides, then the op's own arguments in their documented order.
    def _to_raw(self, a: dict[str, Any]) -> dict[str, Any]:
        p = self.profile(a.get("profile", "dex3"))
        overrides = self.overrides(a)
        phys = {k: float_from_json(a[k], k) for k in ("tau", "dq", "q", "kp", "kd")}
        return p.to_raw(**phys, **overrides)

    def _from_raw(self, a: dict[str, Any]) -> dict[str, Any]:
        p = self.profile(a.get("profile", "dex3"))
        self.overrides(a)  # checked like scale.to_raw's, then without effect
        return {k: float_to_json(v) for k, v in p.to_physical(**{r: _int(a, r) for r in RAW_FIELDS}).items()}

    def _cmd_to_frames(self, a: dict[str, Any]) -> dict[str, Any]:
        from conformance.bridge import cmd_to_frames
        from conformance.idl import hand_cmd_from_json

        p = self.profile(a.get("profile", "dex3"))
        overrides = self.overrides(a)
        cmd = hand_cmd_from_json(a["hand_cmd"])
        return {"frames": [f.hex() for f in cmd_to_frames(cmd, p, **overrides)]}

    def _hand_cmd_encode(self, a: dict[str, Any]) -> dict[str, Any]:
        from conformance.idl import encode_hand_cmd, hand_cmd_from_json

        return {"cdr": encode_hand_cmd(hand_cmd_from_json(a["hand_cmd"])).hex()}

    def _hand_cmd_decode(self, a: dict[str, Any]) -> dict[str, Any]:
        from conformance.idl import decode_hand_cmd, hand_cmd_to_json

        return {"hand_cmd": hand_cmd_to_json(decode_hand_cmd(_hex(a, "cdr")))}

    def _hand_state_encode(self, a: dict[str, Any]) -> dict[str, Any]:
        from conformance.idl import encode_hand_state, hand_state_from_json

        return {"cdr": encode_hand_state(hand_state_from_json(a["hand_state"])).hex()}

    def _hand_state_decode(self, a: dict[str, Any]) -> dict[str, Any]:
        from conformance.idl import decode_hand_state, hand_state_to_json

        return {"hand_state": hand_state_to_json(decode_hand_state(_hex(a, "cdr")))}


VARIANTS: dict[str, tuple[str, ...]] = {
    "rounding": ROUNDING_MODES,
    "saturation": SATURATION_POLICIES,
    "reserved": ("reject",),
    "status6": ("forward", "refuse"),  # A3: conformance.checks.status6 reads it (no reference variant)
    "type-info": ("required",),  # A27: conformance.checks.roles.types reads it (no reference variant)
}


class VariantError(UserError):
    """An --accept value that names no known variant (a usage error)."""


def parse_variant(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    key, value = key.strip(), value.strip()
    if not sep or key not in VARIANTS or value not in VARIANTS[key]:
        known = "; ".join(f"{k}={'|'.join(v)}" for k, v in VARIANTS.items())
        raise VariantError(f"unknown variant {text!r}; known: {known}")
    return key, value


class VariantHandler(ReferenceHandler):
    """The reference with one declared variant applied."""

    def __init__(self, key: str, value: str) -> None:
        super().__init__()
        self.key, self.value = key, value

    def profile(self, name: Any) -> ScalingProfile:
        p = super().profile(name)
        if self.key in ("rounding", "saturation") and getattr(p, self.key) != self.value:
            return p.with_options(**{self.key: self.value})
        return p

    def _frame_decode(self, a: dict[str, Any]) -> dict[str, Any]:
        if self.key == "reserved":
            return decode_frame(_hex(a, "frame"), reserved="error").to_dict()
        return super()._frame_decode(a)
