"""quadpath.adapters.rotorpy on RotorPy 3.0.0 (issue 5).

Skips when rotorpy is not installed, except in CI (CI=true), where a missing rotorpy fails.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

if os.environ.get("CI", "").lower() == "true":
    import rotorpy  # noqa: F401  (must be installed in CI: fail, do not skip)
else:
    pytest.importorskip("rotorpy", reason="rotorpy not installed (pip install 'quadpath[rotorpy]')")

from quadpath.adapters import rotorpy as adapter
from quadpath.paths import Circle, FigureEight
from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.vehicles.multirotor import Multirotor
from rotorpy.wind.default_winds import NoWind
from scipy.spatial.transform import Rotation

QP = adapter.crazyflie_params()
INERTIA = adapter.inertia_matrix(QP)


def _rotorpy_state(Theta, Theta_dot, rotor_speeds=None):
    E = adapter.euler_rate_matrix(Theta)
    return {
        "x": np.zeros(3),
        "v": np.zeros(3),
        "q": Rotation.from_euler("ZYX", Theta).as_quat(),
        "w": E @ np.asarray(Theta_dot, dtype=float),
        "wind": np.zeros(3),
        "rotor_speeds": np.zeros(4) if rotor_speeds is None else rotor_speeds,
    }


@pytest.mark.parametrize(
    "Theta, Theta_dot, u",
    [
        ((0.7, 0.2, -0.15), (0.8, -0.5, 0.3), (1.2, 3.0, -2.0, 5.0)),
        ((-2.5, -0.4, 0.3), (-1.5, 2.0, -1.0), (-0.8, -4.0, 6.0, -3.0)),
        ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.0, 1.0, 1.0)),
    ],
)
def test_mapping_realises_the_commanded_euler_accelerations_in_rotorpy(Theta, Theta_dot, u):
    """RotorPy's own rigid body (statedot, rotors at the commanded speeds, no aero) returns the
    accelerations eq. 4 and eq. 8 prescribe: Theta'' = (u2, u3, u4), V' = r(Theta) (u1+g) - g e3."""
    veh = Multirotor(QP, control_abstraction="cmd_ctbm", aero=False)
    thrust, moment = adapter.virtual_to_ctbm(u, Theta, Theta_dot, QP["mass"], INERTIA)
    control = {"cmd_thrust": thrust, "cmd_moment": moment}
    state = _rotorpy_state(Theta, Theta_dot)
    state["rotor_speeds"] = veh.get_cmd_motor_speeds(state, control)
    assert np.all(state["rotor_speeds"] > 0)  # inside the allocation, nothing clipped
    sd = veh.statedot(state, control, 0.01)
    E = adapter.euler_rate_matrix(Theta)
    Ed = adapter.euler_rate_matrix_dot(Theta, Theta_dot)
    theta_ddot = np.linalg.solve(E, sd["wdot"] - Ed @ np.asarray(Theta_dot))
    np.testing.assert_allclose(theta_ddot, u[1:], rtol=0, atol=1e-9)
    phi, th, ps = Theta
    r = np.array(
        [
            math.cos(phi) * math.sin(th) * math.cos(ps) + math.sin(phi) * math.sin(ps),
            math.sin(phi) * math.sin(th) * math.cos(ps) - math.cos(phi) * math.sin(ps),
            math.cos(th) * math.cos(ps),
        ]
    )
    np.testing.assert_allclose(sd["vdot"], r * (u[0] + 9.81) - [0, 0, 9.81], atol=1e-12)
    back = adapter.ctbm_to_virtual(thrust, moment, Theta, Theta_dot, QP["mass"], INERTIA)
    np.testing.assert_allclose(back, u, atol=1e-9)


def _short_step_error(mapping) -> float:
    """Euler-angle error after 50 ms of RotorPy (fast motors, no aero) under ``mapping``, against
    Theta + Theta' t + Theta'' t^2 / 2 (Theta'' = (u2, u3, u4) held)."""
    params = dict(QP, tau_m=1e-4)
    veh = Multirotor(params, control_abstraction="cmd_ctbm", aero=False,
                     integrator_kwargs={"method": "RK45", "rtol": 1e-10, "atol": 1e-12})
    Theta = np.array([0.4, 0.1, -0.2])
    Theta_dot = np.array([0.5, -0.3, 0.4])
    u = np.array([0.5, 2.0, -1.5, 3.0])
    state = _rotorpy_state(Theta, Theta_dot)
    thrust, moment = mapping(u, Theta, Theta_dot)
    state["rotor_speeds"] = veh.get_cmd_motor_speeds(
        state, {"cmd_thrust": thrust, "cmd_moment": moment})
    dt, n = 0.002, 25
    for _ in range(n):
        # the command is recomputed from RotorPy's true attitude, so the same u is asked for
        Th = Rotation.from_quat(state["q"]).as_euler("ZYX")
        Td = np.linalg.solve(adapter.euler_rate_matrix(Th), state["w"])
        thrust, moment = mapping(u, Th, Td)
        state = veh.step(state, {"cmd_thrust": thrust, "cmd_moment": moment}, dt)
    T = n * dt
    got = Rotation.from_quat(state["q"]).as_euler("ZYX")
    return float(np.max(np.abs(got - (Theta + Theta_dot * T + 0.5 * u[1:] * T**2))))


