"""DDS mutants keep their bug: each one's buggy piece, called in this process without DDS, gives
the declared wrong answer where the correct piece (the simulator's model, the correct driver's
message, the reference bridge) does not.

(Codec mutants declare their probe in mutants.toml; tests/test_mutants.py holds it. The DDS runs
of tests/test_mutants.py show the checks fail; this shows the reason is still the declared bug,
so a mutant that lost its bug and failed for another reason, say it stopped publishing, fails
here.) Every [[dds_mutant]] must have an entry: a new one without an entry fails the last test.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from fixtures.mutants import sweep
from fixtures.mutants._driver import grip

ROOT = Path(__file__).resolve().parents[1]
NS = 1_000_000_000


def _mod(name: str) -> Any:
    return importlib.import_module(f"fixtures.mutants.{name}")


def _driver(answer: Callable[[Any], Any]) -> Callable[[str, pytest.MonkeyPatch], tuple[Any, Any]]:
    """(the mutant's message's answer, the correct driver's) for a driver mutant with build()."""
    return lambda name, mp: (answer(_mod(name).build("left")), answer(grip("left")))


def _ids_are_the_reference(cls: type) -> bool:
    from conformance.idl.reference_ids import load_reference_ids
    from conformance.idl.typeids import python_type_ids, wire_type_name

    return python_type_ids(cls) == load_reference_ids("current")[wire_type_name(cls)]


def _timed_out_after(advance_motor: Callable[..., Any], seconds: float) -> bool:
    """Motor 0 of an armed hand (timeout bit set), ``seconds`` after its last command."""
    from conformance.hand.model import limits
    from conformance.sim.model import MotorSim, SimParams

    lo, hi = limits("left")
    m = MotorSim(q=0.0, target=0.1, armed=True, last_cmd_ns=0, status=1, kp=1.5)
    return advance_motor(m, 0, round(seconds * NS), SimParams(side="left"), lo[0], hi[0]).timed_out


def _q_after(respond: Callable[..., Any]) -> float:
    """Motor 0's position 0.1 s after being driven toward 0.5 rad from 0."""
    from conformance.sim.model import MotorSim, SimParams

    m = MotorSim(q=0.0, target=0.5, status=1, kp=1.5)
    return round(respond(m, 0, NS // 10, SimParams(side="left"), -1.0, 1.0).q, 6)


def _frames(make: Callable[[str], Callable[[Any], list[bytes]]], cmds: list[Any]) -> list[Any]:
    from conformance.bridge import BridgeRejected

    frames = make("dex3")
    out: list[Any] = []
    for c in cmds:
        try:
            out.append([f.hex() for f in frames(c)])
        except BridgeRejected as exc:
            out.append(f"rejected: {exc.kind}")
    return out


def _reference_make(profile: str) -> Callable[[Any], list[bytes]]:
    from conformance.bridge import cmd_to_frames
    from conformance.codec.scaling import load_profile

    p = load_profile(profile)
    return lambda cmd: cmd_to_frames(cmd, p)


def _handler_bridge(answer: Callable[[list[Any]], Any], cmds: Callable[[], list[Any]]):  # type: ignore[no-untyped-def]
    from fixtures.mutants._bridge import handler_frames

    return lambda name, mp: (answer(_frames(handler_frames(_mod(name).Handler), cmds())),
                             answer(_frames(_reference_make, cmds())))


def _nan_cmd() -> Any:
    from dataclasses import replace

    g = grip("left")
    return replace(g, motor_cmd=[replace(m, q=math.nan) if i == 3 else m for i, m in enumerate(g.motor_cmd)])


def _with_modes(modes: dict[int, int]) -> Any:
    """The grip command with the mode bytes ``modes`` (motor -> byte) replaced."""
    from dataclasses import replace

    g = grip("left")
    return replace(g, motor_cmd=[replace(m, mode=modes.get(i, m.mode)) for i, m in enumerate(g.motor_cmd)])


def _lax(cmd: Callable[[], Any]) -> Callable[[str, pytest.MonkeyPatch], tuple[Any, Any]]:
    """Whether the bridge program's frames function actuates ``cmd()``, and the reference's."""
    return lambda name, mp: (isinstance(_frames(_mod(name).make_frames, [cmd()])[0], list),
                             isinstance(_frames(_reference_make, [cmd()])[0], list))


def _hand_follows(name: str, mp: pytest.MonkeyPatch) -> tuple[Any, Any]:
    """Whether the hand takes a command with every mode byte addressed to motor 0, and one with
    status 3 on motor 2: the mutant's acceptance patched into the model as its program does."""
    from conformance.sim import model

    def takes() -> tuple[bool, bool]:
        return (model.command_problem(_with_modes({i: 0x10 for i in range(7)})) is None,
                model.command_problem(_with_modes({2: 0x32})) is None)

    return _patched(model, "command_problem", _mod(name)._problem, mp, takes), takes()


def _crc_ok(frame_hex: str) -> bool:
    from conformance.codec.frame import frame_crc

    b = bytes.fromhex(frame_hex)
    return int.from_bytes(b[16:], "little") == frame_crc(b)


def _moved_cmds() -> list[Any]:
    from dataclasses import replace

    g = grip("left")
    return [g, replace(g, motor_cmd=[replace(m, q=m.q * 0.5) for m in g.motor_cmd])]


def _patched(module: Any, attr: str, new: Any, mp: pytest.MonkeyPatch, call: Callable[[], Any]) -> Any:
    with mp.context() as m:
        m.setattr(module, attr, new)
        return call()


def _stalls(name: str, mp: pytest.MonkeyPatch) -> tuple[Any, Any]:
    from conformance.sim import loop

    class Link:
        def on_rx(self, cb: Any) -> None:
            pass

    mutant = _patched(loop.SimLoop, "__init__", _mod(name).__init__, mp, lambda: loop.SimLoop(Link(), [], 500.0).rate_hz)
    return mutant, loop.SimLoop(Link(), [], 500.0).rate_hz


def _degrees(name: str, mp: pytest.MonkeyPatch) -> tuple[Any, Any]:
    from dataclasses import replace

    from conformance.sim import model

    params = model.SimParams(side="left")
    s = model.initial_state(params)
    s = replace(s, motors=tuple(m._replace(q=0.25) for m in s.motors))
    return _mod(name).state_values(s, params)[2], model.state_values(s, params)[2]  # motor 0's q


def _beyond_limit(name: str, mp: pytest.MonkeyPatch) -> tuple[tuple[bool, bool], tuple[bool, bool]]:
    """(motor 0's target beyond its upper limit, its position there 1 s later) after a command to
    0.5 rad past the limit: the mutant's ``_inside`` patched into the model as its program does,
    and the model as it is."""
    from dataclasses import replace

    from conformance.hand.model import limits
    from conformance.sim import model

    def drive() -> tuple[bool, bool]:
        params = model.SimParams(side="left")
        hi = limits("left")[1][0]
        g = grip("left")
        cmd = replace(g, motor_cmd=[replace(m, q=hi + 0.5) if i == 0 else m for i, m in enumerate(g.motor_cmd)])
        s = model.advance(model.apply_command(model.initial_state(params), cmd, 0, params), NS, params)
        return s.motors[0].target > hi, s.motors[0].q > hi

    return _patched(model, "_inside", _mod(name)._inside, mp, drive), drive()


def _state_topics(name: str, mp: pytest.MonkeyPatch) -> tuple[Any, Any]:
    """The left hand's state topics as the run's default (the seed's name) asks for them."""
    from conformance.sim import node

    return _mod(name).sim_state_topics("left", "seed"), node.sim_state_topics("left", "seed")


def _headers(name: str, mp: pytest.MonkeyPatch) -> tuple[Any, Any]:
    """Each frame's first two bytes and whether its CRC word matches its own first 16 bytes."""
    def answer(make: Callable[[str], Callable[[Any], list[bytes]]]) -> list[Any]:
        return sorted({(f[:4], _crc_ok(f)) for f in _frames(make, [grip("left")])[0]})

    return answer(_mod(name).make_frames), answer(_reference_make)


# mutant id -> (a function giving (the mutant's answer, the correct piece's answer), the declared
# answer of the mutant). The correct piece must not give the declared answer.
BUGS: dict[str, tuple[Callable[[str, pytest.MonkeyPatch], tuple[Any, Any]], Any]] = {
    "driver_reserve_garbage": (_driver(lambda c: (list(c.reserve), sorted({m.reserve for m in c.motor_cmd}))),
                               ([0xDEADBEEF, 1, 0, 0], [0x5A5A5A5A])),
    "driver_nan_target": (_driver(lambda c: [math.isnan(m.q) for m in c.motor_cmd]), [False] * 3 + [True] + [False] * 3),
    "driver_gains_milli": (_driver(lambda c: sorted({(round(m.kp, 6), round(m.kd, 6)) for m in c.motor_cmd})),
                           [(1500.0, 100.0)]),
    "driver_six_motors": (_driver(lambda c: len(c.motor_cmd)), 6),
    "driver_mode_garbage": (_driver(lambda c: [m.mode >> 4 & 7 for m in c.motor_cmd]), [1, 7, 1, 7, 1, 7, 1]),
    "driver_uint8_mode": (_driver(lambda c: _ids_are_the_reference(type(c))), False),
    "driver_mode_ids_shifted": (_driver(lambda c: [m.mode & 0x0F for m in c.motor_cmd]), [1, 2, 3, 4, 5, 6, 7]),
    "driver_sides_swapped": (lambda name, mp: (_mod(name).topic_side("left"), "left"), "right"),
    "driver_publishes_on_change": (
        # the bug is in how it publishes (fixtures/mutants/_driver.py run(on_change=True)): one
        # write for a message that never changes; the correct driver writes it every period
        lambda name, mp: (_writes(on_change=True), _writes(on_change=False)), 1),
    "hand_pressure_scaled": (lambda name, mp: (sorted({v for v in _mod(name).pressure_cells(0, 0.5) if v < 100000}),
                                               sorted({v for v in _sim().pressure_cells(0, 0.5) if v < 100000})), [3.0]),
    "hand_timeout_early": (lambda name, mp: (_timed_out_after(_mod(name)._advance_motor, 0.6),
                                             _timed_out_after(_sim()._advance_motor, 0.6)), True),
    "hand_uint8_type": (lambda name, mp: (_ids_are_the_reference(_mod(name).Uint8HandState_),
                                          _ids_are_the_reference(_types().HandState_)), False),
    "hand_six_motors": (lambda name, mp: (len(_mod(name).initial_state(_sim().SimParams()).motors),
                                          len(_sim().initial_state(_sim().SimParams()).motors)), 6),
    "hand_reports_degrees": (_degrees, math.degrees(0.25)),
    "hand_never_drives": (lambda name, mp: (_q_after(_mod(name)._respond), _q_after(_sim()._respond)), 0.0),
    "hand_state_stalls": (_stalls, 0.5),
    "hand_no_clamp": (_beyond_limit, (True, True)),
    "hand_state_other_side": (_state_topics, ("rt/dex3/right/state",)),
    "hand_state_lf_family": (_state_topics, ("rt/lf/dex3/left/state",)),
    "bridge_wire_urdf_order": (_handler_bridge(lambda out: (sorted(out[0]), out[0] == sorted(out[0], key=lambda f: f[4:6])),
                                               lambda: [grip("left")]),
                               (sorted(_frames(_reference_make, [grip("left")])[0]), False)),
    "bridge_wire_nan_actuates": (_handler_bridge(lambda out: isinstance(out[0], list), lambda: [_nan_cmd()]), True),
    "bridge_wire_six_frames": (_handler_bridge(lambda out: len(out[0]), lambda: [grip("left")]), 6),
    "bridge_wire_stale_crc": (lambda name, mp: ([_crc_ok(f) for f in _frames(_mod(name).make_frames, _moved_cmds())[1]],
                                                [_crc_ok(f) for f in _frames(_reference_make, _moved_cmds())[1]]),
                              [True] + [False] * 6),  # motor 0 sits at q = 0, so its frame did not change
    "bridge_wire_mode_ids_forwarded": (_lax(lambda: _with_modes({i: 0x10 for i in range(7)})), True),
    "bridge_wire_undefined_status": (_lax(lambda: _with_modes({2: 0x32})), True),
    "hand_follows_invalid_modes": (_hand_follows, (True, True)),
    # FE EF on every frame, the CRC computed over it (so only the header is wrong)
    "bridge_wire_bad_header": (_headers, [("feef", True)]),
}


def _sim() -> Any:
    from conformance.sim import model

    return model


def _types() -> Any:
    from conformance.idl import types

    return types


def _writes(on_change: bool) -> int:
    """How many samples fixtures/mutants/_driver.py's loop writes in 0.1 s at 100 Hz (a fake
    writer, matched at once, and participant; the on-change target moves only 4 s after the match)."""
    import sys
    import time
    from unittest import mock

    written: list[Any] = []

    class Writer:
        def __init__(self, *a: Any, **kw: Any) -> None:
            pass

        def write(self, msg: Any) -> None:
            written.append(msg)

        def get_matched_subscriptions(self) -> list[int]:
            return [1]

    from fixtures.mutants import _driver

    real_sleep = time.sleep
    with mock.patch("cyclonedds.pub.DataWriter", Writer), mock.patch("cyclonedds.domain.DomainParticipant"), \
            mock.patch("cyclonedds.topic.Topic"), \
            mock.patch.object(sys, "argv", ["x", "--domain", "1", "--rate", "100", "--lifetime", "0.1"]), \
            mock.patch.object(time, "sleep", lambda s: real_sleep(min(s, 0.01))):
        _driver.run(_driver.grip, on_change=on_change)
    return len(written)


@pytest.fixture(autouse=True)
def _repo_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(ROOT))


DDS = sweep.load_table()["dds_mutant"]


@pytest.mark.parametrize("name", [m["id"] for m in DDS if m["id"] in BUGS])
def test_dds_mutant_keeps_its_bug(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    answers, declared = BUGS[name]
    got, correct = answers(name, monkeypatch)
    assert got == declared, f"{name} lost its bug: {got!r}"
    assert correct != declared, f"the correct piece gives {name}'s declared answer too: {correct!r}"


def test_every_dds_mutant_has_its_bug_held() -> None:
    assert not {m["id"] for m in DDS} - set(BUGS), "add an entry to BUGS for each new [[dds_mutant]]"
