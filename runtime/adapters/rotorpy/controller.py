"""quadpath's observer-based controller behind RotorPy's controller interface."""

from __future__ import annotations

import math
from collections.abc import Mapping
from numbers import Real
from typing import Any

import numpy as np
from quadpath.adapters.rotorpy.imu import AttitudeFilter, euler_zyx
from quadpath.adapters.rotorpy.lag import lag_heading_rate
from quadpath.adapters.rotorpy.mapping import euler_rate_matrix, virtual_to_ctbm, yaw_from_quaternion
from quadpath.adapters.rotorpy.params import inertia_matrix, rotorpy_vehicle
from quadpath.adapters.rotorpy.reconstruction import StateReconstruction
from quadpath.flight.vehicle import G
from scipy.spatial.transform import Rotation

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
    lambda <= ~1.75 rad/s for any k (:func:`quadpath.adapters.rotorpy.lag.lag_growth_rate`,
    table in docs/comparison.md). lambda = 1.5 and k = 60 are what the motor-lag-aware rule
    :func:`~quadpath.adapters.rotorpy.lag.lag_aware_choice` picks for tau_m = 0.072 s at 500 Hz
    (and what short RotorPy flights had picked before the rule); it stays stable in that model
    for lags of 0.05..0.09 s. sat_N levels ``CRAZYFLIE_N`` (quadpath's defaults when this was
    tuned, pinned here so that the figures stay reproducible).
    """
    from quadpath.control.tuning import default_gains

    return default_gains(lam=CRAZYFLIE_LAMBDA, k=CRAZYFLIE_K, N=CRAZYFLIE_N)


def _reference_step(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi (4, 4), gam (4,))`` of one sample of the law's reference, ``ref_next = Phi ref +
    gam v_t`` (steps 7c and 9), taken from :class:`quadpath.control.reference.Reference` itself
    (linear in ``ref`` and ``v_t``)."""
    from quadpath.control.reference import Reference

    r = Reference(dt)
    columns = []
    for ref, v_t in [*((list(e), 0.0) for e in np.eye(4)), ([0.0] * 4, 1.0)]:
        r.ref = ref
        r.set_snap(v_t)
        r.propagate()
        columns.append(list(r.ref))
    m = np.array(columns).T
    return m[:, 0:4], m[:, 4]


ATTITUDE_SOURCES = ("imu", "estimate", "level")
"""Values of ``QuadpathController(attitude=...)``."""


