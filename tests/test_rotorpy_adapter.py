"""quadpath.adapters.rotorpy on RotorPy 3.0.0.

Skips when rotorpy is not installed, except in CI (CI=true), where a missing rotorpy fails.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping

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


# ------------------------------------------------------------------ closed loop on RotorPy
class _GuardedState(Mapping):
    """A RotorPy state that allows reading only 'x' (position) and 'q' (for the yaw): any other
    key, and any bulk access (iteration, len, keys, items, values, copying), raises."""

    def __init__(self, state, log):
        self._state, self._log = state, log

    def __getitem__(self, key):
        if key not in ("x", "q"):
            raise AssertionError(f"the adapter read the forbidden state key {key!r}")
        self._log.add(key)
        return self._state[key]

    def __iter__(self):
        raise AssertionError("the adapter iterated over the state")

    def __len__(self):
        raise AssertionError("the adapter took len() of the state")


class _Forbidden:
    """A flat output the quadpath controller must not touch (its reference is its own)."""

    def __getitem__(self, key):
        raise AssertionError(f"the adapter read the flat output {key!r}")

    def __getattr__(self, name):
        raise AssertionError(f"the adapter used the flat output ({name})")


class _Guard:
    def __init__(self, controller):
        self.controller, self.read = controller, set()

    def update(self, t, state, flat_output, **imu):
        return self.controller.update(t, _GuardedState(state, self.read), _Forbidden(), **imu)


def _exact_imu():
    """RotorPy's IMU without noise (deterministic flights)."""
    from rotorpy.sensors.imu import Imu

    zero = {"initial_bias": np.zeros(3), "noise_density": np.zeros(3), "random_walk": np.zeros(3)}
    return Imu(accelerometer_params=dict(zero), gyroscope_params=dict(zero), sampling_rate=500)


def _circle_flight(duration, implementation="python", attitude="imu"):
    path = Circle(1.5, center=(0, 0, 1))
    traj = adapter.ArcLengthTrajectory(path, 1.5)
    f = traj.update(0.0)
    veh = Multirotor(QP, control_abstraction="cmd_ctbm", aero=True)
    ctrl = adapter.QuadpathController(path, 1.5, QP, 0.002, gains=adapter.crazyflie_gains(),
                                      implementation=implementation, attitude=attitude)
    guard = _Guard(ctrl)
    out = adapter.fly(veh, guard, traj, NoWind(), adapter.hover_state(f["x"], f["yaw"], QP),
                      t_final=duration, dt=0.002, imu=_exact_imu() if attitude == "imu" else None)
    return out, guard, ctrl


def test_closed_loop_circle_on_rotorpy_measures_only_position_yaw_and_imu():
    """6 s on RotorPy's Crazyflie (motor lag, rotor drag) from rest on the circle R = 1.5 m at
    1.5 m/s: no divergence, within 3 cm of the circle throughout (start from rest included; 1.4 cm
    seen), within 1 cm (0.3 cm seen) and moving along it at 1.3..1.8 m/s over the last second (the
    law's along-path reference is still finishing its ramp from rest then). Every state read goes
    through a guard that fails on anything but position and orientation (the IMU measurement
    comes separately, from RotorPy's Imu); the flat output (the timed reference SE3Control
    uses) is never touched. The IMU attitude filter stays within 1 degree of RotorPy's true
    tilt (read here, in the test)."""
    out, guard, ctrl = _circle_flight(6.0)
    assert out["status"] == "ok"
    assert guard.read == {"x", "q"}
    x, v, t = out["x"], out["v"], out["t"]
    dist = np.hypot(np.hypot(x[:, 0], x[:, 1]) - 1.5, x[:, 2] - 1.0)
    assert dist.max() < 0.03, dist.max()
    last = t >= 5.0
    assert dist[last].max() < 0.01, dist[last].max()
    tangent = np.stack([-x[:, 1], x[:, 0], np.zeros_like(t)], axis=1)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    along = np.sum(v * tangent, axis=1) * 1.5 / np.hypot(x[:, 0], x[:, 1])
    assert np.all((along[last] > 1.3) & (along[last] < 1.8)), along[last]
    # the reconstruction from the observer matches RotorPy's true velocity (read here, in the test)
    assert np.linalg.norm(ctrl.y[0:3] - v[-1]) < 0.01
    from scipy.spatial.transform import Rotation

    tilt_true = Rotation.from_quat(out["q"][-1]).as_matrix()[:, 2]
    assert math.degrees(math.acos(min(1.0, ctrl.filter.R[:, 2] @ tilt_true))) < 1.0


