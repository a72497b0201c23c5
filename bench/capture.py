"""``capture validate FILE.pcap`` at scale: an hour of two-hand DDS traffic, generated here.

    nice .venv/bin/python bench/capture.py [--slice-seconds 60] [--full] [--seconds 3600] [--state-hz 500] [--cmd-hz 1000]

Writes (dpkt's pcap writer) an Ethernet/IPv4/UDP capture as ``tcpdump -i eth0`` would record it
on a robot: two hands, each with a driver participant publishing HandCmd_ on rt/dex3/<side>/cmd
and a hand participant publishing HandState_ (7 pressure sensors, 1220 bytes) on
rt/dex3/<side>/state, announced by SEDP at the start; ``--state-hz``/``--cmd-hz`` are the totals
over both hands (the issue's "500 Hz states + 1 kHz commands", 5.4 M samples an hour), every
payload distinct (joint targets on a slow sine, states following, sensor noise) so no cache
flatters the figures. Then it prints, from the same run:

- the decode rate of HandState_ and HandCmd_ for the checks: the fast path
  (``conformance.idl.fastdecode``) beside the strict reference (``idl.cdr`` + ``jsonmap``);
- the whole ``capture validate`` (read, reassemble, decode, every check) of a baseline slice
  with the fast decoder and with the strict one, then of a longer slice (``--slice-seconds``),
  with the time the full capture would take at that rate; ``--full`` also writes the whole hour
  into /tmp (about 3.6 GB) and validates it. Each validation runs in a child process of its own and
  reports its peak resident set (VmHWM), beside the simple path (every message decoded and kept,
  ``validate_traffic(lazy=False)``) on the same slice as the baseline;
- ``read_pcap`` alone on the slice (and on the full file with ``--full``), beside the general path
  (every packet through dpkt and ``rtps.parse_message``, ``read_pcap(_general=True)``) on the slice.

The machine is shared: run it under ``nice`` and read the load average printed beside the figures.
"""

from __future__ import annotations

import argparse
import math
import os
import struct
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import dpkt  # noqa: E402

from conformance.hand.model import HAND, SIDES, cmd_topic, limits, state_topics  # noqa: E402
from conformance.idl import cdr  # noqa: E402
from conformance.idl.typeids import python_type_information  # noqa: E402
from conformance.idl.types import HandCmd_, HandState_, make_hand_cmd, make_hand_state  # noqa: E402

VENDOR = b"\x01\x10"  # Cyclone DDS


def _eth_ip_udp(src: int, dst: int, sport: int, dport: int, payload: bytes, ip_id: int) -> bytes:
    udp = struct.pack(">HHHH", sport, dport, 8 + len(payload), 0) + payload
    ip = struct.pack(">BBHHHBBH4s4s", 0x45, 0, 20 + len(udp), ip_id & 0xFFFF, 0x4000, 64, 17, 0,
                     struct.pack(">I", src), struct.pack(">I", dst)) + udp
    return b"\x00" * 6 + b"\x02" + b"\x00" * 5 + b"\x08\x00" + ip


def _rtps(prefix: bytes, ts: float, writer: int, sn: int, payload: bytes, reader: int = 0) -> bytes:
    sec = int(ts)
    frac = int((ts - sec) * 2**32)
    info_ts = struct.pack("<BBHiI", 0x09, 0x01, 8, sec, frac)
    data = struct.pack("<BBHHH", 0x15, 0x05, 20 + len(payload), 0, 16) + struct.pack(">II", reader, writer) + \
        struct.pack("<iI", sn >> 32, sn & 0xFFFFFFFF) + payload
    return b"RTPS\x02\x01" + VENDOR + prefix + info_ts + data


def _string(s: str) -> bytes:
    b = s.encode() + b"\x00"
    return struct.pack("<I", len(b)) + b + b"\x00" * (-len(b) % 4)


def _param(pid: int, value: bytes) -> bytes:
    value += b"\x00" * (-len(value) % 4)
    return struct.pack("<HH", pid, len(value)) + value


