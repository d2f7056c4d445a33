"""Extended high-gain observer of order 5 per channel (the observer of the paper's output-feedback law),
discretized exactly with a first-order hold on the measurement.

Continuous observer for one channel, state ``z = (xi^1, xi^2, xi^3, xi^4, sigma^)``, measured
input ``y = xi~1`` and known input ``bu = (b0 U)_j``:

    z' = Ao z + L y + e4 bu,   Ao = [-L | shift],   L = (k a1, k^2 a2, k^3 a3, k^4 a4, k^5 a5),

``shift`` the upper shift (z_i' gets z_{i+1}) and e4 the 4th unit vector (the xi^4 row).

Discretization (docs/architecture.md, controller step 6): over ``[t_{k-1}, t_k]`` the
measurement ramps linearly from ``y_{k-1}`` to ``y_k`` (first-order hold: the sampled outputs
are smooth, so the ramp is second-order accurate where a held value is first-order) and the
known input is held at ``bu_{k-1}`` (the control computed at ``t_{k-1}`` and applied over the
sample). This is solved exactly by the expm of the augmented system with states
``(z, y, delta, bu)``, ``y' = delta / dt``, ``delta' = bu' = 0``:

    [Ad, By0 + By1, By1, Bu] = first row block of expm([[Ao, L, 0, e4],
                                                       [0,  0, 1/dt, 0],
                                                       [0,  0, 0,  0],
                                                       [0,  0, 0,  0]] dt)

(``delta = y_k - y_{k-1}``), so that

    z_k = Ad z_{k-1} + By0 y_{k-1} + By1 y_k + Bu bu_{k-1}.

The estimate used by the control at ``t_k`` has then seen ``y_k`` (no one-sample delay).
Numerically the matrices are computed in the scaled coordinates ``w_i = z_i / k^(i-1)`` and time
``k t``, where the observer matrix is the k-free ``Aa = [-a | shift]`` and the exponent is
``Mh = [[Aa h, a h, 0, e4 h], [0, 0, 1, 0], [0, 0, 0, 0], [0, 0, 0, 0]]`` with ``h = k dt``:
``Ad = D E_zz D^-1``, ``By1 = D E_zd``, ``By0 = D (E_zy - E_zd)``, ``Bu = D E_zu / k^4``,
``D = diag(1, k, ..., k^4)``, E = expm(Mh). This is algebraically the expression above and stays
accurate for large k (k^5 a5 is 1e12 at k = 250), unlike expm of the raw matrix. The eigenvalues
of Ad are exp(k dt lambda_i(Aa)), so the discrete observer is stable for every k dt > 0 when a(p)
is Hurwitz; the error of a sample is that of the ramp against the true y, O(dt^2 y'').

Zero innovation (a bad measurement, step 6): ``y(t) = z_1(t)`` over the sample, i.e. the chain
of integrators ``z' = shift z + e4 bu``, exactly ``z_k = T z_{k-1} + c bu_{k-1}`` with
``T_il = dt^(l-i) / (l-i)!`` (l >= i) and ``c = (dt^4/24, dt^3/6, dt^2/2, dt, 0)``
(:func:`open_loop_matrices`).
"""

from __future__ import annotations

import math

import numpy as np
from quadpath.paths.base import as_number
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


def continuous_matrices(a, k: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ao, L, e4) of the continuous observer ``z' = Ao z + L y + e4 bu``."""
    a = _check_a(a)
    k = as_number(k, "k", positive=True)
    L = a * k ** np.arange(1, ORDER + 1)
    Ao = np.zeros((ORDER, ORDER))
    Ao[:, 0] = -L
    Ao[np.arange(ORDER - 1), np.arange(1, ORDER)] = 1.0
    e4 = np.zeros(ORDER)
    e4[3] = 1.0
    return Ao, L, e4