def test_controller_dict_has_the_keys_rotorpy_environment_needs():
    path = Circle(1.5, center=(0, 0, 1))
    ctrl = adapter.QuadpathController(path, 1.5, QP, 0.002, gains=adapter.crazyflie_gains(),
                                      attitude="estimate")
    f = adapter.ArcLengthTrajectory(path, 1.5).update(0.0)
    with pytest.raises(ValueError, match="imu"):
        adapter.QuadpathController(path, 1.5, QP, 0.002).update(
            0.0, adapter.hover_state(f["x"], f["yaw"], QP), None)
    out = ctrl.update(0.0, adapter.hover_state(f["x"], f["yaw"], QP), None)
    for key in ("cmd_thrust", "cmd_moment", "cmd_motor_speeds", "cmd_motor_thrusts", "cmd_q",
                "cmd_w", "cmd_v", "cmd_acc"):
        assert key in out
    # first sample at rest on the path: hover thrust (ubar1 = 0), and the moment that realises
    # the inner controller's first Euler accelerations from a level attitude at rest
    from quadpath.flight.vehicle import forces_to_controls

    assert abs(out["cmd_thrust"] - QP["mass"] * 9.81) < 1e-12
    u = forces_to_controls(ctrl.vehicle, ctrl.inner.F)
    _, moment = adapter.virtual_to_ctbm(u, (f["yaw"], 0, 0), (0, 0, 0), QP["mass"], INERTIA)
    np.testing.assert_allclose(out["cmd_moment"], moment, rtol=1e-12, atol=0)
    assert np.linalg.norm(moment) > 0  # it starts pitching forward at once (sigma~2 = -V*)
    # held between samples, refused when called less often than dt
    held = ctrl.update(0.001, adapter.hover_state(f["x"], f["yaw"], QP), None)
    assert held["cmd_thrust"] == out["cmd_thrust"]
    ctrl.update(0.002, adapter.hover_state(f["x"], f["yaw"], QP), None)
    with pytest.raises(ValueError, match="t"):
        ctrl.update(0.010, adapter.hover_state(f["x"], f["yaw"], QP), None)
    with pytest.raises(ValueError, match="attitude"):
        adapter.QuadpathController(path, 1.5, QP, 0.002, attitude="true")
    with pytest.raises(ValueError, match="implementation"):
        adapter.QuadpathController(path, 1.5, QP, 0.002, implementation="rust")
    for speed in (0.0, -1.0, float("nan"), "fast"):
        with pytest.raises(ValueError, match="speed"):
            adapter.QuadpathController(path, speed, QP, 0.002)


def test_reconstruction_inverts_the_normal_form():
    """StateReconstruction recovers (V, theta, psi, Theta') from exact xi2..xi4 (random states
    near a path that is not arc-length parameterised)."""
    import quadpath

    rng = np.random.default_rng(1)
    rec = adapter.StateReconstruction(iterations=4)
    path = FigureEight(center=(0, 0, 1.5))
    for _ in range(20):
        s = rng.uniform(0, 2 * np.pi)
        jet = path.jet(s)
        t = jet[1] / np.linalg.norm(jet[1])
        n1 = np.array([-t[1], t[0], 0.0]) / np.hypot(t[0], t[1])
        n2 = np.cross(t, n1)
        x = np.zeros(16)
        x[0:3] = jet[0] + 0.1 * rng.normal() * n1 + 0.1 * rng.normal() * n2
        x[3:6] = 1.5 * t + 0.3 * rng.normal(size=3)
        x[6] = math.atan2(t[1], t[0]) + 0.1 * rng.normal()
        x[7:9] = 0.2 * rng.normal(size=2)
        x[9:12] = 0.5 * rng.normal(size=3)
        x[12:16] = 0.5 * rng.normal(size=4)
        r = quadpath.normal_form(x, s, 0.0, jet)
        y0 = np.concatenate([1.5 * t, np.zeros(5)])
        y = rec.solve(x[0:3], x[6], x[12:16], 0.0, jet, r.xi, y0)
        np.testing.assert_allclose(y, x[[3, 4, 5, 7, 8, 9, 10, 11]], atol=1e-9)


