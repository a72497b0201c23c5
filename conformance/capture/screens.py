"""Screens for ``capture validate`` at scale: which HandCmd_ samples a controller check's
per-sample rule could fail, for a whole writer's samples at once (numpy). Pure.

A screen never judges: it flags, and the check itself (``conformance.checks.roles.controller``,
through ``Observation.screen``/``Observation.judged``) judges the flagged samples as it judges
every sample live, so the verdict, the message and the first failing sample stay the check's. A
screen must flag every sample the rule fails (it may flag more): tests/test_capture_pcap.py proves
that against the checks themselves on drawn messages, on boundary values and on the recorded
captures, and that the screened report equals the unscreened one. A payload of another layout
than the common one (``fastdecode.hand_cmd_columns``) is flagged for every rule.

The rules, each as the check states it (``[params.envelope]`` of checks.toml, with the checks'
defaults), one bit per key ``Observation.judged`` is asked for:

- ``CMD-001``: never for the common layout (it has ``HAND.motors`` motor commands);
- ``CMD-002``: a mode byte whose id is not its index or whose status is undefined
  (``RisMode``, by a table of the 256 bytes); ``CMD-002:status6``: a status-6 mode byte;
- ``CMD-003``: a q, dq, tau, kp or kd that is not finite;
- ``CMD-004``: a finite q outside the joint limits of the topic's hand, widened by ``q_tolerance``;
- ``CMD-005``: a finite kp outside [0, kp_max], kd outside [0, kd_max], |tau| above tau_max;
- ``CMD-006``: a reserve word that is not zero;
- ``CMD-007``: a q vector that does not fit the topic's hand's limits (NaN included) but fits the
  other hand's;
- ``STATE-002:refused``: a command a hand must refuse (``conformance.hand.command.command_refusal``,
  which STATE-002 asks of every flagged command: a refused one sets no target): a mode byte
  flagged for CMD-002 or its status 6, a value not finite, a negative kp or kd.

For HandState_ (:func:`state_flags`; the hand checks, ``conformance.checks.roles.hand``):

- ``STATE-001``: a pressure sensor count the check does not accept (the common layout has
  ``HAND.motors`` motor states);
- ``STATE-003:<side>``: a q outside ``side``'s joint limits widened by ``q_tolerance`` (NaN
  included), for both sides (a run's states may come on the other hand's topic);
- ``STATE-004``: a pressure reading that is neither a finite value >= ``HAND.pressure_valid_min``
  nor the no-value marker ``HAND.pressure_no_value``: every reading of a state left unflagged
  classifies as valid or no-value, which STATE-004 counts (from ``readings`` and ``no_value``)
  without classifying them again;
- ``STATE-005``: every motor state's mode byte has the timeout bit (a state that reports a timeout).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import Any

from conformance.codec.mode import RisMode, StatusClass
from conformance.hand.model import HAND, SIDES, limits

BITS = {"CMD-001": 1, "CMD-002": 2, "CMD-002:status6": 4, "CMD-003": 8, "CMD-004": 16, "CMD-005": 32,
        "CMD-006": 64, "CMD-007": 128, "STATE-001": 256, "STATE-003:left": 512, "STATE-003:right": 1024,
        "STATE-004": 2048, "STATE-005": 4096, "STATE-002:refused": 8192}
ALL = sum(BITS.values())


@lru_cache(maxsize=1)
def _mode_tables() -> tuple[Any, Any]:
    """(bad[i, byte]: id not i or status undefined; six[byte]: status known but unnamed)."""
    import numpy as np

    from conformance.checks.status6 import STATUS_KNOWN_UNNAMED

    modes = [RisMode.from_byte(b) for b in range(256)]
    bad = np.array([[m.motor_id != i or m.status_class is StatusClass.UNDEFINED for m in modes]
                    for i in range(HAND.motors)])
    six = np.array([m.status in STATUS_KNOWN_UNNAMED for m in modes])
    return bad, six


@lru_cache(maxsize=1)
def _timeout_table() -> Any:
    """timeout[byte]: the mode byte's timeout bit."""
    import numpy as np

    return np.array([bool(RisMode.from_byte(b).timeout) for b in range(256)])


CHUNK = 65536  # payloads read into columns at a time: the columns' memory does not grow with the capture


