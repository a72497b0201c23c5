"""The plots of the HTML report: what a person would draw for each observation check.

Each observation check names its picture in the catalogue (``plot`` in checks.toml): ``joints``
(per joint, the commanded target and the reported q over time, the joint limits as a band, the
moments the plan's target changes), ``commands`` (per joint, the q a driver commanded, with the
limits), ``timeout`` (the last armed command, the 1 s deadline, the first state with bit 7),
``rate`` (samples per second over time and the interval histogram), ``pressure`` (the readings,
the no-value marker and the validity threshold) and ``bridge`` (the commands sent and the frames
they produced, per motor, on one time axis, discarded runs marked). The sample a failing check
points at (its evidence) is marked on the curve and links to the failure's entry (``#fail-ID``).

Why matplotlib: it writes real vector graphics (SVG) that embed in the single offline HTML file,
it lays out axes, ticks, legends and shared time axes that hand-drawn SVG would have to
reimplement, and it is imported only when an HTML report is written (bench/report.py measures it).
Artists carry ``gid`` attributes (``q-joint-N``, ``target-joint-N``, ``fail-marker``...) so a
browser test can find them in the rendered DOM.

Pure apart from matplotlib: it reads an :class:`~conformance.checks.observation.Observation` and
returns SVG text.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Callable
from typing import Any

from conformance.checks.catalogue import PARAMS
from conformance.checks.observation import Observation
from conformance.codec.mode import RisMode
from conformance.hand.model import HAND, limits
from conformance.idl.jsonmap import JsonMappingError, float_from_json


def _num(x: Any) -> float:
    """A JSON-mapped float as a Python float (nan for what is not one: the plot shows a gap)."""
    try:
        return float_from_json(x)
    except JsonMappingError:
        return math.nan


def pyplot() -> Any:
    import matplotlib

    matplotlib.use("svg", force=False)
    import matplotlib.pyplot as plt

    plt.rcParams["svg.fonttype"] = "none"  # text as <text>, not glyph outlines: smaller, selectable
    plt.rcParams["path.simplify"] = True
    return plt


def _figure(rows: int, height: float = 1.25) -> tuple[Any, Any]:
    plt = pyplot()
    fig, axes = plt.subplots(rows, 1, sharex=True, figsize=(8.5, max(2.2, height * rows + 0.8)), squeeze=False)
    return fig, [row[0] for row in axes]


def svg_text(fig: Any) -> str:
    import matplotlib.pyplot as plt

    buf = io.StringIO()
    fig.savefig(buf, format="svg", bbox_inches="tight")
    plt.close(fig)
    text = buf.getvalue()
    text = re.sub(r'(xlink:href="#[^"]*") target="_blank"', r"\1", text)  # in-page links stay in the page
    return text[text.index("<svg"):]  # drop the XML prolog and doctype: the SVG is inlined in HTML


def _gid(artists: list[Any], gid: str) -> None:
    for a in artists:
        a.set_gid(gid)


def _mark_failure(ax: Any, t: float, y: float | None, check_id: str) -> None:
    """The failing sample: a red marker (and a vertical rule) linking to the failure entry."""
    rule = ax.axvline(t, color="#c00", lw=1, ls=":")
    rule.set_gid("fail-rule")
    if y is not None and math.isfinite(y):
        (pt,) = ax.plot([t], [y], marker="o", ms=8, mfc="none", mec="#c00", mew=2, ls="none")
    else:
        (pt,) = ax.plot([t], [ax.get_ylim()[1]], marker="v", ms=9, color="#c00", ls="none")
    pt.set_gid("fail-marker")
    pt.set_url(f"#fail-{check_id}")


def _rel(obs: Observation, t: float) -> float:
    return t - obs.window[0]


_MAX_POINTS = 400  # per curve: enough for a person's eye, small enough for a CI artifact


def _thin(ts: list[float], vs: list[float]) -> tuple[list[float], list[float]]:
    """At most about _MAX_POINTS points, keeping every point where the value changes a lot and
    the extremes of each stretch (a min/max decimation: spikes and overshoots stay visible)."""
    n = len(ts)
    if n <= _MAX_POINTS:
        return ts, vs
    step = max(1, n // (_MAX_POINTS // 2))
    out_t: list[float] = []
    out_v: list[float] = []
    for k in range(0, n, step):
        seg = range(k, min(n, k + step))
        finite = [j for j in seg if math.isfinite(vs[j])]
        picks = sorted({min(finite, key=vs.__getitem__), max(finite, key=vs.__getitem__)}) if finite else [k]
        for j in picks:
            out_t.append(ts[j])
            out_v.append(vs[j])
    return out_t, out_v


def _joint_series(obs: Observation, writer: str, key: str) -> list[tuple[list[float], list[float]]]:
    """Per motor index, (times, values) of ``key`` ("motor_cmd"/"motor_state") ``q`` from ``writer``."""
    out: list[tuple[list[float], list[float]]] = [([], []) for _ in range(HAND.motors)]
    for s in obs.samples:
        if s.writer != writer:
            continue
        motors = s.msg.get(key)
        if not isinstance(motors, list):
            continue
        for i, m in enumerate(motors[:HAND.motors]):
            if isinstance(m, dict):
                out[i][0].append(_rel(obs, s.t))
                out[i][1].append(_num(m.get("q")))
    return out


def _evidence_joint(evidence: dict[str, Any] | None) -> int | None:
    field = str((evidence or {}).get("field", ""))
    if "[" in field:
        try:
            return int(field.split("[", 1)[1].split("]", 1)[0])
        except ValueError:
            return None
    return None


def _evidence_time(obs: Observation, evidence: dict[str, Any] | None) -> float | None:
    """When the evidence sample came, in seconds since the window opened (``t_s`` as the report
    gives it, or a monotonic ``t``)."""
    if not evidence:
        return None
    if isinstance(evidence.get("t_s"), (int, float)):
        return float(evidence["t_s"])
    if isinstance(evidence.get("t"), (int, float)):
        return _rel(obs, float(evidence["t"]))
    return None


def _evidence_value(obs: Observation, evidence: dict[str, Any] | None) -> tuple[float, float | None] | None:
    """(relative time, the offending value if a q field) of the evidence sample."""
    t = _evidence_time(obs, evidence)
    if t is None:
        return None
    joint = _evidence_joint(evidence)
    for s in obs.samples:
        if abs(_rel(obs, s.t) - t) < 1e-5 and s.topic == (evidence or {}).get("topic") and joint is not None:
            for key in ("motor_state", "motor_cmd"):
                motors = s.msg.get(key)
                if isinstance(motors, list) and joint < len(motors) and isinstance(motors[joint], dict):
                    return t, _num(motors[joint].get("q"))
    return t, None


def joints(obs: Observation, check_id: str, evidence: dict[str, Any] | None, *, reported: bool = True) -> str:
    """Per joint: commanded target (harness or driver) and, for a hand, reported q; limits as a band."""
    lo, hi = limits(obs.plan.side)
    commanded = _joint_series(obs, "harness" if reported else "iut", "motor_cmd")
    states = _joint_series(obs, "iut", "motor_state") if reported else None
    fig, axes = _figure(HAND.motors)
    changes = sorted({round(_rel(obs, obs.window[0] + c.at_s), 6) for k, c in enumerate(obs.plan.commands)
                      if k == 0 or c.msg != obs.plan.commands[k - 1].msg})
    failing = _evidence_value(obs, evidence)
    fail_joint = _evidence_joint(evidence)
    for i, ax in enumerate(axes):
        band = ax.axhspan(lo[i], hi[i], color="#2a7", alpha=0.12, lw=0)
        band.set_gid(f"limits-joint-{i}")
        for t in changes:
            ax.axvline(t, color="#888", lw=0.8, ls="--").set_gid("phase")
        ts, qs = _thin(*commanded[i])
        if ts:
            (line,) = ax.step(ts, qs, where="post", color="#36c", lw=1.2, ls="--",
                              label="commanded q" if reported else "driver's q")
            line.set_gid(f"target-joint-{i}" if reported else f"cmd-joint-{i}")
        if states is not None:
            ts, qs = _thin(*states[i])
            (line,) = ax.plot(ts, qs, color="#d60", lw=1.2, label="reported q")
            line.set_gid(f"q-joint-{i}")
        ax.set_ylabel(f"{i}: {HAND.joints[i]}\n[rad]", fontsize=7)
        ax.tick_params(labelsize=7)
        if failing is not None and (fail_joint is None or fail_joint == i):
            _mark_failure(ax, failing[0], failing[1], check_id)
    axes[0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[0].set_title(f"{check_id}: joint positions, {obs.plan.side} hand (band: joint limits; dashed: plan phases)",
                      fontsize=9)
    axes[-1].set_xlabel("time since the observation started [s]", fontsize=8)
    return svg_text(fig)


def commands(obs: Observation, check_id: str, evidence: dict[str, Any] | None) -> str:
    return joints(obs, check_id, evidence, reported=False)


def _stream(obs: Observation, check_id: str) -> list[float]:
    """Times of the IUT's samples the rate check judges: a hand's states, a driver's commands."""
    want = "motor_state" if obs.plan.name.startswith("hand") else "motor_cmd"
    return [_rel(obs, s.t) for s in obs.samples if s.writer == "iut" and want in s.msg]


