"""Fuzz throughput per adapter and time to first finding per mutant (issue 6).

    .venv/bin/python bench/fuzz.py [--seconds 3] [--skip-mutants]

Targets on this 2-core machine: >= 5 000 cases/s in-process, >= 2 000 cases/s over a pipelined
shim. Also measured: the stream reader through a real pty pair (streams/s), and a hand over DDS
(``--target hand`` against the simulator: stateful steps/s with its real silences, and HandCmd_
cases/s in bursts, each judged from the HandState_ samples received), in-process and as a child
process (``sim:process``). DDS hand mutants are timed with ``--target hand``. Bridge programs
(``--target bridge`` on ``sim:bridge`` and on a bridge built on the C implementation): commands/s
judged (HandCmd_ over DDS in, frames read back from the pty), beside the shim-op bridge figure;
the bridge wire mutants are timed to their first finding (launch included).

HypoFuzz (``--engine hypofuzz``, issue 13): cases/s per worker process for the codec, bridge and
reader targets against the in-process references, with 1 and 2 workers, beside ``dex3-conformance
fuzz`` (the Hypothesis engine, one process) measured in the same run (``--hypofuzz-only``: just
these rows). A HypoFuzz worker's rate is its cases over the time from its first execution to its
last count (start-up, i.e. three pytest collections and the dashboard, not included; printed apart).

Crash recovery: codec cases/s against tests/shims/codec_shim.py (an independent Python shim)
that exits on 1 % of cases (chosen by a hash of the request, so each crash reproduces), once
flushing only when its input is drained (as the C shim does) and once per reply, beside the same
shim without crashes in the same run (5 s each at least: the first seconds shrink the findings).
Every crash costs a restart, plus one to isolate the culprit.
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from conformance.fuzz.campaign import Campaign, CampaignConfig  # noqa: E402
from conformance.iut import IutUnreachable  # noqa: E402


def rate(iut: str, target: str, seconds: float) -> float:
    r = Campaign(CampaignConfig(iut=iut, target=target, budget_s=seconds, seed=0, findings="/tmp/dex3-bench-f",
                                progress=False, save=False)).run()
    return r.cases_per_s


def first_finding(iut: str, target: str, profile: str, limit_s: float) -> tuple[float | None, int]:
    t0 = time.monotonic()
    c = Campaign(CampaignConfig(iut=iut, target=target, profile=profile, budget_s=limit_s, seed=0,
                                findings="/tmp/dex3-bench-f", progress=False, save=False))
    collect = c._collect
    hit: list[float] = []

    def timed(run: int) -> None:
        if c._pending and not hit:
            hit.append(time.monotonic() - t0)
            c._gone = True  # stop at the first finding
        collect(run)
    c._collect = timed  # type: ignore[method-assign]
    r = c.run()
    return (hit[0] if hit else None), r.cases


def hand_steps(iut: str, seconds: float) -> tuple[float, float]:
    """(steps/s, HandCmd_ sent/s) of a --target hand campaign (real silences of up to 1.3 s)."""
    from conformance.fuzz import hand_target

    sent: list[int] = []
    close = hand_target.HandTarget.close

    def counting(self: hand_target.HandTarget) -> None:
        sent.append(self.commands)
        close(self)
    hand_target.HandTarget.close = counting  # type: ignore[method-assign]
    try:
        r = Campaign(CampaignConfig(iut=iut, target="hand", budget_s=seconds, seed=0, findings="/tmp/dex3-bench-f",
                                    progress=False, save=False)).run()
    finally:
        hand_target.HandTarget.close = close  # type: ignore[method-assign]
    return r.cases_per_s, sum(sent) / r.seconds


def hand_bursts(iut: str, seconds: float, size: int = 256) -> float:
    """HandCmd_ cases/s: programs of one burst of ``size`` generated commands (valid, invalid, stop),
    100 us apart, each judged (the states after it, by the hand model)."""
    from hypothesis import strategies as st

    from conformance.fuzz.hand_target import HandTarget
    from conformance.fuzz.stateful import hand_commands, hand_commands_invalid

    pool: list[dict] = []
    while len(pool) < size:  # one Hypothesis example cannot hold 256 commands: draw them 16 at a time
        pool += st.lists(hand_commands() | hand_commands_invalid(), min_size=16, max_size=16).example()
    pool = pool[:size]
    with HandTarget(iut) as t:
        t0, n = time.monotonic(), 0
        while time.monotonic() - t0 < seconds:
            v = t.run([{"do": "burst", "cmds": pool}])
            if v is not None:
                raise SystemExit(f"{iut}: {v.signature}: {v.detail}")
            n += size
        return n / (time.monotonic() - t0)


def first_hand_finding(mutant: dict, limit_s: float) -> tuple[float | None, int]:
    from conformance.adapters.dds_domain import free_domain
    from conformance.fuzz import hand_campaign

    spec = mutant["iut"].replace("{domain}", str(free_domain()))
    launch = mutant["launch"].replace("{python}", sys.executable)
    t0, hit = time.monotonic(), []
    found = hand_campaign.HandCampaign._found

    def timed(self: hand_campaign.HandCampaign, *a: object) -> bool:
        if not hit:
            hit.append(time.monotonic() - t0)
        self.cfg.budget_s = 0.0  # stop at the first finding
        return found(self, *a)  # type: ignore[arg-type]
    hand_campaign.HandCampaign._found = timed  # type: ignore[method-assign]
    try:
        r = Campaign(CampaignConfig(iut=spec, iut_options={"launch": launch}, target="hand", budget_s=limit_s, seed=0,
                                    shrink_s=0, findings="/tmp/dex3-bench-f", progress=False, save=False)).run()
    finally:
        hand_campaign.HandCampaign._found = found  # type: ignore[method-assign]
    return (hit[0] if hit else None), r.cases


def bridge_program_rates(iut: str, seconds: float, options: dict | None = None) -> tuple[float, float]:
    """(commands/s judged by the bridge-program target alone, cases/s of a whole campaign with
    generation, shrinking off): HandCmd_ over DDS in, frames read back from the pty and judged."""
    from conformance.fuzz.bridge_campaign import BridgeWireCampaign

    camp = BridgeWireCampaign(CampaignConfig(iut=iut, iut_options=options or {}, target="bridge", seed=0,
                                             findings="/tmp/dex3-bench-f", progress=False, save=False))
    pool: list = []
    gen = camp.genome()
    while len(pool) < 512:  # batches of generated variants: valid, boundary, invalid, raw CDR
        pool += camp.batch(gen.example())
    camp.open()
    try:
        t0, n = time.monotonic(), 0
        while time.monotonic() - t0 < seconds:
            obs = camp.target.run(pool[n % len(pool):][:64] or pool[:64])
            flagged = [o.flag for o in obs if o.flag is not None]
            if flagged:
                raise SystemExit(f"{iut}: {flagged[0].signature}: {flagged[0].detail}")
            n += len(obs)
        alone = n / (time.monotonic() - t0)
    finally:
        camp.close()
    whole = Campaign(CampaignConfig(iut=iut, iut_options=options or {}, target="bridge", budget_s=seconds, seed=0,
                                    findings="/tmp/dex3-bench-f", progress=False, save=False, shrink_s=0)).run()
    return alone, whole.cases_per_s


def first_bridge_program_finding(mutant: dict, limit_s: float) -> tuple[float | None, int, str]:
    """Seconds to the first finding of a bridge wire mutant (launch included), cases, signature."""
    from conformance.adapters.dds_domain import free_domain
    from conformance.fuzz.bridge_campaign import BridgeWireCampaign

    spec = mutant["iut"].replace("{domain}", str(free_domain()))
    launch = mutant["launch"].replace("{python}", sys.executable)
    camp = BridgeWireCampaign(CampaignConfig(iut=spec, iut_options={"launch": launch, "cwd": str(ROOT)},
                                             target="bridge", budget_s=limit_s, seed=0, shrink_s=0,
                                             findings="/tmp/dex3-bench-f", progress=False, save=False))
    t0, hit = time.monotonic(), []
    collect = camp._collect

    def timed(run: int) -> None:
        if camp._pending and not hit:
            hit.append((time.monotonic() - t0, sorted(camp._pending)[0]))
            camp._gone = True  # stop at the first finding
        collect(run)
    camp._collect = timed  # type: ignore[method-assign]
    r = camp.run()
    return (hit[0][0] if hit else None), r.cases, (hit[0][1] if hit else "")


def hypofuzz_rate(iut: str, target: str, seconds: float, workers: int) -> tuple[float, float, int]:
    """(cases/s per worker, seconds from launch to the first execution, workers that ran) of a
    ``--engine hypofuzz`` run of ``seconds`` of fuzzing (plus its start-up) without the dashboard."""
    import json
    import tempfile

    from conformance.fuzz.hypofuzz_engine import STATS_DIR, HypofuzzConfig, launch

    with tempfile.TemporaryDirectory() as d:
        cfg = HypofuzzConfig(iut="" if target == "reader" else iut, reader=iut if target == "reader" else "",
                             findings=d)
        t0 = time.time()
        startup = 15.0  # generous: three pytest collections on a busy machine
        r = launch(cfg, target, [], workers, "127.0.0.1", 0, False, seconds + startup)
        stats = [json.loads(p.read_text()) for p in (Path(d) / STATS_DIR).glob("*.json")]
        first = min((s["started"] for s in stats), default=t0) - t0
    return r["cases_per_s_per_worker"], first, r["workers"]


def hypofuzz_rows(seconds: float) -> None:
    ref = "python:conformance.shim.reference:ReferenceHandler"
    reader = "python:conformance.codec.reader:FrameReader"
    print(f"{'HypoFuzz vs fuzz (in-process refs)':36} {'fuzz cases/s':>13} {'HypoFuzz 1 w':>13} "
          f"{'HypoFuzz 2 w (each)':>20} {'start-up s':>11}")
    for target, iut in (("codec", ref), ("bridge", ref), ("reader", reader)):
        mine = rate(iut, target, seconds)
        one, up1, _ = hypofuzz_rate(iut, target, seconds, 1)
        two, up2, n = hypofuzz_rate(iut, target, seconds, 2)
        print(f"{target:36} {mine:13,.0f} {one:13,.0f} {two:17,.0f} ({n}) {max(up1, up2):8.1f}")
    print()


def _took(t: float | None) -> str:
    return f"{t:.2f} s" if t is not None else "not found"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--skip-mutants", action="store_true")
    ap.add_argument("--hypofuzz-only", action="store_true", help="only the HypoFuzz rows (and fuzz beside them)")
    a = ap.parse_args()
    warnings.simplefilter("ignore")
    if a.hypofuzz_only:
        hypofuzz_rows(max(a.seconds, 5.0))
        return 0
    py = sys.executable
    adapters = {"in-process (python:)": "python:conformance.shim.reference:ReferenceHandler",
                "Python shim (process:, pipelined)": f"process:{py} -m conformance.shim_server",
                "C shim (process:, pipelined)": f"process:{ROOT}/fixtures/c/build/dex3_shim"}
    print(f"{'adapter':36} {'codec cases/s':>14} {'bridge cases/s':>15}")
    for name, iut in adapters.items():
        print(f"{name:36} {rate(iut, 'codec', a.seconds):14,.0f} {rate(iut, 'bridge', a.seconds):15,.0f}")
    shim = f"{py} {ROOT}/tests/shims/codec_shim.py"
    print(f"{'crash recovery (codec_shim.py)':36} {'codec cases/s':>14}")
    for name, extra in (("no crashes (baseline)", ""), ("1 % crashes, flushes when drained", " --crash-rate 0.01"),
                        ("1 % crashes, flushes each reply", " --flush reply --crash-rate 0.01")):
        print(f"  {name:34} {rate(f'process:{shim}{extra}', 'codec', max(a.seconds, 5.0)):14,.0f}")
    reader = rate("python:conformance.codec.reader:FrameReader", "reader", a.seconds)
    print(f"{'reader (in-process)':36} {reader:14,.0f}  (streams/s)")
    print(f"{'reader through a pty pair':36} "
          f"{rate('python:conformance.fuzz.pty_reader:PtyFrameReader', 'reader', a.seconds):14,.0f}  (streams/s)")
    print()
    hypofuzz_rows(max(a.seconds, 5.0))
    stateful_s = max(a.seconds, 8.0)  # silences of 1.1-1.3 s: a few seconds say nothing
    print(f"{'hand over DDS':36} {'stateful steps/s':>16} {'commands/s':>11} {'burst cases/s':>14}")
    for name, iut in (("sim (in-process, DDS loopback)", "sim"), ("sim:process (child process)", "sim:process")):
        steps, cmds = hand_steps(iut, stateful_s)
        print(f"{name:36} {steps:16.1f} {cmds:11.1f} {hand_bursts(iut, a.seconds):14,.0f}")
    print()
    bridge_s = max(a.seconds, 6.0)  # a launch and discovery first: a few seconds say little
    print(f"{'bridge program (DDS in, pty out)':36} {'commands/s judged':>18} {'campaign cases/s':>17}")
    c_bridge = f"{py} -m tests._c_bridge --domain {{domain}} --side {{side}} --tty {{tty}} --profile {{profile}}"
    from conformance.adapters.dds_domain import free_domain

    for name, iut, opts in (("sim:bridge (reference, child process)", "sim:bridge", None),
                            ("C implementation bridge (child)", f"dds:role=bridge,side=left,domain={free_domain()}",
                             {"launch": c_bridge, "cwd": str(ROOT)})):
        alone, whole = bridge_program_rates(iut, bridge_s, opts)
        print(f"{name:36} {alone:18,.0f} {whole:17,.0f}")
    print()
    if a.skip_mutants:
        return 0
    print(f"{'mutant':34} {'target':7} {'first finding':>13} {'cases':>7}")
    muts = tomllib.loads((ROOT / "fixtures/mutants/mutants.toml").read_text())["mutant"]
    muts += [{"id": p.stem} for p in sorted((ROOT / "fixtures/mutants").glob("fuzz_*.py"))]
    for m in muts:
        args = m.get("args", [])
        profile = args[args.index("--profile") + 1] if "--profile" in args else "dex3"
        target = "reader" if "reader" in m["id"] else "bridge" if "bridge" in m["id"] else "codec"
        obj = "Reader" if target == "reader" else "Handler"
        t, n = first_finding(f"python:fixtures.mutants.{m['id']}:{obj}", target, profile, 30.0)
        print(f"{m['id']:34} {target:7} {_took(t):>13} {n:7}")
    dds = tomllib.loads((ROOT / "fixtures/mutants/mutants.toml").read_text()).get("dds_mutant", [])
    for m in [m for m in dds if m.get("role") == "hand"]:
        try:
            t, n = first_hand_finding(m, 30.0)
        except IutUnreachable as exc:  # states on a wrong topic: the fuzzer refuses (the suite's STATE-007)
            print(f"{m['id']:34} {'hand':7} {'refused':>13} {0:7}  ({str(exc)[-60:]})")
            continue
        print(f"{m['id']:34} {'hand':7} {_took(t):>13} {n:7}")
    for m in [m for m in dds if m.get("role") == "bridge"]:
        t, n, sig = first_bridge_program_finding(m, 60.0)
        print(f"{m['id']:34} {'bridge':7} {_took(t):>13} {n:7}  {sig}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
