"""The along-path channel's LQG (R16, beyond the paper): the speed criterion of objective (5) under a
random gust, where the vehicle's rotors can afford the noise it costs.

Every miss of the Monte Carlo campaign's objective (5) is its speed criterion |sigma' - V*| <= 2 % V*
under a random gust (docs/robustness.md "The gust and objective (5)'s speed criterion"), and the speed
is the along-path channel's xi^2 alone. Within the paper's structure (a chain observer and eq. 21 on
its estimates) no gain reaches the target (docs/robustness.md, tables 4 and 5); a controller designed
with its estimator does. So that channel gets an LQG (the cross-track and yaw channels keep the
paper's law, which holds the inertia range and the attitude-rate noise):

* Model, in chain coordinates ``zeta = (y, y', y'', y''', d)`` of the along-path deviation ``y``
  (:func:`continuous_model`): ``y'''' = u + d / tau^2 - c y'''`` with the gust acceleration ``d`` an
  Ornstein-Uhlenbeck process (``tau`` = ``AP_TAU`` 0.5 s, ``GUST_ACC`` = 0.102 m/s^2 RMS: the campaign's
  0.3 m/s through ``c`` = ``AP_DRAG`` 0.34 N s/m per kg), a white jerk walk ``JERK_WALK`` for what the
  model misses at the snap level (mass and inertia mismatch times the commanded snap; without it the
  estimate's model acceleration drifted against a slow disturbance term and a flight diverged), the
  position measured with ``DESIGN_NOISE`` (0.5 mm). ``d / tau^2 - c y'''`` is the law's lumped term.
* Estimator: the steady-state current-estimate Kalman filter of that model; feedback: the LQR of
  ``E[4 y^2 + y'^2 + RHO u^2]``; ``RHO`` sets the noise's RMS of ``u`` to that of ``(p + 1)^5`` at
  k = 50 at 500 Hz (``bench.gust_limit``; the Crazyflie 16.5 % of hover per rotor, the 1 kg preset 96 %).
* Rule (:func:`along_path_gains`): taken with the default gains when the sensor is the design's (at
  most 0.5 mm declared), its rotor-force cost is within ``ROTOR_NOISE_BUDGET`` (20 % of hover) and the
  flight's heading rate stays within ``TURN_RATE_MAX`` (3.5 rad/s: the LQG's attitude jitter couples into
  the yaw at high heading rates; the figure-eight with 0.5 mm of noise at 1.7 / 1.8 / 2 m/s, up to 3.8 /
  4 / 4 rad/s, missed the 1 degree yaw bound with 1.69 / 2.38 / 3.49 degrees where the law keeps 0.36 /
  0.45 / 0.62, at 1.5 m/s, 3.3 rad/s, 0.56); else the channel flies the law alone.

In flight (docs/architecture.md steps 6 and 7f, :class:`AlongPathLQG`) the LQG is an addition to the
law: the law's observer stays ``z[0]`` (the gate, blind flight, re-acquisition, re-sync and the inertia
estimate run on it), the LQG's state is kept as ``e = zeta - (z[0][0..3], 0)`` so that it takes every
reference shift with ``z[0]``, and its share ``ap_mix`` of the along-path control ramps in over
``AP_RAMP`` once ``AP_START`` has passed after the first sample or a rejoin, on good samples with no hold
or re-sync, while ``|beta - 1| <= AP_BAND`` and while its mean-square innovation (``ap_nu``, over
``AP_NU_TAU``) is within ``AP_NU`` times the design's ``nu_s``: a sensor noisier than the design's (the
innovation is the measurement noise to within microns) drives the rotors beyond the budget (flown at 2 mm
with the 0.5 mm design the Crazyflie's rotors saturated and the helix diverged after a 20 ms gap); then,
and on anything else, the channel flies the law alone. The share rises only while the mean-square
innovation is within ``AP_NU_ON`` (1.25) times the design's (held between the two): after a rejoin at 3 m/s
the law's along-path speed still swung by 0.15 m/s when ``AP_START`` had passed, the LQG's estimate lagged
it, and its share ramped in there kicked the vehicle (the surface, 3.2 cm against the law's 0.7 at the
fault matrix's check; 0.1 cm with the gate).
"""