def cmd_flags(payloads: list[bytes | None], side: str | None, params: dict[str, Any]) -> list[int]:
    """One int per payload: the OR of the ``BITS`` of the rules it could fail (``side``: the hand
    whose command topic carries them; None: not a hand's command topic, every rule flagged)."""
    return cmd_columns(payloads, side, params)[0].tolist()


def cmd_columns(payloads: list[bytes | None], side: str | None, params: dict[str, Any]) -> tuple[Any, Any, Any]:
    """:func:`cmd_flags` as numpy (int64), with what the checks read in bulk from the same bytes:
    ``common`` (bool: the payload has the common layout, ``fastdecode.hand_cmd_columns``) and ``q``
    (float32, (payloads, ``HAND.motors``): the q of each common payload, 0 for the others)."""
    import numpy as np

    parts = [_cmd_flags(payloads[i:i + CHUNK], side, params) for i in range(0, len(payloads), CHUNK)]
    if not parts:
        return (np.zeros(0, np.int64), np.zeros(0, bool), np.zeros((0, HAND.motors), np.float32))
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))  # type: ignore[return-value]


def _cmd_flags(payloads: list[bytes | None], side: str | None, params: dict[str, Any]) -> tuple[Any, Any, Any]:
    import numpy as np

    from conformance.idl.fastdecode import hand_cmd_columns

    ok, rows = hand_cmd_columns(payloads, HAND.motors)
    flags = np.full(len(payloads), ALL, dtype=np.int64)
    qcol = np.zeros((len(payloads), HAND.motors), dtype=np.float32)
    if len(rows):
        qcol[ok] = rows["motor"]["q"]
    if side is None or not len(rows):
        return flags, ok, qcol
    env = params.get("envelope", {})
    tol = float(env.get("q_tolerance", 0.01))
    kp_max, kd_max, tau_max = float(env.get("kp_max", 5)), float(env.get("kd_max", 1)), float(env.get("tau_max", 2))
    m = rows["motor"]
    bad_mode, six = _mode_tables()
    mode = m["mode"]
    idx = np.arange(HAND.motors)
    lo, hi = (np.array(x, dtype=np.float64) for x in limits(side))
    lo_t, hi_t = lo - tol, hi + tol
    with np.errstate(invalid="ignore"):  # a signalling NaN turns quiet on the way to float64: still NaN
        q, dq, tau, kp, kd = (m[f].astype(np.float64) for f in ("q", "dq", "tau", "kp", "kd"))
        fq = np.isfinite(q)
        fits = (lo_t <= q) & (q <= hi_t)  # NaN compares False: does not fit
        f = np.zeros(len(rows), dtype=np.int64)
        f |= np.where(bad_mode[idx, mode].any(axis=1), BITS["CMD-002"], 0)
        f |= np.where(six[mode].any(axis=1), BITS["CMD-002:status6"], 0)
        finite = fq & np.isfinite(dq) & np.isfinite(tau) & np.isfinite(kp) & np.isfinite(kd)
        f |= np.where(~finite.all(axis=1), BITS["CMD-003"], 0)
        f |= np.where((fq & ~fits).any(axis=1), BITS["CMD-004"], 0)
        gains = ((np.isfinite(kp) & ~((0 <= kp) & (kp <= kp_max))) | (np.isfinite(kd) & ~((0 <= kd) & (kd <= kd_max)))
                 | (np.isfinite(tau) & ~(np.abs(tau) <= tau_max)))
        f |= np.where(gains.any(axis=1), BITS["CMD-005"], 0)
        negative = (kp < 0) | (kd < 0)  # one-home: a screen; STATE-002 judges what it flags with command_refusal
        refused = (bad_mode[idx, mode] | six[mode] | ~finite | negative).any(axis=1)
        f |= np.where(refused, BITS["STATE-002:refused"], 0)
        f |= np.where((m["reserve"] != 0).any(axis=1) | (rows["reserve"] != 0).any(axis=1), BITS["CMD-006"], 0)
        lo_o, hi_o = (np.array(x, dtype=np.float64) for x in limits(next(x for x in SIDES if x != side)))
        fits_other = ((lo_o - tol <= q) & (q <= hi_o + tol)).all(axis=1)  # NaN compares False: no fit
        f |= np.where(~fits.all(axis=1) & fits_other, BITS["CMD-007"], 0)
    flags[ok] = f
    return flags, ok, qcol


