"""The fuzz campaign loop (:class:`CampaignBase`): a budget of time or cases, run as a series of
short Hypothesis runs. ``conformance.fuzz.campaign.Campaign`` is the entry point (it picks the
campaign a target needs); the bridge-program campaign (``bridge_campaign``) is a kind of this one.

Each Hypothesis example draws a genome (a base case, a seed) and runs the whole batch
:func:`~conformance.fuzz.expand.expand` makes of it. A finding raises an exception whose *type*
is unique to its signature, so Hypothesis shrinks each bug separately (``report_multiple_bugs``)
and stores each in the example database. After a run, the shrunk findings are saved to the
findings directory and their signatures are known: later runs do not stop for them again, so
generation moves on to new bugs. Runs are seeded ``seed + run`` (deterministic under ``--seed``
and always in ``ci`` mode), and the database is keyed by target, profile and the IUT's ops, so
another worker or a later campaign replays what this one found.

Crashes and hangs of a child process are the exception: the adapter has already charged them to
the one request that breaks a fresh child on its own, so that request is shrunk directly
(:meth:`Campaign._shrink_failure`) instead of by Hypothesis re-running, and re-crashing, whole
batches. Judging follows the suite: declared ``accepts`` variants and the A24 encodings a
decoder may refuse are no finding (:func:`conformance.fuzz.oracles.acceptable`).
"""

from __future__ import annotations

import sys
import time
import unittest
import warnings
from dataclasses import dataclass, field
from typing import Any

from hypothesis import Phase, given, seed, settings
from hypothesis import strategies as st
from hypothesis.errors import HypothesisWarning

from conformance.codec.scaling import load_profile
from conformance.fuzz.database import KeepingDatabase, open_database
from conformance.fuzz.expand import expand, expand_stream, pools
from conformance.fuzz.findings import Finding, FindingStore
from conformance.fuzz.inputs import FuzzUsageError
from conformance.fuzz.oracles import FindingClass
from conformance.fuzz.profiles import profile as settings_profile
from conformance.fuzz.targets import CodecTarget, Observation, ReaderTarget
from conformance.strategies.cases import Case, StreamCase
from conformance.strategies.mutators import mutated_streams
from conformance.strategies.requests import target_requests

TARGETS = ("codec", "bridge", "reader", "hand")
DEFAULT_IUT = "python:conformance.shim.reference:ReferenceHandler"
DEFAULT_CASES = 20_000  # when neither a time nor a case budget is given
CI_EXAMPLES_PER_RUN = 20


#: Replay passes of ``--replay-db`` at most (each pass brings back one more stored bug).
REPLAY_MAX_RUNS = 1000


@dataclass
class CampaignConfig:
    iut: str = DEFAULT_IUT
    iut_options: dict[str, Any] = field(default_factory=dict)
    target: str = "codec"
    budget_s: float | None = None
    cases: int | None = None
    seed: int | None = None
    mode: str = "ci"
    findings: str | None = None
    database: str | None = None  # None: the mode's default; "none"; a path; redis://...
    profile: str = "dex3"
    batch: int = 64
    timeout: float = 2.0
    replay_database_only: bool = False  # phases = reuse: prove what the database holds
    progress: bool | None = None  # None: when stderr is a terminal
    save: bool = True
    hardware: bool = False  # real motors: every command is kept inside conformance.safety.ENVELOPE
    side: str = "left"  # the hand whose joint limits bound q on hardware (and the hand --target hand drives)
    steps: int | None = None  # --target hand: steps per example (default hand_campaign.DEFAULT_STEPS)
    shrink_s: float = 30.0  # --target hand: time for deleting steps from a finding's program (0: none)
    accepts: tuple[str, ...] = ()  # declared variants (--accept rounding=nearest-even...): judged as the suite does
    pace_hz: float | None = None  # --target bridge on a bridge program: commands per second at most