class QuadpathController:
    """quadpath's observer-based controller with RotorPy's controller interface.

    ``update(t, state, flat_output, imu=None)`` reads ``state["x"]`` and ``state["q"]`` (the
    latter only for the yaw, :func:`yaw_from_quaternion`: position and yaw are the paper's
    measurement) and, with ``attitude="imu"``, RotorPy's IMU measurement ``imu`` (``"gyro"``,
    body rates, rad/s; ``"accel"``, specific force, m/s^2, read once at the start to level the
    attitude filter): never RotorPy's true velocity, attitude, body rates, wind or rotor
    speeds. ``flat_output`` is ignored (the path
    and V* are given here; the along-path reference is the inner law's own, from rest to V* and
    lowered by its speed governor ahead of tight turns; attribute ``ref``). It runs one
    step of the inner controller (docs/architecture.md, "Observer-based controller step"), turns
    its rotor forces back into the virtual controls (eq. 4, exact: no force limits), reconstructs
    the attitude the mapping needs (:class:`StateReconstruction`, module docstring) and returns
    RotorPy's control dict for ``control_abstraction="cmd_ctbm"``: ``cmd_thrust`` (N),
    ``cmd_moment`` (N m, body), plus ``cmd_motor_speeds`` and ``cmd_motor_thrusts`` from RotorPy's
    own allocation and ``cmd_q``, ``cmd_w``, ``cmd_v``, ``cmd_acc`` from the estimates (RotorPy's
    ``Environment`` expects these keys); ``quadpath_status`` is the inner status code,
    ``quadpath_v_target`` the target speed the law drove its reference to (m/s; V* where the path's
    curvature allows it and the vehicle is on the path), ``quadpath_v_governor`` the governor's part of it,
    ``quadpath_imu_rejected`` how many reference tilts the attitude filter's gate has ignored so
    far (samples the gyroscope carried alone; 0 without the filter).

    The controller samples every ``dt``: calls in between return the held command (zero-order
    hold, e.g. a RotorPy step shorter than dt); a gap longer than dt raises ValueError.

    Args:
        path: a quadpath Path; speed: V* (m/s); quad_params: RotorPy parameter dict (mass,
            inertia, allocation); dt: controller sample time (s).
        gains: ``quadpath.control.tuning.Gains`` (default ``default_gains()``).
        attitude: where the mapping's Theta and Theta' come from: ``"imu"`` (default: the
            :class:`~quadpath.adapters.rotorpy.imu.AttitudeFilter` on the gyroscope, its tilt
            pulled towards the observer-consistent reconstruction, the rates the gyroscope's;
            ``update`` then needs ``imu``), ``"estimate"`` (the reconstruction alone, which breaks
            on tight turns: docs/comparison.md) or ``"level"`` (Theta = (yaw, 0, 0),
            Theta' = 0; an ablation).
        implementation: ``"python"`` (``quadpath.control.ObserverController``) or ``"c"``
            (``quadpath.control.c_controller.CController``, the generated C in double).
        g, l: gravity and thrust saturation level; further keyword arguments go to the inner
            controller.
        max_heading_rate: the inner law's governor bound (rad/s, step 7b); None: the motor-lag
            value :func:`~quadpath.adapters.rotorpy.lag.lag_heading_rate` of ``quad_params["tau_m"]``
            (2.5 rad/s for the Crazyflie; the rigid vehicle's 4 rad/s diverges behind its 72 ms lag
            on the 2 m/s figure-eight), the inner law's default without ``tau_m``.
    """

    def __init__(self, path: Any, speed: float, quad_params: Mapping, dt: float,
                 gains: Any = None, *, attitude: str = "imu", implementation: str = "python",
                 g: float = G, l: float | None = None, max_heading_rate: float | None = None,
                 **inner_kwargs: Any) -> None:
        if attitude not in ATTITUDE_SOURCES:
            raise ValueError(f"attitude: expected one of {ATTITUDE_SOURCES}, got {attitude!r}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt: expected a positive finite sample time (s), got {dt!r}")
        if not (isinstance(speed, Real) and math.isfinite(speed) and speed > 0.0):
            raise ValueError(f"speed: expected a positive finite V* (m/s), got {speed!r}")
        if gains is None:
            from quadpath.control.tuning import default_gains

            gains = default_gains()
        self.vehicle = rotorpy_vehicle(quad_params)
        if max_heading_rate is None and "tau_m" in quad_params:
            max_heading_rate = lag_heading_rate(quad_params["tau_m"])
        inner_kwargs["max_heading_rate"] = max_heading_rate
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
        self._recon = (StateReconstruction(g=g, l=float(self.inner.l),
                                           yaw_reference=bool(getattr(path, "has_yaw_reference",
                                                                      False)))
                       if attitude != "level" else None)
        self.filter = AttitudeFilter(dt) if attitude == "imu" else None
        """The IMU attitude filter (``attitude="imu"``), else None."""
        self._ref_phi, self._ref_gam = _reference_step(self.dt)
        self.ref = np.full(4, np.nan)
        """The inner law's reference (sigma*, sigma*', sigma*'', sigma*''') at the last
        reconstructed sample (NaN before one; ``attitude="level"`` reconstructs none)."""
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

    def _sample_reference(self) -> np.ndarray:
        """The inner law's along-path reference at the sample its last step (run to the end)
        used, ``(sigma*, sigma*', sigma*'', sigma*''')`` (docs/architecture.md, R1): what its
        observer's sigma channel is taken against.

        The law advances the reference to the next sample at the end of its step (step 9,
        ``ref <- Phi ref + gam v_ref`` with the snap of step 7c fed back); this undoes that one
        propagation with the law's own target ``v_ref`` (after the governor and the rejoin factor), so the value is
        the one the step used, re-sync of step 6 (R1b) included."""
        inner = self.inner
        ref_next = np.asarray(inner.ref if self._c else inner.reference.ref, dtype=float)
        return np.linalg.solve(self._ref_phi, ref_next - self._ref_gam * float(inner.v_ref))

    def update(self, t: float, state: Mapping, flat_output: Any = None,
               imu: Mapping | None = None) -> dict:
        t = float(t)
        if self._last is not None and self._t_next is not None:
            if t < self._t_next - 1e-6 * self.dt:
                return dict(self._last)
            if t > self._t_next + 0.5 * self.dt:
                raise ValueError(f"t: controller sampled every dt = {self.dt} s but called at "
                                 f"{t} after {self._t_next - self.dt}; use a RotorPy step <= dt")
        if self.filter is not None and imu is None:
            raise ValueError("imu: attitude='imu' needs RotorPy's IMU measurement "
                             "({'gyro': ..., 'accel': ...}) at every sample")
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
        solved = self._recon is not None and was_initialised and status == 0
        if solved:
            xi_hat = z[:, 0:4].T.copy()
            self.ref = self._sample_reference()
            xi_hat[1:4, 0] += self.ref[1:4]  # xi_k = xi~_k + sigma*^(k-1) (sigma channel)
            s = float(inner.s)
            jet = self.path.jet(s)
            yaw_jet = self.path.yaw_jet(s) if self._recon.yaw_reference else None
            sigma = float(inner.sigma if self._c else inner.sigma_acc)
            y0 = self.y.copy()
            if self.filter is not None and self.filter.R is not None:
                y0[3:5] = euler_zyx(self.filter.R)[1:]  # warm start at the filter's tilt
            self.y = self._recon.solve(position, yaw, extension, sigma, jet, xi_hat, y0,
                                       yaw_jet)
        if self.filter is not None:
            gyro = np.asarray(imu["gyro"], dtype=float)
            if self.filter.R is None:
                self.filter.start(imu["accel"], yaw)
            else:
                r_ref = (Rotation.from_euler("ZYX", [yaw, self.y[3], self.y[4]]).as_matrix()[:, 2]
                         if solved else None)
                self.filter.update(gyro, yaw, r_ref)
            Theta = euler_zyx(self.filter.R)
            Theta_dot = np.linalg.solve(euler_rate_matrix(Theta), gyro)
        elif self._recon is not None:
            Theta = np.array([yaw, self.y[3], self.y[4]])
            Theta_dot = self.y[5:8]
        else:
            Theta = np.array([yaw, 0.0, 0.0])
            Theta_dot = np.zeros(3)
        thrust, moment = virtual_to_ctbm(u, Theta, Theta_dot, self.mass, self.inertia, self.g)
        rotor_thrusts = self._tm_to_f @ np.concatenate(([thrust], moment))
        speeds = rotor_thrusts / self._k_eta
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
            "quadpath_v_target": float(inner.v_ref),
            "quadpath_v_governor": float(inner.v_t),
            "quadpath_imu_rejected": 0 if self.filter is None else self.filter.rejected,
        }
        self._t_next = (t if self._t_next is None else self._t_next) + self.dt
        return dict(self._last)
