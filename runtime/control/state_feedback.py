"""State feedback (eq. 21) with the exact q and b (Delta = 0), ending in rotor forces:
``U = b^-1 (-q - g1 xi~1 - g2 xi~2 - g3 xi~3 - g4 xi~4)`` at the extended state, through the
dynamic extension of eq. 10. The along-path reference is ``sigma*(t) = sigma(0) + V* (t - t0)``
(eq. 19 with the reference corrected to a point moving at V*)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from quadpath.control.compiled import fast_function
from quadpath.control.extension import ExtensionForces, check_model, propagate_extension
from quadpath.control.linalg import lu_solve4
from quadpath.control.protocol import STATUS_NOT_INITIALISED, STATUS_OK
from quadpath.control.tuning import Gains
from quadpath.flight.vehicle import G, Vehicle
from quadpath.paths.frames import wrap_angle
from quadpath.paths.projection import SEARCH_SAMPLES, arc_increment, global_search, newton


class StateFeedbackController:
    """Eq. 21 with the exact q and b (Delta = 0): ``U = b^-1 (-q - sum_i g_i xi~_i)``.

    Args:
        path, vehicle, speed, g, l, limit_forces: as for :class:`ObserverController`.
        gains: :class:`quadpath.control.tuning.Gains` or just ``gamma = (g1, g2, g3, g4)``.
        dt: sample time (s) for the sampled use (``step``); ignored in continuous mode.

    Sampled use: ``step(t, state12) -> (F, status)`` projects the true position (warm-started
    Newton, global search at the first call), accumulates sigma (Gauss-Legendre), evaluates
    eq. 21 at the extended state ``(state12, ext)``, returns the forces from the extension
    *before* its exact ZOH update (as the observer controller does).
    Continuous use (the simulator integrates ``ext`` with the plant): :meth:`control` and
    :meth:`forces`.
    """

    measures = "state"

    def __init__(self, path, vehicle: Vehicle, gains, speed: float, dt: float | None = None, *,
                 g: float = G, l: float = 0.5, limit_forces: bool = True,
                 search_samples: int = SEARCH_SAMPLES) -> None:
        self.speed, self.g, self.l = check_model(path, vehicle, speed, g, l)
        gamma = gains.gamma if isinstance(gains, Gains) else gains
        gamma = tuple(float(v) for v in np.asarray(gamma, dtype=float).ravel())
        if len(gamma) != 4 or not all(math.isfinite(v) for v in gamma):
            raise ValueError(f"gains: expected Gains or gamma = (g1, g2, g3, g4), got {gains!r}")
        if np.any(np.roots([1.0, gamma[3], gamma[2], gamma[1], gamma[0]]).real >= 0):
            raise ValueError(f"gains: p^4 + g4 p^3 + g3 p^2 + g2 p + g1 must be Hurwitz, got {gamma}")
        if dt is not None:
            dt = float(dt)
            if not (math.isfinite(dt) and dt > 0):
                raise ValueError(f"dt: expected a positive sample time in s, got {dt!r}")
        self.path, self.vehicle, self.gamma, self.dt = path, vehicle, gamma, dt
        self.limit_forces = bool(limit_forces)
        self.search_samples = int(search_samples)
        self.yaw_reference = bool(getattr(path, "has_yaw_reference", False))
        self._normal_form = fast_function(
            "normal_form_yawref" if self.yaw_reference else "normal_form")
        self._params = (self.g, self.l)
        self._mixer = ExtensionForces(vehicle, self.g, self.l, self.limit_forces)
        self.reset()

    def reset(self) -> None:
        self.initialised = False
        self.s_prev = self.sigma_acc = self.t0 = self.s = 0.0
        self.ext = [0.0, 0.0, 0.0, 0.0]
        self.ext_sample = [0.0, 0.0, 0.0, 0.0]
        self.U = [0.0] * 4
        self.F = self._mixer.forces(0.0, 0.0, 0.0, 0.0)
        self.status = STATUS_NOT_INITIALISED

    @property
    def sigma(self) -> float:
        """Arc length at the last sample (``sigma_acc``)."""
        return self.sigma_acc

    def gains_summary(self) -> dict:
        """``gamma`` (for ``SimulationResult.meta``)."""
        return {"gamma": list(self.gamma)}

    def start(self, t: float, P: Sequence[float]) -> float:
        """Global search of s at the first sample; sigma = 0, t0 = t. Returns s."""
        s = global_search(self.path, P, self.search_samples)
        if s is None:
            raise ValueError("state: the initial position has no regular closest point on the path")
        self.s_prev = self.s = s
        self.sigma_acc = 0.0
        self.t0 = float(t)
        self.initialised = True
        return s

    def deviations(self, t: float, x16: Sequence[float], s: float, sigma: float):
        """(xi~, q, b) at the extended state from the generated ``normal_form``: ``xi~`` a
        4x4 nested list, rows xi~1..xi~4 (eq. 19), columns (sigma, e1, e2, dphi); ``q`` (4,);
        ``b`` column-major flat (16,)."""
        jet = self.path.jet_flat(s)
        x = list(x16)
        if self.yaw_reference:
            xi, q, b = self._normal_form(x, sigma, jet, self._params, self.path.yaw_jet(s).tolist())
        else:
            xi, q, b = self._normal_form(x, sigma, jet, self._params)
        rows = [xi[0:4], xi[4:8], xi[8:12], xi[12:16]]
        rows[0][0] -= self.speed * (t - self.t0)
        rows[0][3] = wrap_angle(rows[0][3])
        rows[1][0] -= self.speed
        return rows, q, b

    def control(self, t: float, x16: Sequence[float], s: float, sigma: float) -> list[float]:
        """Eq. 21: ``U = b^-1 (-q - g1 xi~1 - g2 xi~2 - g3 xi~3 - g4 xi~4)``."""
        xi, q, b = self.deviations(t, x16, s, sigma)
        g1, g2, g3, g4 = self.gamma
        w = [-q[j] - g1 * xi[0][j] - g2 * xi[1][j] - g3 * xi[2][j] - g4 * xi[3][j]
             for j in range(4)]
        U = lu_solve4(b, w)
        if U is None or not all(math.isfinite(v) for v in U):
            raise ValueError(f"x16: b is singular or not finite at t = {t:g} s")
        return U

    def forces(self, x16: Sequence[float], U: Sequence[float]) -> tuple:
        """Statement 2 from the extension part of ``x16`` and ``u3 = v3``, ``u4 = v4``."""
        return self._mixer.from_extension(x16[12:16], U[2], U[3])

    def step(self, t: float, state: Sequence[float]) -> tuple[tuple, int]:
        """Sampled eq. 21 on the true plant state (12,); zero-order hold over ``dt``."""
        if self.dt is None:
            raise ValueError("dt: the sampled use needs the controller's sample time")
        P = state[0:3]
        if not self.initialised:
            self.start(t, P)
        s = newton(self.path, P, self.s_prev)
        if s is None:
            raise ValueError(f"state: projection failed at t = {t:g} s (outside the tube of the path)")
        self.sigma_acc += arc_increment(self.path, self.s_prev, s)
        self.s_prev = self.s = s
        x16 = list(state) + self.ext
        U = self.control(t, x16, s, self.sigma_acc)
        F = self.forces(x16, U)
        self.ext_sample = list(self.ext)
        propagate_extension(self.ext, U[0], U[1], self.dt)
        self.U, self.F, self.status = U, F, STATUS_OK
        return F, STATUS_OK