def test_runs_inside_rotorpy_environment():
    """RotorPy's own Environment/simulate loop accepts the controller (its control dict has every
    key simulate merges); 1 s at 500 Hz, guard on the state keys as above. RotorPy's loop gives
    the controller no IMU measurement, so the attitude is the observer-consistent estimate."""
    from rotorpy.environments import Environment
    from rotorpy.simulate import ExitStatus

    path = Circle(1.5, center=(0, 0, 1))
    traj = adapter.ArcLengthTrajectory(path, 1.5)
    f = traj.update(0.0)
    veh = Multirotor(QP, initial_state=adapter.hover_state(f["x"], f["yaw"], QP),
                     control_abstraction="cmd_ctbm", aero=True)
    guard = _Guard(adapter.QuadpathController(path, 1.5, QP, 0.002,
                                              gains=adapter.crazyflie_gains(),
                                              attitude="estimate"))
    env = Environment(vehicle=veh, controller=guard, trajectory=traj, sim_rate=500)
    result = env.run(t_final=1.0, use_mocap=False, terminate=False, plot=False)
    assert result["exit"] == ExitStatus.TIMEOUT
    assert guard.read == {"x", "q"}
    x = result["state"]["x"]
    dist = np.hypot(np.hypot(x[:, 0], x[:, 1]) - 1.5, x[:, 2] - 1.0)
    assert dist.max() < 0.05, dist.max()
    assert np.all(result["control"]["quadpath_status"][1:] == 0)