def screen(key: str, samples: list[Any]) -> Sequence[int]:
    """``Observation.screen`` over samples that carry ``flags`` (``pcap_validate.LazySample``):
    the indices whose flags have ``key``'s bit; every index for a key without a screen, and for a
    sample without flags."""
    bit = BITS.get(key)
    if bit is None:
        return range(len(samples))
    from conformance.checks.observation import BulkSamples

    if isinstance(samples, BulkSamples):  # a pcap_validate.View: its flags are a column
        return samples.flagged(bit)
    return [k for k, s in enumerate(samples) if getattr(s, "flags", ALL) & bit]


def state_flags(payloads: list[bytes | None], params: dict[str, Any]) -> list[int]:
    """One int per HandState_ payload: the OR of the ``BITS`` of the rules it could fail."""
    return state_columns(payloads, params)[0].tolist()


def state_columns(payloads: list[bytes | None], params: dict[str, Any]) -> tuple[Any, Any, Any, Any, Any]:
    """:func:`state_flags` as numpy (int64), with ``common`` (bool, ``fastdecode.hand_state_columns``),
    ``q`` (float32, (payloads, ``HAND.motors``), 0 for a payload not common), ``readings`` (int64:
    the pressure readings a common payload carries, 12 per sensor; -1 for the others) and
    ``no_value`` (int64: how many of them are the no-value marker; -1 for the others)."""
    import numpy as np

    parts = [_state_flags(payloads[i:i + CHUNK], params) for i in range(0, len(payloads), CHUNK)]
    if not parts:
        return (np.zeros(0, np.int64), np.zeros(0, bool), np.zeros((0, HAND.motors), np.float32),
                np.zeros(0, np.int64), np.zeros(0, np.int64))
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(5))  # type: ignore[return-value]


def _state_flags(payloads: list[bytes | None], params: dict[str, Any]) -> tuple[Any, Any, Any, Any, Any]:
    import numpy as np

    from conformance.checks.roles.hand import SENSOR_COUNTS
    from conformance.hand.model import SIDES
    from conformance.idl.fastdecode import hand_state_columns, hand_state_pressures, payload_block

    block = payload_block(payloads)
    ok, rows, sensors = hand_state_columns(payloads, HAND.motors, block)
    flags = np.full(len(payloads), ALL, dtype=np.int64)
    qcol = np.zeros((len(payloads), HAND.motors), dtype=np.float32)
    readings = np.full(len(payloads), -1, dtype=np.int64)
    no_value = np.full(len(payloads), -1, dtype=np.int64)
    if not len(rows):
        return flags, ok, qcol, readings, no_value
    qcol[ok] = rows["motor"]["q"]
    readings[ok] = sensors.astype(np.int64) * 12  # PressSensorState_.pressure: float32[12]
    timeout = _timeout_table()
    tol = float(params.get("envelope", {}).get("q_tolerance", 0.01))
    f = np.where(np.isin(sensors, SENSOR_COUNTS), 0, BITS["STATE-001"]).astype(np.int64)
    f |= np.where(timeout[rows["motor"]["mode"]].all(axis=1), BITS["STATE-005"], 0)
    with np.errstate(invalid="ignore"):  # signalling NaNs turn quiet in float64: still NaN
        q = rows["motor"]["q"].astype(np.float64)
        for side in SIDES:
            lo, hi = (np.array(x, dtype=np.float64) for x in limits(side))
            inside = (lo - tol <= q) & (q <= hi + tol)  # NaN compares False: outside
            f |= np.where(inside.all(axis=1), 0, BITS[f"STATE-003:{side}"])
        good = [p for p, k in zip(payloads, ok) if k] if block is None else []
        in_block = np.flatnonzero(ok)
        none = np.zeros(len(rows), dtype=np.int64)
        for count in np.unique(sensors).tolist():
            at = np.flatnonzero(sensors == count)
            press = (hand_state_pressures([good[i] for i in at], HAND.motors, count) if block is None else
                     hand_state_pressures([], HAND.motors, count, block, in_block[at])).astype(np.float64)
            marker = (press == HAND.pressure_no_value).reshape(len(at), -1)
            valid = (np.isfinite(press) & (press >= HAND.pressure_valid_min)).reshape(len(at), -1)
            f[at] |= np.where((valid | marker).all(axis=1), 0, BITS["STATE-004"])
            none[at] = marker.sum(axis=1)
    flags[ok] = f
    no_value[ok] = none
    return flags, ok, qcol, readings, no_value