def rate(obs: Observation, check_id: str, evidence: dict[str, Any] | None) -> str:
    """Samples per second over time (instantaneous and per 100 ms) and the histogram of intervals."""
    fig, (ax_rate, ax_hist) = pyplot().subplots(2, 1, figsize=(8.5, 4.2))
    ts = sorted(_stream(obs, check_id))
    gaps = [b - a for a, b in zip(ts, ts[1:])]
    if gaps:
        (line,) = ax_rate.plot(ts[1:], [1.0 / g if g > 0 else math.nan for g in gaps], lw=0.8, color="#36c",
                               label="1 / interval")
        line.set_gid("rate-instant")
        width = 0.1
        bins = [0] * (int(max(ts) / width) + 1)
        for t in ts:
            bins[int(t / width)] += 1
        (line,) = ax_rate.step([k * width for k in range(len(bins))], [n / width for n in bins], where="post",
                               color="#d60", lw=1.4, label="per 100 ms")
        line.set_gid("rate-binned")
        hist = ax_hist.hist([g * 1e3 for g in gaps], bins=40, color="#36c")
        for patch in hist[2]:
            patch.set_gid("jitter-bar")
    ax_rate.set_ylabel("samples/s", fontsize=8)
    ax_rate.set_xlabel("time since the observation started [s]", fontsize=8)
    ax_rate.legend(fontsize=7)
    ax_hist.set_xlabel("interval between consecutive samples [ms]", fontsize=8)
    ax_hist.set_ylabel("count", fontsize=8)
    ax_rate.set_title(f"{check_id}: {len(ts)} samples from the IUT", fontsize=9)
    if (t := _evidence_time(obs, evidence)) is not None:
        _mark_failure(ax_rate, t, None, check_id)
    fig.tight_layout()
    return svg_text(fig)


