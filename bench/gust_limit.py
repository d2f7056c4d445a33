"""How far a random gust alone puts the along-path speed from V*: the linearised sampled loop of one
channel, analytically, for the observer-based law and for the exact state feedback (eq. 21).

    python -m bench.gust_limit                              # tables 1-3 (a few seconds)
    OMP_NUM_THREADS=1 python -m bench.gust_limit --shapes   # + table 4, the estimator shape (~90 s CPU)
    OMP_NUM_THREADS=1 python -m bench.gust_limit --retune   # + table 5, the whole law retuned (~20 min CPU)
    python -m bench.gust_limit --campaign DIR [DIR ...]     # + per-base success of stored campaigns

One channel of the deviation dynamics (Statement 1 with the exact q, b = b0), sampled at the
controller's rate with a zero-order hold on the input. The along-path acceleration disturbance
``d`` (the gust through drag, an Ornstein-Uhlenbeck process: std ``sigma_a`` m/s^2, correlation
time ``tau``) enters where the vehicle's true acceleration differs from the model's, and the
vehicle's own drag ``-c sigma'`` damps the speed::

    p1' = p2,  p2' = a + d - c p2,  a' = j,  j' = u (held),  d' = -d / tau + white noise.

Observer-based law (docs/architecture.md, steps 6 and 7f): the exact first-order-hold observer
of :func:`quadpath.control.observer.discretize_foh` on ``y = p1 + noise``, ``u = -z5 - g1 y - g2 z2
- g3 z3 - g4 z4``. State feedback (eq. 21 on the true state, no noise): ``u = -g1 p1 - g2 p2 - g3 a
- g4 j``: ``a`` is the model's acceleration, so the gust is not rejected, only filtered by the
designed dynamics; the observer-based law estimates it (the lumped term ``z5``) and cancels it
up to the observer's bandwidth.

Table 4 compares estimator shapes at the same noise cost (the noise's RMS of ``u``, which sets the
rotor-force fluctuation): (a) the law's observer structure with another gain vector (the Butterworth
pattern of the chain's steady-state Kalman filter with a random-walk lumped term, and the polynomial
optimised for this loop, :func:`shaped_a`); (b) a Kalman filter of the gust model itself inside the law's
control (:func:`gust_kalman_law`); and, as a reference that is not the paper's law, the LQG of the
channel (:func:`lqg_law`), estimator and feedback designed together.

Printed: the stationary RMS of the speed error (discrete Lyapunov equation, exact for the linear
loop), the probability that its maximum over the scored window (duration - transient) stays within
2 % and 5 % of V* (linear Monte Carlo of the same loop, seeded), and the rotor-force fluctuation the
measurement noise costs, as a fraction of the hover force per rotor (horizontal channels through
the attitude: ``theta'' = u / g``, ``dF = J0 theta'' / (4 l_arm)``, pitch and roll; vertical: the
thrust, ``dF = m a / 4``). The figures are for the linear loop: they omit the rotor limits, the
step wind's turning along-path component (given separately as the gain at the heading rate) and
the governor.
"""

from __future__ import annotations

import argparse
import math
import tomllib
from dataclasses import dataclass

import numpy as np
from quadpath.control.observer import discretize_foh
from quadpath.control.tuning import DEFAULT_K, DEFAULT_LAMBDA, gamma_from_poles, observer_coefficients
from quadpath.flight.vehicle import G, preset
from quadpath.scenario import example_scenario_paths
from scipy.linalg import expm, solve_discrete_are, solve_discrete_lyapunov
from scipy.optimize import minimize

CAMPAIGN = "scenarios/campaigns/monte-carlo.toml"
DRAG_PER_KG = 0.34
"""Linear drag per kg (N s/m/kg) of the Monte Carlo campaign."""
GUST_STD = 0.3
"""Gust velocity std per axis (m/s) of the campaign: acceleration std DRAG_PER_KG * GUST_STD."""
GUST_TAU = 0.5
NOISE = 5e-4
BASES = ("circle", "default", "helix", "line", "figure-eight", "viviani", "spline", "parametric", "surface")

# state layout of the sampled loop
P1, P2, A, J, D = range(5)


@dataclass(frozen=True)
class Loop:
    """Sampled closed loop ``S_{k+1} = F S_k + G v_k``, ``v`` white with covariance ``W`` (the
    discretized process noise of the gust, then the measurement noise); ``S[1]`` is the speed error."""

    F: np.ndarray
    G: np.ndarray
    W: np.ndarray
    u_row: np.ndarray | None  # u_k as a row of S_k (None: no input in the state)


