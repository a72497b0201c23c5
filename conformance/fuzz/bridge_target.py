"""``--target bridge`` against a bridge program: HandCmd_ over real DDS in, RS485 frames read back
from the serial line through the stream reader, each command judged from its own window.

The IUT is a ``dds:role=bridge,side=...,domain=N,launch=CMD`` spec (the harness makes the pty and
passes it as ``{tty}``), ``sim:bridge`` (the reference bridge program), or an external bridge
on a given serial line (``--iut-opt tty=PATH`` with ``--allow-hardware``); see
``conformance.adapters.bridge_role``. One IUT is opened per campaign and reused.

Every frame is matched to the command it answers (callers may rely on it):

1. wait for the pace (``pace_hz``, commands per second at most; on hardware never faster than
   the safety envelope's rate);
2. write the command's bytes on ``rt/dex3/<side>/cmd`` and stamp the time (a legacy-layout
   sample with a writer of the legacy type; bytes Cyclone's writer refuses, and legacy samples no
   reader of the bridge matches, are counted in ``refused`` / ``unmatched`` and not judged);
3. a command the reference does not actuate is not waited for: the bridge handles commands in
   order, so whatever it writes for it comes ahead of the next valid command's answer (or in the
   quiet window that ends a batch). Two such commands in a row get a valid *marker* command
   between them (:meth:`BridgeWireTarget.marker`), so frames are always blamed on one command.
   For a command the reference actuates, the line is read until
   the frames end with its 7 reference frames (or a declared variant's), or the line has been
   idle after the first byte for ``idle_s`` (0.1 s; ``DONE_IDLE_S``, 0.02 s, once 7 frames or more
   have come), or ``deadline_s`` has passed with no byte at all
   (then: ``hang``). A partial frame left at the end is waited for up to the serial adapter's
   ``frame_timeout`` and then reported (``partial``). Every read is stamped (``frame_t_s``);
4. the window is judged (:func:`conformance.fuzz.bridge_wire.judge_window`: frames ahead of the
   answer belong to the commands before it that must not actuate); after a finding the line is
   drained until idle, so the next command starts clean.

A batch (and a replayed program) ends with a quiet window of ``probe_s``: frames then answer the
commands still pending (actuation) or nobody (``unsolicited``); a program starts with one too.
Before and after each command the launched process is checked: an exit is a ``crash`` finding
with its output tail, and the bridge is launched again for the rest of the campaign.

What the timing cannot tell (documented, not guessed): frames that come more than ``idle_s``
after the previous frame of the same answer (``DONE_IDLE_S`` once it has 7 or more), or later
than ``probe_s`` after the last command, are counted in the next window (a valid bridge on
loopback answers in about a millisecond: docs/performance.md).
"""

from __future__ import annotations

import time
from typing import Any, Self

from conformance.adapters.spec import IutSpecError, open_iut
from conformance.codec.scaling import ScalingProfile, load_profile
from conformance.errors import HarnessBug
from conformance.fuzz.bridge_wire import (
    CDR_OP,
    CMD_OP,
    Expected,
    Window,
    expected_for,
    judge_quiet,
    judge_window,
    program_case,
    wire_bytes,
)
from conformance.fuzz.oracles import FindingClass, Flag
from conformance.fuzz.targets import Observation
from conformance.idl.jsonmap import hand_cmd_to_json
from conformance.iut import HasBridgeEndpoint, IutFailure, IutUnreachable
from conformance.strategies.cases import Case

DEADLINE_S = 2.0  # no byte at all this long after a valid command: hang (--timeout)
IDLE_S = 0.1  # an answer short of its frames is over once the line is idle this long (a stalled writer)
DONE_IDLE_S = 0.02  # ... and one with all of them (wrong ones: no frame can end it early) after this
PROBE_S = 0.05  # the quiet window that ends a batch or program
LEGACY_MATCH_S = 1.0  # once per opened bridge: how long a new legacy-layout writer may take to match
MAX_RESTARTS = 50  # relaunches of a crashed bridge per campaign


def bridge_endpoint(iut: object, side: str) -> Any:
    """The ``dds:role=bridge`` adapter of ``iut`` for ``side`` (IutSpecError if it has none)."""
    from conformance.adapters.bridge_role import BridgeIut

    if isinstance(iut, BridgeIut):
        if iut.target.side != side:
            raise IutSpecError(f"the IUT is the {iut.target.side} hand's bridge; pass --side {iut.target.side}")
        return iut
    if isinstance(iut, HasBridgeEndpoint) and "bridge" in iut.roles:
        return iut.bridge(side)
    raise IutSpecError("--target bridge on a bridge program needs dds:role=bridge,side=...,domain=N,launch=CMD "
                       "(or tty=PATH) or sim:bridge")