def test_c_controller_flies_rotorpy_like_the_python_one():
    """implementation="c" (the generated C controller in double, through ctypes) gives the same
    flight as the Python controller on RotorPy (1 s, same plant)."""
    pytest.importorskip("quadpath.control.c_controller")
    py, _, _ = _circle_flight(1.0, implementation="python")
    c, _, _ = _circle_flight(1.0, implementation="c")
    assert py["status"] == c["status"] == "ok"
    np.testing.assert_allclose(c["x"], py["x"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(c["cmd_moment"], py["cmd_moment"], rtol=1e-6, atol=1e-12)


def test_arc_length_trajectory_on_an_open_path_holds_the_end():
    from quadpath.paths import Helix

    path = Helix(1.5, pitch=0.5, turns=1.0, center=(0, 0, 0.5))
    traj = adapter.ArcLengthTrajectory(path, 1.5)
    end = traj.update(2.0 * path.length / 1.5)
    np.testing.assert_allclose(end["x"], path.jet(path.s_range[1])[0], atol=1e-12)
    assert np.all(end["x_dot"] == 0) and end["yaw_dot"] == 0
    mid = traj.update(0.5 * path.length / 1.5)
    np.testing.assert_allclose(mid["x"], path.jet(0.5 * path.s_range[1])[0], atol=1e-9)


def test_fly_rejects_bad_steps():
    path = Circle(1.5, center=(0, 0, 1))
    traj = adapter.ArcLengthTrajectory(path, 1.5)
    veh = Multirotor(QP, control_abstraction="cmd_ctbm", aero=False)
    st = adapter.hover_state(traj.update(0.0)["x"], 0.0, QP)
    with pytest.raises(ValueError, match="dt"):
        adapter.fly(veh, SE3Control(QP), traj, NoWind(), st, 1.0, 0.0)
    with pytest.raises(ValueError, match="t_final"):
        adapter.fly(veh, SE3Control(QP), traj, NoWind(), st, float("nan"), 0.01)


class _TiltProbe:
    """Passes the calls on to the adapter and records the angle (deg) between the thrust axis
    the adapter's mapping uses and RotorPy's true one (the test reads the truth, not the adapter)."""

    def __init__(self, controller):
        self.controller, self.errors = controller, []

    def update(self, t, state, flat_output, **imu):
        from scipy.spatial.transform import Rotation

        c = self.controller
        out = c.update(t, state, flat_output, **imu)
        true = Rotation.from_quat(state["q"])
        yaw = true.as_euler("ZYX")[0]  # the measured yaw, as the adapter uses it
        used = (c.filter.R[:, 2] if c.filter is not None
                else Rotation.from_euler("ZYX", [yaw, c.y[3], c.y[4]]).as_matrix()[:, 2])
        self.errors.append(math.degrees(math.acos(min(1.0, float(used @ true.as_matrix()[:, 2])))))
        return out


def test_tight_turns_fly_on_the_imu_attitude_where_the_estimate_breaks():
    """The scenario figure-eight (radius of curvature down to 0.45 m) at 1 m/s, 6 s from rest:
    with the attitude from the observer's estimates alone the reconstructed tilt leaves the true
    one by more than 5 degrees; with the IMU attitude filter it stays within 2 degrees of it and
    the flight stays within 10 cm of the path (about 5 cm seen during the start)."""
    from quadpath.paths import FigureEight
    from quadpath.results.truth import truth_columns

    path = FigureEight(2.0, 2.0, 0.5, center=(0, 0, 1.5))
    traj = adapter.ArcLengthTrajectory(path, 1.0)
    f = traj.update(0.0)
    worst = {}
    for attitude in ("estimate", "imu"):
        ctrl = adapter.QuadpathController(path, 1.0, QP, 0.002, gains=adapter.crazyflie_gains(),
                                          attitude=attitude)
        veh = Multirotor(QP, control_abstraction="cmd_ctbm", aero=True)
        probe = _TiltProbe(ctrl)
        out = adapter.fly(veh, probe, traj, NoWind(), adapter.hover_state(f["x"], f["yaw"], QP),
                          t_final=6.0, dt=0.002, imu=_exact_imu() if attitude == "imu" else None)
        worst[attitude] = (max(probe.errors), out)
    assert worst["estimate"][0] > 5.0
    err, out = worst["imu"]
    assert out["status"] == "ok" and err < 2.0, err
    dist = truth_columns(path, out["t"], out["x"], out["v"], 1.0)["dist"]
    assert dist.max() < 0.10, dist.max()


class _ReferenceProbe:
    """Passes the calls on to the adapter and records, per sample, the time, how far the
    adapter's reference ``ref[0]`` is from the one the inner law used (``sigma - xi~1[0]``),
    the error of the reconstructed velocity against RotorPy's true one (read here, in the test),
    the law's governed target speed and its reference speed sigma*' (advanced to the next
    sample)."""

    def __init__(self, controller):
        self.controller, self.rows = controller, []

    def update(self, t, state, flat_output, **imu):
        c = self.controller
        out = c.update(t, state, flat_output, **imu)
        inner = c.inner
        self.rows.append((t, c.ref[0] - (inner.sigma - inner.xi1[0]),
                          float(np.linalg.norm(c.y[0:3] - state["v"])), inner.v_t,
                          inner.reference.ref[1]))
        return out


def test_tight_turns_at_2_m_s_reconstruct_against_the_law_s_own_reference():
    """The scenario figure-eight (radius of curvature down to 0.45 m) at V* = 2 m/s, 4 s from
    rest on the IMU attitude: the law's governor lowers the target speed to the adapter's motor-lag
    heading-rate bound (lag_heading_rate(tau_m) = 2.5 rad/s, below the rigid vehicle's R_MAX, times
    the 0.45 m radius of curvature), the flight stays within 5 cm of the path (2.6 cm seen), the
    reference the adapter reconstructs against is the one the law's step used, and the
    reconstructed velocity matches RotorPy's true one within 1 cm/s while that reference is
    still accelerating from rest (the former assumption sigma*' = V* was off by V* - sigma*',
    more than 1 m/s at first)."""
    from quadpath.control.reference import R_MAX
    from quadpath.results.truth import truth_columns

    path = FigureEight(2.0, 2.0, 0.5, center=(0, 0, 1.5))
    traj = adapter.ArcLengthTrajectory(path, 2.0)
    f = traj.update(0.0)
    ctrl = adapter.QuadpathController(path, 2.0, QP, 0.002, gains=adapter.crazyflie_gains())
    r_max = adapter.lag_heading_rate(QP["tau_m"])
    assert ctrl.inner.max_heading_rate == r_max < R_MAX
    probe = _ReferenceProbe(ctrl)
    veh = Multirotor(QP, control_abstraction="cmd_ctbm", aero=True)
    out = adapter.fly(veh, probe, traj, NoWind(), adapter.hover_state(f["x"], f["yaw"], QP),
                      t_final=4.0, dt=0.002, imu=_exact_imu())
    assert out["status"] == "ok"
    dist = truth_columns(path, out["t"], out["x"], out["v"], 2.0)["dist"]
    assert dist.max() < 0.05, dist.max()
    t, ref_gap, vel_err, v_t, ref1 = np.array(probe.rows).T
    assert v_t.min() == pytest.approx(r_max * 0.45, rel=0.01), v_t.min()
    solved = np.isfinite(ref_gap)
    assert solved[1:].all()
    assert np.abs(ref_gap[solved]).max() < 1e-9
    accelerating = (t >= 0.5) & (ref1 < 0.9 * v_t)
    assert accelerating.sum() > 250
    assert vel_err[accelerating].max() < 0.01, vel_err[accelerating].max()


@pytest.mark.parametrize("implementation", ["python", "c"])
def test_adapter_passes_the_motor_lag_heading_rate_bound(implementation):
    """Without max_heading_rate the inner law gets lag_heading_rate(tau_m) (lower for a longer lag,
    R_MAX for a short one), with it the given value; a bad one is refused by name."""
    from quadpath.control.reference import R_MAX

    path = Circle(1.0, center=(0, 0, 1))
    assert adapter.lag_heading_rate(0.144) < adapter.lag_heading_rate(0.072) < R_MAX
    assert adapter.lag_heading_rate(0.01) == R_MAX
    for tau in (0.072, 0.144):
        ctrl = adapter.QuadpathController(path, 1.0, {**QP, "tau_m": tau}, 0.002, implementation=implementation)
        assert ctrl.inner.max_heading_rate == adapter.lag_heading_rate(tau)
        assert ctrl.inner.gains_summary()["governor"]["max_heading_rate"] == adapter.lag_heading_rate(tau)
    ctrl = adapter.QuadpathController(path, 1.0, QP, 0.002, implementation=implementation, max_heading_rate=3.0)
    assert ctrl.inner.max_heading_rate == 3.0
    with pytest.raises(ValueError, match="max_heading_rate"):
        adapter.QuadpathController(path, 1.0, QP, 0.002, implementation=implementation, max_heading_rate=-1.0)


def test_lag_aware_gains_follow_the_motor_lag():
    """The rule picks slower poles for a longer lag, the chosen loop decays, quadpath's default
    gains do not behind the Crazyflie's lag, and crazyflie_gains() is the rule's choice."""
    from quadpath.adapters.rotorpy import lag
    from quadpath.control.tuning import DEFAULT_K, DEFAULT_LAMBDA

    tau = QP["tau_m"]
    assert lag.lag_growth_rate(DEFAULT_LAMBDA, DEFAULT_K, 0.002, tau) > 0.0
    lam, k, rate = lag.lag_aware_choice(tau, 0.002)
    assert rate <= -lag.DECAY_FRACTION * lam
    assert (lam, k) == (adapter.CRAZYFLIE_LAMBDA, adapter.CRAZYFLIE_K)
    assert lag.lag_aware_choice(0.02, 0.002)[0] > lam > lag.lag_aware_choice(0.09, 0.002)[0]
    with pytest.raises(ValueError, match="tau"):
        lag.lag_aware_choice(0.5, 0.002)
    with pytest.raises(ValueError, match="tau"):
        lag.lag_growth_rate(1.5, 60.0, 0.002, -1.0)
