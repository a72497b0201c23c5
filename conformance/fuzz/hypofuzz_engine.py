"""``dex3-conformance fuzz --engine hypofuzz``: the fuzz targets run by HypoFuzz (issue 13).

HypoFuzz (PyPI ``hypofuzz``, by the Hypothesis authors) runs Hypothesis tests as coverage-guided
fuzz targets on worker processes, keeps each test's corpus and failures in the Hypothesis example
database (a Redis database spans hosts) and serves a live dashboard. The tests it runs are
:mod:`conformance.fuzz.hypofuzz_targets`; this module is their harness and the ``fuzz`` verb's
engine:

- :class:`HypofuzzConfig`: what the tests fuzz, passed to HypoFuzz's processes as environment
  variables (``DEX3_FUZZ_IUT``, ``DEX3_FUZZ_IUT_OPTIONS`` (JSON), ``DEX3_FUZZ_READER``,
  ``DEX3_FUZZ_DB``, ``DEX3_FUZZ_PROFILE``, ``DEX3_FUZZ_ACCEPT`` (JSON), ``DEX3_FUZZ_BATCH``,
  ``DEX3_FUZZ_TIMEOUT``, and the findings store's ``DEX3_FINDINGS``);
- :class:`Harness`: one per target and process; a :class:`~conformance.fuzz.campaign.Campaign`
  opened once (the same IUT handling, batches, oracles, declared variants, findings store as
  ``dex3-conformance fuzz``). A flagged case is saved as a finding and then raised with an
  exception type unique to its signature; HypoFuzz shrinks the genome and re-runs it, and every
  smaller failing case replaces the file this process wrote for that signature, so what stays is
  the shrunk one. Per-process counters go to ``FINDINGS/hypofuzz-stats/HOST-PID.json``
  (cases, executions, and for each signature the id and execution number of its first failure);
- :func:`run`: the verb. It checks the IUT once (exit 3 if unreachable), starts ``hypothesis fuzz``
  in a process group of its own with the dashboard on loopback, stops it after ``--budget``
  (SIGTERM to its process group, then SIGKILL if any of it lingers; every wait bounded) and reports the findings this run saved.

HypoFuzz's rules, which this engine keeps: a test stops at its first failure (the other tests go
on; ``test_codec`` is one test per op for that reason) and replays its stored failures first when
it starts again, so a restarted campaign, or another host on the same database, reproduces every
stored finding before it explores.
"""

from __future__ import annotations

import atexit
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from conformance.fuzz.inputs import FuzzUsageError

ENGINE_TARGETS = ("codec", "bridge", "reader")
DEFAULT_PORT = 9999
DEFAULT_HOST = "127.0.0.1"
STOP_GRACE_S = 10.0  # after SIGTERM, how long HypoFuzz's processes get before SIGKILL
STATS_DIR = "hypofuzz-stats"
DB_DIR = "hypofuzz-examples"  # default example database: FINDINGS/hypofuzz-examples
_ENV = {"iut": "DEX3_FUZZ_IUT", "iut_options": "DEX3_FUZZ_IUT_OPTIONS", "reader": "DEX3_FUZZ_READER",
        "database": "DEX3_FUZZ_DB", "profile": "DEX3_FUZZ_PROFILE", "accepts": "DEX3_FUZZ_ACCEPT",
        "batch": "DEX3_FUZZ_BATCH", "timeout": "DEX3_FUZZ_TIMEOUT", "findings": "DEX3_FINDINGS"}
_JSON = ("iut_options", "accepts")


def _defaults() -> tuple[str, str]:
    from conformance.fuzz.campaign_base import DEFAULT_IUT
    from conformance.fuzz.inputs import TARGET_IUTS

    return DEFAULT_IUT, TARGET_IUTS["reader"]


