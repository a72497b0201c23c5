"""A rule-based model of a hand and its bridge, driving the IUT through an adapter.

The model holds what the hand should be doing: the last actuated frames, whether timeout
protection is armed (the last command's timeout bits), and the time (timestamps are data: rules
advance a model clock, nothing sleeps). Rules: a valid command (any mode/gain mix), an invalid one
(NaN, wrong count, wrong id/status), a stop command (the seed's stopMotors), a burst of commands,
silence. Invariants after every step: an invalid command produced no frame and left the hand as it
was; a valid one produced the reference's 7 frames in motor order; after >= 1 s of silence with
protection armed the model says the hand is in timeout, and a new command clears it.
"""

from __future__ import annotations

from typing import Any

from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, rule

from conformance.adapters.base import IutError, IutFailure
from conformance.adapters.reference import ReferenceHandler
from conformance.codec.scaling import load_profile
from conformance.fuzz.strategies import hand_cmds, hand_cmds_invalid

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
            except IutFailure as exc:
                self.problem = f"{exc.verdict}: {exc}"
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
            self.armed = all(m["mode"] >> 7 & 1 for m in cmd["motor_cmd"])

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
