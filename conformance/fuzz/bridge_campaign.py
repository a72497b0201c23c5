"""A ``--target bridge`` campaign on a bridge program (``dds:role=bridge`` or ``sim:bridge``).

The generation is the shim-op bridge target's: each Hypothesis example draws a HandCmd_ request
(valid, boundary, invalid by count, mode or NaN/inf; ``conformance.strategies``) and a seed,
and :func:`~conformance.fuzz.expand.expand` makes a batch of variants of it; a quarter of the
examples draw a valid command whose batch is turned into raw CDR instead (:func:`malformed_cdr`: a sequence length that lies, a
truncated sequence, trailing bytes, the legacy layout, another encapsulation, flipped bytes).
The batch is sent to the bridge program in lockstep (``conformance.fuzz.bridge_target``).

A run stops at the first new signature (Hypothesis' own shrinker is off: every example costs real
time on a real line). The failing program (the batch up to the failing command) is then shrunk
here, for at most ``--shrink-budget`` seconds: commands deleted (halves first, then single
ones) while the same signature still comes, then the last command simplified (whole motors, then
single values, set to a held motor's zeros). Candidates run on the campaign's bridge; the result
is confirmed on a freshly launched one (a bridge keeps state: a stale-CRC cache needs the earlier
command), and if it does not fail there, shrinking starts again from the batch with a fresh
launch per candidate. What is saved always failed on a fresh launch when the bridge is launched
by the harness (``finding.shrunk`` says whether shrinking finished); an external bridge is
confirmed on itself.
"""

from __future__ import annotations

import random
import sys
import time
from collections.abc import Callable, Iterator
from typing import Any

from hypothesis import strategies as st

from conformance.fuzz.bridge_target import DEADLINE_S, BridgeWireTarget
from conformance.fuzz.bridge_wire import CDR_HOWS, CDR_OP, CMD_OP, OP, program_commands
from conformance.fuzz.campaign_base import CampaignBase, _jsonable
from conformance.fuzz.expand import expand
from conformance.fuzz.findings import Finding
from conformance.fuzz.oracles import Flag
from conformance.strategies.cases import Case
from conformance.strategies.messages import hand_cmds
from conformance.strategies.requests import profile_arg, target_requests

CDR_SHARE = 0.25  # of the drawn examples: their batch is written as malformed raw CDR


def malformed_cdr(case: Case, how: str, rng: random.Random) -> Case:
    """``case`` (a ``bridge.cmd_to_frames`` request) as raw CDR bytes broken the ``how`` way."""
    from conformance.idl import cdr
    from conformance.idl.jsonmap import hand_cmd_from_json
    from conformance.idl.legacy import LegacyHandCmd_, encode_legacy_hand_cmd

    msg = hand_cmd_from_json(case.args["hand_cmd"])
    raw = bytearray(cdr.encode(msg))
    n = len(msg.motor_cmd)
    if how == "length-long":
        raw[4:8] = rng.choice([n + 1, n + rng.randint(2, 9), 0xFFFFFFFF]).to_bytes(4, "little")
    elif how == "length-short":
        raw[4:8] = max(0, n - rng.randint(1, max(1, n))).to_bytes(4, "little")
    elif how == "truncated":
        raw = raw[:rng.randrange(4, len(raw))]
    elif how == "trailing":
        raw += bytes(rng.randrange(256) for _ in range(rng.choice([1, 3, 4, 8, 28])))
    elif how == "legacy":
        raw = bytearray(encode_legacy_hand_cmd(LegacyHandCmd_(motor_cmd=msg.motor_cmd)))
    elif how == "header":
        raw[0:4] = rng.choice([b"\x00\x00\x00\x00", b"\x00\x07\x00\x00", b"\x00\x01\x00\x04", b"\x00\x01\x00\x03"])
    else:  # bytes: a few flipped bits anywhere after the header
        for _ in range(rng.randint(1, 3)):
            k = rng.randrange(4, len(raw))
            raw[k] ^= 1 << rng.randrange(8)
    return Case(CDR_OP, {"cdr": bytes(raw).hex()}, ("cdr:" + how,))


