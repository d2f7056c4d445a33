"""Summary of a flight against the paper's objective (5).

Objective (5), as the project reads it (docs/paper-notes.md): after a transient,

* ``dist(P, S) <= dist_max`` (m), the distance to the closest point of the path;
* ``|sigma' - V*| <= speed_error_max * V*``, the along-path speed error (a fraction of V*);
  where the controller lowered the target (column ``v_target`` < V*: its speed governor, or the
  rejoin factor while the vehicle is off the path) the speed is judged against that target instead
  (beyond the paper: a path the vehicle cannot fly at V* is flown slower, and the summary's
  ``governor`` and ``rejoin`` say where and by how much);
* ``|yaw - phi*(s)| <= yaw_error_max_deg`` (degrees), phi* the tangent heading alpha(s) or the
  designer's yaw reference. Pitch and roll are not held at 0 (a turn needs tilt), so only the
  yaw part of ``Theta - Theta*`` is checked.

:func:`summarize` takes a :class:`quadpath.simulate.SimulationResult` (columns t, dist,
sigma_dot, dyaw, F1..F4; optional status, v_target and v_governor) and returns a plain JSON-ready
dict, including the controller's degraded modes (:func:`degraded_modes`), the governor's activity
(:func:`governor_activity`) and the rejoin factor's (:func:`rejoin_activity`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from quadpath.derive.contract import (
    STATUS_BAD_MEASUREMENT,
    STATUS_PROJECTION_FAILED,
    STATUS_REACQUIRED,
    STATUS_REJECTED,
    STATUS_STATE_RESET,
    STATUS_TIMESTAMP_FAULT,
)
from quadpath.paths.base import as_number


@dataclass(frozen=True)
class Objective:
    """Thresholds of objective (5), checked for t >= ``transient`` (s): dist(P, S) <=
    ``dist_max`` (m), |sigma' - V*| <= ``speed_error_max`` x V* (a fraction), |yaw error| <=
    ``yaw_error_max_deg`` (degrees); ``transient`` None means :func:`default_transient`."""

    dist_max: float = 0.02
    speed_error_max: float = 0.02
    yaw_error_max_deg: float = 1.0
    transient: float | None = None

    def transient_for(self, duration: float) -> float:
        """``transient``, or :func:`default_transient` of ``duration`` when it is None."""
        return default_transient(duration) if self.transient is None else self.transient


DEFAULT_OBJECTIVE = Objective()


def default_transient(duration: float) -> float:
    """The default start of the checked window: ``min(10 s, duration / 2)``."""
    return min(10.0, 0.5 * float(duration))


def summarize(
    result: Any,
    *,
    transient: float | None = None,
    dist_max: float = DEFAULT_OBJECTIVE.dist_max,
    speed_error_max: float = DEFAULT_OBJECTIVE.speed_error_max,
    yaw_error_max_deg: float = DEFAULT_OBJECTIVE.yaw_error_max_deg,
) -> dict[str, Any]:
    """Objective (5) summary of ``result``.

    Args:
        result: a SimulationResult (needs columns t, dist, sigma_dot, dyaw, F1..F4 and
            ``meta["speed"]``, ``meta["Fmax"]``).
        transient: start (s) of the window checked by objective (5); default
            :func:`default_transient` (``min(10, duration / 2)``).
        dist_max, speed_error_max, yaw_error_max_deg: thresholds (m, fraction of V*, degrees).

    Returns keys: max_dist, max_dist_after_transient, rms_dist, rms_dist_after_transient,
    max_speed_error_after_transient (m/s, against V* or the governed target),
    max_yaw_error_after_transient (rad),
    settling_time (first time from which all three conditions hold to the end, or None),
    transient_s, objective_5_met, thresholds, rotor_saturation_time (s with any rotor at 0 or
    Fmax; 0 without rotor limits), rotor_saturation_fraction, duration, samples, degraded
    (samples per degraded controller status), governor (:func:`governor_activity`), rejoin
    (:func:`rejoin_activity`).
    """
    dist_max = as_number(dist_max, "dist_max", positive=True)
    speed_error_max = as_number(speed_error_max, "speed_error_max", positive=True)
    yaw_error_max_deg = as_number(yaw_error_max_deg, "yaw_error_max_deg", positive=True)
    t = np.asarray(result["t"], dtype=float)
    if t.size < 2:
        raise ValueError("result: expected at least 2 samples")
    duration = float(t[-1] - t[0])
    if transient is None:
        transient = default_transient(duration)
    transient = float(transient)
    if not math.isfinite(transient) or transient < 0 or transient >= t[-1]:
        raise ValueError(f"transient: expected a time in [0, {t[-1]:g}) s, got {transient!r}")
    speed = float(result.meta["speed"])
    dist = np.asarray(result["dist"], dtype=float)
    target = _target_speed(result, speed)
    speed_err = np.abs(np.asarray(result["sigma_dot"], dtype=float) - target)
    yaw_err = np.abs(np.asarray(result["dyaw"], dtype=float))
    yaw_max = math.radians(yaw_error_max_deg)
    ok = (dist <= dist_max) & (speed_err <= speed_error_max * target) & (yaw_err <= yaw_max)
    after = t >= transient
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        settling: float | None = float(t[0])
    elif bad[-1] + 1 < t.size:
        settling = float(t[bad[-1] + 1])
    else:
        settling = None

    F = np.stack([np.asarray(result[f"F{i}"], dtype=float) for i in range(1, 5)], axis=1)
    fmax = result.meta.get("Fmax")  # None: no rotor limits in force
    if fmax is None:
        at_limit = np.zeros(t.size, dtype=bool)
    else:
        at_limit = np.any(F <= 0.0, axis=1) | np.any(F >= float(fmax) * (1.0 - 1e-12), axis=1)
    dt_rec = np.diff(t, append=t[-1])  # each sample holds until the next one
    sat_time = float(np.sum(dt_rec[at_limit]))

    def _max(a: np.ndarray) -> float:
        return float(np.max(a)) if a.size else float("nan")

    return {
        "max_dist": _max(dist),
        "max_dist_after_transient": _max(dist[after]),
        "rms_dist": float(np.sqrt(np.mean(dist**2))),
        "rms_dist_after_transient": float(np.sqrt(np.mean(dist[after] ** 2))),
        "max_speed_error_after_transient": _max(speed_err[after]),
        "max_yaw_error_after_transient": _max(yaw_err[after]),
        "settling_time": settling,
        "transient_s": transient,
        "objective_5_met": bool(np.all(ok[after])),
        "thresholds": {
            "dist_max": dist_max,
            "speed_error_max": speed_error_max,
            "speed_error_max_abs": speed_error_max * speed,
            "yaw_error_max_deg": yaw_error_max_deg,
        },
        "rotor_saturation_time": sat_time,
        "rotor_saturation_fraction": sat_time / duration if duration > 0 else 0.0,
        "duration": duration,
        "samples": int(t.size),
        "degraded": degraded_modes(result),
        "governor": governor_activity(result),
        "rejoin": rejoin_activity(result),
    }


def _target_speed(result: Any, speed: float) -> np.ndarray | float:
    """V*, or the governed target where the column ``v_target`` is below V*."""
    if "v_target" not in result.columns:
        return speed
    return np.minimum(np.asarray(result["v_target"], dtype=float), speed)


DEGRADED = {"bad_measurements": STATUS_BAD_MEASUREMENT, "projection_failures": STATUS_PROJECTION_FAILED,
            "rejected": STATUS_REJECTED, "reacquired": STATUS_REACQUIRED, "state_resets": STATUS_STATE_RESET,
            "timestamp_faults": STATUS_TIMESTAMP_FAULT}
"""Summary key -> controller status counted in ``degraded``."""


def degraded_modes(result: Any) -> dict[str, int]:
    """Samples per degraded status of the controller (``DEGRADED``; 0 when the column is absent)."""
    status = np.asarray(result["status"], dtype=float) if "status" in result.columns else np.zeros(0)
    return {key: int(np.count_nonzero(status == code)) for key, code in DEGRADED.items()}


def _intervals(t: np.ndarray, active: np.ndarray, value: np.ndarray, max_intervals: int) -> list:
    """Up to ``max_intervals`` runs of ``active`` as ``[t_start, t_end, lowest value]``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], active.astype(int), [0]])))
    return [[float(t[a]), float(t[b - 1]), float(np.min(value[a:b]))]
            for a, b in zip(edges[0::2], edges[1::2])][:max_intervals]