def _sedp(prefix: bytes, entity: int, topic: str, cls: type) -> bytes:
    from conformance.idl.types import wire_type_name

    guid = prefix + struct.pack(">I", entity)
    body = (_param(0x0005, _string(topic)) + _param(0x0007, _string(wire_type_name(cls))) +
            _param(0x005A, guid) + _param(0x0050, prefix + b"\x00\x00\x01\xc1") +
            _param(0x0075, python_type_information(cls)) + struct.pack("<HH", 0x0001, 0))
    return b"\x00\x03\x00\x00" + body


def generate(path: str, seconds: float, state_hz: float, cmd_hz: float) -> int:
    """Write the capture; returns the number of application samples in it."""
    t0 = 1_765_000_000.0
    streams = []  # (period, side, kind, prefix, entity, ip)
    for k, side in enumerate(SIDES):
        drv = bytes([0x01, 0x10, 0xD0, k]) + b"\x00" * 7 + bytes([k + 1])
        hand = bytes([0x01, 0x10, 0xA0, k]) + b"\x00" * 7 + bytes([k + 1])
        streams.append((2.0 / cmd_hz, side, "cmd", drv, 0x00000103, 0x0A000010 + k))
        streams.append((2.0 / state_hz, side, "state", hand, 0x00000203, 0x0A000020 + k))
    out = open(path, "wb")
    w = dpkt.pcap.Writer(out, snaplen=65535, linktype=dpkt.pcap.DLT_EN10MB)
    ip_id = 0
    for _period, side, kind, prefix, entity, ip in streams:  # SEDP first, as after discovery
        topic, cls, wid = (cmd_topic(side), HandCmd_, 0x000003C2) if kind == "cmd" else \
            (state_topics(side)[0], HandState_, 0x000003C2)
        pkt = _rtps(prefix, t0, wid, 1, _sedp(prefix, entity, topic, cls))
        w.writepkt(_eth_ip_udp(ip, 0x0A0000FF, 7410, 7411, pkt, ip_id), ts=t0)
        ip_id += 1
    templates = {}
    for side in SIDES:
        templates[(side, "cmd")] = bytearray(cdr.encode_hand_cmd(make_hand_cmd(q=0.0)))
        templates[(side, "state")] = bytearray(cdr.encode_hand_state(make_hand_state(press_sensors=7)))
    for side in SIDES:  # valid pressure readings (>= 100000) in every sensor of the template
        buf = templates[(side, "state")]
        first = 8 + 56 * HAND.motors + 4
        for j in range(7):
            for k in range(12):
                struct.pack_into("<f", buf, first + 104 * j + 4 * k, 100000.0 + 100 * j + k)
    lo_hi = {side: limits(side) for side in SIDES}
    # q offsets in the payloads (4-byte header, 4-byte sequence length, then the structs)
    cmd_q = [8 + 28 * i + 4 for i in range(HAND.motors)]
    state_q = [8 + 56 * i + 4 for i in range(HAND.motors)]
    press0 = 8 + 56 * HAND.motors + 4
    n = 0
    next_t = [t0 + 0.01 + k * 1e-4 for k in range(len(streams))]
    sns = [0] * len(streams)
    pf = struct.Struct("<f")
    end = t0 + 0.01 + seconds
    import heapq

    heap = [(t, k) for k, t in enumerate(next_t)]
    heapq.heapify(heap)
    while heap:
        t, k = heapq.heappop(heap)
        if t >= end:
            continue
        period, side, kind, prefix, entity, ip = streams[k]
        sns[k] += 1
        lo, hi = lo_hi[side]
        buf = templates[(side, kind)]
        phase = (t - t0) / 4.0
        for i in range(HAND.motors):
            frac = 0.5 + 0.4 * math.sin(phase + i)
            q = lo[i] + frac * (hi[i] - lo[i])
            if kind == "cmd":
                pf.pack_into(buf, cmd_q[i], q)
            else:
                pf.pack_into(buf, state_q[i], q + 0.001 * math.sin(sns[k] * 0.7 + i))
        if kind == "state":
            pf.pack_into(buf, press0, 100000.0 + (sns[k] % 977))
        jitter = 40e-6 * math.sin(sns[k] * 12.9898 + k)  # a little scheduling noise on the capture clock
        pkt = _rtps(prefix, t, entity, sns[k], bytes(buf))
        w.writepkt(_eth_ip_udp(ip, 0x0A0000FF, 7420, 7421, pkt, ip_id), ts=t + jitter)
        ip_id += 1
        n += 1
        heapq.heappush(heap, (t + period, k))
    out.close()
    return n


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "?"


