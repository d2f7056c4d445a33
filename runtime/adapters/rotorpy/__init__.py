"""Fly quadpath's observer-based controller on RotorPy 3.0.0 (an independent, higher-fidelity plant).

Public API (``pip install quadpath[rotorpy]``; RotorPy is imported only when needed):

- :class:`QuadpathController` - RotorPy controller (``update(t, state, flat_output) -> dict``)
  running :class:`quadpath.control.ObserverController` and mapping its virtual controls to
  RotorPy's ``cmd_ctbm`` abstraction (collective thrust, body moments).
- :class:`ArcLengthTrajectory` - RotorPy trajectory (``update(t) -> flat outputs``) that moves along
  a quadpath :class:`~quadpath.paths.Path` at constant speed (arc-length timing), yaw along the
  tangent: the reference for RotorPy's ``SE3Control`` baseline.
- :func:`crazyflie_gains` - the gains used on RotorPy's Crazyflie (lambda = 1.5, k = 60);
  :class:`StateReconstruction` - the observer-consistent state estimate the mapping uses.
- :func:`virtual_to_ctbm`, :func:`euler_rate_matrix`, :func:`euler_rate_matrix_dot`,
  :func:`yaw_from_quaternion` - the exact mapping below; :func:`fly` - a fixed-step flight loop
  with RotorPy's own ``Multirotor.step`` (the same order of operations as
  ``rotorpy.simulate.simulate``); :func:`crazyflie_params` - RotorPy's Crazyflie parameters.

Frames (checked numerically in tests/test_rotorpy_adapter.py): RotorPy's world frame is z up, the
body frame is FLU (x forward, y left, z up), ``state['q'] = (qx, qy, qz, qw)`` (scalar last, scipy)
is the rotation body -> world, ``state['w']`` are body rates. quadpath's attitude
``Theta = (phi, theta, psi)`` = (yaw, pitch, roll) is the intrinsic Z-Y-X sequence
``R = Rz(phi) Ry(theta) Rx(psi)``, so the third column of R is the thrust direction r(Theta) of
eq. 8, and ``scipy.spatial.transform.Rotation.from_euler("ZYX", Theta)`` is RotorPy's attitude.

Mapping of the virtual controls to ``cmd_ctbm`` (exact for the rigid body, no small-angle step)
-------------------------------------------------------------------------------------------------
The model of eqs. 4 and 8 is ``V' = r(Theta) (u1 + g) - (0, 0, g)`` and
``Theta'' = (u2, u3, u4)``. RotorPy's rigid body is ``m V' = R (0, 0, T) + m (0, 0, -g)`` (+ aero)
and ``I omega' = M - omega x I omega`` with omega the body rates. Hence

1. collective thrust along body z: ``T = m (u1 + g)``;
2. Euler-rate kinematics for Z-Y-X angles: ``omega = E(Theta) Theta'`` with::

       E(Theta) = [[-sin th,        0,       1],
                   [ sin ps cos th,  cos ps,  0],
                   [ cos ps cos th, -sin ps,  0]]      (columns: phi', theta', psi')

   so the commanded Euler accelerations give ``omega' = E Theta'' + E'(Theta, Theta') Theta'``;
3. rotational dynamics inverted, gyroscopic term included: ``M = I omega' + omega x (I omega)``.

``E`` is singular only at ``cos theta = 0`` (pitch +-90 deg), where the paper's angles fail anyway.

What the adapter measures, and where the attitude for the mapping comes from
-----------------------------------------------------------------------------
``update`` reads only ``state['x']`` (position) and ``state['q']`` - the latter solely to compute
the yaw ``phi = atan2(R[1,0], R[0,0])`` (the paper measures x, y, z and yaw); never velocity,
attitude, body rates, wind or rotor speeds. The mapping above, though, needs ``Theta`` and
``Theta'`` (through E, E' and the gyroscopic term). They are taken from the controller's own
knowledge: the state estimate ``x_hat`` that is consistent with the observer (its state after
the step, i.e. the estimates at this sample that the control law used). Because the exact
normal form is a diffeomorphism (total relative degree 16 = state dimension), the observer's
estimates ``xi_hat_k = z[:, k-1] + xi_k*`` (k = 2..4) together with the measured position and yaw
and the controller's own extension state (ubar1, rho1, u2, rho2) determine the remaining plant
state (V, theta, psi, Theta'). :class:`StateReconstruction` solves
``normal_form(x_hat).xi[1:4] = xi_hat[1:4]`` block by block (xi2 -> V, phi'; xi3 -> theta, psi;
xi4 -> theta', psi') with Newton steps on the generated expression graph (exact Jacobian),
warm-started from the previous sample; pitch and roll clipped to +-60 deg and rates to
+-20 rad/s against observer peaking. In calm air on RotorPy it matches the true velocity to
about 0.01 m/s and pitch/roll to about 0.03 rad (the rest is the rotor-drag tilt the model does
not know).
The alternatives were rejected: integrating the commanded Euler accelerations open loop drifts
without bound under any unmodelled moment (RotorPy's rotor drag acts at the hubs and produces
one), and a level attitude ignores the bank of about 9 deg needed on a 1.5 m circle at 1.5 m/s.
``attitude="level"`` (Theta = (yaw, 0, 0), Theta' = 0) is kept as an ablation.

Unmodelled here, on purpose (they are what makes the plant independent): the first-order motor
lag (tau_m = 0.072 s for the Crazyflie, i.e. the moments arrive late), rotor drag and induced
inflow (aero=True), the rotor-speed limits 0..2500 rad/s and the wind. The observer lumps them into
its extended state (sigma^), exactly as the paper intends for model mismatch.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from quadpath.flight.vehicle import G

_INSTALL_HINT = "RotorPy is an optional extra: pip install 'quadpath[rotorpy]' (rotorpy==3.0.0)"


def _import_rotorpy() -> Any:
    try:
        import rotorpy  # noqa: F401  (absolute import: the package, not this module)
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError(_INSTALL_HINT) from exc
    return Multirotor


def _vector(name: str, value: Any, n: int) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values, got {a}")
    return a


# ----------------------------------------------------------------------------- exact mapping
def euler_rate_matrix(Theta: Any) -> np.ndarray:
    """E(Theta) with body rates ``omega = E(Theta) Theta'`` for ``R = Rz(phi) Ry(theta) Rx(psi)``.

    ``Theta = (phi, theta, psi)`` = (yaw, pitch, roll), the paper's order (eq. 4).
    """
    _, th, ps = _vector("Theta", Theta, 3)
    st, ct, sp, cp = math.sin(th), math.cos(th), math.sin(ps), math.cos(ps)
    return np.array([[-st, 0.0, 1.0], [sp * ct, cp, 0.0], [cp * ct, -sp, 0.0]])


def euler_rate_matrix_dot(Theta: Any, Theta_dot: Any) -> np.ndarray:
    """Time derivative of :func:`euler_rate_matrix` along ``Theta' = Theta_dot``."""
    _, th, ps = _vector("Theta", Theta, 3)
    _, dth, dps = _vector("Theta_dot", Theta_dot, 3)
    st, ct, sp, cp = math.sin(th), math.cos(th), math.sin(ps), math.cos(ps)
    return np.array(
        [
            [-ct * dth, 0.0, 0.0],
            [cp * ct * dps - sp * st * dth, -sp * dps, 0.0],
            [-sp * ct * dps - cp * st * dth, -cp * dps, 0.0],
        ]
    )


