"""Truth columns of a flight: path errors computed afterwards from the *true* states,
independently of the controller's generated code.

For the samples' positions P, velocities V and (optionally) yaw: ``s`` (closest-point
parameter by :func:`quadpath.paths.projection.project_points`, continued along the flight,
unwrapped on closed paths), ``sigma`` (arc length from the first sample's closest point, so
``sigma(0) = 0``, by 4-point Gauss-Legendre between samples), ``sigma_ref = V* (t - t0)``,
``sigma_error``, ``e1``, ``e2`` (eq. 7 rows 2, 3, or Remark 2's frame), ``dyaw`` (yaw minus the
heading reference, wrapped to (-pi, pi]), ``dist = |P - eta(s)|``, ``sigma_dot = |eta'| (eta'.V)
/ (|eta'|^2 - (P - eta).eta'')``, ``speed_error = sigma_dot - V*``, ``tube_ok`` (1 where the
closest point is regular, g' < 0).
"""

from __future__ import annotations

import numpy as np
from quadpath.paths.base import dot3
from quadpath.paths.frames import deviation_frames, wrap_angle, yaw_references
from quadpath.paths.projection import arc_lengths, project_points

TRUTH_COLUMNS = ("s", "sigma", "sigma_ref", "sigma_error", "e1", "e2", "dyaw", "dist",
                 "sigma_dot", "speed_error", "tube_ok")
"""The columns :func:`truth_columns` returns (``dyaw`` only with a yaw)."""


def _unwrap(path, s: np.ndarray) -> np.ndarray:
    """Continue s across the seam of a closed path (jumps of more than half a period)."""
    if not path.closed or s.size < 2:
        return s
    ds = np.diff(s)
    half = 0.5 * path.period
    if not np.any(np.abs(ds) > half):
        return s
    return np.concatenate(([s[0]], s[0] + np.cumsum((ds + half) % path.period - half)))


def truth_columns(path, t: np.ndarray, P: np.ndarray, V: np.ndarray, speed: float,
                  yaw: np.ndarray | None = None, s_guess: np.ndarray | None = None,
                  samples: int = 512) -> dict[str, np.ndarray]:
    """The truth columns (module docstring) for times t (N,), positions P and velocities V
    (N, 3), V* ``speed`` and the yaw (N,) if given. The closest point starts at ``s_guess``
    (N,) where it is finite (e.g. the controller's s), else at the nearest of ``samples``
    parameters."""
    P = np.asarray(P, dtype=float)
    V = np.asarray(V, dtype=float)
    t = np.asarray(t, dtype=float)
    s, tube_ok = project_points(path, P, s_guess, samples)
    s = _unwrap(path, s)
    jets = path.jet(s, slice(0, 3))  # eta, eta', eta''
    _, n1, n2, heading = deviation_frames(jets, yaw_references(path, s))
    r = P - jets[:, 0, :]
    d1, d2 = jets[:, 1, :], jets[:, 2, :]
    speed_sq = dot3(d1, d1)
    s_dot = dot3(d1, V) / (speed_sq - dot3(r, d2))
    cols = {"s": s, "sigma": arc_lengths(path, s), "sigma_ref": speed * (t - t[0])}
    cols["sigma_error"] = cols["sigma"] - cols["sigma_ref"]
    cols["e1"] = dot3(n1, r)
    cols["e2"] = dot3(n2, r)
    if yaw is not None:
        cols["dyaw"] = wrap_angle(np.asarray(yaw, dtype=float) - heading)
    cols["dist"] = np.sqrt(dot3(r, r))
    cols["sigma_dot"] = np.sqrt(speed_sq) * s_dot
    cols["speed_error"] = cols["sigma_dot"] - speed
    cols["tube_ok"] = tube_ok.astype(float)
    return cols