def decode_rates(path: str, budget_s: float) -> None:
    from conformance.capture.pcap import read_pcap
    from conformance.idl import fastdecode

    tr = read_pcap(path) if os.path.getsize(path) < 50_000_000 else None
    if tr is None:
        return
    by_kind = {"HandCmd_": [], "HandState_": []}
    for s in tr.samples:
        if s.payload:
            by_kind["HandCmd_" if len(s.payload) < 400 else "HandState_"].append(s.payload)
    for kind, payloads in by_kind.items():
        for label, fn in (("fast", lambda p, k=kind: fastdecode.FAST[k](p)),
                          ("strict (idl.cdr + jsonmap)", lambda p, k=kind: fastdecode.strict_json(k, p))):
            done, t = 0, time.perf_counter()
            while time.perf_counter() - t < budget_s and done < len(payloads):
                fn(payloads[done])
                done += 1
            el = time.perf_counter() - t
            print(f"  decode {kind:<10} {label:<28} {done / el:>12,.0f} samples/s")


def hand_burst(n: int = 20_000) -> None:
    """The issue's figure: the hand role judging a burst of ``n`` states (one hand, 500 Hz, holding
    a commanded position): decoding them for the checks (fast and strict) and the STATE- checks."""
    from conformance.checks.base import CheckContext
    from conformance.checks.catalogue import PARAMS
    from conformance.checks.observation import Observation, Sample, hold_command, plan_for
    from conformance.checks.registry import observation_impl
    from conformance.codec.scaling import load_profile
    from conformance.idl import fastdecode

    cmd = hold_command("left", 0.5)
    buf = bytearray(cdr.encode_hand_state(make_hand_state(q=[m["q"] for m in cmd["motor_cmd"]], press_sensors=7)))
    first = 8 + 56 * HAND.motors + 4
    for j in range(7):
        for k in range(12):
            struct.pack_into("<f", buf, first + 104 * j + 4 * k, 100000.0 + 100 * j + k)
    payloads = []
    for i in range(n):  # distinct states: a little sensor noise on q
        struct.pack_into("<f", buf, 8 + 4, cmd["motor_cmd"][0]["q"] + 1e-4 * math.sin(i))
        payloads.append(bytes(buf))
    for label, fn in (("fast", lambda p: fastdecode.to_json("HandState_", p)),
                      ("strict", lambda p: fastdecode.strict_json("HandState_", p))):
        for paused in (False, True):
            t = time.perf_counter()
            if paused:
                with fastdecode.gc_paused():
                    msgs = [fn(p) for p in payloads]
            else:
                msgs = [fn(p) for p in payloads]
            print(f"  hand burst: decode {n:,} HandState_ ({label:<6}, collector {'paused' if paused else 'on':<6}) "
                  f"{time.perf_counter() - t:7.2f} s")
    samples = [Sample(0.0, "rt/dex3/left/cmd", cmd, "harness")]
    samples += [Sample(0.001 + i / 500, "rt/dex3/left/state", m) for i, m in enumerate(msgs)]
    obs = Observation(plan_for("hand", "left"), (0.0, n / 500 + 0.01), samples)
    ctx = CheckContext(profile=load_profile("dex3"), side="left", params=PARAMS)
    t = time.perf_counter()
    verdicts = {c: observation_impl(c)(obs, ctx).verdict for c in ("STATE-001", "STATE-002", "STATE-003",
                                                                   "STATE-004", "STATE-006", "STATE-007")}
    print(f"  hand burst: STATE-001..004, 006, 007 over {n:,} states   {time.perf_counter() - t:7.2f} s  "
          f"{sorted(set(verdicts.values()))}")