def virtual_to_ctbm(
    u: Any, Theta: Any, Theta_dot: Any, mass: float, inertia: Any, g: float = G
) -> tuple[float, np.ndarray]:
    """Virtual controls of eq. 4 -> RotorPy ``cmd_ctbm`` (collective thrust N, body moment N m).

    ``u = (u1, u2, u3, u4)``: ``u1 + g`` the specific thrust, ``(u2, u3, u4) = Theta''``
    (yaw, pitch, roll accelerations). Returns ``T = m (u1 + g)`` and
    ``M = I (E Theta'' + E' Theta') + omega x I omega`` with ``omega = E Theta'`` (module docstring).
    """
    u = _vector("u", u, 4)
    Theta_dot = _vector("Theta_dot", Theta_dot, 3)
    inertia = np.asarray(inertia, dtype=float)
    if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
        raise ValueError(f"inertia: expected a finite (3, 3) matrix, got shape {inertia.shape}")
    if not (math.isfinite(mass) and mass > 0.0):
        raise ValueError(f"mass: expected a positive finite number, got {mass!r}")
    E = euler_rate_matrix(Theta)
    omega = E @ Theta_dot
    omega_dot = E @ u[1:] + euler_rate_matrix_dot(Theta, Theta_dot) @ Theta_dot
    moment = inertia @ omega_dot + np.cross(omega, inertia @ omega)
    return float(mass * (u[0] + g)), moment