from __future__ import annotations

import math

import numpy as np
from quadpath.control.bandwidth import DESIGN_NOISE
from quadpath.derive.contract import ROBUST
from quadpath.flight.vehicle import G, Vehicle
from scipy.linalg import expm, solve_discrete_are, solve_discrete_lyapunov

AP_TAU = ROBUST["AP_TAU"][0]  # s, the gust's correlation time
AP_DRAG = ROBUST["AP_DRAG"][0]  # 1/s, linear drag per kg
GUST_ACC = AP_DRAG * 0.3  # m/s^2 RMS per axis: the campaign's 0.3 m/s gust through 0.34 N s/m per kg
JERK_WALK = 0.01  # m^2 s^-5: intensity of the white jerk walk (the snap-level model error)
WEIGHTS = (4.0, 1.0)  # LQR weights of y^2 and y'^2
RHO = 2.5598e-12  # LQR weight of u^2: the noise's RMS of u of (p + 1)^5 at k = 50, 500 Hz
ROTOR_NOISE_BUDGET = 0.2  # RMS rotor-force fluctuation from the noise, fraction of the hover force per rotor
TURN_RATE_MAX = 3.5  # rad/s: the highest heading rate V kappa of the flight the rule gives the LQG for
ORDER = 5


def continuous_model() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A (5,5), B (5,), Qc (5,5))`` of ``zeta' = A zeta + B u + w`` in chain coordinates (module
    docstring): the chain y -> y' -> y'' -> y''', ``y'''' = u + d / tau^2 - c y'''``, ``d' = -d / tau``;
    ``Qc`` the white process noise: the gust's ``d'`` (intensity ``2 GUST_ACC^2 / tau``; it enters
    ``y''`` with gain 1 and ``y'''`` with ``-(1 / tau + c)``) and the jerk walk (``y'''``)."""
    tau, c = AP_TAU, AP_DRAG
    A = np.zeros((ORDER, ORDER))
    A[0, 1] = A[1, 2] = A[2, 3] = 1.0
    A[3, 3] = -c
    A[3, 4] = 1.0 / tau**2
    A[4, 4] = -1.0 / tau
    B = np.zeros(ORDER)
    B[3] = 1.0
    gd = np.array([0.0, 0.0, 1.0, -(1.0 / tau + c), 1.0])
    gj = np.array([0.0, 0.0, 0.0, 1.0, 0.0])
    Qc = (2.0 * GUST_ACC**2 / tau) * np.outer(gd, gd) + JERK_WALK * np.outer(gj, gj)
    return A, B, Qc


def model(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi (5,5), Gam (5,))`` of ``zeta_k = Phi zeta_{k-1} + Gam u_{k-1}``, ``u`` held over the sample
    (expm of the 6x6 augmented matrix; C: ``qp_observer_tables``)."""
    A, B, _ = continuous_model()
    M = np.zeros((ORDER + 1, ORDER + 1))
    M[:ORDER, :ORDER] = A
    M[:ORDER, ORDER] = B
    E = expm(M * dt)
    return E[:ORDER, :ORDER], E[:ORDER, ORDER]