def _plant(dt: float, tau: float, drag: float, sigma_a: float, slow: tuple[float, float] | None = None):
    """Sampled plant ``(Phi, Gam, Qd)`` of the state ``(p1, p2, a, j, d)``; with ``slow = (std, tau_s)``
    a sixth state, a slow Ornstein-Uhlenbeck acceleration term (a stand-in for the constant ones:
    step wind, mass mismatch) entering like ``d``."""
    n = 5 if slow is None else 6
    Ac = np.zeros((n, n))
    Ac[P1, P2] = 1.0
    Ac[P2, P2] = -drag
    Ac[P2, A] = 1.0
    Ac[P2, D] = 1.0
    Ac[A, J] = 1.0
    Ac[D, D] = -1.0 / tau
    if slow is not None:
        Ac[P2, 5] = 1.0
        Ac[5, 5] = -1.0 / slow[1]
    Bu = np.zeros(n)
    Bu[J] = 1.0
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = Ac
    M[:n, n] = Bu
    E = expm(M * dt)
    Phi, Gam = E[:n, :n], E[:n, n]
    # Van Loan: covariance of the process noise over one sample (white noise on d', 2 sigma^2 / tau)
    Qc = np.zeros((n, n))
    Qc[D, D] = 2.0 * sigma_a**2 / tau
    if slow is not None:
        Qc[5, 5] = 2.0 * slow[0] ** 2 / slow[1]
    V = np.zeros((2 * n, 2 * n))
    V[:n, :n] = -Ac
    V[:n, n:] = Qc
    V[n:, n:] = Ac.T
    EV = expm(V * dt)
    Qd = EV[n:, n:].T @ EV[:n, n:]
    return Phi, Gam, 0.5 * (Qd + Qd.T)


def loop(law: str, lam: float = DEFAULT_LAMBDA, k: float = DEFAULT_K, dt: float = 0.002,
         tau: float = GUST_TAU, drag: float = DRAG_PER_KG, sigma_a: float = DRAG_PER_KG * GUST_STD,
         noise: float = NOISE, a=None, gamma=None) -> Loop:
    """The sampled loop of ``law`` (``"observer"`` or ``"state"``), closed-loop poles all at ``-lam``
    (or the coefficients ``gamma``), observer polynomial ``a`` (default ``(p + 1)^5``) scaled by ``k``,
    gust std ``sigma_a`` (m/s^2), measurement noise std ``noise`` (m)."""
    g1, g2, g3, g4 = gamma_from_poles(lam=lam) if gamma is None else gamma
    Phi, Gam, Qd = _plant(dt, tau, drag, sigma_a)
    if law == "state":
        # S = (p1, p2, a, j, d, u); u_{k+1} = -K x_{k+1}
        K = np.array([g1, g2, g3, g4, 0.0])
        F = np.zeros((6, 6))
        F[:5, :5] = Phi
        F[:5, 5] = Gam
        F[5] = -K @ F[:5]
        G_ = np.zeros((6, 5))
        G_[:5, :5] = np.eye(5)
        G_[5, :5] = -K
        return Loop(F, G_, Qd, np.eye(6)[5])
    if law != "observer":
        raise ValueError(f"law: expected 'observer' or 'state', got {law!r}")
    Ad, By0, By1, Bu = discretize_foh(observer_coefficients() if a is None else a, k, dt)
    # S = (p1, p2, a, j, d, z1..z5, y, u): n = 12; inputs (w (5), n (1))
    n = 12
    F = np.zeros((n, n))
    G_ = np.zeros((n, 6))
    F[:5, :5] = Phi
    F[:5, 11] = Gam
    G_[:5, :5] = np.eye(5)
    # y_{k+1} = p1_{k+1} + noise n_{k+1}
    F[10] = F[P1]
    G_[10] = G_[P1]
    G_[10, 5] = noise
    # z_{k+1} = Ad z_k + By0 y_k + By1 y_{k+1} + Bu u_k
    F[5:10, 5:10] = Ad
    F[5:10, 10] += By0
    F[5:10, 11] += Bu
    F[5:10] += np.outer(By1, F[10])
    G_[5:10] += np.outer(By1, G_[10])
    # u_{k+1} = -z5 - g1 y - g2 z2 - g3 z3 - g4 z4 (at k + 1)
    c = np.zeros(n)
    c[9], c[10], c[6], c[7], c[8] = -1.0, -g1, -g2, -g3, -g4
    F[11] = c @ F
    G_[11] = c @ G_
    W = np.zeros((6, 6))
    W[:5, :5] = Qd
    W[5, 5] = 1.0
    return Loop(F, G_, W, np.eye(n)[11])


def kalman_bound(dt: float = 0.002, tau: float = GUST_TAU, drag: float = DRAG_PER_KG,
                 sigma_a: float = DRAG_PER_KG * GUST_STD, noise: float = NOISE) -> Loop:
    """Lower bound for ANY causal controller measuring the position only: the steady-state Kalman
    filter's posterior error of the speed, for the plant ``p1'' = d - c p1' + (known control)`` with
    the gust model ``d`` itself known to the filter and ``y = p1 + noise`` at every sample. A
    controller that cancelled the estimated speed error and disturbance instantly, with unlimited
    force, would leave exactly this error: the returned loop is the error's dynamics."""
    Phi5, _, Q5 = _plant(dt, tau, drag, sigma_a)
    keep = [P1, P2, D]
    Phi, Q = Phi5[np.ix_(keep, keep)], Q5[np.ix_(keep, keep)]
    H = np.array([[1.0, 0.0, 0.0]])
    R = np.array([[noise**2]])
    Pm = solve_discrete_are(Phi.T, H.T, Q + 1e-30 * np.eye(3), R)
    K = Pm @ H.T / (H @ Pm @ H.T + R)
    IKH = np.eye(3) - K @ H
    G_ = np.zeros((3, 4))
    G_[:, :3] = IKH
    G_[:, 3] = -K[:, 0] * noise
    W = np.zeros((4, 4))
    W[:3, :3] = Q
    W[3, 3] = 1.0
    return Loop(IKH @ Phi, G_, W, None)


