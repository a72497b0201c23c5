"""Rule-based models driving an IUT through an adapter: a hand over DDS, and a bridge's mapping.

:func:`hand_machine` drives a hand (``sim``, ``sim:process``, ``dds:role=hand,...``) through
``conformance.fuzz.hand_target.HandTarget``: rules send valid commands (any mode mix, with and
without the timeout bit), invalid ones (wrong count, id, status, NaN, negative gains), Unitree's
stop command (0x90 + i, zero gains), resumes (timeout bit clear), bursts 100 us apart and
silences (short, or 1.1-1.3 s to cross the 1 s timeout); after every step the invariants of
``conformance.fuzz.hand.HandJudge`` are judged from the HandState_ samples received and their
timestamps (joints inside the limits, nothing changed by an invalid command, the timeout reported
no earlier than 1.0 s and no later than 1.25 s after the last command with the bit, cleared only by
a command with the bit clear). Real time passes: keep runs short (few examples, few steps).

:func:`bridge_machine` drives a bridge's ``bridge.cmd_to_frames`` in process. Its model holds
what the hand should be doing: the last actuated frames, whether timeout protection is armed (the
last command's timeout bits), and the time (timestamps are data: rules advance a model clock,
nothing sleeps). Rules: a valid command (any mode/gain mix), an invalid one
(NaN, wrong count, wrong id/status), a stop command (the seed's stopMotors), a burst of commands,
silence. Invariants after every step: an invalid command produced no frame and left the hand as it
was; a valid one produced the reference's 7 frames in motor order; after >= 1 s of silence with
protection armed the model says the hand is in timeout, and a new command clears it.
"""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, rule

from conformance.codec.f32 import f32_inside
from conformance.codec.mode import RisMode
from conformance.codec.scaling import load_profile
from conformance.iut import IutBroken, IutError, cause_of
from conformance.shim.reference import ReferenceHandler
from conformance.strategies.messages import (
    hand_cmd_json,
    hand_cmds,
    hand_cmds_invalid,
    motor_cmd_json,
)

PROFILE = load_profile("dex3")
TIMEOUT_S = 1.0  # seed: "Default 1s timeout"


def bridge_machine(open_iut: Any) -> type[RuleBasedStateMachine]:
    """A state machine class over the IUT ``open_iut()`` returns (a fresh one per run)."""

    class BridgeMachine(RuleBasedStateMachine):
        def __init__(self) -> None:
            super().__init__()
            self.iut = open_iut()
            self.ref = ReferenceHandler()
            self.now = 0.0
            self.last_cmd_at = 0.0
            self.armed = False
            self.frames: list[str] = []
            self.problem: str | None = None

        def teardown(self) -> None:
            self.iut.close()

        def _send(self, cmd: dict[str, Any]) -> None:
            args = {"profile": "dex3", "hand_cmd": cmd}
            try:
                exp: Any = self.ref.handle("bridge.cmd_to_frames", args)["frames"]
            except IutError:
                exp = None
            try:
                got: Any = self.iut.call("bridge.cmd_to_frames", args)["frames"]
            except IutError:
                got = None
            except IutBroken as exc:
                self.problem = f"{cause_of(exc)}: {exc}"
                return
            if exp is None:
                if got:
                    self.problem = "actuation on an invalid command"
                return  # the hand keeps doing what it did
            if got != exp:
                self.problem = f"frames differ from the reference: {got!r} != {exp!r}"
                return
            self.frames = got
            self.last_cmd_at = self.now
            self.armed = all(RisMode.from_byte(m["mode"]).timeout for m in cmd["motor_cmd"])

        @rule(cmd=hand_cmds(PROFILE), dt=st.floats(0.0005, 0.05))
        def valid(self, cmd: dict[str, Any], dt: float) -> None:
            self.now += dt
            self._send(cmd)

        @rule(pair=hand_cmds_invalid(PROFILE))
        def invalid(self, pair: tuple[dict[str, Any], str]) -> None:
            before = list(self.frames)
            self._send(pair[0])
            assert self.frames == before, "an invalid command changed what the hand does"

        @rule()
        def stop(self) -> None:
            from conformance.idl.jsonmap import hand_cmd_to_json
            from conformance.idl.types import make_hand_cmd

            self._send(hand_cmd_to_json(make_hand_cmd(timeout=True)))  # seed's stopMotors: 0x90 + i

        @rule(cmds=st.lists(hand_cmds(PROFILE), min_size=2, max_size=5))
        def burst(self, cmds: list[dict[str, Any]]) -> None:
            for c in cmds:
                self.now += 0.0001  # the seed's rotate demo publishes every 100 us
                self._send(c)

        @rule(dt=st.floats(0.1, 3.0))
        def silence(self, dt: float) -> None:
            self.now += dt

        @invariant()
        def no_problem(self) -> None:
            assert self.problem is None, self.problem

        @invariant()
        def timing(self) -> None:
            in_timeout = self.armed and self.now - self.last_cmd_at >= TIMEOUT_S
            assert not in_timeout or self.frames, "timeout protection armed without an actuated command"
            assert self.now >= self.last_cmd_at

    return BridgeMachine


# -- the hand over DDS ----------------------------------------------------------------------------
SILENCE_MS = st.one_of(st.integers(50, 400), st.integers(1100, 1300))  # short, or across the timeout