@dataclass
class HypofuzzConfig:
    """What the HypoFuzz tests fuzz; travels to HypoFuzz's processes as environment variables."""

    iut: str = ""  # codec and bridge tests (default: the in-process reference handler)
    iut_options: dict[str, Any] = field(default_factory=dict)
    reader: str = ""  # the reader test: a python:MODULE:CLASS stream reader (default: the reference reader)
    database: str = ""  # a directory or redis://HOST:PORT/N (default: FINDINGS/hypofuzz-examples)
    profile: str = "dex3"
    accepts: list[str] = field(default_factory=list)
    batch: int = 64
    timeout: float = 2.0
    findings: str = ""  # the findings store (default as dex3-conformance fuzz)

    def __post_init__(self) -> None:
        iut, reader = _defaults()
        self.iut = self.iut or iut
        self.reader = self.reader or reader

    def resolved_database(self) -> str:
        from conformance.fuzz.findings import findings_dir

        return self.database or str(findings_dir(self.findings or None) / DB_DIR)

    @classmethod
    def from_env(cls, env: dict[str, str] | None = None) -> HypofuzzConfig:
        env = os.environ if env is None else env
        kw: dict[str, Any] = {}
        for name, var in _ENV.items():
            text = env.get(var)
            if not text:
                continue
            try:
                kw[name] = json.loads(text) if name in _JSON else int(text) if name == "batch" else \
                    float(text) if name == "timeout" else text
            except ValueError as exc:
                raise FuzzUsageError(f"{var}={text!r}: {exc}") from exc
        return cls(**kw)

    def to_env(self) -> dict[str, str]:
        out = {}
        for name, value in asdict(self).items():
            out[_ENV[name]] = json.dumps(value) if name in _JSON else str(value)
        out[_ENV["database"]] = self.resolved_database()
        return out


def load_settings_profile(cfg: HypofuzzConfig | None = None) -> None:
    """Register and load the Hypothesis profile ``dex3-hypofuzz``: the ``nightly`` settings with
    the configured example database (HypoFuzz uses the default profile's database for every test
    it fuzzes, and fuzzes only tests that do not name another)."""
    from hypothesis import HealthCheck, settings

    from conformance.fuzz.database import open_database
    from conformance.fuzz.profiles import profile

    cfg = cfg or HypofuzzConfig.from_env()
    nightly = profile("nightly")
    # the harness fixture is function-scoped but returns this process's one harness: nothing to reset
    checks = [*nightly.suppress_health_check, HealthCheck.function_scoped_fixture]
    settings.register_profile("dex3-hypofuzz", parent=nightly, database=open_database(cfg.resolved_database()),
                              suppress_health_check=checks)
    settings.load_profile("dex3-hypofuzz")


# -- inside HypoFuzz's worker processes ---------------------------------------------------------
class Stats:
    """This process's counters, written to ``FINDINGS/hypofuzz-stats/HOST-PID.json`` at most once
    every half second (and at once at every failing execution)."""

    def __init__(self, root: Path) -> None:
        self.path = root / STATS_DIR / f"{socket.gethostname()}-{os.getpid()}.json"
        self.data: dict[str, Any] = {"host": socket.gethostname(), "pid": os.getpid(), "started": time.time(),
                                     "updated": time.time(), "busy_s": 0.0, "cases": 0, "executions": 0,
                                     "tests": {}, "first_failures": {}}
        self._written = 0.0
        atexit.register(self.write)

    def count(self, test: str, cases: int, busy_s: float) -> int:
        t = self.data["tests"].setdefault(test, {"executions": 0, "cases": 0})
        t["executions"] += 1
        t["cases"] += cases
        self.data["executions"] += 1
        self.data["cases"] += cases
        self.data["busy_s"] += busy_s
        if time.monotonic() - self._written >= 0.5:
            self.write()
        return int(t["executions"])

    def failure(self, signature: str, finding_id: str, test: str, execution: int) -> None:
        """A failing execution: the first of a signature is kept (which input, at which execution of
        its test); the last (the shrunk one, once HypoFuzz's shrinker is done) is updated."""
        now = {"id": finding_id, "test": test, "execution": execution, "t": time.time()}
        self.data["first_failures"].setdefault(signature, now)
        self.data.setdefault("last_failures", {})[signature] = {**now, "saves": self.data.get("last_failures", {})
                                                                 .get(signature, {}).get("saves", 0) + 1}
        self.write()

    def write(self) -> None:
        self._written = time.monotonic()
        self.data["updated"] = time.time()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_suffix(".tmp")
            tmp.write_text(json.dumps(self.data, sort_keys=True), "utf-8")
            tmp.replace(self.path)
        except OSError as exc:
            print(f"dex3 hypofuzz: cannot write {self.path}: {exc}", file=sys.stderr)


