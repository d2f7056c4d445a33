"""An arc-length timed RotorPy trajectory along a quadpath Path: the reference of RotorPy's
``SE3Control`` baseline."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def _time_derivatives(jet: np.ndarray, speed: float) -> tuple[np.ndarray, ...]:
    """Position and its first four time derivatives along ``eta(s(t))`` with ``sigma' = speed``.

    ``sigma(s)`` is the arc length, ``sigma_s = |eta'| = g0``; differentiating ``g0(s) s' = speed``
    (constant) gives s'' .. s'''' (Faa di Bruno), then the chain rule gives the position jet.
    """
    J1, J2, J3, J4 = jet[1], jet[2], jet[3], jet[4]
    h = J1 @ J1
    h1 = 2.0 * (J1 @ J2)
    h2 = 2.0 * (J2 @ J2 + J1 @ J3)
    h3 = 2.0 * (3.0 * (J2 @ J3) + J1 @ J4)
    g0 = math.sqrt(h)
    g1 = h1 / (2.0 * g0)
    g2 = (h2 - 2.0 * g1 * g1) / (2.0 * g0)
    g3 = (h3 - 6.0 * g1 * g2) / (2.0 * g0)
    s1 = speed / g0
    s2 = -g1 * s1 * s1 / g0
    s3 = -(g2 * s1**3 + 3.0 * g1 * s1 * s2) / g0
    s4 = -(g3 * s1**4 + 6.0 * g2 * s1 * s1 * s2 + g1 * (3.0 * s2 * s2 + 4.0 * s1 * s3)) / g0
    x1 = J1 * s1
    x2 = J2 * s1**2 + J1 * s2
    x3 = J3 * s1**3 + 3.0 * J2 * s1 * s2 + J1 * s3
    x4 = J4 * s1**4 + 6.0 * J3 * s1**2 * s2 + J2 * (3.0 * s2**2 + 4.0 * s1 * s3) + J1 * s4
    return jet[0].copy(), x1, x2, x3, x4


class ArcLengthTrajectory:
    """RotorPy trajectory: a quadpath path flown at constant speed, yaw along the tangent.

    ``update(t)`` returns RotorPy's flat outputs (x, x_dot, x_ddot, x_dddot, x_ddddot, yaw,
    yaw_dot, yaw_ddot) of the point ``eta(s(t))`` with arc length ``sigma(t) = speed t`` from
    ``s0`` (the same timing as quadpath's along-path reference ``sigma* = sigma(0) + V* t``).
    Yaw is the tangent heading ``alpha = atan2(eta'_y, eta'_x)``, as quadpath's dphi = phi - alpha.
    A closed path repeats; an open path holds its end point (hover) once it is reached.
    """

    def __init__(self, path: Any, speed: float, s0: float | None = None) -> None:
        if not (math.isfinite(speed) and speed > 0.0):
            raise ValueError(f"speed: expected a positive finite number (m/s), got {speed!r}")
        self.path = path
        self.speed = float(speed)
        lo, hi = (float(v) for v in path.s_range)
        self.s0 = lo if s0 is None else float(s0)
        if not lo <= self.s0 <= hi:
            raise ValueError(f"s0: expected a value in s_range [{lo}, {hi}], got {s0!r}")
        self._closed = bool(path.closed)
        self._sigma_base = float(path.arc_length(self.s0))
        if self._closed:
            self._period = float(path.period)
            self._length = float(path.arc_length(self.s0 + self._period)) - self._sigma_base
        else:
            self._length = float(path.arc_length(hi)) - self._sigma_base
        self._s_hi = hi
        self._s_last = self.s0
        self._laps = 0

    def _s_of_sigma(self, sigma: float) -> float:
        """Invert the arc length by Newton from the previous solution (monotone, |eta'| > 0)."""
        s = self._s_last
        for _ in range(50):
            f = float(self.path.arc_length(s)) - self._sigma_base - sigma
            ds = -f / float(np.linalg.norm(self.path.jet(s)[1]))
            s += ds
            if abs(ds) < 1e-13 * (1.0 + abs(s)):
                break
        else:
            raise RuntimeError(f"arc-length inversion did not converge at sigma = {sigma}")
        self._s_last = s
        return s

    def update(self, t: float) -> dict:
        sigma = self.speed * float(t)
        hold = False
        if self._closed:
            laps = math.floor(sigma / self._length)
            sigma -= laps * self._length
            if laps != self._laps:  # crossed the seam: restart Newton at the start parameter
                self._laps, self._s_last = laps, self.s0
        elif sigma >= self._length:
            sigma, hold = self._length, True
        s = self._s_hi if hold else self._s_of_sigma(sigma)
        jet = np.asarray(self.path.jet(s), dtype=float)
        x, x1, x2, x3, x4 = _time_derivatives(jet, self.speed)
        yaw = math.atan2(jet[1][1], jet[1][0])
        if hold:
            x1 = x2 = x3 = x4 = np.zeros(3)
            return {"x": x, "x_dot": x1, "x_ddot": x2, "x_dddot": x3, "x_ddddot": x4,
                    "yaw": yaw, "yaw_dot": 0.0, "yaw_ddot": 0.0}
        d = x1[0] ** 2 + x1[1] ** 2
        n = x1[0] * x2[1] - x1[1] * x2[0]
        n_dot = x1[0] * x3[1] - x1[1] * x3[0]
        d_dot = 2.0 * (x1[0] * x2[0] + x1[1] * x2[1])
        yaw_dot = n / d
        yaw_ddot = (n_dot * d - n * d_dot) / (d * d)
        return {"x": x, "x_dot": x1, "x_ddot": x2, "x_dddot": x3, "x_ddddot": x4,
                "yaw": yaw, "yaw_dot": yaw_dot, "yaw_ddot": yaw_ddot}
