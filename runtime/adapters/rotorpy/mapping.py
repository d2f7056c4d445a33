"""The exact mapping of quadpath's virtual controls to RotorPy's ``cmd_ctbm`` (collective
thrust, body moments) and the frame conventions it relies on.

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
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from quadpath.flight.vehicle import G


def as_vector(name: str, value: Any, n: int) -> np.ndarray:
    """``value`` as a finite array of shape (n,), else ValueError naming ``name``."""
    a = np.asarray(value, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values, got {a}")
    return a



def euler_rate_matrix(Theta: Any) -> np.ndarray:
    """E(Theta) with body rates ``omega = E(Theta) Theta'`` for ``R = Rz(phi) Ry(theta) Rx(psi)``.

    ``Theta = (phi, theta, psi)`` = (yaw, pitch, roll), the paper's order (eq. 4).
    """
    _, th, ps = as_vector("Theta", Theta, 3)
    st, ct, sp, cp = math.sin(th), math.cos(th), math.sin(ps), math.cos(ps)
    return np.array([[-st, 0.0, 1.0], [sp * ct, cp, 0.0], [cp * ct, -sp, 0.0]])


def euler_rate_matrix_dot(Theta: Any, Theta_dot: Any) -> np.ndarray:
    """Time derivative of :func:`euler_rate_matrix` along ``Theta' = Theta_dot``."""
    _, th, ps = as_vector("Theta", Theta, 3)
    _, dth, dps = as_vector("Theta_dot", Theta_dot, 3)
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
    u = as_vector("u", u, 4)
    Theta_dot = as_vector("Theta_dot", Theta_dot, 3)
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
    moment = as_vector("moment", moment, 3)
    Theta_dot = as_vector("Theta_dot", Theta_dot, 3)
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
    x, y, z, w = as_vector("q", q, 4)
    n2 = x * x + y * y + z * z + w * w
    if n2 <= 0.0:
        raise ValueError("q: expected a non-zero quaternion")
    r10 = 2.0 * (x * y + z * w) / n2
    r00 = 1.0 - 2.0 * (y * y + z * z) / n2
    return math.atan2(r10, r00)
