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

Modules: :mod:`~quadpath.adapters.rotorpy.mapping` (frames and the exact mapping),
:mod:`~quadpath.adapters.rotorpy.reconstruction`, :mod:`~quadpath.adapters.rotorpy.trajectory`,
:mod:`~quadpath.adapters.rotorpy.controller`, :mod:`~quadpath.adapters.rotorpy.params`,
:mod:`~quadpath.adapters.rotorpy.loop`, :mod:`~quadpath.adapters.rotorpy.imu` (the attitude filter on
RotorPy's IMU), :mod:`~quadpath.adapters.rotorpy.lag` (motor-lag-aware gains and heading-rate bound),
:mod:`~quadpath.adapters.rotorpy.scenario` (``[simulation] plant = "rotorpy"``).

Unmodelled here, on purpose (they are what makes the plant independent): the first-order motor
lag (tau_m = 0.072 s for the Crazyflie, i.e. the moments arrive late), rotor drag and induced
inflow (aero=True), the rotor-speed limits 0..2500 rad/s and the wind. The observer lumps them into
its extended state (sigma^), exactly as the paper intends for model mismatch.
"""

from quadpath.adapters.rotorpy.controller import (
    CRAZYFLIE_K,
    CRAZYFLIE_LAMBDA,
    CRAZYFLIE_N,
    QuadpathController,
    crazyflie_gains,
)
from quadpath.adapters.rotorpy.imu import AttitudeFilter
from quadpath.adapters.rotorpy.lag import lag_aware_choice, lag_aware_gains, lag_growth_rate, lag_heading_rate
from quadpath.adapters.rotorpy.loop import fly, hover_state
from quadpath.adapters.rotorpy.mapping import (
    ctbm_to_virtual,
    euler_rate_matrix,
    euler_rate_matrix_dot,
    virtual_to_ctbm,
    yaw_from_quaternion,
)
from quadpath.adapters.rotorpy.params import crazyflie_params, inertia_matrix, rotorpy_vehicle
from quadpath.adapters.rotorpy.reconstruction import StateReconstruction
from quadpath.adapters.rotorpy.trajectory import ArcLengthTrajectory

__all__ = [
    "CRAZYFLIE_K",
    "CRAZYFLIE_LAMBDA",
    "CRAZYFLIE_N",
    "ArcLengthTrajectory",
    "AttitudeFilter",
    "QuadpathController",
    "StateReconstruction",
    "crazyflie_gains",
    "crazyflie_params",
    "ctbm_to_virtual",
    "euler_rate_matrix",
    "euler_rate_matrix_dot",
    "fly",
    "hover_state",
    "inertia_matrix",
    "lag_aware_choice",
    "lag_aware_gains",
    "lag_growth_rate",
    "lag_heading_rate",
    "rotorpy_vehicle",
    "virtual_to_ctbm",
    "yaw_from_quaternion",
]