def design(dt: float, noise: float = DESIGN_NOISE, rho: float = RHO) -> tuple[tuple, tuple, float]:
    """``(kf, kc, nu)``: the steady-state current-estimate Kalman gain for ``y`` measured with ``noise`` m
    RMS, the LQR feedback ``u = -kc . zeta`` (module docstring) and the innovation variance ``nu``
    (m^2), at sample time ``dt``."""
    A, _B, Qc = continuous_model()
    Phi, Gam = model(dt)
    n = ORDER
    V = np.zeros((2 * n, 2 * n))  # Van Loan: the process noise over one sample
    V[:n, :n], V[:n, n:], V[n:, n:] = -A, Qc, A.T
    EV = expm(V * dt)
    Qd = EV[n:, n:].T @ EV[:n, n:]
    Qd = 0.5 * (Qd + Qd.T)
    H = np.zeros((1, n))
    H[0, 0] = 1.0
    P = solve_discrete_are(Phi.T, H.T, Qd + 1e-30 * np.eye(n), np.array([[noise**2]]))
    nu = float(P[0, 0] + noise**2)
    kf = (P @ H.T / nu)[:, 0]
    Qx = np.zeros((n, n))
    Qx[0, 0], Qx[1, 1] = WEIGHTS
    S = solve_discrete_are(Phi, Gam[:, None], Qx + 1e-12 * np.eye(n), np.array([[rho]]))
    kc = (Gam @ S @ Phi) / (rho + Gam @ S @ Gam)
    return tuple(float(v) for v in kf), tuple(float(v) for v in kc), nu


def snap_noise(kf, kc, dt: float) -> float:
    """Stationary RMS of the channel's input u (m s^-4) per m RMS of white measurement noise: the
    sampled loop of a chain of four integrators (u held; b = b0, no gust) and the LQG; inf when that
    loop is unstable."""
    kf, kc = np.asarray(kf, float), np.asarray(kc, float)
    Phi, Gam = model(dt)
    M = np.zeros((5, 5))
    M[np.arange(4), np.arange(1, 5)] = 1.0
    E = expm(M * dt)
    Pc, Gc = E[:4, :4], E[:4, 4]
    # S = (x1..x4, zeta (5), u); input: the noise n of y_{k+1} = x1_{k+1} + n
    n = 10
    F = np.zeros((n, n))
    Gn = np.zeros(n)
    F[:4, :4], F[:4, 9] = Pc, Gc
    # zeta_{k+1} = (I - kf e1) (Phi zeta_k + Gam u_k) + kf y_{k+1}
    IK = np.eye(ORDER) - np.outer(kf, np.eye(ORDER)[0])
    F[4:9, 4:9] = IK @ Phi
    F[4:9, 9] = IK @ Gam
    F[4:9] += np.outer(kf, F[0])
    Gn[4:9] = kf
    F[9], Gn[9] = -kc @ F[4:9], -kc @ Gn[4:9]  # u_{k+1} = -kc . zeta_{k+1}
    if np.max(np.abs(np.linalg.eigvals(F))) >= 1.0:
        return math.inf
    P = solve_discrete_lyapunov(F, np.outer(Gn, Gn))
    return math.sqrt(P[9, 9])


def rotor_noise(vehicle: Vehicle, v_rms: float, g: float = G) -> float:
    """RMS rotor-force fluctuation per rotor, as a fraction of the hover force ``m g / 4``, of a
    horizontal channel's input v of RMS ``v_rms`` (m s^-4): attitude acceleration v / g, torque
    J0 v / g shared by a rotor pair over the arm."""
    return v_rms * vehicle.J0 / (vehicle.l_arm * vehicle.m * g * g)


