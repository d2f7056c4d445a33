"""The deviation frame along a path (eq. 7, or Remark 2's frame with a yaw reference) and the
angle wrap to (-pi, pi].

Eq. 7: tangent heading ``alpha = atan2(t_y, t_x)``, elevation ``beta = atan2(t_z, |t_xy|)``,
``n1 = (-sin alpha, cos alpha, 0)``, ``n2 = (-cos alpha sin beta, -sin alpha sin beta, cos beta)``;
the heading reference is ``alpha``. Remark 2 (yaw reference ``phi_ref``): the lateral axis
``h = (-sin phi_ref, cos phi_ref, 0)`` made orthogonal to the tangent, ``n1 = (h - (h.t) t) /
|h - (h.t) t|``, ``n2 = t x n1``; the heading reference is ``phi_ref``. The generated
``deviations`` (derive/) carry the same frame symbolically; this is its numpy twin for the
truth columns, the initial state and the scenario checks.
"""

from __future__ import annotations

import math

import numpy as np
from quadpath.paths.base import dot3

TWO_PI = 2.0 * math.pi


def wrap_angle(a):
    """Wrap to (-pi, pi]: ``a - 2 pi ceil((a - pi) / (2 pi))`` (the C controller's formula);
    a number gives a float (the controller step), anything else is taken as an array."""
    if isinstance(a, (float, int)):
        return a - TWO_PI * math.ceil((a - math.pi) / TWO_PI)
    a = np.asarray(a, dtype=float)
    return a - TWO_PI * np.ceil((a - math.pi) / TWO_PI)


def yaw_references(path, s: np.ndarray) -> np.ndarray | None:
    """``phi_ref(s)`` (N,) of a path with a yaw reference, else None."""
    if not getattr(path, "has_yaw_reference", False):
        return None
    return np.array([path.yaw_jet(float(si))[0] for si in np.asarray(s, dtype=float).ravel()])


def deviation_frames(jets: np.ndarray, yaw_ref: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Unit tangent t, n1, n2 (N, 3) and the heading reference (N,) for jets (N, >=2, 3): the
    frame of eq. 7 or, with ``yaw_ref`` (N,), Remark 2's frame (module docstring)."""
    d1 = jets[:, 1, :]
    t = d1 / np.sqrt(dot3(d1, d1))[:, None]
    if yaw_ref is None:
        alpha = np.arctan2(t[:, 1], t[:, 0])
        beta = np.arctan2(t[:, 2], np.hypot(t[:, 0], t[:, 1]))
        ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
        n1 = np.stack([-sa, ca, np.zeros_like(ca)], axis=1)
        n2 = np.stack([-ca * sb, -sa * sb, cb], axis=1)
        return t, n1, n2, alpha
    h = np.stack([-np.sin(yaw_ref), np.cos(yaw_ref), np.zeros_like(yaw_ref)], axis=1)
    n1 = h - dot3(h, t)[:, None] * t
    n1 /= np.sqrt(dot3(n1, n1))[:, None]
    n2 = np.cross(t, n1)
    return t, n1, n2, yaw_ref


def frame_at(path, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(eta(s), n1, n2, heading reference) of the deviation frame at ``s``."""
    jets = path.jet(np.array([float(s)]))
    _, n1, n2, heading = deviation_frames(jets, yaw_references(path, [float(s)]))
    return jets[0, 0], n1[0], n2[0], float(heading[0])


def max_yaw_offset(path, samples: int = 4001) -> tuple[float, float]:
    """``(s, offset_deg)`` where Remark 2's lateral axis h leans most toward the tangent t,
    offset = 90 deg - angle(h, t) (= |phi_ref - alpha| on a level path), over ``samples``
    parameters of ``path.s_range``; the frame and b degenerate as it nears 90 deg. The path
    must have a yaw reference."""
    phi_grid = np.linspace(*path.s_range, samples)
    phi = yaw_references(path, phi_grid)
    if phi is None:
        raise ValueError("path: expected a path with a yaw reference (has_yaw_reference)")
    d1 = path.jet(phi_grid)[:, 1, :]
    t = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
    cos_angle = np.abs(-np.sin(phi) * t[:, 0] + np.cos(phi) * t[:, 1])
    i = int(np.argmax(cos_angle))
    return float(phi_grid[i]), 90.0 - math.degrees(math.acos(min(1.0, float(cos_angle[i]))))