def ctbm_to_virtual(
    thrust: float, moment: Any, Theta: Any, Theta_dot: Any, mass: float, inertia: Any,
    g: float = G,
) -> np.ndarray:
    """Inverse of :func:`virtual_to_ctbm`: the (u1, u2, u3, u4) a thrust and body moment realise."""
    moment = _vector("moment", moment, 3)
    Theta_dot = _vector("Theta_dot", Theta_dot, 3)
    inertia = np.asarray(inertia, dtype=float)
    E = euler_rate_matrix(Theta)
    omega = E @ Theta_dot
    omega_dot = np.linalg.solve(inertia, moment - np.cross(omega, inertia @ omega))
    theta_ddot = np.linalg.solve(E, omega_dot - euler_rate_matrix_dot(Theta, Theta_dot) @ Theta_dot)
    return np.concatenate(([thrust / mass - g], theta_ddot))


def yaw_from_quaternion(q: Any) -> float:
    """Yaw phi of ``R = Rz(phi) Ry(theta) Rx(psi)`` from RotorPy's scalar-last quaternion.

    ``phi = atan2(R[1,0], R[0,0])``; the quaternion need not be normalised.
    """
    x, y, z, w = _vector("q", q, 4)
    n2 = x * x + y * y + z * z + w * w
    if n2 <= 0.0:
        raise ValueError("q: expected a non-zero quaternion")
    r10 = 2.0 * (x * y + z * w) / n2
    r00 = 1.0 - 2.0 * (y * y + z * z) / n2
    return math.atan2(r10, r00)


def crazyflie_params() -> dict:
    """A deep copy of RotorPy's Crazyflie parameter dict (rotorpy.vehicles.crazyflie_params)."""
    _import_rotorpy()
    from rotorpy.vehicles.crazyflie_params import quad_params

    return copy.deepcopy(quad_params)


def inertia_matrix(quad_params: Mapping) -> np.ndarray:
    """The inertia matrix of a RotorPy parameter dict (kg m^2)."""
    try:
        return np.array(
            [
                [quad_params["Ixx"], quad_params["Ixy"], quad_params["Ixz"]],
                [quad_params["Ixy"], quad_params["Iyy"], quad_params["Iyz"]],
                [quad_params["Ixz"], quad_params["Iyz"], quad_params["Izz"]],
            ],
            dtype=float,
        )
    except KeyError as exc:
        raise ValueError(f"quad_params: missing field {exc.args[0]!r}") from None


# ------------------------------------------------------------ state reconstruction (x_hat)
_UNKNOWN = (3, 4, 5, 7, 8, 9, 10, 11)  # vx, vy, vz, theta, psi, phi', theta', psi' in x (16)
# (rows of the 12 equations xi2, xi3, xi4; columns of y): xi2 does not depend on the attitude,
# xi3 not on the pitch and roll rates, so the Jacobian is block lower-triangular
_BLOCKS = ((np.arange(0, 4), np.array([0, 1, 2, 5])), (np.arange(4, 8), np.array([3, 4])),
           (np.arange(8, 12), np.array([6, 7])))
_Y_LIMITS = np.array([20.0, 20.0, 20.0, math.radians(60.0), math.radians(60.0), 20.0, 20.0, 20.0])