def _closed_kalman(Phi: np.ndarray, Gam: np.ndarray, Qd: np.ndarray, Kf: np.ndarray, Kc: np.ndarray,
                   noise: float) -> Loop:
    """Loop of the plant ``(Phi, Gam, Qd)`` with a current-estimate filter of gain ``Kf`` on ``y = p1 +
    noise`` (its model the plant itself) and the control ``u = -Kc xhat``: ``S = (x, xhat)``."""
    n = len(Phi)
    H = np.zeros((1, n))
    H[0, P1] = 1.0
    B = Gam[:, None]
    Kf = Kf.reshape(n, 1)
    F = np.zeros((2 * n, 2 * n))
    G_ = np.zeros((2 * n, n + 1))
    F[:n, :n] = Phi
    F[:n, n:] = -B @ Kc[None, :]
    G_[:n, :n] = np.eye(n)
    # xhat+ = (I - Kf H)(Phi xhat + B u) + Kf (H (Phi x + B u + w) + noise)
    F[n:, :n] = Kf @ H @ Phi
    F[n:, n:] = (np.eye(n) - Kf @ H) @ Phi - B @ Kc[None, :]
    G_[n:, :n] = Kf @ H
    G_[n:, n] = Kf[:, 0] * noise
    W = np.zeros((n + 1, n + 1))
    W[:n, :n] = Qd
    W[n, n] = 1.0
    u_row = np.zeros(2 * n)
    u_row[n:] = -Kc
    return Loop(F, G_, W, u_row)


def _kalman_gain(Phi: np.ndarray, Q: np.ndarray, noise: float) -> np.ndarray:
    """Steady-state gain of the current-estimate Kalman filter on ``y = p1 + noise``. ``a`` and ``j``
    are known to the law (integrals of its own input): a tiny process noise on them (1e-6 of the
    gust's per sample) only makes the filter's zero error of them decay instead of stay."""
    n = len(Phi)
    H = np.zeros((1, n))
    H[0, P1] = 1.0
    Q = Q.copy()
    Q[A, A] += 1e-6 * Q[D, D]
    Q[J, J] += 1e-6 * Q[D, D]
    Pm = solve_discrete_are(Phi.T, H.T, Q + 1e-30 * np.eye(n), np.array([[noise**2]]))
    return (Pm @ H.T / (H @ Pm @ H.T + noise**2))[:, 0]


def gust_kalman_law(lam: float = DEFAULT_LAMBDA, dt: float = 0.002, sigma_a: float = DRAG_PER_KG * GUST_STD,
                    noise: float = NOISE) -> Loop:
    """Candidate (b), the estimator alone shaped like the gust: the steady-state Kalman filter of the
    plant ``(p1, p2, a, j, d)`` with the OU gust (designed for the campaign's gust and noise), its
    estimate mapped to the law's coordinates ``z = (p1, p2, a + d, j - d / tau, d / tau^2)`` (the
    derivatives of ``p1`` and the expected lumped term ``d''``) and the law's control ``u = -z5 - g1 p1 -
    g2 z2 - g3 z3 - g4 z4``."""
    Phi, Gam, Qd = _plant(dt, GUST_TAU, DRAG_PER_KG, sigma_a)
    _, _, Qm = _plant(dt, GUST_TAU, DRAG_PER_KG, DRAG_PER_KG * GUST_STD)
    g1, g2, g3, g4 = gamma_from_poles(lam=lam)
    tau = GUST_TAU
    T = np.array([[1, 0, 0, 0, 0], [0, 1, 0, 0, 0], [0, 0, 1, 0, 1], [0, 0, 0, 1, -1 / tau], [0, 0, 0, 0, 1 / tau**2]])
    Kc = np.array([g1, g2, g3, g4, 1.0]) @ T
    return _closed_kalman(Phi, Gam, Qd, _kalman_gain(Phi, Qm, NOISE), Kc, noise)


SLOW = (1.0, 50.0)
"""The slow acceleration term of the LQG design (std m/s^2, time constant s): it gives the design
the rejection of the constant disturbances that the law's lumped term has (the LQG of the gust
alone would leave a constant force's deviation)."""