def validate(path: str, *, lazy: bool = True, strict: bool = False) -> tuple[float, float, int, bool, str, float]:
    """(seconds reading, seconds judging, samples, ok, first failing check, peak RSS in MB) of one
    file, validated in a child process of its own so the peak is this validation's alone.
    ``lazy=False`` is the simple path (every message decoded once and kept: the path before the
    lazy one, the baseline); ``strict``: the strict decoder instead of the fast one."""
    import json
    import subprocess

    cmd = [sys.executable, __file__, "--validate-one", path] + ([] if lazy else ["--simple"]) + \
        (["--strict"] if strict else [])
    got = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if got.returncode != 0:
        raise SystemExit(f"validating {path} failed: {got.stderr}")
    r = json.loads(got.stdout.strip().splitlines()[-1])
    return r["read"], r["judge"], r["samples"], r["ok"], r["first"], r["peak_mb"]


def _validate_one(path: str, lazy: bool, strict: bool) -> None:
    """The child of :func:`validate`: prints one JSON line."""
    import json

    from conformance.capture.pcap import read_pcap
    from conformance.capture.pcap_validate import validate_traffic
    from conformance.checks.registry import observation_impl
    from conformance.idl import fastdecode

    observation_impl("CMD-001")  # the checks' imports (Hypothesis among them) before the clock starts
    if strict:
        fastdecode.FAST = {k: (lambda _p: None) for k in fastdecode.FAST}
    t = time.perf_counter()
    tr = read_pcap(path)
    t_read = time.perf_counter() - t
    report = validate_traffic(tr, lazy=lazy)
    t_judge = time.perf_counter() - t - t_read
    n = report.counts.get("samples_HandCmd_", 0) + report.counts.get("samples_HandState_", 0)
    first = report.failures[0].check if report.failures else "-"
    print(json.dumps({"read": t_read, "judge": t_judge, "samples": n, "ok": report.ok, "first": first,
                      "peak_mb": _rss_mb()}))


def read_only(path: str, *, general: bool = False) -> tuple[float, int, float]:
    """(seconds, samples, peak RSS in MB) of ``read_pcap`` alone on one file, in a child process of
    its own; ``general``: every packet through the general path (dpkt per packet, the baseline)."""
    import json
    import subprocess

    cmd = [sys.executable, __file__, "--read-one", path] + (["--general"] if general else [])
    got = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if got.returncode != 0:
        raise SystemExit(f"reading {path} failed: {got.stderr}")
    r = json.loads(got.stdout.strip().splitlines()[-1])
    return r["read"], r["samples"], r["peak_mb"]


def _read_one(path: str, general: bool) -> None:
    """The child of :func:`read_only`: prints one JSON line."""
    import json

    from conformance.capture.pcap import read_pcap

    read_pcap(ROOT / "fixtures" / "captures" / "sim_hand.pcap.gz")  # imports (numpy, dpkt) before the clock
    t = time.perf_counter()
    tr = read_pcap(path, _general=general)
    print(json.dumps({"read": time.perf_counter() - t, "samples": len(tr.samples), "peak_mb": _rss_mb()}))


def _read_line(label: str, r: tuple[float, int, float]) -> str:
    el, n, peak = r
    return f"  {label:<40} {el:8.2f} s  {n / el:>9,.0f} samples/s  peak RSS {peak:,.0f} MB"


def _line(label: str, r: tuple[float, float, int, bool, str, float]) -> str:
    t_read, t_judge, n, ok, first, peak = r
    el = t_read + t_judge
    return (f"  {label:<40} {el:8.2f} s (read {t_read:.2f}, judge {t_judge:.2f})  {n / el:>9,.0f} samples/s  "
            f"peak RSS {peak:,.0f} MB  ok={ok} {first if not ok else ''}")