class Harness:
    """One target's campaign machinery in this process (see the module docstring)."""

    def __init__(self, target: str, cfg: HypofuzzConfig) -> None:
        from conformance.adapters.spec import is_bridge_program
        from conformance.fuzz.campaign import Campaign, CampaignConfig

        if target not in ENGINE_TARGETS:
            raise FuzzUsageError(f"HypoFuzz fuzzes the targets {ENGINE_TARGETS}, not {target!r}")
        reader = target == "reader"
        if not reader and is_bridge_program(cfg.iut):
            raise FuzzUsageError(f"{cfg.iut} is a bridge program: `dex3-conformance fuzz --target bridge` fuzzes it "
                             "(HypoFuzz's shrinker would re-run it over DDS hundreds of times)")
        cc = CampaignConfig(iut=cfg.reader if reader else cfg.iut, iut_options={} if reader else dict(cfg.iut_options),
                            target=target, mode="hypofuzz", findings=cfg.findings or None, database="none",
                            profile=cfg.profile, batch=cfg.batch, timeout=cfg.timeout, progress=False,
                            accepts=tuple(cfg.accepts))
        self.target = target
        self.camp = Campaign(cc)
        self.camp.open()
        self._strategies: dict[str | None, Any] = {}
        self._saved: dict[str, str] = {}  # signature -> the id of the finding this process saved last
        self._before = {p.stem for p in self.camp.store.root.glob("*.json")} if self.camp.store.root.is_dir() else set()

    def _genome(self, op: str | None) -> Any:
        from hypothesis import strategies as st

        if op not in self._strategies:
            if op is None:
                self._strategies[op] = self.camp.genome()
            else:
                from conformance.strategies.requests import requests

                self._strategies[op] = st.tuples(requests(op, self.camp.profile), st.integers(0, 2**32 - 1))
        return self._strategies[op]

    def fuzz_one(self, data: Any, op: str | None = None) -> None:
        """One HypoFuzz execution: a genome drawn, its batch run and judged; the first flagged case
        is saved and raised."""
        import pytest
        from hypothesis import event

        ops = self.camp.ops
        wanted = [op] if op else [] if self.target == "reader" else ["bridge.cmd_to_frames"]
        missing = [o for o in wanted if ops is not None and o not in ops]
        if missing:
            pytest.skip(f"{self.camp.cfg.iut} does not offer {missing[0]}")
        genome = data.draw(self._genome(op), label="genome")
        t0 = time.perf_counter()
        obs = self.camp.target.run(self.camp.batch(genome))
        test = f"{self.target}[{op}]" if op else self.target
        stats = _stats(self.camp.store.root)  # made at the first execution: not by the verb's own check
        execution = stats.count(test, len(obs), time.perf_counter() - t0)
        for behaviour in sorted({o.behaviour for o in obs}):
            event(behaviour)  # HypoFuzz counts events as behaviours, beside branch coverage
        for o in obs:
            if o.flag is not None:
                finding = self._save(o)
                stats.failure(o.flag.signature, finding.id, test, execution)
                raise self.camp._exception(o.flag.signature)(f"{o.flag.signature}: {o.flag.detail[:300]}")

    def _save(self, obs: Any) -> Any:
        """Save the finding (the campaign's own record: ``Campaign._collect``); a smaller case of the
        same signature found while HypoFuzz shrinks replaces the one this process saved before."""
        assert obs.flag is not None
        sig = obs.flag.signature
        self.camp._pending = {sig: (obs, 0)}
        self.camp._collect(0)
        finding = self.camp.findings.pop()
        previous = self._saved.get(sig)
        if previous and previous != finding.id and previous not in self._before:
            self.camp.store.path(previous).unlink(missing_ok=True)
        self._saved[sig] = finding.id
        return finding