def test_mapping_over_a_short_rotorpy_step_matches_the_euler_model():
    """End to end through RotorPy's integrator and quaternion (frames: body FLU, scalar-last q,
    Z-Y-X angles). A naive small-angle mapping M = I (psi'', theta'', phi'') without E' and the
    gyroscopic term fails the same check, so the check can tell the difference."""
    def exact(u, Th, Td):
        return adapter.virtual_to_ctbm(u, Th, Td, QP["mass"], INERTIA)

    def naive(u, Th, Td):
        return QP["mass"] * (u[0] + 9.81), INERTIA @ u[1:][::-1]

    assert _short_step_error(exact) < 1e-5  # the rest is the 2 ms zero-order hold
    assert _short_step_error(naive) > 1e-4


def test_yaw_from_quaternion_matches_zyx_euler_angles():
    rng = np.random.default_rng(3)
    for _ in range(200):
        Theta = rng.uniform([-math.pi, -1.4, -1.4], [math.pi, 1.4, 1.4])
        q = Rotation.from_euler("ZYX", Theta).as_quat() * rng.uniform(0.5, 2.0)
        assert abs(adapter.yaw_from_quaternion(q) - Theta[0]) < 1e-12
    with pytest.raises(ValueError, match="q"):
        adapter.yaw_from_quaternion([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="q"):
        adapter.yaw_from_quaternion([0.0, 0.0, 1.0])


def test_mapping_rejects_bad_input():
    with pytest.raises(ValueError, match="u"):
        adapter.virtual_to_ctbm([0.0, 0.0, 0.0], (0, 0, 0), (0, 0, 0), 0.03, INERTIA)
    with pytest.raises(ValueError, match="Theta_dot"):
        adapter.virtual_to_ctbm([0, 0, 0, 0], (0, 0, 0), (0, float("nan"), 0), 0.03, INERTIA)
    with pytest.raises(ValueError, match="mass"):
        adapter.virtual_to_ctbm([0, 0, 0, 0], (0, 0, 0), (0, 0, 0), -1.0, INERTIA)
    with pytest.raises(ValueError, match="inertia"):
        adapter.virtual_to_ctbm([0, 0, 0, 0], (0, 0, 0), (0, 0, 0), 0.03, np.eye(2))


@pytest.mark.parametrize("path", [Circle(1.5, center=(0, 0, 1)), FigureEight(center=(0, 0, 1.5))])
def test_arc_length_trajectory_derivatives_and_speed(path):
    traj = adapter.ArcLengthTrajectory(path, 1.5)
    h = 1e-4
    pairs = [("x", "x_dot"), ("x_dot", "x_ddot"), ("x_ddot", "x_dddot"), ("x_dddot", "x_ddddot"),
             ("yaw", "yaw_dot"), ("yaw_dot", "yaw_ddot")]
    for t in (0.3, 1.7, 4.2):
        f0, fp, fm = traj.update(t), traj.update(t + h), traj.update(t - h)
        assert abs(np.linalg.norm(f0["x_dot"]) - 1.5) < 1e-9
        for a, b in pairs:
            fd = (np.asarray(fp[a]) - np.asarray(fm[a])) / (2 * h)
            scale = 1.0 + np.max(np.abs(f0[b]))
            assert np.max(np.abs(fd - f0[b])) < 1e-5 * scale, (t, a, b)
        f0 = traj.update(t)  # the point itself lies at arc length 1.5 t (mod one lap)
        s = np.asarray([traj._s_last])
        assert np.allclose(path.jet(float(s[0]))[0], f0["x"])
        sigma = path.arc_length(s[0]) - path.arc_length(0.0)
        assert abs(sigma - (1.5 * t) % path.length) < 1e-9
    with pytest.raises(ValueError, match="speed"):
        adapter.ArcLengthTrajectory(path, 0.0)


def test_se3_baseline_tracks_the_timed_circle_without_wind():
    """The baseline is set up correctly: SE3Control on the same plant flies the arc-length timed
    circle to within 1 cm (after a 3 s start transient) in calm air."""
    path = Circle(1.5, center=(0, 0, 1))
    traj = adapter.ArcLengthTrajectory(path, 1.5)
    f = traj.update(0.0)
    veh = Multirotor(QP, control_abstraction="cmd_ctbm", aero=True)
    out = adapter.fly(veh, SE3Control(QP), traj, NoWind(), adapter.hover_state(f["x"], f["yaw"], QP),
                      t_final=5.0, dt=0.005)
    assert out["status"] == "ok"
    x = out["x"]
    dist = np.hypot(np.hypot(x[:, 0], x[:, 1]) - 1.5, x[:, 2] - 1.0)
    assert dist[out["t"] > 3.0].max() < 0.01