@dataclass
class CampaignResult:
    cases: int
    seconds: float
    runs: int
    findings: list[Finding]
    behaviours: int
    first_finding_s: float | None = None  # seconds from the start to the first new finding
    # (seconds, cases, findings, behaviours) about every TICK_S: the HTML summary's curves
    timeline: list[tuple[float, int, int, int]] = field(default_factory=list)

    @property
    def cases_per_s(self) -> float:
        return self.cases / self.seconds if self.seconds > 0 else 0.0


class FindingRaised(Exception):
    """Base of the per-signature exception types raised inside the Hypothesis test."""


class Progress:
    """On a terminal, one status line redrawn at most 5 times a second; elsewhere (CI logs, a pipe)
    one plain line every ``LINE_EVERY_S`` seconds, so a long campaign shows it is alive."""

    LINE_EVERY_S = 5.0
    TICK_S = 0.25  # the timeline's resolution (recorded whether or not anything is shown)

    def __init__(self, enabled: bool, label: str, tty: bool = True) -> None:
        self.enabled, self.label, self.tty, self._last = enabled, label, tty, time.monotonic()
        self.timeline: list[tuple[float, int, int, int]] = [(0.0, 0, 0, 0)]

    def show(self, cases: int, elapsed: float, findings: int, behaviours: int, budget: str, force: bool = False) -> None:
        if force or elapsed - self.timeline[-1][0] >= self.TICK_S:
            self.timeline.append((round(elapsed, 3), cases, findings, behaviours))
        now = time.monotonic()
        every = 0.2 if self.tty else self.LINE_EVERY_S
        if not self.enabled or (not force and now - self._last < every):
            return
        self._last = now
        rate = cases / elapsed if elapsed > 0 else 0.0
        text = (f"{self.label}  cases {cases}  {rate:,.0f}/s  findings {findings}  "
                f"behaviours {behaviours}  {elapsed:5.1f}s{budget}")
        sys.stderr.write(f"\r{text}\x1b[K" if self.tty else text + "\n")
        sys.stderr.flush()

    def done(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")


class CampaignBase:
    hypothesis_shrinks = True  # False: a subclass shrinks its findings itself (bridge programs: real time)

    def __init__(self, cfg: CampaignConfig) -> None:
        if cfg.target not in TARGETS:
            raise FuzzUsageError(f"target must be one of {TARGETS}, not {cfg.target!r}")
        from conformance.shim.reference import parse_variant

        for text in cfg.accepts:
            parse_variant(text)  # a VariantError (ValueError) names the known variants: a usage error
        self.cfg = cfg
        self.store = FindingStore(cfg.findings)
        self.profile = load_profile(cfg.profile)
        self.pools = pools(self.profile)
        self.known: set[str] = set()
        self.findings: list[Finding] = []
        self.cases = 0
        self.behaviours: set[str] = set()
        self._pending: dict[str, tuple[Observation, int]] = {}
        self._types: dict[str, type[FindingRaised]] = {}
        self._raised = False
        self._gone = False
        self.first_finding_s: float | None = None  # seconds from the start to the first new finding
        self._last_sent = 0.0
        if cfg.hardware and cfg.target != "bridge":
            raise FuzzUsageError("--allow-hardware fuzzes the bridge only (the other targets move nothing)")
        if cfg.pace_hz and not (cfg.target == "bridge" and _bridge_program(cfg.iut)):
            raise FuzzUsageError("--pace applies to --target bridge on a bridge program (dds:role=bridge or sim:bridge)")
        if cfg.target in ("codec", "reader") and _bridge_program(cfg.iut):
            raise FuzzUsageError(f"{cfg.iut} is a bridge program (HandCmd_ over DDS in, frames on a serial line out): "
                             "fuzz it with --target bridge")
        self.iut: Any = None
        self.target: Any = None
        self.ops: frozenset[str] | None = None
        self.database = self._database()
        tty = sys.stderr.isatty()
        self.progress = Progress(True if cfg.progress is None else cfg.progress, f"fuzz {cfg.target} {cfg.iut}", tty)

    # -- setup ------------------------------------------------------------------------------
    def _database(self) -> Any:
        default = self.store.root / "examples" if self.cfg.mode == "nightly" else None
        db = open_database(self.cfg.database, default)
        return KeepingDatabase(db) if db is not None else None

    def open(self) -> None:
        if self.cfg.target == "reader":
            from conformance.adapters.inprocess import load_object
            from conformance.adapters.spec import IutSpecError, split_spec

            scheme, body = split_spec(self.cfg.iut)
            if scheme != "python":
                raise IutSpecError("--target reader needs a python:MODULE:CLASS stream reader")
            self.target = ReaderTarget(load_object(body), timeout=self.cfg.timeout)
            return
        from conformance.adapters.spec import open_iut, split_spec

        opts = dict(self.cfg.iut_options)
        # A fuzzer crashes its IUT on purpose: restart it for as long as the budget lasts.
        opts.setdefault("max_restarts", {"python": 10**9, "process": 1000}.get(split_spec(self.cfg.iut)[0], 0))
        if not opts["max_restarts"]:
            del opts["max_restarts"]
        self.iut = open_iut(self.cfg.iut, **opts)
        self.ops = self.iut.hello().ops
        self.target = CodecTarget(self.iut, timeout=self.cfg.timeout, accepts=tuple(self.cfg.accepts))

    def close(self) -> None:
        if self.iut is not None:
            self.iut.close()
            self.iut = None

    def genome(self) -> st.SearchStrategy[tuple[Any, int]]:
        base = mutated_streams() if self.cfg.target == "reader" else \
            target_requests(self.cfg.target, self.profile, self.ops)
        return st.tuples(base, st.integers(0, 2**32 - 1))

    def database_key(self) -> bytes:
        ops = ",".join(sorted(self.ops or ()))
        return f"dex3-fuzz|{self.cfg.target}|{self.profile.name}|{ops}".encode()

    # -- budget -----------------------------------------------------------------------------
    def _over(self) -> bool:
        if self._gone:
            return True
        if self.cfg.cases is not None and self.cases >= self.cfg.cases:
            return True
        if self.cfg.budget_s is not None and time.monotonic() - self._t0 >= self.cfg.budget_s:
            return True
        return self.cfg.cases is None and self.cfg.budget_s is None and self.cases >= DEFAULT_CASES

    def _budget_text(self) -> str:
        if self.cfg.budget_s is not None:
            return f"/{self.cfg.budget_s:.0f}s"
        return f"  of {self.cfg.cases or DEFAULT_CASES} cases"

    # -- one batch --------------------------------------------------------------------------
    def batch(self, genome: tuple[Any, int]) -> list[Case] | list[StreamCase]:
        base, s = genome
        if isinstance(base, StreamCase):
            return expand_stream(base, s, max(1, self.cfg.batch // 8))
        cases = expand(base, s, self.cfg.batch, self.pools)
        if self.cfg.hardware:
            cases = [self._safe(c) for c in cases]
        return cases

    def _safe(self, c: Case) -> Case:
        """On hardware: the command pulled inside the envelope, and sent no faster than its rate."""
        from conformance.safety import ENVELOPE

        gap = 1.0 / ENVELOPE.rate_hz_max - (time.monotonic() - self._last_sent)
        if gap > 0:
            time.sleep(min(gap, 1.0))
        self._last_sent = time.monotonic()
        return Case(c.op, {**c.args, "hand_cmd": ENVELOPE.make_safe(c.args.get("hand_cmd") or {}, self.cfg.side)},
                    c.tags + ("envelope",))

    def _exception(self, signature: str) -> type[FindingRaised]:
        if signature not in self._types:
            self._types[signature] = type(f"Finding{len(self._types)}", (FindingRaised,), {})
        return self._types[signature]

    def _one(self, genome: tuple[Any, int]) -> None:
        if self._over() and not self._raised:
            return  # out of budget: let the run end quickly (never while a bug is being shrunk)
        obs = self.target.run(self.batch(genome))
        self.cases += len(obs)
        for o in obs:
            self.behaviours.add(o.behaviour)
            if o.flag is not None and o.flag.signature.endswith(":unreachable"):
                self._gone = True  # the IUT cannot be restarted any more: nothing more to learn
            if o.flag is not None and o.flag.signature not in self.known:
                if self.first_finding_s is None:
                    self.first_finding_s = time.monotonic() - self._t0
                if o.flag.cls in (FindingClass.CRASH, FindingClass.HANG) and self._restarts_cost():
                    # The adapter already charged this to the one request that breaks a fresh IUT on
                    # its own; shrink that request directly instead of re-running (and re-crashing,
                    # a restart each time) whole batches under Hypothesis's shrinker. Such findings
                    # are in the findings directory, not in the example database.
                    self._pending[o.flag.signature] = (self._shrink_failure(o), genome[1])
                    self.known.add(o.flag.signature)
                    continue
                self._pending[o.flag.signature] = (o, genome[1])
                self._raised = True
                raise self._exception(o.flag.signature)(o.flag.signature)
        self.progress.show(self.cases, time.monotonic() - self._t0, len(self.findings), len(self.behaviours),
                           self._budget_text())

    def _restarts_cost(self) -> bool:
        """A crash restarts a child process (not an in-process handler, re-created for nothing)."""
        return self.iut is not None and not getattr(self.target, "_in_process", True)

    def _shrink_failure(self, obs: Observation, tries: int = 48, seconds: float = 5.0) -> Observation:
        """Simplify the request that crashed (or hung) the IUT while it still does so alone, greedily
        (an argument at a time: empty, halved, zero); bounded by ``tries`` and ``seconds``."""
        assert obs.flag is not None and isinstance(obs.case, Case)
        best, sig = obs, obs.flag.signature
        if self.cfg.budget_s is not None:  # a time budget bounds shrinking too (at least half a second)
            seconds = min(seconds, max(0.5, self.cfg.budget_s - (time.monotonic() - self._t0)))
        deadline = time.monotonic() + seconds
        improved = True
        while improved and tries > 0 and time.monotonic() < deadline:
            improved = False
            for args in simpler_args(best.case.args):  # type: ignore[union-attr]
                tries -= 1
                again = self.target.run([Case(best.case.op, args, best.case.tags)])[0]
                if again.flag is not None and again.flag.signature == sig:
                    best, improved = again, True
                    break
                if tries <= 0 or time.monotonic() >= deadline:
                    break
        return best

    def _test(self, run: int, examples: int) -> Any:
        base = settings_profile(self.cfg.mode)
        phases = (Phase.reuse,) if self.cfg.replay_database_only else base.phases
        if not self.hypothesis_shrinks:
            phases = tuple(p for p in phases if p is not Phase.shrink)
        s = settings(base, max_examples=examples, database=self.database, phases=phases)

        @s
        @given(self.genome())
        def fuzz_one(genome: tuple[Any, int]) -> None:
            self._one(genome)

        fuzz_one.hypothesis.inner_test._hypothesis_internal_add_digest = self.database_key()  # type: ignore[attr-defined]
        if self.cfg.seed is not None or self.cfg.mode == "ci":
            fuzz_one = seed((self.cfg.seed or 0) + run)(fuzz_one)
        return fuzz_one

    # -- the campaign -----------------------------------------------------------------------
    def run(self) -> CampaignResult:
        self._t0 = time.monotonic()
        self.open()
        runs, examples = 0, CI_EXAMPLES_PER_RUN
        try:
            while runs == 0 or not self._over():
                t_run, before = time.monotonic(), self.cases
                self._raised = False
                try:
                    with warnings.catch_warnings():
                        # e.g. "Generating overly large repr" for a 1 kB HandState_: noise on stderr
                        warnings.simplefilter("ignore", HypothesisWarning)
                        self._test(runs, examples)()
                except (FindingRaised, BaseExceptionGroup):
                    pass
                except unittest.SkipTest:
                    pass  # Hypothesis had nothing to run (an empty database with --replay-db)
                except Exception as exc:
                    if not self._pending:
                        raise
                    _ = exc
                found = len(self.findings)
                self._collect(runs)
                runs += 1
                if self.cfg.replay_database_only:
                    # Hypothesis stops replaying at the first stored example that fails (one bug per
                    # run): replay again, the bugs found so far now known, until a replay finds
                    # nothing new, so every stored finding comes back (bounded: each pass adds one).
                    if len(self.findings) == found or runs >= REPLAY_MAX_RUNS:
                        break
                    continue
                if self.cfg.mode == "ci":
                    continue  # fixed run sizes: the same seed gives the same campaign
                # Size the next run to about a second, so budgets are kept and findings come back.
                dt = time.monotonic() - t_run
                per_example = dt / max(1, (self.cases - before) / self.cfg.batch)
                examples = int(min(500, max(5, 1.0 / max(per_example, 1e-6))))
        finally:
            self.close()
            self.progress.show(self.cases, time.monotonic() - self._t0, len(self.findings), len(self.behaviours),
                               self._budget_text(), force=True)
            self.progress.done()
        return CampaignResult(self.cases, time.monotonic() - self._t0, runs, self.findings, len(self.behaviours),
                              self.first_finding_s, self.progress.timeline)

    def _collect(self, run: int) -> None:
        for sig, (obs, _s) in sorted(self._pending.items()):
            self.known.add(sig)
            flag = obs.flag
            assert flag is not None
            f = Finding(cls=flag.cls.value, signature=sig, detail=flag.detail, target=self.cfg.target,
                        iut=self.cfg.iut, case=obs.case.to_json(), expected=flag.expected, got=flag.got,
                        profile=self.cfg.profile, iut_options=_jsonable(self.cfg.iut_options),
                        accepts=list(self.cfg.accepts),
                        seed=(self.cfg.seed or 0) + run if self.cfg.seed is not None or self.cfg.mode == "ci" else None,
                        mode=self.cfg.mode)
            if self.cfg.save:
                self.store.save(f)
            self.findings.append(f)
        self._pending.clear()


def _bridge_program(spec: str) -> bool:
    from conformance.adapters.spec import is_bridge_program

    return is_bridge_program(spec)


def simpler_args(args: dict[str, Any]) -> Any:
    """Candidate simplifications of request args, one member changed each (nested objects and
    arrays too): a string emptied or halved (hex stays even), a number zeroed, an array halved."""
    def variants(v: Any) -> Any:
        if isinstance(v, bool) or v is None:
            return
        if isinstance(v, str) and v:
            yield ""
            half = len(v) // 2
            yield v[: half - half % 2]
            if set(v) - {"0"}:
                yield "0" * len(v)
        elif isinstance(v, (int, float)) and v != 0:
            yield 0
        elif isinstance(v, list) and v:
            yield v[: len(v) // 2]
            for i, item in enumerate(v):
                for w in variants(item):
                    yield v[:i] + [w] + v[i + 1:]
        elif isinstance(v, dict):
            for k in sorted(v):
                for w in variants(v[k]):
                    yield {**v, k: w}
    yield from variants(args)


def _jsonable(opts: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in opts.items() if isinstance(v, (str, int, float, bool)) or v is None}


def replay_options(finding: Finding, allow_hardware: bool = False) -> dict[str, Any]:
    """The finding's adapter options for a replay: a stored ``allow_hardware`` is dropped (a
    findings file alone must never aim the harness at a robot); ``--allow-hardware`` sets it."""
    options = {k: v for k, v in finding.iut_options.items() if k != "allow_hardware"}
    if allow_hardware:
        options["allow_hardware"] = True
    return options