def _rss_mb() -> float:
    """This process's peak resident set (VmHWM of /proc/self/status; getrusage where there is none)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3600.0, help="the full capture's length (3600)")
    ap.add_argument("--state-hz", type=float, default=500.0, help="HandState_ per second, both hands (500)")
    ap.add_argument("--cmd-hz", type=float, default=1000.0, help="HandCmd_ per second, both hands (1000)")
    ap.add_argument("--slice-seconds", type=float, default=60.0, help="the slice validated (60 s)")
    ap.add_argument("--baseline-seconds", type=float, default=10.0, help="the strict-decoder baseline's slice (10 s)")
    ap.add_argument("--full", action="store_true", help="also generate the full capture and validate it")
    ap.add_argument("--generate-full", action="store_true", help="also generate the full capture (not validated)")
    ap.add_argument("--out", default="/tmp/dex3-bench-capture.pcap")
    ap.add_argument("--keep", action="store_true", help="keep the generated files")
    ap.add_argument("--reuse", action="store_true", help="validate the full capture already at --out (--full)")
    ap.add_argument("--validate-one", metavar="PATH", help=argparse.SUPPRESS)
    ap.add_argument("--simple", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--strict", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--read-one", metavar="PATH", help=argparse.SUPPRESS)
    ap.add_argument("--general", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.validate_one:
        _validate_one(a.validate_one, not a.simple, a.strict)
        return
    if a.read_one:
        _read_one(a.read_one, a.general)
        return

    print(f"load average before: {_load()} (2 cores shared; run under nice)")
    hand_burst()
    base = a.out.replace(".pcap", "-baseline.pcap")
    sl = a.out.replace(".pcap", "-slice.pcap")
    n_base = generate(base, a.baseline_seconds, a.state_hz, a.cmd_hz)
    decode_rates(base, 2.0)
    print(f"baseline slice: {n_base:,} samples ({a.baseline_seconds:g} s of traffic)")
    print(_line("validate, lazy (fast decoder)", validate(base)))
    print(_line("validate, simple path (fast decoder)", validate(base, lazy=False)))
    print(_line("validate, simple path, strict decoder", validate(base, lazy=False, strict=True)))
    t = time.perf_counter()
    n_slice = generate(sl, a.slice_seconds, a.state_hz, a.cmd_hz)
    print(f"slice: {n_slice:,} samples ({a.slice_seconds:g} s, {os.path.getsize(sl) / 1e6:.0f} MB) written in "
          f"{time.perf_counter() - t:.1f} s; load average {_load()}")
    r = validate(sl)
    print(_line("validate slice, lazy", r))
    print(_line("validate slice, simple path (baseline)", validate(sl, lazy=False)))
    print(_read_line("read slice only (read_pcap)", read_only(sl)) + f"; load average {_load()}")
    print(_read_line("read slice only, general path (baseline)", read_only(sl, general=True)))
    per_s = r[2] / (r[0] + r[1])
    full_n = round(a.seconds * (a.state_hz + a.cmd_hz))
    print(f"  projected for {a.seconds:g} s ({full_n:,} samples): {full_n / per_s:,.0f} s at the lazy rate")
    if a.full or a.generate_full:
        if a.reuse and os.path.exists(a.out):
            print(f"full: reusing {a.out} ({os.path.getsize(a.out) / 1e9:.2f} GB)")
        else:
            t = time.perf_counter()
            n_all = generate(a.out, a.seconds, a.state_hz, a.cmd_hz)
            print(f"full: {n_all:,} samples ({a.seconds:g} s, {os.path.getsize(a.out) / 1e9:.2f} GB) written in "
                  f"{time.perf_counter() - t:.1f} s; load average {_load()}")
        if a.full:
            print(_line("validate full file, lazy", validate(a.out)) + f"  (target: < 60 s); load average {_load()}")
            print(_read_line("read full file only (read_pcap)", read_only(a.out)) + f"; load average {_load()}")
    print(f"load average after: {_load()}")
    if not a.keep:
        for p in (a.out, sl, base):
            if os.path.exists(p):
                os.unlink(p)


if __name__ == "__main__":
    main()
