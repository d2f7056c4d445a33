"""Fly a scenario on RotorPy's Multirotor (``[simulation] plant = "rotorpy"``).

The same scenario file, flown on RotorPy's Crazyflie (``Multirotor``, ``cmd_ctbm``, aero on,
motor lag, rotor-speed limits) through :class:`~quadpath.adapters.rotorpy.controller.QuadpathController`
with the IMU attitude filter (``attitude="imu"``: RotorPy's ``Imu`` with its default noise,
seeded by ``disturbances.seed``), one RotorPy step per controller sample (``1/controller.rate``;
``simulation.dt`` is the quadpath plant's step and is not used). Mapped from the scenario:

- the path, ``reference.speed``, the start (position and heading of ``[initial]``, at rest);
- ``[controller]`` gains; with neither ``poles``/``gamma`` nor ``k`` given, the motor-lag-aware
  choice for RotorPy's rotor lag (:func:`~quadpath.adapters.rotorpy.lag.lag_aware_choice`);
  ``max_heading_rate``, without it the motor-lag value (:func:`~quadpath.adapters.rotorpy.lag.lag_heading_rate`);
- ``[[disturbances.wind]]`` entries with ``velocity``: their profiles summed into RotorPy's wind
  (which acts through RotorPy's own rotor drag, so ``drag`` is not used); ``force`` entries
  cannot be mapped (RotorPy has no external force) and are refused.

Refused (ScenarioError naming the field): anything but the observer controller in Python, sampled
mode, faults, mass/inertia mismatch, measurement noise, vehicle overrides (RotorPy's Crazyflie is
the vehicle). The result has the timeseries columns of the quadpath plant (rotor forces F1..F4
are RotorPy's rotor thrusts ``k_eta w^2`` in RotorPy's rotor order; ``v_target`` and ``v_governor`` are the law's
target speeds at each sample) and ``meta`` with ``speed``,
``Fmax``, ``plant`` and ``rotorpy`` (exit status, attitude-filter rejections, samples with a
non-zero controller status) for the summary.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

_REFUSED_DEFAULTS = (
    ("simulation.engine", lambda s: s.simulation.engine, "python"),
    ("simulation.mode", lambda s: s.simulation.mode, "sampled"),
    ("controller.type", lambda s: s.controller.type, "observer"),
    ("disturbances.mass_mismatch", lambda s: s.disturbances.mass_mismatch, 0.0),
    ("disturbances.inertia_mismatch", lambda s: s.disturbances.inertia_mismatch, 0.0),
    ("disturbances.noise_position", lambda s: s.disturbances.noise_position, 0.0),
    ("disturbances.noise_yaw", lambda s: s.disturbances.noise_yaw, 0.0),
)


def check_scenario(scenario: Any) -> None:
    """ScenarioError for what RotorPy cannot fly (module docstring)."""
    from quadpath.scenario.reader import ScenarioError

    src = scenario.source
    for key, get, expected in _REFUSED_DEFAULTS:
        if get(scenario) != expected:
            raise ScenarioError(f'{src}: {key}: plant = "rotorpy" flies only {key} = '
                                f"{expected!r}, got {get(scenario)!r}")
    if scenario.faults:
        raise ScenarioError(f'{src}: faults: plant = "rotorpy" flies no faults')
    v = scenario.vehicle
    overrides = sorted(v.overrides) + (["Fmax"] if v.Fmax is not None else []) + (
        ["rotor_limits"] if not v.rotor_limits else [])
    if v.preset != "crazyflie" or overrides:
        key = "vehicle." + (overrides[0] if overrides else "preset")
        raise ScenarioError(f'{src}: {key}: plant = "rotorpy" flies RotorPy\'s Crazyflie '
                            "(preset \"crazyflie\", no overrides)")
    for i, w in enumerate(scenario.disturbances.wind):
        if w.force is not None:
            raise ScenarioError(f'{src}: disturbances.wind[{i}].force: plant = "rotorpy" maps '
                                "wind velocities only (RotorPy has no external force)")


class _ScenarioWind:
    """RotorPy wind (``update(t, position) -> m/s``): the sum of the scenario's wind profiles."""

    def __init__(self, profiles: list) -> None:
        self.profiles = profiles

    def update(self, t: float, position: Any) -> np.ndarray:
        w = np.zeros(3)
        for p in self.profiles:
            w += np.asarray(p(t), dtype=float)
        return w