class StateReconstruction:
    """The plant state the observer's estimates imply: solve ``normal_form(x).xi[1:4] = xi_hat``.

    Known: the measured position P and yaw phi, the controller's extension state
    (ubar1, rho1, u2, rho2), the closest point (s, sigma, jet). Unknown:
    ``y = (V, theta, psi, phi', theta', psi')`` (8). The 12 equations are the generated
    ``xi2, xi3, xi4`` (eq. 12, exact) against the estimates. They are block triangular: ``xi2``
    (kinematic) fixes V and phi' exactly (4 equations, 4 unknowns); ``xi3`` then fixes the
    thrust direction (theta, psi) in the least-squares sense (the thrust magnitude is the
    controller's own u1), ``xi4`` its rate (theta', psi'). Solving block by block keeps an
    acceleration the model cannot explain (wind drag, 4 equations for 2 unknowns) from leaking
    into the velocity, which one joint least-squares fit does (seen in RotorPy under a wind step:
    velocity errors near 1 m/s). Newton steps use the exact Jacobian (CasADi over the generated
    expression graph, built once), warm-started from the previous solution; each update is
    clipped to ``_Y_LIMITS`` (|V| <= 20 m/s, |theta|, |psi| <= 60 deg, rates <= 20 rad/s) so that
    a peaking observer cannot command absurd attitudes.
    """

    def __init__(self, g: float = G, l: float = 0.5, yaw_reference: bool = False,
                 iterations: int = 2) -> None:
        import casadi as ca
        from quadpath.normal_form import generated_function

        if iterations < 1:
            raise ValueError(f"iterations: expected >= 1, got {iterations!r}")
        f = generated_function("normal_form_yawref" if yaw_reference else "normal_form")
        x = ca.SX.sym("x", 16)
        sigma = ca.SX.sym("sigma")
        jet = ca.SX.sym("jet", 18)
        params = ca.SX.sym("params", 2)
        extra = [ca.SX.sym("yaw_jet", 5)] if yaw_reference else []
        xi = f(x, sigma, jet, params, *extra)[0]
        jac = ca.jacobian(xi, x)[:, list(_UNKNOWN)]
        self._f = ca.Function("xi_and_jacobian", [x, sigma, jet, params, *extra], [xi, jac],
                              {"cse": True})
        self._params = np.array([float(g), float(l)])
        self.iterations = int(iterations)
        self.yaw_reference = bool(yaw_reference)
        self.residual = float("nan")
        """Residual norm of the last solve (12 equations, mixed units)."""

    def solve(self, position: np.ndarray, yaw: float, extension: np.ndarray, sigma: float,
              jet: np.ndarray, xi_hat: np.ndarray, y0: np.ndarray,
              yaw_jet: np.ndarray | None = None) -> np.ndarray:
        """``y = (vx, vy, vz, theta, psi, phi', theta', psi')`` for ``xi_hat`` (4, 4), rows 1..3
        used (``xi_hat[k] = xi_{k+1}``, columns sigma, e1, e2, dphi)."""
        x = np.zeros(16)
        x[0:3] = position
        x[6] = yaw
        x[12:16] = extension
        y = np.clip(np.asarray(y0, dtype=float), -_Y_LIMITS, _Y_LIMITS)
        target = np.asarray(xi_hat, dtype=float).reshape(16)[4:]
        extra = [] if yaw_jet is None else [yaw_jet]
        jet_flat = np.asarray(jet, dtype=float).reshape(18)
        for _ in range(self.iterations):
            x[list(_UNKNOWN)] = y
            xi, jac = self._f(x, sigma, jet_flat, self._params, *extra)
            r = np.asarray(xi).reshape(16)[4:] - target
            J = np.asarray(jac)[4:, :]
            # block lower-triangular Newton step: xi2 -> (V, phi') exactly, then xi3 -> (theta,
            # psi) and xi4 -> (theta', psi') in the least-squares sense given the blocks above
            dy = np.zeros(8)
            for rows, cols in _BLOCKS:
                rhs = -(r[rows] + J[rows] @ dy)
                dy[cols] = np.linalg.lstsq(J[np.ix_(rows, cols)], rhs, rcond=None)[0]
            y = np.clip(y + dy, -_Y_LIMITS, _Y_LIMITS)
        x[list(_UNKNOWN)] = y
        xi = np.asarray(self._f(x, sigma, jet_flat, self._params, *extra)[0]).reshape(16)[4:]
        self.residual = float(np.linalg.norm(xi - target))
        return y


# ------------------------------------------------------------------ arc-length timed reference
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


# ------------------------------------------------------------------------ the controller
CRAZYFLIE_LAMBDA = 1.5
"""Closed-loop poles (all at -lambda, rad/s) used on RotorPy's Crazyflie (docs/comparison.md)."""
CRAZYFLIE_K = 60.0
"""Observer gain (poles at -k, rad/s) used on RotorPy's Crazyflie (docs/comparison.md)."""
CRAZYFLIE_N = (1.0e4, 1.0e4, 1.0e3, 1.0e3)
"""sat_N levels for (v1, v2, v3, v4) used on RotorPy's Crazyflie."""


