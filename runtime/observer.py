"""Extended high-gain observer of order 5 per channel (the paper's observer under eq. U_sat),
discretized exactly with zero-order hold.

Continuous observer for one channel, state ``z = (xi^1, xi^2, xi^3, xi^4, sigma^)``, measured
input ``y = xi~1`` and known input ``bu = (b0 U)_j``:

    z' = Ao z + L y + e4 bu,   Ao = [-L | shift],   L = (k a1, k^2 a2, k^3 a3, k^4 a4, k^5 a5),

``shift`` the upper shift (z_i' gets z_{i+1}) and e4 the 4th unit vector (the xi^4 row). With y
and bu held over a sample of length dt this is exactly

    z <- Ad z + By y + Bu bu,   [Ad, [By Bu]] = expm([[Ao, [L e4]], [0, 0]] dt)

(docs/architecture.md, controller step 8). Numerically the matrices are computed in the scaled
coordinates ``w_i = z_i / k^(i-1)`` and time ``k t``, where the system matrix is the k-free
``Aa = [-a | shift]``: ``Ad = D expm(Aa h) D^-1``, ``By = D Gamma(h) a``,
``Bu = D Gamma(h) e4 / k^4`` with ``h = k dt``, ``D = diag(1, k, ..., k^4)`` and
``Gamma(h) = int_0^h expm(Aa u) du``. This is algebraically the expression above and stays
accurate for large k (k^5 a5 is 1e12 at k = 250), unlike expm of the raw matrix. The
eigenvalues of Ad are exp(k dt lambda_i(Aa)), so the discrete observer is stable for every
k dt > 0 when a(p) is Hurwitz.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

ORDER = 5
CHANNELS = 4


def _check_a(a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.shape != (ORDER,) or not np.all(np.isfinite(a)):
        raise ValueError(f"a: expected 5 finite coefficients (a1..a5), got {a!r}")
    roots = np.roots(np.concatenate(([1.0], a)))
    if np.any(roots.real >= 0):
        raise ValueError(f"a: p^5 + a1 p^4 + ... + a5 must be Hurwitz, roots {roots}")
    return a


def _check_positive(name: str, v) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a positive finite number, got {v!r}") from None
    if not math.isfinite(x) or x <= 0:
        raise ValueError(f"{name}: expected a positive finite number, got {v!r}")
    return x


def continuous_matrices(a, k: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ao, L, e4) of the continuous observer ``z' = Ao z + L y + e4 bu``."""
    a = _check_a(a)
    k = _check_positive("k", k)
    L = a * k ** np.arange(1, ORDER + 1)
    Ao = np.zeros((ORDER, ORDER))
    Ao[:, 0] = -L
    Ao[np.arange(ORDER - 1), np.arange(1, ORDER)] = 1.0
    e4 = np.zeros(ORDER)
    e4[3] = 1.0
    return Ao, L, e4


def discretize(a, k: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order-hold matrices (Ad (5,5), By (5,), Bu (5,)), see the module docstring."""
    a = _check_a(a)
    k = _check_positive("k", k)
    dt = _check_positive("dt", dt)
    h = k * dt
    Aa = np.zeros((ORDER, ORDER))
    Aa[:, 0] = -a
    Aa[np.arange(ORDER - 1), np.arange(1, ORDER)] = 1.0
    big = np.zeros((2 * ORDER, 2 * ORDER))
    big[:ORDER, :ORDER] = Aa * h
    big[:ORDER, ORDER:] = np.eye(ORDER) * h
    E = expm(big)
    Phi = E[:ORDER, :ORDER]
    Gamma = E[:ORDER, ORDER:]
    D = k ** np.arange(ORDER, dtype=float)
    Ad = (D[:, None] * Phi) / D[None, :]
    By = D * (Gamma @ a)
    Bu = D * Gamma[:, 3] / k**4
    return Ad, By, Bu


def discretize_direct(a, k: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same matrices from expm of the raw 7x7 augmented matrix (architecture step 8 as
    written); for comparison only, it loses accuracy for large k."""
    Ao, L, e4 = continuous_matrices(a, k)
    dt = _check_positive("dt", dt)
    big = np.zeros((ORDER + 2, ORDER + 2))
    big[:ORDER, :ORDER] = Ao
    big[:ORDER, ORDER] = L
    big[:ORDER, ORDER + 1] = e4
    E = expm(big * dt)
    return E[:ORDER, :ORDER], E[:ORDER, ORDER], E[:ORDER, ORDER + 1]


class ObserverBank:
    """Four identical extended observers (one per channel sigma, e1, e2, dphi).

    ``z`` is a (4, 5) array: ``z[j] = (xi^1_j, xi^2_j, xi^3_j, xi^4_j, sigma^_j)``.
    """

    def __init__(self, a, k: float, dt: float) -> None:
        self.a = _check_a(a)
        self.k = _check_positive("k", k)
        self.dt = _check_positive("dt", dt)
        self.Ad, self.By, self.Bu = discretize(self.a, self.k, self.dt)
        self._AdT = np.ascontiguousarray(self.Ad.T)
        self._B = np.array([self.By, self.Bu])
        self.z = np.zeros((CHANNELS, ORDER))

    def reset(self, z0) -> None:
        """Set the state, a (4, 5) array."""
        z0 = np.asarray(z0, dtype=float)
        if z0.shape != (CHANNELS, ORDER) or not np.all(np.isfinite(z0)):
            raise ValueError(f"z0: expected a finite (4, 5) array, got shape {z0.shape}")
        self.z = z0.copy()

    def update(self, y: np.ndarray, bu: np.ndarray) -> None:
        """One sample: ``z_j <- Ad z_j + By y_j + Bu bu_j`` for the four channels."""
        self.z = self.z @ self._AdT + np.array([y, bu]).T @ self._B


def discretize_ramp(a, k: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact matrices for a measurement that ramps linearly between samples (first-order hold)
    and a held known input: ``z_k = Ad z_{k-1} + By0 y_{k-1} + By1 y_k + Bu bu_{k-1}``.

    Same scaled computation as :func:`discretize`; ``By0 + By1`` equals its ``By``.
    """
    a = _check_a(a)
    k = _check_positive("k", k)
    dt = _check_positive("dt", dt)
    h = k * dt
    Aa = np.zeros((ORDER, ORDER))
    Aa[:, 0] = -a
    Aa[np.arange(ORDER - 1), np.arange(1, ORDER)] = 1.0
    n = ORDER
    big = np.zeros((3 * n, 3 * n))
    big[:n, :n] = Aa * h
    big[:n, n:2 * n] = np.eye(n) * h
    big[n:2 * n, 2 * n:] = np.eye(n)
    E = expm(big)
    Phi, Gamma0, Gamma1 = E[:n, :n], E[:n, n:2 * n], E[:n, 2 * n:]
    D = k ** np.arange(ORDER, dtype=float)
    Ad = (D[:, None] * Phi) / D[None, :]
    By1 = D * (Gamma1 @ a)
    By0 = D * ((Gamma0 - Gamma1) @ a)
    Bu = D * Gamma0[:, 3] / k**4
    return Ad, By0, By1, Bu