def hand_commands(side: str = "left", timeout: bool | None = None) -> st.SearchStrategy[dict[str, Any]]:
    """HandCmd_ (JSON mapping) a hand must accept, inside the safety envelope of conformance.safety
    (q inside the joint limits less the margin, kp 0..5, kd 0..1, |dq| <= 2, |tau| <= 2): 7 motors,
    ids in order, LOCK or FOC, timeout bits all set, all clear or mixed (``timeout`` forces them)."""
    from conformance.hand.model import HAND
    from conformance.safety import ENVELOPE

    def motor(i: int, bit: st.SearchStrategy[int]) -> st.SearchStrategy[dict[str, Any]]:
        b = {k: f32_inside(*v) for k, v in ENVELOPE.bounds(side, i).items()}
        values = st.fixed_dictionaries({
            "q": st.floats(*b["q"], width=32), "dq": st.floats(*b["dq"], width=32),
            "tau": st.floats(*b["tau"], width=32),
            "kp": st.sampled_from([0.0, 1.5]) | st.floats(*b["kp"], width=32),
            "kd": st.sampled_from([0.0, 0.1]) | st.floats(*b["kd"], width=32)})
        return st.builds(lambda s, t, v: motor_cmd_json(RisMode(i, s, t).byte, v), st.sampled_from([0, 1]), bit, values)

    def with_bits(pattern: str) -> st.SearchStrategy[dict[str, Any]]:
        bit = {"all": st.just(1), "none": st.just(0)}.get(pattern, st.integers(0, 1))
        return st.tuples(*[motor(i, bit) for i in range(HAND.motors)]).map(lambda ms: hand_cmd_json(list(ms)))

    if timeout is not None:
        return with_bits("all" if timeout else "none")
    return st.sampled_from(["all", "none", "mixed"]).flatmap(with_bits)


def hand_commands_invalid(side: str = "left") -> st.SearchStrategy[dict[str, Any]]:
    """HandCmd_ a hand must refuse whole: the bridge's invalid ones (count, id, status, NaN and
    infinities) and a valid one with one negative gain."""
    def negative(cmd: dict[str, Any], k: int, gain: str, v: float) -> dict[str, Any]:
        ms = [dict(m) for m in cmd["motor_cmd"]]
        ms[k][gain] = -v
        return {**cmd, "motor_cmd": ms}

    neg = st.builds(negative, hand_commands(side), st.integers(0, 6), st.sampled_from(["kp", "kd"]),
                    st.sampled_from([1e-3, 0.5, 1.5]))
    return hand_cmds_invalid(PROFILE).map(lambda pair: pair[0]) | neg


def hand_machine(target: Any, should_stop: Any = lambda: False, side: str = "left", known: set[str] | None = None,
                 seen: list[Any] | None = None) -> type[RuleBasedStateMachine]:
    """A state machine over ``target`` (a ``HandTarget``, opened once and reused: every example
    starts with its reset). ``should_stop()`` true: the remaining steps do nothing (a spent
    budget). A violation fails the invariant with :class:`HandViolation` and is appended to
    ``seen`` with its program (the steps so far); one whose signature is in ``known`` ends the
    example quietly instead (a campaign moves on to new bugs)."""
    known = known if known is not None else set()
    seen = seen if seen is not None else []
    from conformance.idl.jsonmap import hand_cmd_to_json
    from conformance.idl.types import make_hand_cmd

    stop_cmd = hand_cmd_to_json(make_hand_cmd(timeout=True))  # the seed's stopMotors: 0x90 + i, zero gains

    class HandMachine(RuleBasedStateMachine):
        def __init__(self) -> None:
            super().__init__()
            self.begun = not should_stop()
            self.quiet = False  # a known violation ended this example
            if self.begun:
                target.begin()

        def _do(self, step: dict[str, Any]) -> None:
            if self.begun and not self.quiet and not should_stop():
                target.step(step)

        @rule(cmd=hand_commands(side))
        def valid(self, cmd: dict[str, Any]) -> None:
            self._do({"do": "command", "cmd": cmd, "why": "valid"})

        @rule(cmd=hand_commands_invalid(side))
        def invalid(self, cmd: dict[str, Any]) -> None:
            self._do({"do": "command", "cmd": cmd, "why": "invalid"})

        @rule()
        def stop(self) -> None:
            self._do({"do": "command", "cmd": stop_cmd, "why": "stop"})

        @rule(cmd=hand_commands(side, timeout=False))
        def resume(self, cmd: dict[str, Any]) -> None:
            self._do({"do": "command", "cmd": cmd, "why": "resume"})

        @rule(cmds=st.lists(hand_commands(side), min_size=2, max_size=5))
        def burst(self, cmds: list[dict[str, Any]]) -> None:
            self._do({"do": "burst", "cmds": cmds})

        @rule(ms=SILENCE_MS)
        def silence(self, ms: int) -> None:
            self._do({"do": "silence", "s": ms / 1000})

        def teardown(self) -> None:
            # Every program ends with the silence its last armed command needs: the timeout it
            # armed is judged (reported in [1.0, 1.25] s) in every example, not only when a
            # silence rule happened to come after it; an example cut short by the budget too.
            if not self.begun or self.quiet:
                return
            s = target.closing_silence()
            if s:
                target.step({"do": "silence", "s": s, "why": "closing"})
                self.judged()

        @invariant()
        def judged(self) -> None:
            if not self.begun or self.quiet:
                return
            v = target.check()
            if v is None:
                return
            if v.signature in known:
                self.quiet = True
                return
            seen.append((v, list(target.steps)))
            self.quiet = True  # teardown (run after a failure too) has nothing left to judge
            raise HandViolation(v)

    return HandMachine


class HandViolation(AssertionError):
    """An invariant of the hand model failed; ``violation`` says which and where."""

    def __init__(self, violation: Any) -> None:
        super().__init__(f"{violation.signature}: {violation.detail}")
        self.violation = violation