def crazyflie_gains() -> Any:
    """``default_gains(lam=1.5, k=60)``: the simplified tuning re-done for RotorPy's Crazyflie.

    quadpath's default closed-loop poles diverge on RotorPy: its 72 ms motor lag, unmodelled,
    destabilises them. One channel (four integrators behind the lag, the observer step of
    docs/architecture.md, the sampled law at 500 Hz) predicts that and a stable band of
    lambda <= ~1.75 rad/s for any k (``lag_growth_rate`` in bench/compare.py, table in
    docs/comparison.md). Within it, lambda = 1.5 and k = 60 were picked by short RotorPy flights
    (circle in a step wind, figure-eight in calm air) among lambda 1.25..1.75, k 20..80; it stays
    stable in that model for lags of 0.05..0.09 s. sat_N levels ``CRAZYFLIE_N`` (quadpath's
    defaults when this was tuned, pinned here so that the figures stay reproducible).
    """
    from quadpath.control.tuning import default_gains

    return default_gains(lam=CRAZYFLIE_LAMBDA, k=CRAZYFLIE_K, N=CRAZYFLIE_N)


_ALLOWED_STATE_KEYS = ("x", "q")


def rotorpy_vehicle(quad_params: Mapping) -> Any:
    """The paper's vehicle model (eq. 4) of a RotorPy parameter dict, without rotor limits.

    Only the force <-> virtual-control round trip (Statement 2 and eq. 4) uses it here, which is
    exact for any positive parameters; ``Fmax = None`` so that quadpath does not clip forces
    with the paper's mixing (RotorPy clips rotor speeds with its own allocation instead).
    """
    from quadpath.flight.vehicle import Vehicle

    try:
        arm = float(abs(np.asarray(quad_params["rotor_pos"]["r1"], dtype=float)[0]))
        c_rho = quad_params["k_m"] / quad_params["k_eta"] / quad_params["Izz"]
        return Vehicle(m=quad_params["mass"], l_arm=arm, J0=quad_params["Iyy"],
                       Jpsi=quad_params["Ixx"], C_rho=c_rho, Fmax=None, name="rotorpy")
    except (KeyError, TypeError, IndexError) as exc:
        raise ValueError(f"quad_params: expected a RotorPy parameter dict ({exc})") from None


