"""The oracles: what makes one case a finding, and which class of finding. Pure.

Six classes, reported apart (each has its own :class:`FindingClass`):

- ``crash``: the IUT died or raised (adapter verdict ``crashed``/``unreachable``);
- ``hang``: no answer within the timeout (``timeout``);
- ``protocol-error``: an answer that is not a shim reply (garbage, wrong id, twice...);
- ``actuation-on-invalid``: the reference refuses the input and the IUT acts on it: a bridge that
  returns motor frames for an invalid HandCmd_, a decoder that accepts a frame the reference
  rejects, a reader that emits a frame from bytes the reference discards. Safety first: this class
  wins over ``differential`` when both apply;
- ``differential``: any other disagreement with the reference (the comparison is the check
  catalogue's :func:`conformance.checks.compare.diff`, with the float rule the catalogue's checks
  use for that op);
- ``unsolicited``: a bridge program writing frames while no command is outstanding
  (``conformance.fuzz.bridge_wire``).

A flag's ``signature`` is stable across runs and inputs (class, op, what went wrong, CRC class):
the campaign keeps one finding per signature.
"""

from __future__ import annotations

import enum
import re
from dataclasses import dataclass
from typing import Any

from conformance.checks.compare import diff
from conformance.shim.ops import BY_NAME, actuating_ops
from conformance.shim.outcome import Outcome
from conformance.strategies.cases import Case


class FindingClass(str, enum.Enum):
    CRASH = "crash"
    HANG = "hang"
    PROTOCOL = "protocol-error"
    ACTUATION = "actuation-on-invalid"
    DIFFERENTIAL = "differential"
    UNSOLICITED = "unsolicited"  # a bridge program's frames while no command was outstanding


_FAILURE_CLASS = {"crashed": FindingClass.CRASH, "unreachable": FindingClass.CRASH,
                  "timeout": FindingClass.HANG, "protocol-error": FindingClass.PROTOCOL}
#: Ops whose ok answer makes something move: a motor frame sent, or a frame accepted (the shim
#: ops the op table marks actuating, and the stream reader's pseudo-op: a frame emitted).
ACTUATING_OPS = actuating_ops() | {"reader.feed"}


@dataclass(frozen=True)
class Flag:
    """One case judged a finding."""

    cls: FindingClass
    signature: str
    detail: str
    expected: dict[str, Any]
    got: dict[str, Any]


def float_rule(op: str) -> str:
    """The float comparison the catalogue's checks of ``op`` use (the loosest of them)."""
    rules = _catalogue_rules()
    return rules.get(op, BY_NAME[op].floats if op in BY_NAME else "exact")


_RULES: dict[str, str] | None = None
_LOOSENESS = ("exact", "f32", "ulp4")


def _catalogue_rules() -> dict[str, str]:
    global _RULES
    if _RULES is None:
        _RULES = {}
        try:
            from conformance.checks.registry import codec_impl, registered_ids

            for cid in sorted(registered_ids()):
                try:
                    impl = codec_impl(cid)
                except KeyError:
                    continue  # an observation check
                op, rule = impl.op, getattr(impl, "floats", "exact")
                if op and rule in _LOOSENESS and _LOOSENESS.index(rule) > _LOOSENESS.index(_RULES.get(op, "exact")):
                    _RULES[op] = rule
        except Exception:  # noqa: BLE001 - the catalogue is optional for the fuzzer: fall back to our rules
            _RULES = {}
    return _RULES


_DEATH = re.compile(r"killed by (SIG\w+)|exited with status (-?\d+)|raised (\w+)")


def _how_it_died(message: str) -> str:
    """``:SIGSEGV``, ``:exit-3`` or ``:ZeroDivisionError`` (in-process): two different crash bugs in
    one op get two signatures (the adapters write these words in every crash message)."""
    m = _DEATH.search(message)
    if m is None:
        return ""
    sig, status, exc = m.groups()
    return f":{sig}" if sig else f":exit-{status}" if status is not None else f":{exc}"