def _wind(scenario: Any) -> _ScenarioWind:
    from quadpath.flight import disturbances as dist
    from quadpath.scenario.build import WIND_PROFILES, scenario_error

    profiles = []
    for i, w in enumerate(scenario.disturbances.wind):
        try:
            profiles.append(WIND_PROFILES[w.type](dist, w.velocity, w, scenario.simulation.duration))
        except ValueError as exc:
            raise scenario_error(exc, scenario.source, f"disturbances.wind[{i}]") from None
    return _ScenarioWind(profiles)


def _gains(scenario: Any, quad_params: dict, dt: float) -> Any:
    from dataclasses import replace

    from quadpath.adapters.rotorpy.lag import lag_aware_choice
    from quadpath.control.tuning import gamma_from_poles
    from quadpath.scenario.build import build_gains

    c = scenario.controller
    gains = build_gains(c, scenario.source)
    if c.poles is None and c.gamma is None and c.k is None:
        lam, k, _ = lag_aware_choice(float(quad_params["tau_m"]), dt)
        gains = replace(gains, gamma=gamma_from_poles(lam=lam), k=k)
    return gains


def fly_scenario(scenario: Any, path: Any, state0: Any, progress: bool = False) -> Any:
    """Fly ``scenario`` on RotorPy from the quadpath start state ``state0`` (12,: position,
    velocity, Theta = (yaw, pitch, roll), Theta'); returns a SimulationResult."""
    from quadpath.adapters.rotorpy.controller import QuadpathController
    from quadpath.adapters.rotorpy.loop import fly, hover_state
    from quadpath.adapters.rotorpy.params import crazyflie_params
    from quadpath.adapters.rotorpy.trajectory import ArcLengthTrajectory
    from quadpath.results.truth import truth_columns
    from quadpath.simulate import SimulationResult
    from rotorpy.sensors.imu import Imu
    from rotorpy.vehicles.multirotor import Multirotor
    from scipy.spatial.transform import Rotation

    check_scenario(scenario)
    qp = crazyflie_params()
    dt = 1.0 / scenario.controller.rate
    speed = scenario.reference.speed
    gains = _gains(scenario, qp, dt)
    controller = QuadpathController(path, speed, qp, dt, gains=gains, l=scenario.controller.l,
                                    max_heading_rate=scenario.controller.max_heading_rate,
                                    inertia_estimate=scenario.controller.inertia_estimate)
    vehicle = Multirotor(qp, control_abstraction="cmd_ctbm", aero=True)
    state = hover_state(np.asarray(state0[0:3], dtype=float), float(state0[6]), qp)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(scenario.simulation.duration / dt), unit="step", leave=False)
    rng_state = np.random.get_state()  # RotorPy's Imu draws from numpy's global generator
    np.random.seed(scenario.disturbances.seed)
    try:
        out = fly(vehicle, controller, ArcLengthTrajectory(path, speed), _wind(scenario), state,
                  scenario.simulation.duration, dt,
                  progress=None if bar is None else (lambda i, n: bar.update(1)),
                  imu=Imu(sampling_rate=round(1.0 / dt)))
    finally:
        np.random.set_state(rng_state)
        if bar is not None:
            bar.close()
    t, x, v = out["t"], out["x"], out["v"]
    euler = Rotation.from_quat(out["q"]).as_euler("ZYX")
    cols = {"t": t, "x": x[:, 0], "y": x[:, 1], "z": x[:, 2], "vx": v[:, 0], "vy": v[:, 1],
            "vz": v[:, 2], "yaw": euler[:, 0], "pitch": euler[:, 1], "roll": euler[:, 2]}
    cols.update(truth_columns(path, t, x, v, speed, yaw=euler[:, 0]))
    thrusts = qp["k_eta"] * out["rotor_speeds"] ** 2
    for i in range(4):
        cols[f"F{i + 1}"] = thrusts[:, i]
    cols["v_target"] = out["quadpath_v_target"]
    cols["v_governor"] = out["quadpath_v_governor"]
    status = out["quadpath_status"]
    meta = {
        "speed": speed, "Fmax": qp["k_eta"] * qp["rotor_speed_max"] ** 2, "plant": "rotorpy",
        "controller": "QuadpathController", "gains": controller.inner.gains_summary(),
        "rotorpy": {"exit": out["status"], "imu_rejected": int(controller.filter.rejected),
                    "bad_status_samples": int(np.count_nonzero(status)),
                    "flown_s": float(t[-1]), "step_s": dt},
    }
    if not math.isclose(float(t[-1]), scenario.simulation.duration, abs_tol=dt):
        meta["rotorpy"]["stopped_early"] = True
    return SimulationResult(cols, meta)