class BridgeWireCampaign(CampaignBase):
    """``Campaign`` with the bridge program as its target (see the module docstring)."""

    hypothesis_shrinks = False  # every example costs real time on a real line: findings are shrunk below

    def open(self) -> None:
        cfg = self.cfg
        self.target = BridgeWireTarget(cfg.iut, cfg.iut_options, side=cfg.side, profile=cfg.profile,
                                       accepts=tuple(cfg.accepts), deadline_s=cfg.timeout or DEADLINE_S,
                                       pace_hz=cfg.pace_hz, hardware=cfg.hardware, known=self.known)
        self.iut = self.target  # closed by Campaign.close
        self.ops = frozenset({CMD_OP})

    def genome(self) -> st.SearchStrategy[tuple[Any, int]]:
        base = target_requests("bridge", self.profile, self.ops)
        if not self.cfg.hardware:  # on hardware only valid commands inside the envelope are sent
            # malformed bytes of a command that would be valid: a lenient decoder then actuates
            arg = profile_arg(self.profile)
            valid = hand_cmds(self.profile).map(lambda c: Case(CMD_OP, {"profile": arg, "hand_cmd": c}))
            how = st.sampled_from(CDR_HOWS)
            cdr = st.tuples(valid, how).map(lambda t: Case(t[0].op, t[0].args, t[0].tags + ("cdr:" + t[1],)))
            base = st.one_of(base, base, base, cdr)  # CDR_SHARE of the examples
        return st.tuples(base, st.integers(0, 2**32 - 1))

    def database_key(self) -> bytes:
        return f"dex3-fuzz|bridge-wire|{self.profile.name}|{self.cfg.side}".encode()

    def batch(self, genome: tuple[Any, int]) -> list[Case]:
        base, s = genome
        cases = expand(base, s, self.cfg.batch, self.pools)
        how = base.tag("cdr")
        if how is not None:
            rng = random.Random(s ^ 0x5EED)
            cases = [malformed_cdr(c, how if rng.random() < 0.5 else rng.choice(CDR_HOWS), rng) for c in cases]
        if self.cfg.hardware:
            from conformance.safety import ENVELOPE

            cases = [Case(c.op, {**c.args, "hand_cmd": ENVELOPE.make_safe(c.args.get("hand_cmd") or {}, self.cfg.side)},
                          c.tags + ("envelope",)) for c in cases]  # the target paces them
        return cases

    # -- findings ----------------------------------------------------------------------------
    def _collect(self, run: int) -> None:
        for sig, (obs, _s) in sorted(self._pending.items()):
            self.known.add(sig)
            flag = obs.flag
            assert flag is not None
            case = obs.case.to_json()
            case, flag, shrunk = self._shrink(case, flag)
            f = Finding(cls=flag.cls.value, signature=sig, detail=flag.detail, target="bridge", iut=self.cfg.iut,
                        case=case, expected=flag.expected, got=flag.got, profile=self.cfg.profile,
                        iut_options=_jsonable(self.cfg.iut_options),
                        seed=(self.cfg.seed or 0) + run if self.cfg.seed is not None or self.cfg.mode == "ci" else None,
                        mode=self.cfg.mode, shrunk=shrunk)
            if self.cfg.save:
                self.store.save(f)
            self.findings.append(f)
        self._pending.clear()

    def _fresh(self) -> BridgeWireTarget:
        t = self.target
        return BridgeWireTarget(self.cfg.iut, self.cfg.iut_options, side=t.side, profile=t.profile_arg,
                                accepts=t.accepts, deadline_s=t.deadline_s, pace_hz=t.pace_hz,
                                hardware=t.hardware)

    def _fresh_run(self, cmds: list[Case], probe: bool, want: str) -> Flag | None:
        with self._fresh() as t:
            return t.run_program(cmds, probe, want)

    def _shrink(self, case: dict[str, Any], flag: Flag) -> tuple[dict[str, Any], Flag, bool]:
        """(case, its flag, finished): see the module docstring."""
        cmds, probe = program_commands(case), bool(case["args"].get("probe"))
        sig = flag.signature
        deadline = time.monotonic() + max(0.0, self.cfg.shrink_s)
        live = Shrinker(lambda c: self.target.run_program(c, probe, sig), sig, deadline)
        small, finished = live.shrink(cmds)
        if not self.target.launched:  # an external bridge: no fresh launch to confirm on
            best = live.best or self.target.run_program(small, probe, sig)
            if best is None or best.signature != sig:
                small, finished, best = cmds, False, flag
            return self._case(small, probe), best, finished
        self.target.suspend()  # one bridge on the domain at a time
        try:
            again = self._fresh_run(small, probe, sig)
            if again is not None and again.signature == sig:
                return self._case(small, probe), again, finished
            fresh = Shrinker(lambda c: self._fresh_run(c, probe, sig), sig, deadline)
            small, finished = fresh.shrink(cmds)
            best = fresh.best or self._fresh_run(small, probe, sig)
        finally:
            self.target.resume()
        if best is None or best.signature != sig:
            print(f"fuzz bridge: {sig} did not reproduce on a fresh launch of the bridge (it depends on what the "
                  "campaign sent before the batch); saved as found, not shrunk", file=sys.stderr)
            return self._case(cmds, probe), flag, False
        return self._case(small, probe), best, finished

    def _case(self, cmds: list[Case], probe: bool) -> dict[str, Any]:
        return self.target._program(cmds, probe).to_json()