_HARNESSES: dict[str, Harness] = {}
_STATS: Stats | None = None


def _stats(root: Path) -> Stats:
    global _STATS
    if _STATS is None:
        _STATS = Stats(root)
    return _STATS


def pytest_overrides(config: Any) -> dict[str, Any]:
    """The project plugin's pytest options that were given, as :class:`HypofuzzConfig` fields
    (they win over the environment): ``--dex3-fuzz-iut`` (the codec and bridge tests' IUT),
    ``--dex3-fuzz-iut-opt``, ``--dex3-findings``, ``--dex3-fuzz-profile`` (when not ``dex3``)."""
    from conformance.adapters.spec import parse_options

    out: dict[str, Any] = {}
    if config.getoption("dex3_fuzz_iut", None):
        out["iut"] = config.getoption("dex3_fuzz_iut")
    if config.getoption("dex3_fuzz_iut_opt", None):
        out["iut_options"] = parse_options(config.getoption("dex3_fuzz_iut_opt"))
    if config.getoption("dex3_findings", None):
        out["findings"] = str(Path(config.getoption("dex3_findings")).resolve())
    if config.getoption("dex3_fuzz_profile", "dex3") != "dex3":
        out["profile"] = config.getoption("dex3_fuzz_profile")
    return out


def harness(target: str, overrides: dict[str, Any] | None = None) -> Harness:
    """This process's harness for ``target`` (opened on first use, closed at exit)."""
    if target not in _HARNESSES:
        cfg = HypofuzzConfig.from_env()
        for name, value in (overrides or {}).items():
            setattr(cfg, name, value)
        h = Harness(target, cfg)
        _HARNESSES[target] = h
        atexit.register(h.camp.close)
    return _HARNESSES[target]


def targets_file() -> Path:
    return Path(__file__).with_name("hypofuzz_targets.py")


def nodeids(target: str, ops: list[str]) -> list[str]:
    """The HypoFuzz tests of ``target`` as pytest node ids relative to :func:`targets_file`'s folder."""
    name = targets_file().name
    if target == "codec" and ops:
        return [f"{name}::test_codec[{op}]" for op in ops]
    return [f"{name}::test_{target}"]


def command_line(target: str, ops: list[str], workers: int, host: str, port: int, dashboard: bool) -> list[str]:
    """``python -c ... fuzz -n N --host H --port P -- PYTEST_ARGS``: the ``hypothesis fuzz`` command
    line. pytest runs from the targets' folder with ``--rootdir`` there, so a test's node id (and so
    its database key) is the same on every host, wherever the package is installed."""
    folder = targets_file().parent
    cli = ["fuzz", "-n", str(workers), "--host", host, "--port", str(port)]
    if not dashboard:
        cli.append("--no-dashboard")
    pytest_args = ["-p", "no:cacheprovider", "-q", f"--rootdir={folder}", f"--confcutdir={folder}",
                   *[str(folder / n) for n in nodeids(target, ops)]]
    return [sys.executable, "-c", "from hypothesis.extra.cli import main; main(prog_name='hypothesis')",
            *cli, "--", *pytest_args]