def governor_activity(result: Any, max_intervals: int = 20) -> dict[str, Any]:
    """Where and by how much the speed governor lowered V* (column ``v_governor``; ``v_target`` when
    it is absent): the fraction of samples governed, the lowest target, the largest lowering in
    percent of V*, and up to ``max_intervals`` intervals ``[t_start, t_end, lowest target]``."""
    speed = float(result.meta["speed"])
    t = np.asarray(result["t"], dtype=float)
    column = "v_governor" if "v_governor" in result.columns else "v_target"
    if column not in result.columns:
        return {"active_fraction": 0.0, "min_target_speed": speed, "max_lowering_pct": 0.0, "intervals": []}
    v = np.asarray(result[column], dtype=float)
    active = v < speed
    intervals = _intervals(t, active, v, max_intervals)
    vmin = float(np.min(v)) if v.size else speed
    return {"active_fraction": float(np.mean(active)) if v.size else 0.0, "min_target_speed": vmin,
            "max_lowering_pct": 100.0 * (speed - vmin) / speed if speed > 0 else 0.0, "intervals": intervals}


def rejoin_activity(result: Any, max_intervals: int = 20) -> dict[str, Any]:
    """Where the rejoin factor (R13) slowed the reference below the governor's target because the
    vehicle was off the path (``v_target < v_governor``): the fraction of samples, the lowest factor
    ``v_target / v_governor`` and up to ``max_intervals`` intervals ``[t_start, t_end, lowest factor]``
    (none without both columns)."""
    if "v_target" not in result.columns or "v_governor" not in result.columns:
        return {"active_fraction": 0.0, "min_factor": 1.0, "intervals": []}
    t = np.asarray(result["t"], dtype=float)
    vt = np.asarray(result["v_target"], dtype=float)
    vg = np.asarray(result["v_governor"], dtype=float)
    active = vt < vg
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.where(vg > 0.0, vt / vg, 1.0)
    return {"active_fraction": float(np.mean(active)) if t.size else 0.0,
            "min_factor": float(np.min(factor[active])) if np.any(active) else 1.0,
            "intervals": _intervals(t, active, factor, max_intervals)}