class BridgeWireTarget:
    """One bridge program; :meth:`run` a campaign batch, :meth:`run_program` a finding's commands."""

    def __init__(self, spec: str, options: dict[str, Any] | None = None, *, side: str = "left",
                 profile: str = "dex3", accepts: tuple[str, ...] = (), deadline_s: float = DEADLINE_S,
                 idle_s: float = IDLE_S, probe_s: float = PROBE_S,
                 pace_hz: float | None = None, hardware: bool = False, known: set[str] | None = None) -> None:
        self.spec, self.side, self.accepts = spec, side, tuple(accepts)
        self.profile_arg = profile
        self.profile: ScalingProfile = load_profile(profile)
        self.deadline_s, self.idle_s, self.probe_s = deadline_s, idle_s, probe_s
        self.hardware = hardware
        if hardware:
            from conformance.safety import ENVELOPE

            pace_hz = min(pace_hz or ENVELOPE.rate_hz_max, ENVELOPE.rate_hz_max)
        self.pace_hz = pace_hz
        self.known = known if known is not None else set()
        self.options = dict(options or {})
        self.options.setdefault("profile", profile)  # the launched bridge's {profile}
        self.restarts = 0
        self.commands = 0
        self.refused = 0  # raw CDR samples Cyclone's writer refused to send
        self.unmatched = 0  # legacy-layout samples no reader of the bridge could receive (none matched)
        self.gone = False
        self._last_sent = 0.0
        self._expected: dict[str, Expected] = {}
        self._before: list[Expected] = []  # commands sent that must not actuate, not judged yet
        self._last_batch: list[Case] = []
        self._marker: Case | None = None
        self._open()

    # -- the IUT -----------------------------------------------------------------------------
    def _open(self) -> None:
        self._legacy_writer = False  # made on the new link at the first legacy sample
        self.iut = open_iut(self.spec, **self.options)
        try:
            self.bridge = bridge_endpoint(self.iut, self.side)
            self.bridge.discover()
        except IutFailure as exc:  # silence, a wrong type, a dead launch: nothing to fuzz (exit 3)
            self.iut.close()
            raise IutUnreachable(f"{self.spec}: {exc.verdict}: {exc}") from exc
        except BaseException:
            self.iut.close()
            raise
        self.serial = self.bridge.serial

    @property
    def launched(self) -> bool:
        return getattr(self.bridge, "peer", None) is not None

    def timing(self) -> dict[str, float]:
        out = {"deadline_s": self.deadline_s, "idle_s": self.idle_s, "probe_s": self.probe_s}
        if self.pace_hz:
            out["pace_hz"] = self.pace_hz
        return out

    def _crashed(self) -> Flag | None:
        peer = getattr(self.bridge, "peer", None)
        if peer is None or peer.exited() is None:
            return None
        tail = peer.output_tail()[-1500:] or "(no output)"
        return Flag(FindingClass.CRASH, "crash:bridge.wire:exited", f"the bridge process {peer.describe_exit()}; "
                    f"output tail:\n{tail}", {"alive": True}, {"exit": peer.describe_exit(), "stderr_tail": tail})

    def suspend(self) -> None:
        """Stop the IUT (its DDS reader would also take the commands another target sends on the
        same domain, and write their frames into this line); :meth:`resume` opens it again."""
        self.iut.close()

    def resume(self) -> None:
        self._before = []
        self._open()

    def _restart(self) -> None:
        """A crashed launched bridge is launched again (the campaign goes on); else it is gone."""
        self.iut.close()
        if not self.launched or self.restarts >= MAX_RESTARTS:
            self.gone = True
            return
        self.restarts += 1
        try:
            self._open()
        except (IutUnreachable, IutSpecError):
            self.gone = True

    # -- one command -------------------------------------------------------------------------
    def expected(self, case: Case) -> Expected:
        key = repr((case.op, sorted(case.args.items()) if case.op == CDR_OP else case.args, case.tags))
        exp = self._expected.get(key)
        if exp is None:
            if len(self._expected) > 4096:
                self._expected.clear()
            exp = self._expected[key] = expected_for(case, self.profile, self.accepts)
        return exp

    def _pace(self) -> None:
        if self.pace_hz:
            gap = 1.0 / self.pace_hz - (time.monotonic() - self._last_sent)
            if gap > 0:
                time.sleep(gap)

    def _write(self, case: Case) -> float | None:
        raw = wire_bytes(case)
        if self.hardware:  # the campaign made every command safe; never send one that is not
            from conformance.safety import ENVELOPE

            bad = ["raw CDR"] if case.op == CDR_OP else ENVELOPE.violations(case.args["hand_cmd"], self.side)
            if bad:
                raise HarnessBug(f"harness bug: a command outside the safety envelope reached the sender: {bad[:2]}")
        layout = "legacy" if case.op == CDR_OP and case.tag("cdr") == "legacy" else "current"
        if layout == "legacy" and not self._legacy_matched():
            # A legacy-layout sample is written as a legacy controller would: by a writer of the
            # legacy type on the same topic. Cyclone matches type identifiers, so a bridge whose
            # reader has the current type never sees it (nor would it on a robot). Counted, not judged.
            self.unmatched += 1
            return None
        self._pace()
        try:
            sample = self.bridge.link.write(self.bridge.cmd_topic, raw, layout)
        except RuntimeError:
            if case.op != CDR_OP:
                raise
            # cyclonedds-python's writer checks the serialized data against the writer's type
            # (dds_stream_normalize; DDS_RETCODE_BAD_PARAMETER): a sequence length longer than the
            # bytes, a truncated sample, an encapsulation whose body it cannot read. Such bytes
            # cannot reach a bridge through a Cyclone participant (docs/fuzzing.md). Counted, not judged.
            self.refused += 1
            return None
        self._last_sent = time.monotonic()
        self.commands += 1
        return sample.t_ns / 1e9

    def _legacy_matched(self) -> bool:
        """Whether the legacy-layout writer on the command topic (made at the first legacy sample,
        then given up to ``LEGACY_MATCH_S`` once to match) matches a reader of the bridge now."""
        link = self.bridge.link
        if not self._legacy_writer:
            link.add_writer(self.bridge.cmd_topic, "HandCmd_", layout="legacy")
            self._legacy_writer = True
            end = time.monotonic() + LEGACY_MATCH_S
            while not link.writer_matches(self.bridge.cmd_topic, "legacy") and time.monotonic() < end:
                time.sleep(0.01)
        return link.writer_matches(self.bridge.cmd_topic, "legacy") > 0

    def _collect(self, w: Window, t0: float, first_wait: float, done: list[list[str]] | None = None) -> None:
        """Read into ``w`` until the frames end with one of ``done``, or the line has been idle
        ``idle_s`` after the first byte, or ``first_wait`` has passed with no byte (step 3)."""
        started = False
        end = t0 + first_wait
        n = len(done[0]) if done else 0
        while True:
            now = time.monotonic()
            wait = (DONE_IDLE_S if len(w.frames) >= n else self.idle_s) if started else end - now
            if wait <= 0:
                break
            got = self.serial.read(frames=1, timeout=wait, idle=min(wait, self.idle_s))
            now = time.monotonic()
            if got.chunks:
                started = True
            if got.frames or got.discarded:
                w.frames += [f.raw.hex() for f in got.frames]
                w.frame_t += [round(now - t0, 6)] * len(got.frames)
                w.discarded += [(d.data.hex(), d.reason) for d in got.discarded]
                w.latency_s = now - t0
            elif not got.chunks and (started or now >= end):
                break
            if done and len(w.frames) >= n and w.frames[-n:] in done and not self.serial.buffered:
                break
        if self.serial.buffered:  # a started frame: wait for the rest, or have it reported as partial
            got = self.serial.read(timeout=self.serial.frame_timeout + self.idle_s, idle=self.serial.frame_timeout)
            w.frames += [f.raw.hex() for f in got.frames]
            w.frame_t += [round(time.monotonic() - t0, 6)] * len(got.frames)
            w.discarded += [(d.data.hex(), d.reason) for d in got.discarded]
        w.waited_s = time.monotonic() - t0

    def command(self, case: Case) -> tuple[Flag | None, Window | None]:
        """Send one command. A valid one's window is read and judged (with the commands that must
        not actuate sent since the last window); one that must not actuate is judged by the next
        window (the bridge answers in order), so it costs no waiting of its own."""
        exp = self.expected(case)
        marked: tuple[Flag | None, Window | None] = (None, None)
        if exp.frames is None and self._before:
            marked = self.command(self.marker())  # at most one pending: frames are blamed on the right one
        t0 = self._write(case)
        if t0 is None:
            return marked
        if exp.frames is None:
            self._before.append(exp)
            return marked
        w = Window()
        self._collect(w, t0, self.deadline_s, [exp.frames, *exp.variants.values()])
        flag = judge_window(case, exp, w, self.side, self._before)
        self._before = []
        if flag is not None:
            self._collect(w, time.monotonic(), self.idle_s)  # drain: the next command starts clean
        return flag, w

    def marker(self) -> Case:
        """The valid command sent between two commands that must not actuate (every motor LOCK,
        values zero, timeout bit clear): its answer ends the first one's window, so each command's
        frames are blamed on it alone. Sent by rule, so a replayed program sends it again."""
        if self._marker is None:
            from conformance.idl.types import STATUS_LOCK, make_hand_cmd

            self._marker = Case(CMD_OP, {"profile": self.profile_arg,
                                         "hand_cmd": hand_cmd_to_json(make_hand_cmd(status=STATUS_LOCK, timeout=False))},
                                ("marker",))
        return self._marker

    def probe(self, when: str) -> Flag | None:
        """A quiet window of ``probe_s``: judges the commands still pending, and frames nobody asked for."""
        w = Window()
        self._collect(w, time.monotonic(), self.probe_s)
        flag = judge_quiet(w, when, self._before)
        self._before = []
        return flag

    # -- batches and programs ----------------------------------------------------------------
    def _program(self, cmds: list[Case], probe: bool = False) -> Case:
        return program_case(cmds, side=self.side, profile=self.profile_arg, accepts=self.accepts, probe=probe,
                            timing=self.timing())

    def run(self, cases: list[Case]) -> list[Observation]:
        """One campaign batch, judged command by command; stops after the first flag whose
        signature is not in ``known``. A flagged observation's case is the program of the batch
        up to that command (what a finding stores)."""
        out: list[Observation] = []
        if self.gone:
            flag = Flag(FindingClass.CRASH, "crash:bridge.wire:unreachable",
                        f"the bridge is gone (restarted {self.restarts} times)", {}, {})
            return [Observation(self._program(cases[:1]), flag, "bridge.wire:gone")]
        previous, self._last_batch = self._last_batch, cases
        for k, c in enumerate(cases):
            dead = self._crashed()
            if dead is not None:  # died after the last window: the commands since are the program
                out.append(Observation(self._program(cases[:k] or previous), dead, "bridge.wire:crash"))
                self._restart()
                return out
            refused, unmatched = self.refused, self.unmatched
            flag, w = self.command(c)
            behaviour = f"bridge.wire:{self.expected(c).why}:" + \
                ("refused-by-writer" if self.refused > refused else "no-matching-reader" if self.unmatched > unmatched
                 else "frames" if w and w.frames else "none")
            dead = self._crashed()  # died answering this command (a hang then is the crash)
            if dead is not None:
                out.append(Observation(self._program(cases[:k + 1]), dead, "bridge.wire:crash"))
                self._restart()
                return out
            out.append(Observation(self._program(cases[:k + 1]) if flag else c, flag, behaviour))
            if flag is not None and flag.signature not in self.known:
                return out
        pending = bool(self._before)
        flag = self.probe("after the last command's answer")
        if flag is not None:  # the pending commands' verdict, or frames nobody asked for
            out.append(Observation(self._program(cases, probe=not pending), flag, "bridge.wire:probe"))
        return out

    def run_program(self, cmds: list[Case], probe: bool = False, want: str | None = None) -> Flag | None:
        """A finding's commands in order, from a quiet window; the first flag (a crash, a command's,
        or the closing quiet window's), or None. With ``want`` (a signature), flags with other
        signatures do not stop the program (as in the campaign, where they were known already):
        the first flag with ``want`` is returned if any comes, else the first flag."""
        if self.gone:
            return Flag(FindingClass.CRASH, "crash:bridge.wire:unreachable", "the bridge is gone", {}, {})
        self._before = []
        first = self.probe("before the first command")
        if first is not None and (want is None or first.signature == want):
            return first
        for c in cmds:
            flag, _ = self.command(c)
            dead = self._crashed()
            if dead is not None:
                self._restart()
                return dead
            if flag is not None and (want is None or flag.signature == want):
                return flag
            first = first or flag
        if probe or self._before:
            flag = self.probe("after the last command's answer")
            if flag is not None and (want is None or flag.signature == want):
                return flag
            first = first or flag
        return first

    def close(self) -> None:
        self.iut.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
