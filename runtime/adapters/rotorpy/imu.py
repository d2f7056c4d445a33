"""Attitude and body rates from RotorPy's IMU, as a vehicle's attitude estimator would get them.

The mapping of the virtual controls to ``cmd_ctbm`` (:mod:`~quadpath.adapters.rotorpy.mapping`)
needs the attitude Theta and its rate Theta'. A vehicle measures its body rates (gyroscope) and
its specific force (accelerometer); it does not measure its attitude. :class:`AttitudeFilter` is
a complementary filter on SO(3) (Mahony et al., IEEE TAC 53(5), 2008, the "passive" form):

- start: at rest the accelerometer reads ``R^T g e3``; the tilt is taken from it, the heading from
  the measured yaw;
- propagation: ``R <- R expm([omega_m dt]x)`` with the gyroscope's body rates ``omega_m``;
- correction (world frame, after each propagation): the thrust axis ``b3 = R e3`` is turned
  towards a reference direction ``r_ref`` at the rate ``tilt_gain`` (1/s), and the heading towards
  the measured yaw at the rate ``yaw_gain`` (1/s). ``r_ref`` is the thrust direction the
  observer's estimates imply (:class:`~quadpath.adapters.rotorpy.reconstruction.StateReconstruction`):
  the only low-frequency information on the tilt the controller has, since in flight the
  accelerometer of a multirotor reads mostly the thrust along its own z axis. A reference that
  leaves the filter's tilt by more than ``gate`` (rad) is ignored for that sample (observer
  peaking), so the gyroscope alone carries the attitude through it.

The rates the mapping uses are the gyroscope's: ``Theta' = E(Theta)^-1 omega_m`` (eq. 8 angles,
Z-Y-X); the gyroscopic term uses ``omega_m`` directly.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation


def _skew_exp(v: np.ndarray) -> np.ndarray:
    return Rotation.from_rotvec(v).as_matrix()


def euler_zyx(R: np.ndarray) -> np.ndarray:
    """``Theta = (phi, theta, psi)`` (yaw, pitch, roll) of ``R = Rz(phi) Ry(theta) Rx(psi)``."""
    return np.array([
        math.atan2(R[1, 0], R[0, 0]),
        -math.asin(max(-1.0, min(1.0, R[2, 0]))),
        math.atan2(R[2, 1], R[2, 2]),
    ])


class AttitudeFilter:
    """Complementary attitude filter: gyroscope propagation, tilt towards a reference thrust
    direction, heading towards the measured yaw (module docstring).

    Args:
        dt: sample period (s); tilt_gain, yaw_gain: correction rates (1/s, >= 0);
        gate: largest tilt innovation (rad) a reference may have to be used.

    The defaults were chosen on RotorPy's Crazyflie (figure-eight with 0.45 m turns at 1 m/s,
    6-12 s flights): tilt_gain 1/s with a 10 degree gate left 2.1 degrees of tilt error, 0.3/s with
    5 degrees 0.7 degrees (the true attitude: 14.4 mm RMS distance after 8 s, the filter 14.7 mm).
    """

    def __init__(self, dt: float, tilt_gain: float = 0.3, yaw_gain: float = 5.0,
                 gate: float = math.radians(5.0)) -> None:
        for name, value in (("dt", dt), ("gate", gate)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: expected a positive finite number, got {value!r}")
        for name, value in (("tilt_gain", tilt_gain), ("yaw_gain", yaw_gain)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
        self.dt = float(dt)
        self.tilt_gain = float(tilt_gain)
        self.yaw_gain = float(yaw_gain)
        self.gate = float(gate)
        self.R: np.ndarray | None = None
        """Estimated rotation body -> world (None before the first sample)."""
        self.rejected = 0
        """Number of reference directions ignored by the gate."""

    def reset(self) -> None:
        self.R = None
        self.rejected = 0

    def start(self, accel: Any, yaw: float) -> None:
        """Initialise at rest: tilt from the accelerometer (``R^T g e3``), heading ``yaw``."""
        a = np.asarray(accel, dtype=float)
        n = float(np.linalg.norm(a))
        if a.shape != (3,) or not (math.isfinite(n) and n > 0.0):
            raise ValueError(f"accel: expected a finite non-zero (3,) vector, got {accel!r}")
        f = a / n  # = R^T e3 at rest
        theta = -math.asin(max(-1.0, min(1.0, f[0])))
        psi = math.atan2(f[1], f[2])
        self.R = Rotation.from_euler("ZYX", [float(yaw), theta, psi]).as_matrix()

    def update(self, gyro: Any, yaw: float, r_ref: Any = None) -> np.ndarray:
        """Propagate with the body rates ``gyro`` over dt and correct; returns R (3, 3)."""
        if self.R is None:
            raise ValueError("AttitudeFilter.update: call start() first")
        w = np.asarray(gyro, dtype=float)
        if w.shape != (3,) or not np.all(np.isfinite(w)):
            raise ValueError(f"gyro: expected a finite (3,) vector, got {gyro!r}")
        R = self.R @ _skew_exp(w * self.dt)
        correction = np.zeros(3)
        if r_ref is not None:
            r = np.asarray(r_ref, dtype=float)
            nr = float(np.linalg.norm(r))
            if np.all(np.isfinite(r)) and nr > 0.0:
                e = np.cross(R[:, 2], r / nr)
                if math.asin(min(1.0, float(np.linalg.norm(e)))) <= self.gate:
                    correction += self.tilt_gain * e
                else:
                    self.rejected += 1
        if math.isfinite(yaw):
            err = math.remainder(float(yaw) - math.atan2(R[1, 0], R[0, 0]), 2.0 * math.pi)
            correction[2] += self.yaw_gain * err
        R = _skew_exp(correction * self.dt) @ R
        u, _, vt = np.linalg.svd(R)  # re-orthonormalise
        self.R = u @ vt
        return self.R