def pressure(obs: Observation, check_id: str, evidence: dict[str, Any] | None) -> str:
    """Per state sample, the lowest and highest value any sensor sent, and the distinct values
    seen (a value that is neither a reading nor the marker stands out), with both thresholds."""
    fig, (ax,) = _figure(1, 3.0)
    ts: list[float] = []
    lows: list[float] = []
    highs: list[float] = []
    distinct: dict[float, float] = {}  # value -> first time seen
    for s in obs.samples:
        if s.writer != "iut":
            continue
        values = [_num(v) for sensor in s.msg.get("press_sensor_state") or [] if isinstance(sensor, dict)
                  for v in sensor.get("pressure") or []]
        finite = [v for v in values if math.isfinite(v)]
        if not finite:
            continue
        ts.append(_rel(obs, s.t))
        lows.append(min(finite))
        highs.append(max(finite))
        for v in finite:
            distinct.setdefault(v, ts[-1])
    if ts:
        _gid(ax.plot(*_thin(ts, lows), color="#36c", lw=1, label="lowest value"), "pressure-low")
        _gid(ax.plot(*_thin(ts, highs), color="#d60", lw=1, label="highest value"), "pressure-high")
        odd = [(t, v) for v, t in distinct.items() if v != HAND.pressure_no_value and v < HAND.pressure_valid_min]
        if odd:
            _gid(ax.plot([t for t, _ in odd], [v for _, v in odd], ls="none", marker="x", color="#c00",
                         label="out of spec"), "pressure-odd")
    no_value, valid_min = HAND.pressure_no_value, HAND.pressure_valid_min
    ax.axhline(no_value, color="#888", ls="--", lw=1, label=f"{no_value}: no value").set_gid("no-value")
    ax.axhline(valid_min, color="#2a7", ls=":", lw=1, label=f">= {valid_min}: valid").set_gid("valid-from")
    ax.set_yscale("symlog", linthresh=1000)
    ax.legend(fontsize=7)
    ax.set_title(f"{check_id}: pressure sensor values", fontsize=9)
    ax.set_xlabel("time since the observation started [s]", fontsize=8)
    if (t := _evidence_time(obs, evidence)) is not None:
        _mark_failure(ax, t, None, check_id)
    return svg_text(fig)