def launch(cfg: HypofuzzConfig, target: str, ops: list[str], workers: int, host: str, port: int,
           dashboard: bool, budget_s: float | None) -> dict[str, Any]:
    """Run ``hypothesis fuzz`` until ``budget_s`` (None: until it ends or we are interrupted); the
    figures and the findings saved meanwhile. HypoFuzz's output goes to stderr, line by line."""
    from conformance.fuzz.findings import FindingStore

    store = FindingStore(cfg.findings)
    stats_dir = store.root / STATS_DIR
    t_start = time.time()
    env = {**os.environ, **cfg.to_env()}
    cmd = command_line(target, ops, workers, host, port, dashboard)
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    seen: dict[str, str] = {}
    echo = threading.Thread(target=_echo, args=(proc, seen), daemon=True)
    echo.start()
    t0 = time.monotonic()

    def terminated(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt  # a service stop (SIGTERM) ends the run as Ctrl-C does: HypoFuzz stopped too

    before = signal.signal(signal.SIGTERM, terminated) if threading.current_thread() is threading.main_thread() \
        else None
    try:
        proc.wait(timeout=budget_s)
    except subprocess.TimeoutExpired:
        pass
    except KeyboardInterrupt:
        print("dex3-conformance fuzz: interrupted: stopping HypoFuzz", file=sys.stderr)
    finally:
        stop(proc, seen)
        echo.join(timeout=5)
        if before is not None:
            signal.signal(signal.SIGTERM, before)
    seconds = time.monotonic() - t0
    if proc.returncode not in (0, 1, -signal.SIGINT, -signal.SIGKILL, -signal.SIGTERM) and "url" not in seen:
        raise RuntimeError(f"hypothesis fuzz exited with status {proc.returncode} before fuzzing:\n"
                           + seen.get("tail", ""))
    workers_stats = [s for s in _read_stats(stats_dir) if s.get("updated", 0) >= t_start and s.get("started", 0) >= t_start - 1]
    cases = sum(int(s.get("cases", 0)) for s in workers_stats)
    per_worker = [s["cases"] / max(1e-9, s["updated"] - s["started"]) for s in workers_stats if s.get("cases")]
    first: dict[str, Any] = {}
    for s in workers_stats:
        for sig, ff in s.get("first_failures", {}).items():
            if sig not in first or ff["t"] < first[sig]["t"]:
                first[sig] = {**ff, "host": s.get("host"), "pid": s.get("pid")}
    made = [f for f in store.all() if store.path(f.id).stat().st_mtime >= t_start - 1]
    return {"engine": "hypofuzz", "target": target, "cases": cases, "seconds": round(seconds, 3),
            "workers": len(workers_stats),
            "cases_per_s_per_worker": round(sum(per_worker) / len(per_worker)) if per_worker else 0,
            "dashboard": seen.get("url"), "database": cfg.resolved_database(),
            "first_failures": first,
            "findings": [{"id": f.id, "class": f.cls, "signature": f.signature, "summary": f.summary(),
                          "replay": f.replay_command(store.root)} for f in made]}


_URL = re.compile(r"Now serving dashboard at (http://\S+)")


def _echo(proc: subprocess.Popen[str], seen: dict[str, str]) -> None:
    assert proc.stdout is not None
    tail: list[str] = []
    for line in proc.stdout:
        m = _URL.search(line)
        if m:
            seen["url"] = m.group(1)
        if "stopping" not in seen:
            sys.stderr.write(line)
            sys.stderr.flush()
        tail = (tail + [line])[-40:]
        seen["tail"] = "".join(tail)


def stop(proc: subprocess.Popen[Any], quiet: dict[str, str] | None = None) -> None:
    """SIGTERM to HypoFuzz's process group (its hub, workers, dashboard and multiprocessing's
    manager: they end quietly, where SIGINT makes each print a traceback), SIGKILL after
    ``STOP_GRACE_S``; returns once the hub is gone. What the workers stored is in the database (but
    for writes of the last moment: HypoFuzz writes from a background thread)."""
    if quiet is not None:
        quiet["stopping"] = "1"
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None  # a second Ctrl-C must not orphan them
    try:
        from conformance.adapters.launch import stop_group

        # SIGTERM, then SIGKILL to whatever of the group is left (workers outlive their hub)
        stop_group(proc, ((signal.SIGTERM, STOP_GRACE_S), (signal.SIGKILL, STOP_GRACE_S)))
    finally:
        if old is not None:
            signal.signal(signal.SIGINT, old)


def _read_stats(folder: Path) -> list[dict[str, Any]]:
    out = []
    for p in sorted(folder.glob("*.json")) if folder.is_dir() else []:
        try:
            out.append(json.loads(p.read_text("utf-8")))
        except (OSError, ValueError):
            continue  # being replaced right now: the next read has it
    return out