class QuadpathController:
    """quadpath's observer-based controller with RotorPy's controller interface.

    ``update(t, state, flat_output)`` reads ``state["x"]`` and ``state["q"]`` (the latter only for
    the yaw, :func:`yaw_from_quaternion`) and nothing else; ``flat_output`` is ignored (the path
    and V* are given here, the reference is quadpath's ``sigma* = sigma(0) + V* t``). It runs one
    step of the inner controller (docs/architecture.md, "Observer-based controller step"), turns
    its rotor forces back into the virtual controls (eq. 4, exact: no force limits), reconstructs
    the attitude the mapping needs (:class:`StateReconstruction`, module docstring) and returns
    RotorPy's control dict for ``control_abstraction="cmd_ctbm"``: ``cmd_thrust`` (N),
    ``cmd_moment`` (N m, body), plus ``cmd_motor_speeds`` and ``cmd_motor_thrusts`` from RotorPy's
    own allocation and ``cmd_q``, ``cmd_w``, ``cmd_v``, ``cmd_acc`` from the estimates (RotorPy's
    ``Environment`` expects these keys); ``quadpath_status`` is the inner status code.

    The controller samples every ``dt``: calls in between return the held command (zero-order
    hold, e.g. a RotorPy step shorter than dt); a gap longer than dt raises ValueError.

    Args:
        path: a quadpath Path; speed: V* (m/s); quad_params: RotorPy parameter dict (mass,
            inertia, allocation); dt: controller sample time (s).
        gains: ``quadpath.control.tuning.Gains`` (default ``default_gains()``).
        attitude: ``"estimate"`` (default, observer-consistent reconstruction) or ``"level"``
            (Theta = (yaw, 0, 0), Theta' = 0; an ablation).
        implementation: ``"python"`` (``quadpath.control.ObserverController``) or ``"c"``
            (``quadpath.control.c_controller.CController``, the generated C in double).
        g, l: gravity and thrust saturation level; further keyword arguments go to the inner
            controller.
    """

    def __init__(self, path: Any, speed: float, quad_params: Mapping, dt: float,
                 gains: Any = None, *, attitude: str = "estimate", implementation: str = "python",
                 g: float = G, l: float = 0.5, **inner_kwargs: Any) -> None:
        if attitude not in ("estimate", "level"):
            raise ValueError(f"attitude: expected 'estimate' or 'level', got {attitude!r}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt: expected a positive finite sample time (s), got {dt!r}")
        if gains is None:
            from quadpath.control.tuning import default_gains

            gains = default_gains()
        self.vehicle = rotorpy_vehicle(quad_params)
        if implementation == "python":
            from quadpath.control import ObserverController

            self.inner = ObserverController(path, self.vehicle, gains, speed, dt, g=g, l=l,
                                            **inner_kwargs)
        elif implementation == "c":
            from quadpath.control.c_controller import CController

            self.inner = CController(path, self.vehicle, gains, speed, dt, g=g, l=l,
                                     **inner_kwargs)
        else:
            raise ValueError(f"implementation: expected 'python' or 'c', got {implementation!r}")
        self._c = implementation == "c"
        self.path = path
        self.speed = float(speed)
        self.dt = float(dt)
        self.g = float(g)
        self.attitude = attitude
        self.mass = float(quad_params["mass"])
        self.inertia = inertia_matrix(quad_params)
        k = quad_params["k_m"] / quad_params["k_eta"]
        rotors = [np.asarray(quad_params["rotor_pos"][key], dtype=float)
                  for key in quad_params["rotor_pos"]]
        f_to_tm = np.vstack((
            np.ones((1, len(rotors))),
            np.array([np.cross(r, [0.0, 0.0, 1.0])[0:2] for r in rotors]).T,
            k * np.asarray(quad_params["rotor_directions"], dtype=float).reshape(1, -1),
        ))
        self._tm_to_f = np.linalg.inv(f_to_tm)
        self._k_eta = float(quad_params["k_eta"])
        self._recon = (StateReconstruction(g=g, l=l,
                                           yaw_reference=bool(getattr(path, "has_yaw_reference",
                                                                      False)))
                       if attitude == "estimate" else None)
        self.y = np.zeros(8)
        """Last reconstruction (vx, vy, vz, theta, psi, phi', theta', psi')."""
        self._t_next: float | None = None
        self._last: dict | None = None

    def _extension(self) -> np.ndarray:
        """Extension (ubar1, rho1, u2, rho2) before the step: the one this sample's forces come
        from (architecture step 8; step 9 then advances it to the next sample)."""
        return np.array(self.inner.extension if self._c else self.inner.ext, dtype=float)

    def _observer(self) -> np.ndarray:
        """Observer state z (4, 5) after the step: the estimates at this sample, updated with its
        measurement, that the control law used (architecture steps 6 and 7)."""
        return np.array(self.inner.z if self._c else self.inner.observer.z, dtype=float)

    def update(self, t: float, state: Mapping, flat_output: Any = None) -> dict:
        t = float(t)
        if self._last is not None and self._t_next is not None:
            if t < self._t_next - 1e-6 * self.dt:
                return dict(self._last)
            if t > self._t_next + 0.5 * self.dt:
                raise ValueError(f"t: controller sampled every dt = {self.dt} s but called at "
                                 f"{t} after {self._t_next - self.dt}; use a RotorPy step <= dt")
        position = np.array(state["x"], dtype=float)
        yaw = yaw_from_quaternion(state["q"])
        inner = self.inner
        was_initialised = bool(inner.initialised)
        extension = self._extension()
        F, status = inner.step(t, float(position[0]), float(position[1]), float(position[2]),
                               yaw)
        z = self._observer()
        from quadpath.flight.vehicle import forces_to_controls

        u = forces_to_controls(self.vehicle, F, self.g)
        if self._recon is not None and was_initialised and status == 0:
            xi_hat = z[:, 0:4].T.copy()
            xi_hat[1, 0] += self.speed
            s = float(inner.s)
            jet = self.path.jet(s)
            yaw_jet = self.path.yaw_jet(s) if self._recon.yaw_reference else None
            sigma = float(inner.sigma if self._c else inner.sigma_acc)
            self.y = self._recon.solve(position, yaw, extension, sigma, jet, xi_hat, self.y,
                                       yaw_jet)
        Theta = np.array([yaw, self.y[3], self.y[4]])
        Theta_dot = self.y[5:8] if self._recon is not None else np.zeros(3)
        if self._recon is None:
            Theta[1:] = 0.0
        thrust, moment = virtual_to_ctbm(u, Theta, Theta_dot, self.mass, self.inertia, self.g)
        rotor_thrusts = self._tm_to_f @ np.concatenate(([thrust], moment))
        speeds = rotor_thrusts / self._k_eta
        from scipy.spatial.transform import Rotation

        rot = Rotation.from_euler("ZYX", Theta)
        self._last = {
            "cmd_thrust": thrust,
            "cmd_moment": moment,
            "cmd_motor_thrusts": rotor_thrusts,
            "cmd_motor_speeds": np.sign(speeds) * np.sqrt(np.abs(speeds)),
            "cmd_q": rot.as_quat(),
            "cmd_w": euler_rate_matrix(Theta) @ Theta_dot,
            "cmd_v": self.y[0:3].copy(),
            "cmd_acc": rot.as_matrix()[:, 2] * (u[0] + self.g),
            "quadpath_status": int(status),
        }
        self._t_next = (t if self._t_next is None else self._t_next) + self.dt
        return dict(self._last)