def lqg_law(rho: float, dt: float = 0.002, sigma_a: float = DRAG_PER_KG * GUST_STD, noise: float = NOISE) -> Loop:
    """A law of another structure: the LQG of the channel (steady-state Kalman filter of ``(p1, p2, a,
    j, d, slow)``, LQR of ``E[4 p1^2 + p2^2 + rho u^2]``), designed for the campaign's gust and noise
    and the slow term :data:`SLOW`; flown on the plant with the gust ``sigma_a`` and noise ``noise``
    (no slow term)."""
    Phi, Gam, Qd = _plant(dt, GUST_TAU, DRAG_PER_KG, sigma_a, slow=(0.0, SLOW[1]))
    _, _, Qm = _plant(dt, GUST_TAU, DRAG_PER_KG, DRAG_PER_KG * GUST_STD, slow=SLOW)
    n = len(Phi)
    Qx = np.zeros((n, n))
    Qx[P1, P1], Qx[P2, P2] = 4.0, 1.0
    B = Gam[:, None]
    P = solve_discrete_are(Phi, B, Qx + 1e-12 * np.eye(n), np.array([[rho]]))
    Kc = np.linalg.solve(rho + B.T @ P @ B, B.T @ P @ Phi)[0]
    return _closed_kalman(Phi, Gam, Qd, _kalman_gain(Phi, Qm, NOISE), Kc, noise)


def _noise_u(lp_noise: Loop) -> float:
    return rms(lp_noise)["u"]


def _bisect_log(f, target: float, lo: float, hi: float, increasing: bool, steps: int = 40) -> float:
    """x in [lo, hi] (log scale) with f(x) = target, f monotone."""
    for _ in range(steps):
        mid = math.sqrt(lo * hi)
        if (f(mid) < target) == increasing:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def butterworth_a(radius: float) -> tuple:
    """Observer polynomial of the chain's steady-state Kalman filter with a random-walk lumped term
    (process noise at the snap level only, position measured): the Butterworth pattern of order 5,
    poles ``radius exp(i pi (4 + 2 m) / 10)`` (m = 0..4), for ``k = 1``."""
    return observer_coefficients([radius * complex(math.cos(t), math.sin(t))
                                  for t in (math.pi * (6 + 2 * m) / 10 for m in range(5))])


def shaped_a(u_budget: float, zeta_min: float, k: float = DEFAULT_K, lam: float = DEFAULT_LAMBDA) -> tuple:
    """Candidate (a): the observer polynomial (same structure, gain vector ``k^i a_i``) minimising the
    speed-error RMS of the loop (gust and noise), with the noise's RMS of ``u`` and of ``a`` at most
    ``u_budget`` times those of ``(p + 1)^5``, every observer pole damped by at least ``zeta_min`` and
    none slower than ``1.5 lam`` (the lumped estimate settles faster than the closed loop).
    Nelder-Mead on log a from the binomial and the Butterworth pattern at the budget (the better of
    the two), deterministic."""
    ref = rms(loop("observer", lam=lam, k=k, sigma_a=0.0))

    def cost(th: np.ndarray) -> float:
        a = np.exp(th)
        roots = k * np.roots(np.concatenate(([1.0], a)))
        if np.any(roots.real >= 0):
            return 1e6
        speed = rms(loop("observer", lam=lam, k=k, a=a))["speed"]
        if not math.isfinite(speed):
            return 1e6
        rn = rms(loop("observer", lam=lam, k=k, a=a, sigma_a=0.0))
        zeta = float(np.min(-roots.real / np.abs(roots)))
        slow = float(np.min(np.abs(roots)))
        over = (max(0.0, rn["u"] / (u_budget * ref["u"]) - 1.0) ** 2 + max(0.0, rn["a"] / (u_budget * ref["a"]) - 1.0) ** 2
                + max(0.0, zeta_min - zeta) ** 2 + max(0.0, 1.0 - slow / (1.5 * lam)) ** 2)
        return 1e3 * speed + 1e5 * over

    best = None
    for family in (lambda r: observer_coefficients([-r] * 5), butterworth_a):  # starts at the budget
        r = _bisect_log(lambda r, f=family: rms(loop("observer", lam=lam, k=k, a=f(r), sigma_a=0.0))["u"],
                        u_budget * ref["u"], 0.3, 3.0, increasing=True)
        th = np.log(np.asarray(family(r)))
        for _ in range(2):
            th = minimize(cost, th, method="Nelder-Mead", options={"maxiter": 3000, "xatol": 1e-5, "fatol": 1e-6}).x
        if best is None or cost(th) < cost(best):
            best = th
    return tuple(float(v) for v in np.exp(best))


def rms(lp: Loop) -> dict[str, float]:
    """Stationary RMS of the speed error p2 (m/s), the model acceleration a (m/s^2), the jerk j (m/s^3:
    g times the attitude rate in the horizontal channels) and u (m/s^4)."""
    if np.max(np.abs(np.linalg.eigvals(lp.F))) >= 1.0:
        return {"speed": math.inf, "a": math.inf, "j": math.inf, "u": math.inf}
    P = solve_discrete_lyapunov(lp.F, lp.G @ lp.W @ lp.G.T)
    if lp.u_row is None:
        return {"speed": math.sqrt(P[P2, P2]), "a": math.nan, "j": math.nan, "u": math.nan}
    return {"speed": math.sqrt(P[P2, P2]), "a": math.sqrt(P[A, A]), "j": math.sqrt(P[J, J]),
            "u": math.sqrt(lp.u_row @ P @ lp.u_row)}