def timeout(obs: Observation, check_id: str, evidence: dict[str, Any] | None) -> str:
    """Commands sent (armed ones marked), the 1 s deadline after the last armed one, and per
    state the number of motors reporting the timeout bit."""
    fig, (ax,) = _figure(1, 3.0)
    armed = [_rel(obs, s.t) for s in obs.sent()
             if any(isinstance(m, dict) and RisMode.from_byte(int(m.get("mode", 0)) & 0xFF).timeout
                    for m in s.msg.get("motor_cmd") or [])]
    sent = [_rel(obs, s.t) for s in obs.sent()]
    states = [(_rel(obs, s.t), sum(1 for m in s.msg.get("motor_state") or []
                                   if isinstance(m, dict) and RisMode.from_byte(int(m.get("mode", 0)) & 0xFF).timeout))
              for s in obs.samples if s.writer == "iut" and "motor_state" in s.msg]
    if sent:
        _gid(ax.plot(sent, [-0.5] * len(sent), ls="none", marker="|", color="#36c", label="commands sent"), "sent")
    if states:
        _gid(ax.step([t for t, _ in states], [n for _, n in states], where="post", color="#d60",
                label="motors reporting the timeout bit"), "timeout-bits")
        first = next((t for t, n in states if n), None)
        if first is not None:
            ax.axvline(first, color="#d60", lw=1).set_gid("first-timeout")
    if armed:
        last = max(armed)
        ax.axvline(last, color="#36c", lw=1, label="last armed command").set_gid("last-armed")
        ax.axvline(last + PARAMS["timing"]["timeout_s"], color="#c00", lw=1, ls="--", label="deadline").set_gid("deadline")
    ax.set_ylim(-1, HAND.motors + 1)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"{check_id}: timeout protection", fontsize=9)
    ax.set_xlabel("time since the observation started [s]", fontsize=8)
    if (t := _evidence_time(obs, evidence)) is not None:
        _mark_failure(ax, t, None, check_id)
    return svg_text(fig)


def bridge(obs: Observation, check_id: str, evidence: dict[str, Any] | None) -> str:
    """Commands sent (valid ones blue, invalid red) and the frames that followed, per motor id."""
    fig, (ax,) = _figure(1, 3.2)
    for c in obs.plan.commands:
        ax.axvline(c.at_s, color="#36c" if c.valid else "#c00", lw=1, alpha=0.6).set_gid(
            "cmd-valid" if c.valid else "cmd-invalid")
        ax.text(c.at_s, HAND.motors + 0.3, c.label, fontsize=6, rotation=30)
    ft, fm, bad = [], [], []
    for f in obs.frames:
        t = _rel(obs, f.t)
        if f.reason is None and len(f.data) >= 6:
            ft.append(t)
            fm.append(RisMode.from_byte(int(f.data[4:6], 16)).motor_id)
        else:
            bad.append(t)
    if ft:
        _gid(ax.plot(ft, fm, ls="none", marker="s", ms=3, color="#222", label="frames (motor id)"), "frames")
    if bad:
        _gid(ax.plot(bad, [-1] * len(bad), ls="none", marker="x", ms=6, color="#c00",
                label="discarded runs"), "discarded")
    ax.set_ylim(-2, HAND.motors + 1.5)
    ax.set_ylabel("motor id", fontsize=8)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(f"{check_id}: commands over DDS and frames on the serial line", fontsize=9)
    ax.set_xlabel("time since the observation started [s]", fontsize=8)
    if (t := _evidence_time(obs, evidence)) is not None:
        _mark_failure(ax, t, None, check_id)
    return svg_text(fig)


PLOTS: dict[str, Callable[[Observation, str, dict[str, Any] | None], str]] = {
    "joints": joints, "commands": commands, "rate": rate, "pressure": pressure, "timeout": timeout, "bridge": bridge,
}


def plot(kind: str, obs: Observation, check_id: str, evidence: dict[str, Any] | None = None) -> str:
    """The SVG for one check (``kind`` from the catalogue); ValueError for an unknown kind."""
    if kind not in PLOTS:
        raise ValueError(f"unknown plot kind {kind!r}; known: {', '.join(PLOTS)}")
    return PLOTS[kind](obs, check_id, evidence)