def discretize_foh(a, k: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact first-order-hold matrices ``(Ad (5,5), By0 (5,), By1 (5,), Bu (5,))`` of
    ``z_k = Ad z_{k-1} + By0 y_{k-1} + By1 y_k + Bu bu_{k-1}`` (module docstring), from the
    expm of the 8x8 augmented system in scaled coordinates."""
    a = _check_a(a)
    k = as_number(k, "k", positive=True)
    dt = as_number(dt, "dt", positive=True)
    h = k * dt
    n = ORDER
    M = np.zeros((n + 3, n + 3))
    M[:n, 0] = -a * h
    M[np.arange(n - 1), np.arange(1, n)] = h
    M[:n, n] = a * h  # y
    M[3, n + 2] = h  # bu / k^4 enters the xi^4 row
    M[n, n + 1] = 1.0  # y' = delta / dt, i.e. d y / d(t/dt) = delta
    E = expm(M)
    D = k ** np.arange(n, dtype=float)
    Ad = (D[:, None] * E[:n, :n]) / D[None, :]
    By1 = D * E[:n, n + 1]
    By0 = D * (E[:n, n] - E[:n, n + 1])
    Bu = D * E[:n, n + 2] / k**4
    return Ad, By0, By1, Bu


def discretize_foh_direct(a, k: float, dt: float):
    """The same matrices from expm of the raw (unscaled) 8x8 augmented matrix, as written in
    docs/architecture.md; for comparison only, it loses accuracy for large k."""
    Ao, L, e4 = continuous_matrices(a, k)
    dt = as_number(dt, "dt", positive=True)
    n = ORDER
    M = np.zeros((n + 3, n + 3))
    M[:n, :n] = Ao
    M[:n, n] = L
    M[:n, n + 2] = e4
    M[n, n + 1] = 1.0 / dt
    E = expm(M * dt)
    return E[:n, :n], E[:n, n] - E[:n, n + 1], E[:n, n + 1], E[:n, n + 2]


def open_loop_matrices(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(T (5,5), c (5,))`` of the zero-innovation propagation ``z_k = T z_{k-1} + c bu_{k-1}``
    (the chain of integrators ``z' = shift z + e4 bu``): ``T_il = dt^(l-i)/(l-i)!`` for l >= i,
    ``c = (dt^4/24, dt^3/6, dt^2/2, dt, 0)``."""
    dt = as_number(dt, "dt", positive=True)
    T = np.zeros((ORDER, ORDER))
    for i in range(ORDER):
        for j in range(i, ORDER):
            T[i, j] = dt ** (j - i) / math.factorial(j - i)
    c = np.array([dt**4 / 24.0, dt**3 / 6.0, dt**2 / 2.0, dt, 0.0])
    return T, c


class ObserverBank:
    """Four identical extended observers (one per channel sigma, e1, e2, dphi), first-order
    hold on the measurement (module docstring).

    ``z`` is a (4, 5) array: ``z[j] = (xi^1_j, xi^2_j, xi^3_j, xi^4_j, sigma^_j)``.
    """

    def __init__(self, a, k: float, dt: float) -> None:
        self.a = _check_a(a)
        self.k = as_number(k, "k", positive=True)
        self.dt = as_number(dt, "dt", positive=True)
        self.Ad, self.By0, self.By1, self.Bu = discretize_foh(self.a, self.k, self.dt)
        self.T, self.c = open_loop_matrices(self.dt)
        # per output entry m: (Ad[m, 0..4], By0[m], By1[m], Bu[m]) and (T[m, 0..4], c[m]) as floats
        self._foh = [(*self.Ad[m].tolist(), float(self.By0[m]), float(self.By1[m]), float(self.Bu[m]))
                     for m in range(ORDER)]
        self._open = [(*self.T[m].tolist(), float(self.c[m])) for m in range(ORDER)]
        self.z = np.zeros((CHANNELS, ORDER))

    def reset(self, z0) -> None:
        """Set the state, a (4, 5) array."""
        z0 = np.asarray(z0, dtype=float)
        if z0.shape != (CHANNELS, ORDER) or not np.all(np.isfinite(z0)):
            raise ValueError(f"z0: expected a finite (4, 5) array, got shape {z0.shape}")
        self.z = z0.copy()

    def update(self, y_prev, y, bu_prev) -> None:
        """One sample with the measurement ramping from ``y_prev`` to ``y`` and ``bu_prev``
        held: ``z_j <- Ad z_j + By0 y_prev_j + By1 y_j + Bu bu_prev_j`` (4 channels).

        Sums in a fixed order (not BLAS) so that the C controller reproduces it bit for bit:
        ``((((A0 z0 + A1 z1) + A2 z2) + A3 z3) + A4 z4) + ((By0 y_prev + By1 y) + Bu bu_prev)``
        per entry (plain floats: cheaper than numpy on a (4, 5) state)."""
        foh = self._foh
        self.z = np.array([
            [((((z0 * a0 + z1 * a1) + z2 * a2) + z3 * a3) + z4 * a4) + ((p * b0 + q * b1) + u * bu)
             for a0, a1, a2, a3, a4, b0, b1, bu in foh]
            for (z0, z1, z2, z3, z4), p, q, u in zip(self.z.tolist(), _floats(y_prev, "y_prev"),
                                                     _floats(y, "y"), _floats(bu_prev, "bu_prev"))])

    def update_open_loop(self, bu_prev) -> None:
        """One sample with zero innovation: ``z_j <- T z_j + c bu_prev_j`` (fixed summation order,
        as :meth:`update`)."""
        self.z = np.array([
            [((((z0 * t0 + z1 * t1) + z2 * t2) + z3 * t3) + z4 * t4) + u * c
             for t0, t1, t2, t3, t4, c in self._open]
            for (z0, z1, z2, z3, z4), u in zip(self.z.tolist(), _floats(bu_prev, "bu_prev"))])


def _floats(v, name: str) -> tuple[float, float, float, float]:
    """The 4 channel values of ``v`` as floats, else ValueError naming ``name``."""
    try:
        a, b, c, d = v
        return float(a), float(b), float(c), float(d)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected {CHANNELS} channel values (numbers), got {v!r}") from None