def _pole_pairs(th: np.ndarray) -> list[complex]:
    """Two complex pole pairs from ``(log r, logit zeta)`` twice."""
    out = []
    for lr, lz in ((th[0], th[1]), (th[2], th[3])):
        r, z = math.exp(lr), 1.0 / (1.0 + math.exp(-lz))
        w = r * math.sqrt(max(1.0 - z * z, 0.0))
        out += [complex(-r * z, w), complex(-r * z, -w)]
    return out


def retuned_gains(u_k: float, a_k: float, j_budget: float | None = None, slowest: float = 2.0,
                  rounds: int = 5) -> tuple[tuple, tuple]:
    """The whole law retuned for this loop, ``(a, gamma)`` at k = 30: the observer polynomial and the
    closed-loop poles together minimising the speed-error RMS (gust and noise), with the noise's RMS of
    ``u`` at most that of ``(p + 1)^5`` at k = ``u_k``, of ``a`` at most that at k = ``a_k``, and (given
    ``j_budget``) of the jerk at most ``j_budget`` times that of the law (k = 30, poles -4): the
    attitude-rate noise, which the linear loop does not charge for (docs/robustness.md "Retuning the
    whole law"). Closed-loop poles: two pairs, none slower than ``-slowest``, damping >= 0.5; observer
    poles damped >= 0.5 and no slower than 1.5 times the fastest closed-loop pole. Nelder-Mead from
    ``(p + 1)^5`` at k = ``u_k`` and poles near -4, deterministic."""
    law = rms(loop("observer", sigma_a=0.0))
    u_ref = rms(loop("observer", k=u_k, sigma_a=0.0))["u"]
    a_ref = rms(loop("observer", k=a_k, sigma_a=0.0))["a"]

    def design(th: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[complex]]:
        poles = _pole_pairs(th[5:9])
        c = np.real(np.poly(poles))
        return np.exp(th[:5]), np.array([c[4], c[3], c[2], c[1]]), poles

    def cost(th: np.ndarray) -> float:
        a, gamma, poles = design(th)
        pen = sum(max(0.0, slowest + p.real) ** 2 + max(0.0, 0.5 + p.real / abs(p)) ** 2 for p in poles)
        roots = DEFAULT_K * np.roots(np.concatenate(([1.0], a)))
        pen += (max(0.0, 1.0 - np.min(np.abs(roots)) / (1.5 * max(abs(p) for p in poles))) ** 2
                + max(0.0, 0.5 - float(np.min(-roots.real / np.abs(roots)))) ** 2)
        speed = rms(loop("observer", a=a, gamma=gamma))["speed"]
        if not math.isfinite(speed):
            return 1e6
        rn = rms(loop("observer", a=a, gamma=gamma, sigma_a=0.0))
        over = max(0.0, rn["u"] / u_ref - 1.0) ** 2 + max(0.0, rn["a"] / a_ref - 1.0) ** 2
        if j_budget is not None:
            over += max(0.0, rn["j"] / (j_budget * law["j"]) - 1.0) ** 2
        return 1e3 * speed + 1e5 * (over + pen)

    k0 = u_k / DEFAULT_K
    a_start = np.array(observer_coefficients()) * np.array([k0**i for i in range(1, 6)])
    th = np.concatenate([np.log(a_start), [math.log(4.0), 2.0, math.log(4.0), 0.0]])
    for _ in range(rounds):
        th = minimize(cost, th, method="Nelder-Mead", options={"maxiter": 6000, "xatol": 1e-6, "fatol": 1e-7}).x
    a, gamma, _ = design(th)
    return tuple(float(v) for v in a), tuple(float(v) for v in gamma)


