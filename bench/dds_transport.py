"""DDS figures for bench/transport.py: HandCmd_ round trips and two hands at 1 kHz, over loopback.

    .venv/bin/python bench/dds_transport.py [--round-trips 2000] [--seconds 5] [--skip-c]

Everything goes through the harness's own DDS path (``conformance.adapters.dds_link``: raw CDR
written with ``ddspy_write``, taken undecoded by the receiving thread), RELIABLE / VOLATILE, the
generated loopback config, on free non-zero domains. Peers run in their own processes:

- the Python echo peer (``--echo-peer``, below): a DdsLink that answers every HandCmd_ with one
  HandState_ whose ``reserve[0]`` is the command's ``reserve[0]`` (no decoding: bytes patched);
- the C peer ``fixtures/c/build/dds_peer hand --seq`` (Cyclone 0.10.2), same echo of reserve[0].

Figures: lock-step round trips (send HandCmd_ #k, wait for HandState_ echoing k) per second of
wall time, and latency p50/p99 (from just before the write to the take of the echo in the
harness's receiving thread); and two hands at 1 kHz each for ``--seconds``: the harness publishes both
command streams with a sequence number in ``reserve[0]`` on absolute 1 ms deadlines, every peer
counts the gaps in the commands it got, the harness counts gaps in the echoed states. "No sample
lost" means every gap count is zero and every count equals what was sent. Last, the simulator
(``dex3-conformance sim --rate 1000``, its own process) publishing both hands: states received
per second and the worst gap.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import struct
import sys
import threading
import time
from itertools import pairwise
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
C_PEER = ROOT / "fixtures" / "c" / "build" / "dds_peer"
SIDES = ("left", "right")
_SEQ_CMD = 4 + 4 + 7 * 28  # offset of HandCmd_.reserve[0] in a 7-motor sample (header included)


def _cmd_template() -> bytes:
    from conformance.idl.cdr import encode_hand_cmd
    from conformance.idl.types import make_hand_cmd

    return encode_hand_cmd(make_hand_cmd(q=0.1, kp=1.5, kd=0.1))


def _with_seq(template: bytes, seq: int) -> bytes:
    return template[:_SEQ_CMD] + struct.pack("<I", seq) + template[_SEQ_CMD + 4:]


def _state_seq(raw: bytes) -> int:
    return struct.unpack_from("<I", raw, len(raw) - 8)[0]  # HandState_.reserve[0]: the last 8 bytes are reserve[2]


# ------------------------------------------------------------------------------ the Python echo peer


def echo_peer(domain: int, count: int) -> int:
    """Answer each command with the simulated hand's first state, reserve[0] = the command's."""
    from conformance.adapters.dds_link import DdsLink
    from conformance.hand.model import cmd_topic, state_topics
    from conformance.idl.cyclone_config import loopback_config
    from conformance.sim.model import SimParams, initial_state, state_values
    from conformance.sim.wire import StatePacker

    link = DdsLink(domain, loopback_config(domain))
    state = {}
    for side in SIDES:
        p = SimParams(side)
        state[side] = StatePacker(7, p.press_sensors).pack_values(state_values(initial_state(p, 0), p))
        link.add_reader(cmd_topic(side), "HandCmd_")
        link.add_writer(state_topics(side)[0], "HandState_")
    stats = {side: {"received": 0, "gaps": 0, "dups": 0, "last": -1} for side in SIDES}
    topic_side = {cmd_topic(s): s for s in SIDES}
    done = threading.Event()

    def on_cmd(sample) -> None:
        side = topic_side[sample.topic]
        st = stats[side]
        seq = struct.unpack_from("<I", sample.cdr, _SEQ_CMD)[0]
        st["received"] += 1
        if seq <= st["last"]:
            st["dups"] += 1
        else:
            st["gaps"] += seq - st["last"] - 1
            st["last"] = seq
        raw = state[side]
        link.write(state_topics(side)[0], raw[:-8] + struct.pack("<I", seq) + raw[-4:])
        if count and all(s["received"] >= count for s in stats.values()):
            done.set()

    link.on_rx(on_cmd)
    link.start()
    print(json.dumps({"event": "ready"}), flush=True)
    done.wait(60.0)
    time.sleep(0.5)  # linger: let our last states be acknowledged
    link.close()
    print(json.dumps({"event": "done", **{s: {k: v for k, v in st.items() if k != "last"} for s, st in stats.items()}}),
          flush=True)
    return 0


# ------------------------------------------------------------------------------ the harness side


class _Harness:
    """A DdsLink writing both hands' commands and counting the echoed states per side."""

    def __init__(self, domain: int, sides: tuple[str, ...]) -> None:
        from conformance.adapters.dds_link import DdsLink
        from conformance.hand.model import cmd_topic, state_topics
        from conformance.idl.cyclone_config import loopback_config

        self.link = DdsLink(domain, loopback_config(domain))
        self.cmd = {s: cmd_topic(s) for s in sides}
        self.side_of = {state_topics(s)[0]: s for s in sides}
        for s in sides:
            self.link.add_writer(self.cmd[s], "HandCmd_")
            self.link.add_reader(state_topics(s)[0], "HandState_")
        self.arrived: dict[str, dict[int, int]] = {s: {} for s in sides}
        self.gaps = {s: 0 for s in sides}
        self._last = {s: -1 for s in sides}
        self.cond = threading.Condition()
        self.link.on_rx(self._on_state)
        self.link.start()

    def _on_state(self, sample) -> None:
        side = self.side_of[sample.topic]
        seq = _state_seq(sample.cdr)
        with self.cond:
            self.arrived[side][seq] = sample.t_ns
            if seq > self._last[side]:
                self.gaps[side] += seq - self._last[side] - 1
                self._last[side] = seq
            self.cond.notify_all()

    def wait_matched(self, timeout: float = 15.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            m = self.link.matched()
            if all(any(e.topic == t and e.kind == "reader" for e in m) for t in self.cmd.values()) and \
                    all(any(e.topic == t and e.kind == "writer" for e in m) for t in self.side_of):
                return
            time.sleep(0.02)
        raise RuntimeError("the echo peer(s) did not match within the bound")

    def close(self) -> None:
        self.link.close()


def _start_peers(kind: str, domain: int, count: int) -> list:
    from conformance.adapters.launch import LaunchedPeer
    from conformance.idl.cyclone_config import loopback_config

    env = dict(os.environ, CYCLONEDDS_URI=loopback_config(domain))
    if kind == "python":
        me = f"{shlex.quote(sys.executable)} {shlex.quote(str(Path(__file__).resolve()))}"
        return [LaunchedPeer(f"{me} --echo-peer {domain} {count}", env=env)]
    return [LaunchedPeer(f"{shlex.quote(str(C_PEER))} hand --domain {domain} --side {side} --seq --quiet "
                         f"--count {count} --lifetime 60 --linger 0.5", env=env) for side in SIDES]


def _finish(peers: list) -> list[dict]:
    out = []
    for p in peers:
        deadline = time.monotonic() + 15
        while p.exited() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        lines = [json.loads(x) for x in p.output_tail().splitlines() if x.startswith("{")]
        out += [x for x in lines if x.get("event") == "done"]
        p.close()
    return out


def round_trips(label: str, kind: str, n: int) -> None:
    from conformance.adapters.dds_domain import free_domain

    d = free_domain()
    h = _Harness(d, ("left",))
    peers = _start_peers(kind, d, 0)
    try:
        h.wait_matched()
        tpl, topic, lat = _cmd_template(), h.cmd["left"], []
        t_wall = 0.0
        for k in range(-50, n):  # 50 warm-up round trips
            if k == 0:
                t_wall = time.perf_counter()
            seq = k + 50
            raw = _with_seq(tpl, seq)
            t0 = time.monotonic_ns()
            h.link.write(topic, raw)
            with h.cond:
                if not h.cond.wait_for(lambda: seq in h.arrived["left"], timeout=2.0):  # noqa: B023
                    raise RuntimeError(f"no echo for round trip {seq}")
            if k >= 0:
                lat.append(h.arrived["left"][seq] - t0)
        total = time.perf_counter() - t_wall
    finally:
        h.close()
        for p in peers:
            p.close()
    q = statistics.quantiles(lat, n=100)
    print(f"  {label:<38} {n / total:>8,.0f} round trips/s (lock-step)   p50 {q[49] / 1000:>6.1f} us  "
          f"p99 {q[98] / 1000:>7.1f} us")


def two_hands(label: str, kind: str, seconds: float, rate: float = 1000.0) -> None:
    from conformance.adapters.dds_domain import free_domain

    n = int(seconds * rate)
    d = free_domain()
    h = _Harness(d, SIDES)
    peers = _start_peers(kind, d, n)
    try:
        h.wait_matched()
        tpl = _cmd_template()
        period = round(1e9 / rate)
        t_start = time.monotonic_ns()
        late = 0
        for k in range(n):
            deadline = t_start + k * period
            while (now := time.monotonic_ns()) < deadline:
                time.sleep(max(0.0, (deadline - now) / 1e9 - 50e-6))
            if now - deadline > period:
                late += 1
            raw = _with_seq(tpl, k)
            for s in SIDES:
                h.link.write(h.cmd[s], raw)
        elapsed = (time.monotonic_ns() - t_start) / 1e9
        time.sleep(1.0)
        done = _finish(peers)
    finally:
        h.close()
        for p in peers:
            p.close()
    if kind == "python":
        peer_got = {s: done[0][s]["received"] for s in SIDES} if done else {}
        peer_gaps = sum(done[0][s]["gaps"] for s in SIDES) if done else None
    else:
        peer_got = {s: d_["received"] for s, d_ in zip(SIDES, done)}
        peer_gaps = sum(d_.get("seq_gaps", 0) for d_ in done) if len(done) == 2 else None
    back = {s: len(h.arrived[s]) for s in SIDES}
    lost = (peer_gaps != 0 or any(peer_got.get(s) != n for s in SIDES) or any(back[s] != n for s in SIDES)
            or any(h.gaps.values()))
    print(f"  {label:<38} sent {n:,} x 2 in {elapsed:.2f} s ({n / elapsed:,.0f} Hz per hand, {late} late ticks); "
          f"peer got {'/'.join(f'{peer_got.get(s, 0):,}' for s in SIDES)} (gaps {peer_gaps}); "
          f"echoes back {'/'.join(f'{back[s]:,}' for s in SIDES)} (gaps {sum(h.gaps.values())}): "
          f"{'SAMPLES LOST' if lost else 'no sample lost'}")


def sim_rate(seconds: float, rate: float = 1000.0) -> None:
    """The simulator (``dex3-conformance sim`` in its own process) publishing both hands at ``rate``."""
    from conformance.adapters.dds_domain import free_domain
    from conformance.adapters.launch import LaunchedPeer

    d = free_domain()
    h = _Harness(d, SIDES)
    stamps: dict[str, list[int]] = {s: [] for s in SIDES}
    h.link.on_rx(lambda smp: stamps[h.side_of[smp.topic]].append(smp.t_ns))
    sim = LaunchedPeer(f"{shlex.quote(sys.executable)} -m conformance sim --domain {d} --side both --rate {rate:g}")
    try:
        deadline = time.monotonic() + 15
        while not all(stamps.values()) and time.monotonic() < deadline:
            time.sleep(0.05)
        t0 = time.monotonic_ns()
        time.sleep(seconds)
        t1 = time.monotonic_ns()
    finally:
        sim.close()
        h.close()
    parts = []
    for side in SIDES:
        ts = [t for t in stamps[side] if t0 <= t < t1]
        gaps = [b - a for a, b in pairwise(ts)] or [0]
        parts.append(f"{side} {len(ts) / seconds:,.0f}/s (max gap {max(gaps) / 1e6:.1f} ms)")
    print(f"  {'sim verb, 2 hands at ' + f'{rate:g} Hz':<38} HandState_ received: {', '.join(parts)}")


def figures(round_trip_count: int = 2000, seconds: float = 5.0, skip_c: bool = False) -> None:
    """Print the DDS lines of bench/transport.py (two-space indent, one line per figure)."""
    round_trips("HandCmd_ Python <-> Python echo", "python", round_trip_count)
    if skip_c:
        print(f"  {'HandCmd_ Python <-> C peer (0.10.2)':<38} skipped (--skip-c)")
    elif not C_PEER.exists():
        print(f"  {'HandCmd_ Python <-> C peer (0.10.2)':<38} not built ({C_PEER}; run make -C fixtures/c)")
    else:
        round_trips("HandCmd_ Python <-> C peer (0.10.2)", "c", round_trip_count)
    two_hands("2 hands x 1 kHz, Python echo peer", "python", seconds)
    if not skip_c and C_PEER.exists():
        two_hands("2 hands x 1 kHz, C peers (0.10.2)", "c", seconds)
    sim_rate(min(seconds, 3.0))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--echo-peer"]:
        return echo_peer(int(argv[1]), int(argv[2]))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--round-trips", type=int, default=2000)
    parser.add_argument("--seconds", type=float, default=5.0, help="length of the two-hands run")
    parser.add_argument("--skip-c", action="store_true")
    args = parser.parse_args(argv)
    print("DDS (Cyclone, loopback)")
    figures(args.round_trips, args.seconds, args.skip_c)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
