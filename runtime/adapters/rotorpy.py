"""Fly quadpath's observer-based controller on RotorPy 3.0.0 (an independent, higher-fidelity plant).

Public API (``pip install quadpath[rotorpy]``; RotorPy is imported only when needed):

- :class:`QuadpathController` - RotorPy controller (``update(t, state, flat_output) -> dict``)
  running :class:`quadpath.controllers.ObserverController` and mapping its virtual controls to
  RotorPy's ``cmd_ctbm`` abstraction (collective thrust, body moments).
- :class:`ArcLengthTrajectory` - RotorPy trajectory (``update(t) -> flat outputs``) that moves along
  a quadpath :class:`~quadpath.paths.Path` at constant speed (arc-length timing), yaw along the
  tangent: the reference for RotorPy's ``SE3Control`` baseline.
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
knowledge: the state estimate ``x_hat`` that is consistent with the observer. Because the exact
normal form is a diffeomorphism (total relative degree 16 = state dimension), the observer's
estimates ``xi_hat_k = z[:, k-1] + xi_k*`` (k = 2..4) together with the measured position and yaw
and the controller's own extension state (ubar1, rho1, u2, rho2) determine the remaining plant
state (V, theta, psi, Theta'). :class:`QuadpathController` solves
``normal_form(x_hat).xi[1:4] = xi_hat[1:4]`` by Gauss-Newton (forward-difference Jacobian, one
batched call of :func:`quadpath.normal_form_batch` per iteration, warm-started from the previous
sample; pitch and roll clipped to +-60 deg and rates to +-20 rad/s against observer peaking).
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
from quadpath.vehicle import G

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