def _sqrt_psd(P: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(0.5 * (P + P.T))
    return V * np.sqrt(np.clip(w, 0.0, None))


def max_speed_error(lp: Loop, window: float, dt: float = 0.002, runs: int = 400, seed: int = 0) -> np.ndarray:
    """Max |p2| over ``window`` s of the stationary loop, ``runs`` seeded realisations (m/s)."""
    rng = np.random.default_rng(seed)
    P = solve_discrete_lyapunov(lp.F, lp.G @ lp.W @ lp.G.T)
    Ls = _sqrt_psd(P)
    W = lp.W
    Lw = _sqrt_psd(W)
    S = rng.standard_normal((runs, len(P))) @ Ls.T
    Ft, Gt = lp.F.T, (lp.G @ Lw).T
    peak = np.abs(S[:, P2])
    for _ in range(round(window / dt)):
        S = S @ Ft + rng.standard_normal((runs, W.shape[0])) @ Gt
        np.maximum(peak, np.abs(S[:, P2]), out=peak)
    return peak


def step_and_turn(law: str, dt: float = 0.002, omegas: tuple[float, ...] = (1.0, 2.2)) -> tuple[float, list[float]]:
    """(peak |speed error| per m/s^2 of an along-path acceleration step, |H(j omega)| of the speed
    error per m/s^2 of a sinusoidal along-path acceleration at each ``omega`` rad/s: a fixed wind
    seen from a path whose heading turns at omega). No gust, no noise; ``d`` held over each sample."""
    lp = loop(law, dt=dt, tau=1e12, sigma_a=0.0, noise=0.0)
    n = lp.F.shape[0]
    x = np.zeros(n)
    x[D] = 1.0
    peak = 0.0
    for _ in range(int(10.0 / dt)):
        x = lp.F @ x
        peak = max(peak, abs(x[P2]))
    B = lp.F[:, D].copy()
    B[D] = 0.0
    Fo = lp.F.copy()
    Fo[:, D] = 0.0
    Fo[D, D] = 0.0
    gains = [abs(np.linalg.solve(np.exp(1j * w * dt) * np.eye(n) - Fo, B)[P2]) for w in omegas]
    return peak, gains


def _bases() -> dict[str, dict]:
    files = {p.stem: p for p in example_scenario_paths()}
    out = {}
    for name in BASES:
        data = tomllib.loads(files[name].read_text())
        sim, obj = data["simulation"], data.get("objective", {})
        out[name] = {"speed": float(data["reference"]["speed"]),
                     "window": float(sim["duration"]) - float(obj.get("transient", 0.0)),
                     "vehicle": data.get("vehicle", {}).get("preset", "crazyflie")}
    return out


def force_fraction(u_rms: float, a_rms: float, vehicle: str) -> tuple[float, float]:
    """(horizontal, vertical) RMS rotor-force fluctuation as a fraction of the hover force per rotor."""
    v = preset(vehicle)
    hover = v.m * G / 4.0
    horizontal = (u_rms / G) * v.J0 / (4.0 * v.l_arm) / hover
    vertical = v.m * a_rms / 4.0 / hover
    return horizontal, vertical


def _fmt_p(x: np.ndarray, bound: float) -> str:
    return f"{100.0 * float(np.mean(x <= bound)):5.1f} %"


def table_laws(runs: int) -> None:
    bases = _bases()
    print("1. Speed error of the linear loop per base scenario (gust 0.3 m/s per axis through 0.34 N s/m/kg:"
          f" sigma_a = {DRAG_PER_KG * GUST_STD:.3f} m/s^2, tau = {GUST_TAU} s; noise 0.5 mm; poles -4, k = 30, 500 Hz)")
    print("   RMS in mm/s; P(max over the scored window <= 2 % / 5 % V*), linear Monte Carlo, "
          f"{runs} runs")
    cases = (("observer, gust + noise", "observer", 1.0, 1.0), ("observer, gust only", "observer", 1.0, 0.0),
             ("observer, noise only", "observer", 0.0, 1.0), ("state feedback, gust", "state", 1.0, 0.0))
    print(f"   {'case':26s} {'RMS':>7s}  " + "  ".join(f"{b:>16s}" for b in bases))
    for label, law, gust, noise in cases + (("bound: Kalman, any law", "bound", 1.0, 1.0),):
        if law == "bound":
            lp = kalman_bound()
        else:
            lp = loop(law, sigma_a=gust * DRAG_PER_KG * GUST_STD, noise=noise * NOISE)
        r = rms(lp)
        cells = []
        cache: dict[float, np.ndarray] = {}
        for b in bases.values():
            w = b["window"]
            if w not in cache:
                cache[w] = max_speed_error(lp, w, runs=runs)
            peak = cache[w]
            cells.append(f"{_fmt_p(peak, 0.02 * b['speed'])}/{_fmt_p(peak, 0.05 * b['speed'])}")
        print(f"   {label:26s} {1e3 * r['speed']:7.2f}  " + "  ".join(f"{c:>16s}" for c in cells))
    print("   V* (m/s), window (s): " + ", ".join(f"{n} {b['speed']:g}/{b['window']:g}" for n, b in bases.items()))
    print()
    print("2. Step wind (along-path acceleration step, per m/s^2; 2.5 m/s through 0.34 N s/m/kg = 0.85 m/s^2)")
    for law in ("observer", "state"):
        peak, (h1, h2) = step_and_turn(law)
        print(f"   {law:9s} peak speed error of a step {1e3 * peak:7.2f} mm/s per m/s^2 ({1e3 * 0.85 * peak:6.2f} mm/s at"
              f" 0.85); turning wind |H| at 1 rad/s {1e3 * h1:7.2f}, at 2.2 rad/s {1e3 * h2:7.2f} mm/s per m/s^2")


def table_gains(runs: int, speed: float, window: float, vehicle: str) -> None:
    print(f"3. Observer law: gains vs the 2 % bound at V* = {speed:g} m/s ({1e3 * 0.02 * speed:.1f} mm/s), window"
          f" {window:g} s, and what the 0.5 mm noise costs ({vehicle}: rotor-force RMS / hover, horizontal channel"
          " via attitude, vertical via thrust)")
    print(f"   {'poles':>5s} {'k':>5s} {'RMS gust':>9s} {'RMS noise':>9s} {'RMS both':>9s} {'P(2 %) gust':>12s}"
          f" {'P(2 %) both':>12s} {'P(5 %) both':>12s} {'dF/hover h':>11s} {'dF/hover v':>11s}")
    kb = kalman_bound()
    print(f"   bound (Kalman, any law, unlimited force): RMS {1e3 * rms(kb)['speed']:.2f} mm/s,"
          f" P(2 %) {_fmt_p(max_speed_error(kb, window, runs=runs), 0.02 * speed)}")
    for lam in (4.0, 6.0):
        for k in (30.0, 40.0, 50.0, 60.0, 90.0):
            if k < 5 * lam:
                continue
            lg = loop("observer", lam=lam, k=k, noise=0.0)
            ln = loop("observer", lam=lam, k=k, sigma_a=0.0)
            lb = loop("observer", lam=lam, k=k)
            rg, rn, rb = rms(lg), rms(ln), rms(lb)
            if not math.isfinite(rb["speed"]):
                print(f"   {lam:5g} {k:5g}  unstable")
                continue
            pg = max_speed_error(lg, window, runs=runs)
            pb = max_speed_error(lb, window, runs=runs)
            fh, fv = force_fraction(rn["u"], rn["a"], vehicle)
            print(f"   {-lam:5g} {k:5g} {1e3 * rg['speed']:8.2f}  {1e3 * rn['speed']:8.2f}  {1e3 * rb['speed']:8.2f}"
                  f"  {_fmt_p(pg, 0.02 * speed):>11s}  {_fmt_p(pb, 0.02 * speed):>11s}  {_fmt_p(pb, 0.05 * speed):>11s}"
                  f"  {100 * fh:9.1f} % {100 * fv:9.1f} %")


def table_shapes(runs: int) -> None:
    """4. The estimator's shape at equal noise cost (the noise's RMS of u, i.e. of the rotor forces)."""
    print("4. Estimator shape at the noise cost of (p + 1)^5 at k = 30 / 40 / 50 (noise RMS of u equal): gust + noise,"
          " poles -4 unless the law is the LQG")
    print(f"   {'design':44s} {'RMS gust/noise/both':>20s} {'P(2%) 1 m/s':>11s} {'P(2%) helix':>11s}"
          f" {'P(5%) fig-8':>11s} {'dF/hover cf / 1 kg':>19s}  observer poles (rad/s)")

    def row(label: str, make, poles: str = "") -> None:
        lg, ln, lb = make({"noise": 0.0}), make({"sigma_a": 0.0}), make({})
        rg, rn, rb = rms(lg), rms(ln), rms(lb)
        p10 = max_speed_error(lb, 10.0, runs=runs)
        p20 = max_speed_error(lb, 20.0, runs=runs)
        cf, _ = force_fraction(rn["u"], rn["a"], "crazyflie")
        kg, _ = force_fraction(rn["u"], rn["a"], "one_kg")
        print(f"   {label:44s} {1e3 * rg['speed']:6.2f} {1e3 * rn['speed']:6.2f} {1e3 * rb['speed']:6.2f}"
              f" {_fmt_p(p10, 0.02):>11s} {_fmt_p(p10, 0.03):>11s} {_fmt_p(p20, 0.05 * 0.45):>11s}"
              f" {100 * cf:8.1f} % {100 * kg:6.1f} %  {poles}")

    def poles_of(a, k: float) -> str:
        r = np.sort_complex(k * np.roots(np.concatenate(([1.0], a))))
        r = r[r.imag >= -1e-9]
        return ", ".join(f"{z.real:.1f}" if abs(z.imag) < 1e-2 * abs(z) else f"{z.real:.1f}+-{abs(z.imag):.1f}j" for z in r)

    u30 = _noise_u(loop("observer", sigma_a=0.0))
    for k in (30.0, 40.0, 50.0):
        target = _noise_u(loop("observer", k=k, sigma_a=0.0))
        row(f"(p + 1)^5, k = {k:g} (the law's family)", lambda kw, k=k: loop("observer", k=k, **kw),
            poles_of(observer_coefficients(), k))
        budget = target / u30
        radius = _bisect_log(lambda r: _noise_u(loop("observer", a=butterworth_a(r), sigma_a=0.0)), target,
                             0.3, 3.0, increasing=True)
        ab = butterworth_a(radius)
        row("(a) chain Kalman filter (Butterworth), k = 30", lambda kw, a=ab: loop("observer", a=a, **kw),
            poles_of(ab, DEFAULT_K) + f"; a = ({', '.join(f'{v:.4f}' for v in ab)})")
        for zeta in (0.5, 0.0) if k < 50.0 else ():
            a = shaped_a(budget, zeta)
            row(f"(a) L optimised, damping >= {zeta:g}, k = 30", lambda kw, a=a: loop("observer", a=a, **kw),
                poles_of(a, DEFAULT_K) + f"; a = ({', '.join(f'{v:.4f}' for v in a)})")
        if k == 30.0:
            row("(b) gust Kalman filter + the law's control", lambda kw: gust_kalman_law(**kw))
        rho = _bisect_log(lambda r: _noise_u(lqg_law(r, sigma_a=0.0)), target, 1e-14, 1e-6, increasing=False)
        row(f"LQG of the channel (another law), rho = {rho:.2g}", lambda kw, rho=rho: lqg_law(rho, **kw))


RETUNED = {"rotor-force cost of k = 40": {"u_k": 40.0, "a_k": 40.0},
           "k = 40's, thrust k = 30's, attitude rate <= 1.5x": {"u_k": 40.0, "a_k": 30.0, "j_budget": 1.5}}
"""The two retuned designs of table 5 (``retuned_gains`` arguments), flown by bench/gust_retuned.toml."""


def table_retune(runs: int) -> None:
    """5. The whole law retuned (observer polynomial and closed-loop poles), :func:`retuned_gains`."""
    print("5. The law retuned for the gust (observer a(p) at k = 30 and the closed-loop poles together), gust + noise")
    print(f"   {'design':50s} {'RMS gust/noise/both':>20s} {'P(2%) 1 m/s':>11s} {'P(5%) fig-8':>11s}"
          f" {'rate noise':>10s} {'dF/hover cf / 1 kg':>19s}")
    designs = {"the law: (p + 1)^5, k = 30, poles -4": (observer_coefficients(), gamma_from_poles(lam=DEFAULT_LAMBDA))}
    designs |= {label: retuned_gains(**kw) for label, kw in RETUNED.items()}
    for label, (a, gamma) in designs.items():
        lg, ln, lb = (loop("observer", a=a, gamma=gamma, **kw) for kw in ({"noise": 0.0}, {"sigma_a": 0.0}, {}))
        rg, rn, rb = rms(lg), rms(ln), rms(lb)
        p10, p20 = max_speed_error(lb, 10.0, runs=runs), max_speed_error(lb, 20.0, runs=runs)
        cf, _ = force_fraction(rn["u"], rn["a"], "crazyflie")
        kg, _ = force_fraction(rn["u"], rn["a"], "one_kg")
        print(f"   {label:50s} {1e3 * rg['speed']:6.2f} {1e3 * rn['speed']:6.2f} {1e3 * rb['speed']:6.2f}"
              f" {_fmt_p(p10, 0.02):>11s} {_fmt_p(p20, 0.05 * 0.45):>11s} {rn['j'] / G:6.3f} rad/s"
              f" {100 * cf:8.1f} % {100 * kg:6.1f} %")
        cl = np.roots(np.array([1.0, gamma[3], gamma[2], gamma[1], gamma[0]]))
        print(f"      a = ({', '.join(repr(v) for v in a)}), gamma = ({', '.join(repr(v) for v in gamma)});"
              f" closed-loop poles {', '.join(f'{z:.2f}' for z in cl)}")


def table_campaigns(dirs: list[str]) -> None:
    import pyarrow.parquet as pq

    for d in dirs:
        t = pq.read_table(f"{d}/flights.parquet").to_pandas()
        keys = [c for c in ("controller.type", "controller.k", "gust", "noise", "design") if c in t.columns]
        print(f"campaign {d}: {len(t)} flights; met (5) / wide per base scenario, grouped by {keys or 'nothing'}")
        groups = t.groupby(keys) if keys else [((), t)]
        for key, g in groups:
            cells = []
            for b in BASES:
                s = g[g["base"] == b]
                cells.append(f"{b} {int(s['objective_5_met'].sum())}/{int(s['wide_met'].sum())}/{len(s)}")
            tot = f"all {int(g['objective_5_met'].sum())}/{int(g['wide_met'].sum())}/{len(g)}, diverged {int(g['diverged'].sum())}"
            print(f"  {dict(zip(keys, key if isinstance(key, tuple) else (key,), strict=False))}: {tot}")
            print("    " + "; ".join(cells))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=200, help="linear Monte Carlo runs per figure (default 200)")
    ap.add_argument("--campaign", nargs="*", default=[], help="campaign output folders to tabulate")
    ap.add_argument("--no-analysis", action="store_true", help="only the campaign tables")
    ap.add_argument("--shapes", action="store_true",
                    help="also table 4, the estimator shape at equal noise cost (about 90 s of CPU with OMP_NUM_THREADS=1)")
    ap.add_argument("--retune", action="store_true",
                    help="also table 5, the law retuned for the gust (about 20 min of CPU with OMP_NUM_THREADS=1)")
    args = ap.parse_args(argv)
    if not args.no_analysis:
        table_laws(args.runs)
        print()
        table_gains(args.runs, 0.45, 20.0, "crazyflie")
        print()
        table_gains(args.runs, 1.0, 10.0, "crazyflie")
        print()
        if args.shapes:
            table_shapes(args.runs)
            print()
        if args.retune:
            table_retune(args.runs)
            print()
    table_campaigns(args.campaign)


if __name__ == "__main__":
    main()