def along_path_gains(vehicle: Vehicle, noise: float, r: float, dt: float, turn_rate: float = 0.0,
                     g: float = G) -> tuple[tuple | None, tuple | None, float | None, float]:
    """``(kf, kc, nu, cost)`` for the default gains at bandwidth scale ``r``
    (:mod:`quadpath.control.bandwidth`): the LQG when the sensor is the one it was designed for
    (``r = 1``: at most 0.5 mm declared) and its rotor-force cost (:func:`rotor_noise` at
    ``max(noise, DESIGN_NOISE)``) is within ``ROTOR_NOISE_BUDGET`` and the flight's highest heading rate
    ``turn_rate`` (rad/s, :func:`turn_rate`) within ``TURN_RATE_MAX``, else ``(None, None, None, cost)``: the law
    alone (a noisier sensor slows the whole loop by ``r``; a faster along-path design there diverged
    after a 3 s dropout and a 0.5 m measurement offset with 1 mm of noise, where the law recovers)."""
    kf, kc, nu = design(dt)
    cost = rotor_noise(vehicle, max(float(noise), DESIGN_NOISE) * snap_noise(kf, kc, dt), g)
    if r == 1.0 and cost <= ROTOR_NOISE_BUDGET and turn_rate <= TURN_RATE_MAX:
        return kf, kc, nu, cost
    return None, None, None, cost


def turn_rate(path, speed: float, heading_rate_max: float, samples: int = 2000) -> float:
    """The highest heading rate ``min(speed kappa, heading_rate_max)`` (rad/s) over ``samples`` points of
    ``path`` (the governor holds ``V kappa`` within its bound)."""
    from quadpath.control.reference import curvature

    a, b = path.s_range
    kappa = 0.0
    for s in np.linspace(a, b, samples):
        k = curvature(path.jet_flat(float(s)))
        if math.isinf(k):  # a zero tangent: the governor's bound holds the rate
            return float(heading_rate_max)
        if math.isfinite(k):
            kappa = max(kappa, k)
    return min(float(speed) * kappa, float(heading_rate_max))


class AlongPathLQG:
    """The LQG's sampled filter and feedback (the C twin's summation order), on the state ``e``
    (5): ``zeta = (z[0][0..3] + e[0..3], e[4])`` with ``z[0]`` the law's along-path observer."""

    def __init__(self, kf, kc, dt: float) -> None:
        Phi, Gam = model(dt)
        self.kf = tuple(float(v) for v in kf)
        self.kc = tuple(float(v) for v in kc)
        if np.any(np.tril(Phi, -1) != 0.0):
            raise ValueError("the along-path LQG's Phi must be upper triangular (its model's A is)")
        self._rows = [(tuple(float(v) for v in Phi[i, i:]), float(Gam[i])) for i in range(ORDER)]

    @staticmethod
    def zeta(z0, e) -> list[float]:
        """The LQG's chain-coordinate state from the law's along-path observer ``z0`` and ``e``."""
        return [z0[0] + e[0], z0[1] + e[1], z0[2] + e[2], z0[3] + e[3], e[4]]

    @staticmethod
    def difference(zeta, z0) -> list[float]:
        """``e`` of ``zeta`` against ``z0``."""
        return [zeta[0] - z0[0], zeta[1] - z0[1], zeta[2] - z0[2], zeta[3] - z0[3], zeta[4]]

    def propagate(self, zeta, u: float) -> list[float]:
        """``Phi zeta + Gam u``: one sample with no measurement (``Phi`` upper triangular: row i summed
        from the diagonal, left to right, as in C)."""
        out = []
        for i, (row, g) in enumerate(self._rows):
            acc = row[0] * zeta[i]
            for m in range(1, len(row)):
                acc = acc + row[m] * zeta[i + m]
            out.append(acc + g * u)
        return out

    def update(self, zeta, u: float, y: float) -> tuple[list[float], float]:
        """One sample with the measurement ``y`` (current-estimate form): predict, then correct;
        also the innovation ``y - (Phi zeta + Gam u)[0]``."""
        zp = self.propagate(zeta, u)
        r = y - zp[0]
        return [zp[i] + self.kf[i] * r for i in range(ORDER)], r

    def control(self, zeta) -> float:
        """``u = -kc . zeta``."""
        k0, k1, k2, k3, k4 = self.kc
        return -((((k0 * zeta[0] + k1 * zeta[1]) + k2 * zeta[2]) + k3 * zeta[3]) + k4 * zeta[4])
