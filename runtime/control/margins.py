"""How far the true input gain may be from the observer's ``b0``: the stability window of the
sampled observer loop in ``c``, an eigenvalue of ``b b0^-1``.

The four channels share the gains, so the loop linearised about steady flight decouples along
the eigenvalues ``c`` of ``b b0^-1``: per channel a chain of four integrators with
``xi4' = c (b0 U)`` held over the sample, the controller's own discrete observer
(:func:`quadpath.control.observer.discretize_foh`, first-order hold on the measurement) and
``b0 U = -z5 - g1 y - g2 z2 - g3 z3 - g4 z4`` (docs/architecture.md, steps 6-9). The loop is
stable while the spectral radius of its 11-state transition matrix is below 1. With the default
gains (poles -4, k = 30, 500 Hz) the window is 0.513 < c < 1.803: +30 % mass with the paper's b0
(c = 0.49), inertia x2 (c = 0.5) and x0.5 (c = 2) fall outside it.
"""

from __future__ import annotations

import math

import numpy as np
from quadpath.control.observer import discretize_foh
from quadpath.control.tuning import Gains


def loop_matrix(gains: Gains, dt: float, c: complex) -> np.ndarray:
    """Transition matrix of one channel's sampled loop, state ``(xi (4), z (5), y_prev, bu_prev)``."""
    Ad, By0, By1, Bu = discretize_foh(gains.a, gains.k, dt)
    g1, g2, g3, g4 = gains.gamma
    # plant: exact ZOH of the integrator chain xi' = shift xi + e4 u
    Phi = np.array([[dt ** (j - i) / math.factorial(j - i) if j >= i else 0.0 for j in range(4)]
                    for i in range(4)])
    Gam = np.array([dt ** (4 - i) / math.factorial(4 - i) for i in range(4)])
    n = 11
    # z_k = Ad z + By0 y_prev + By1 xi0 + Bu bu_prev  (as rows acting on the old state)
    Zrow = np.zeros((5, n), dtype=complex)
    Zrow[:, 0] = By1
    Zrow[:, 4:9] = Ad
    Zrow[:, 9] = By0
    Zrow[:, 10] = Bu
    # u_k = -z5 - g1 y - g2 z2 - g3 z3 - g4 z4 with y = xi0 and z = z_k
    urow = -Zrow[4] - g2 * Zrow[1] - g3 * Zrow[2] - g4 * Zrow[3]
    urow[0] -= g1
    M = np.zeros((n, n), dtype=complex)
    M[0:4, 0:4] = Phi
    M[0:4, :] += np.outer(Gam * c, urow)
    M[4:9, :] = Zrow
    M[9, 0] = 1.0
    M[10, :] = urow
    return M


def spectral_radius(gains: Gains, dt: float, c: complex) -> float:
    """Largest eigenvalue magnitude of :func:`loop_matrix`."""
    return float(np.max(np.abs(np.linalg.eigvals(loop_matrix(gains, dt, c)))))


def gain_ratio_window(gains: Gains, dt: float, tol: float = 1e-4) -> tuple[float, float]:
    """The real interval ``(c_lo, c_hi)`` around 1 of gain ratios for which the loop is stable
    (bisection to ``tol``); ValueError if ``c = 1`` itself is unstable."""
    if not spectral_radius(gains, dt, 1.0) < 1.0:
        raise ValueError("gains: the sampled loop is unstable at b = b0 (c = 1)")

    def edge(inside: float, outside: float) -> float:
        while spectral_radius(gains, dt, outside) < 1.0:
            inside, outside = outside, 2 * outside if outside > 1 else outside / 2
            if outside > 1e6 or outside < 1e-6:
                return outside
        while abs(outside - inside) > tol * inside:
            mid = 0.5 * (inside + outside)
            if spectral_radius(gains, dt, mid) < 1.0:
                inside = mid
            else:
                outside = mid
        return inside

    return edge(1.0, 0.5), edge(1.0, 2.0)