def _path(detail: str) -> str:
    """The field a difference is in, list indices dropped (one bug, whichever motor or event)."""
    head = detail.split(":", 1)[0]
    return re.sub(r"\[\d+\]", "[]", head) if head.startswith("result") else "value"


def acceptable(case: Case, expected: Outcome, got: Outcome, alternatives: dict[str, Outcome] | None = None) -> bool:
    """The suite's rules for answers that differ from the reference and are still right: a
    declared ``--accept`` variant's answer (``alternatives``), and a decoder refusing as
    ``invalid`` what docs/protocol.md A24 leaves to the decoder (non-zero CDR padding, a
    big-endian header, encapsulation options)."""
    rule = float_rule(case.op)
    if alternatives and any(diff(alt, got, rule) is None for alt in alternatives.values()):
        return True
    if expected.ok and got.error_kind == "invalid" and case.op in _A24_OPS:
        from conformance.idl import cdr

        try:
            data = bytes.fromhex(case.args.get("cdr", ""))
        except (TypeError, ValueError):
            return False
        return cdr.acceptable_either_way(_A24_OPS[case.op](), data) is not None
    return False


def _hand_cmd() -> type:
    from conformance.idl.types import HandCmd_

    return HandCmd_


def _hand_state() -> type:
    from conformance.idl.types import HandState_

    return HandState_


_A24_OPS = {"hand_cmd.decode": _hand_cmd, "hand_state.decode": _hand_state}


def judge(case: Case, expected: Outcome, got: Outcome, alternatives: dict[str, Outcome] | None = None) -> Flag | None:
    """The finding ``got`` makes for ``case`` (``expected`` from the reference), or None.

    ``alternatives``: the outcomes of the declared ``--accept`` variants (see :func:`acceptable`)."""
    crc = case.tag("crc")
    suffix = f"[crc:{crc}]" if crc else ""

    def flag(cls: FindingClass, what: str, detail: str) -> Flag:
        return Flag(cls, f"{cls.value}:{case.op}:{what}{suffix}", detail, expected.to_json(), got.to_json())

    if got.failure is not None:
        # A dead or stuck IUT is one bug whatever the CRC class of the input that hit it.
        cls = _FAILURE_CLASS.get(got.failure, FindingClass.CRASH)
        how = _how_it_died(got.message) if cls is FindingClass.CRASH and got.failure == "crashed" else ""
        return Flag(cls, f"{cls.value}:{case.op}:{got.failure}{how}", got.message, expected.to_json(), got.to_json())
    if acceptable(case, expected, got, alternatives):
        return None
    if not expected.ok and got.ok and case.op in ACTUATING_OPS and _acts(case.op, got.result):
        return flag(FindingClass.ACTUATION, f"accepted-{expected.error_kind}",
                    f"reference refuses ({expected.error_kind}: {expected.message}); the IUT acted on it")
    if "malformed" in case.tags and not expected.ok and not got.ok:
        return None  # wrong argument types: any error reply is right
    d = diff(expected, got, float_rule(case.op))
    if d is None:
        return None
    # Where the reference found the fault (a field, a message path; list indices dropped), so one
    # finding cannot hide a different bug in another field behind the same error kind.
    at = "@" + re.sub(r"\[\d+\]", "[]", expected.where) if expected.where else ""
    if expected.ok != got.ok:
        what = f"error-{got.error_kind}" if expected.ok else f"ok-not-{expected.error_kind}{at}"
    elif not expected.ok:
        what = f"kind-{expected.error_kind}-got-{got.error_kind}{at}"
    else:
        what = _path(d)
    return flag(FindingClass.DIFFERENTIAL, what, d)


def _acts(op: str, result: dict[str, Any] | None) -> bool:
    if op == "bridge.cmd_to_frames":
        frames = (result or {}).get("frames")
        return bool(frames) if isinstance(frames, list) else True
    return True
