"""The plant state the observer's estimates imply (the attitude the mapping needs).

What the adapter measures, and where the attitude for the mapping comes from
-----------------------------------------------------------------------------
``update`` reads only ``state['x']`` (position) and ``state['q']`` - the latter solely to compute
the yaw ``phi = atan2(R[1,0], R[0,0])`` (the paper measures x, y, z and yaw) - and, with
``attitude="imu"`` (the default), RotorPy's IMU measurement (:mod:`~quadpath.adapters.rotorpy.imu`);
never the true velocity, attitude, body rates, wind or rotor speeds. The mapping, though, needs
``Theta`` and ``Theta'`` (through E, E' and the gyroscopic term). With ``attitude="imu"`` they
come from the IMU attitude filter, whose tilt is pulled towards the reconstruction below; with
``attitude="estimate"`` from the reconstruction alone, which breaks on tight turns (radius of
curvature ~0.5 m at 1 m/s: more than 5 degrees of tilt error, then the clip below). The
reconstruction is the controller's own knowledge: the state estimate ``x_hat`` that is consistent with the observer (its state after
the step, i.e. the estimates at this sample that the control law used). Because the exact
normal form is a diffeomorphism (total relative degree 16 = state dimension), the observer's
estimates ``xi_hat_k = z[:, k-1] + xi_k*`` (k = 2..4; ``xi_k* = (sigma*^(k-1), 0, 0, 0)`` from the
inner law's own feasible reference at the sample, ``QuadpathController.reference``) together with the measured position and yaw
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
"""

from __future__ import annotations

import math

import numpy as np
from quadpath.flight.vehicle import G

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