# ------------------------------------------------------------------------------ flight loop
def hover_state(position: Any, yaw: float, quad_params: Mapping) -> dict:
    """RotorPy initial state at rest at ``position`` with heading ``yaw``, rotors at hover speed."""
    from scipy.spatial.transform import Rotation

    position = _vector("position", position, 3)
    w_hover = math.sqrt(quad_params["mass"] * G / (quad_params["num_rotors"] * quad_params["k_eta"]))
    return {
        "x": position.copy(),
        "v": np.zeros(3),
        "q": Rotation.from_euler("z", float(yaw)).as_quat(),
        "w": np.zeros(3),
        "wind": np.zeros(3),
        "rotor_speeds": np.full(quad_params["num_rotors"], w_hover),
    }


def fly(
    vehicle: Any,
    controller: Any,
    trajectory: Any,
    wind: Any,
    initial_state: Mapping,
    t_final: float,
    dt: float,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Fixed-step closed loop on RotorPy's ``Multirotor.step`` (same order as ``simulate``).

    Per step: ``control = controller.update(t, state, trajectory.update(t))``; the wind at
    ``t + dt`` is written into the state (RotorPy's convention); ``state = vehicle.step(...)``.
    Stops early (``status`` "diverged") like RotorPy's safety exit: |v| > 20 m/s, |w| > 100 rad/s
    or a non-finite state. Returns arrays ``t`` (N,), ``x``, ``v`` (N, 3), ``q`` (N, 4), ``w``,
    ``wind``, ``rotor_speeds``, ``cmd_thrust`` (N,), ``cmd_moment`` (N, 3), and ``status``.
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt: expected a positive finite step (s), got {dt!r}")
    if not (math.isfinite(t_final) and t_final > 0.0):
        raise ValueError(f"t_final: expected a positive finite duration (s), got {t_final!r}")
    n = round(t_final / dt)
    state = {k: np.array(v, dtype=float) for k, v in initial_state.items()}
    state["wind"] = np.asarray(wind.update(0.0, state["x"]), dtype=float)
    keys = ("x", "v", "q", "w", "wind", "rotor_speeds")
    rec: dict[str, list] = {k: [] for k in keys + ("t", "cmd_thrust", "cmd_moment")}
    status = "ok"
    for i in range(n + 1):
        t = i * dt
        control = controller.update(t, state, trajectory.update(t))
        rec["t"].append(t)
        for k in keys:
            rec[k].append(np.array(state[k], dtype=float))
        rec["cmd_thrust"].append(float(control["cmd_thrust"]))
        rec["cmd_moment"].append(np.array(control["cmd_moment"], dtype=float))
        if i == n:
            break
        state["wind"] = np.asarray(wind.update(t + dt, state["x"]), dtype=float)
        state = vehicle.step(state, control, dt)
        if (
            not all(np.all(np.isfinite(state[k])) for k in keys)
            or np.any(np.abs(state["v"]) > 20.0)
            or np.any(np.abs(state["w"]) > 100.0)
        ):
            status = "diverged"
            break
        if progress is not None:
            progress(i + 1, n)
    out = {k: np.array(v) for k, v in rec.items()}
    out["status"] = status
    return out