class Shrinker:
    """Delete commands, then simplify the last one, while ``run`` still gives ``signature``."""

    def __init__(self, run: Any, signature: str, deadline: float) -> None:
        self.run, self.signature, self.deadline = run, signature, deadline
        self.best: Flag | None = None
        self.runs = 0

    def fails(self, cmds: list[Case]) -> bool:
        self.runs += 1
        f = self.run(cmds)
        if f is not None and f.signature == self.signature:
            self.best = f
            return True
        return False

    def shrink(self, cmds: list[Case]) -> tuple[list[Case], bool]:
        """(the smallest failing program found, finished within the deadline)."""
        size = max(1, len(cmds) // 2)
        while True:
            k, changed = 0, False
            while k < len(cmds):
                if time.monotonic() >= self.deadline:
                    return cmds, False
                cand = cmds[:k] + cmds[k + size:]
                if cand and self.fails(cand):
                    cmds, changed = cand, True
                else:
                    k += size
            if size == 1 and not changed:
                break
            size = max(1, size // 2) if not changed or size > 1 else 1
        for patch in simplifications(cmds[-1]) if cmds else ():
            if time.monotonic() >= self.deadline:
                return cmds, False
            cand = cmds[:-1] + [patch(cmds[-1])]
            if cand[-1] != cmds[-1] and self.fails(cand):
                cmds = cand
        return cmds, True


_ZERO = {"q": 0.0, "dq": 0.0, "tau": 0.0, "kp": 0.0, "kd": 0.0}


def simplifications(case: Case) -> Iterator[Callable[[Case], Case]]:
    """Changes that make one command simpler, tried in order on the command kept so far: each
    motor's values zeroed (its mode kept), then each value alone. Raw CDR is left as it is (its
    bytes are the finding)."""
    if case.op != CMD_OP:
        return
    motors = case.args["hand_cmd"].get("motor_cmd")
    if not isinstance(motors, list):
        return
    for i in range(len(motors)):
        yield lambda c, i=i: _patch(c, i, _ZERO)
    for i in range(len(motors)):
        for k in _ZERO:
            yield lambda c, i=i, k=k: _patch(c, i, {k: 0.0})


def _patch(case: Case, i: int, values: dict[str, Any]) -> Case:
    motors = list(case.args["hand_cmd"]["motor_cmd"])
    if not isinstance(motors[i], dict):
        return case
    motors[i] = {**motors[i], **values}
    return Case(case.op, {**case.args, "hand_cmd": {**case.args["hand_cmd"], "motor_cmd": motors}}, case.tags)


def replay_program(finding: Finding, iut: str | None = None, allow_hardware: bool = False) -> Flag | None:
    """Send a bridge-program finding's commands again (to ``iut`` if given, else through the same
    launch and a new pty); the flag they raise now, or None. A stored ``allow_hardware`` is dropped
    unless the replay itself says ``--allow-hardware`` (campaign.replay_options)."""
    from conformance.adapters.spec import split_spec
    from conformance.fuzz.campaign_base import replay_options

    args = finding.case["args"]
    same = iut is None or split_spec(iut)[0] == split_spec(finding.iut)[0]
    options = replay_options(finding, allow_hardware) if same else {}
    timing = args.get("timing") or {}
    with BridgeWireTarget(iut or finding.iut, options, side=args.get("side", "left"),
                          profile=args.get("profile", finding.profile), accepts=tuple(args.get("accepts") or ()),
                          deadline_s=timing.get("deadline_s", DEADLINE_S), pace_hz=timing.get("pace_hz")) as t:
        return t.run_program(program_commands(finding.case), bool(args.get("probe")), finding.signature)


__all__ = ["OP", "BridgeWireCampaign", "Shrinker", "malformed_cdr", "replay_program", "simplifications"]
