"""Motor-lag-aware tuning: the closed-loop poles, observer gain and governor heading-rate bound a
first-order rotor lag allows.

The paper's model (eq. 4) has no rotor dynamics; RotorPy's rotors follow their command through
a first-order lag (``tau_m`` = 0.072 s on the Crazyflie). quadpath's default poles (-4 rad/s)
diverge behind that lag. :func:`lag_growth_rate` measures the slowest mode of one channel of the
sampled loop with the lag, :func:`lag_aware_gains` picks the gains from it by a fixed rule.
(The alternative, a model variant with rotor lag derived by ``make derive``, would raise the
relative degree of every channel by one and change the observer order; not done.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from quadpath.control.reference import R_MAX

LAMBDAS = (1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 4.0)
"""Candidate closed-loop poles (all at -lambda, rad/s), in increasing order."""
KS = (20.0, 30.0, 40.0, 60.0)
"""Candidate observer gains (observer poles at -k), in increasing order: the smallest k that
does the job is taken (the noise the observer passes on grows like k^4..k^5)."""
DECAY_FRACTION = 0.5
"""Required decay of the slowest loop mode, as a fraction of lambda."""
LAG_HEADING = 0.18
"""Heading (rad) the governor lets the path turn per motor time constant: the heading-rate bound
behind a lag ``tau`` is ``LAG_HEADING / tau`` (:func:`lag_heading_rate`). Measured on RotorPy's
Crazyflie (tau_m = 0.072 s), the 2 m/s figure-eight in calm air (``bench.compare``, settled worst
distance): 0.18 rad (2.5 rad/s) 0.7 cm, 0.216 (3 rad/s) 1.9 cm, 0.252 (3.5 rad/s) 7.6 cm, 0.288
(4 rad/s) diverges at 8.9 s."""


def lag_growth_rate(lam: float, k: float, dt: float, tau: float) -> float:
    """Slowest-mode rate (1/s, > 0 unstable) of one channel of the sampled loop with a motor lag.

    Plant: four integrators behind a first-order lag ``1/(tau p + 1)`` (the nominal b = b0 = 1),
    input held over each sample; controller: quadpath's observer step (docs/architecture.md
    steps 6-9: first-order hold on the measurement, ``(p+1)^5`` scaled by k) and
    ``U = -z5 - g1 y - g2 z2 - g3 z3 - g4 z4`` with poles at -lam (eq. 21 with the observer's
    estimates). The loop state is (plant 5, observer 5, y_prev, bu_prev); returns
    ``log(spectral radius) / dt``.
    """
    from quadpath.control.observer import discretize_foh
    from quadpath.control.tuning import gamma_from_poles, observer_coefficients
    from scipy.linalg import expm

    for name, value in (("lam", lam), ("k", k), ("dt", dt), ("tau", tau)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name}: expected a positive finite number, got {value!r}")
    g1, g2, g3, g4 = gamma_from_poles(lam=lam)
    Ad, By0, By1, Bu = discretize_foh(observer_coefficients(), k, dt)
    A = np.zeros((5, 5))
    A[0, 1] = A[1, 2] = A[2, 3] = A[3, 4] = 1.0
    A[4, 4] = -1.0 / tau
    big = np.zeros((6, 6))
    big[:5, :5] = A * dt
    big[4, 5] = dt / tau
    E = expm(big)
    Phi, Gam = E[:5, :5], E[:5, 5]

    def step(state: np.ndarray) -> np.ndarray:
        x, z, y_prev, bu_prev = state[0:5], state[5:10], state[10], state[11]
        y = x[0]
        z = Ad @ z + By0 * y_prev + By1 * y + Bu * bu_prev
        u = -z[4] - g1 * y - g2 * z[1] - g3 * z[2] - g4 * z[3]
        return np.concatenate((Phi @ x + Gam * u, z, [y, u]))

    cl = np.column_stack([step(e) for e in np.eye(12)])
    return float(np.log(np.max(np.abs(np.linalg.eigvals(cl)))) / dt)


def lag_aware_choice(tau: float, dt: float, lambdas: Sequence[float] = LAMBDAS,
                     ks: Sequence[float] = KS) -> tuple[float, float, float]:
    """``(lam, k, rate)``: the largest lambda of ``lambdas`` for which some k of ``ks`` makes the
    slowest mode decay at least at ``DECAY_FRACTION * lam`` (:func:`lag_growth_rate`), with the
    smallest such k. Raises ValueError when no candidate qualifies."""
    for lam in sorted(lambdas, reverse=True):
        for k in sorted(ks):
            rate = lag_growth_rate(lam, k, dt, tau)
            if rate <= -DECAY_FRACTION * lam:
                return float(lam), float(k), rate
    raise ValueError(f"tau: no gains among lambda {tuple(lambdas)}, k {tuple(ks)} keep the loop "
                     f"decaying at {DECAY_FRACTION} lambda behind a lag of {tau} s")


def lag_aware_gains(tau: float, dt: float, N: Any = None) -> Any:
    """``default_gains`` with the poles and observer gain of :func:`lag_aware_choice`."""
    from quadpath.control.tuning import DEFAULT_N, default_gains

    lam, k, _ = lag_aware_choice(tau, dt)
    return default_gains(lam=lam, k=k, N=DEFAULT_N if N is None else N)


def lag_heading_rate(tau: float) -> float:
    """The speed governor's heading-rate bound (rad/s, the law's ``max_heading_rate``, step 7b)
    behind a first-order motor lag ``tau`` (s): ``min(R_MAX, LAG_HEADING / tau)`` (2.5 rad/s for
    RotorPy's Crazyflie; ``R_MAX`` = 4 rad/s, the rigid vehicle's, for lags up to 45 ms). A turn at
    heading rate ``r`` rotates the thrust the rotors must deliver at ``r``, which the lag follows
    ``atan(r tau)`` behind (10 degrees at the bound)."""
    tau = float(tau)
    if not (math.isfinite(tau) and tau > 0.0):
        raise ValueError(f"tau: expected a positive finite motor time constant (s), got {tau!r}")
    return min(R_MAX, LAG_HEADING / tau)
