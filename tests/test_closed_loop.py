"""Closed-loop verification: exact linearization with state feedback,
objective (5) with the observer-based law on every built-in path, robustness bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadpath.control import ObserverController, StateFeedbackController
from quadpath.control.tuning import default_gains
from quadpath.flight import disturbances as dist
from quadpath.flight.plant import Plant
from quadpath.flight.vehicle import crazyflie, one_kg
from quadpath.normal_form import normal_form_batch
from quadpath.paths import Circle, FigureEight, Helix, Line, Viviani
from quadpath.results.metrics import summarize
from quadpath.simulate import COLUMNS, initial_state, simulate
from scipy.linalg import expm

GAINS = default_gains()


def _measured_xi_tilde(path, result, speed):
    """xi~ (N, 4, 4) from the recorded true states through the generated normal form."""
    s = result["s"]
    nf = normal_form_batch(result.state16(), s, result["sigma"], path.jet(s))
    xi = nf.xi.copy()
    xi[:, 0, 0] -= speed * result["t"]
    xi[:, 1, 0] -= speed
    xi[:, 0, 3] -= 2 * np.pi * np.round(xi[:, 0, 3] / (2 * np.pi))  # heading atan2 jumps by 2 pi
    return xi


def _predicted_xi_tilde(xi0, gamma, t):
    """The designed linear dynamics (eq. 21 closed loop) per channel, from xi~(0)."""
    g1, g2, g3, g4 = gamma
    A = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [-g1, -g2, -g3, -g4]], dtype=float)
    return np.stack([expm(A * ti) @ xi0 for ti in t])


def _linearization_gaps(path, result, speed):
    """Max over time of |xi~ - predicted| / max |predicted|, per (level, channel): (4, 4)."""
    xi = _measured_xi_tilde(path, result, speed)
    pred = _predicted_xi_tilde(xi[0], GAINS.gamma, result["t"])
    scale = np.max(np.abs(pred), axis=0)
    return np.max(np.abs(xi - pred), axis=0) / scale


FIG8 = FigureEight(2.0, 2.0, 0.5, (0.0, 0.0, 1.5))


def test_exact_linearization_in_continuous_mode():
    """State feedback inside the integrator: the deviations follow the designed linear dynamics
    exactly (Delta = 0), on a path of varying curvature, over 10 s."""
    ctrl = StateFeedbackController(FIG8, one_kg(), GAINS, 1.0, limit_forces=False)
    x0 = initial_state(FIG8, 0.4, 0.3, yaw_offset=0.1)
    r = simulate(FIG8, ctrl, 10.0, x0, mode="continuous", dt=1e-3, record_every=20)
    gap = float(np.max(_linearization_gaps(FIG8, r, 1.0)))
    print(f"continuous mode, 1 ms RK4: max relative gap to the linear prediction {gap:.2e}")
    assert gap <= 1e-6
    assert r["dist"][-1] < 1e-4 and r["dist"][0] == pytest.approx(0.5, abs=1e-12)


def test_zero_order_hold_at_1khz_is_close_to_the_linear_design():
    """Sampled at 1 kHz (forces held 1 ms): the regulated outputs xi~1 stay within 1 % of the
    linear design (the heading channel is the worst: about 0.7 % on dphi, 14 % on its xi~4)."""
    ctrl = StateFeedbackController(FIG8, one_kg(), GAINS, 1.0, dt=1e-3, limit_forces=False)
    x0 = initial_state(FIG8, 0.4, 0.3, yaw_offset=0.1)
    r = simulate(FIG8, ctrl, 10.0, x0, dt=1e-3, record_every=20)
    gaps = _linearization_gaps(FIG8, r, 1.0)
    print("sampled at 1 kHz (ZOH): relative gap per (level, channel sigma e1 e2 dphi)\n"
          + np.array2string(gaps, precision=4))
    assert 1e-5 < np.max(gaps[0]) < 1e-2  # xi~1 = (sigma~, e1, e2, dphi)
    assert np.max(gaps[:, :3]) < 1e-2  # sigma, e1, e2 channels, all levels
    assert np.max(gaps) < 0.2


def _scenario_path(stem):
    """The path of scenarios/<stem>.toml (the spline, expression and surface examples)."""
    from quadpath.scenario import build_path, example_scenario_paths, load_scenario

    file = next(f for f in example_scenario_paths() if f.stem == stem)
    return build_path(load_scenario(file).path)


BUILT_IN = {
    # name: (path, V*, (offset_e1, offset_e2), s0) -- the example scenario of each built-in
    # curve, 0.5 m off the path at rest. The figure-eight flies at 0.45 m/s: its heading turns
    # fast (radius of curvature down to 0.45 m) and the 1 degree yaw objective needs the
    # observer to track the heading's lumped term (scenarios/figure-eight.toml; a faster
    # observer that flies it at 1 m/s is in test_faster_observer_flies_the_figure_eight_at_1_m_s).
    # The helix starts 0.5 m towards its axis (its turns are 0.5 m apart, so a vertical offset
    # would be closer to the next turn); Viviani's curve starts at its top, s = pi (s = 0 is
    # its double point). "expression" has a designer yaw reference (Remark 2).
    "line": (lambda: Line((0.0, 0.0, 1.0), (30.0, 0.0, 1.0)), 1.0, (0.4, 0.3), None),
    "circle": (lambda: Circle(1.5, (0.0, 0.0, 1.0)), 1.0, (0.4, 0.3), None),
    "helix": (lambda: Helix(1.5, 0.5, 4.0, (0.0, 0.0, 1.0)), 1.0, (0.5, 0.0), None),
    "figure-eight": (lambda: FIG8, 0.45, (0.4, 0.3), None),
    "viviani": (lambda: Viviani(1.0, (0.0, 0.0, 1.0)), 1.0, (0.4, 0.3), math.pi),
    "spline": (lambda: _scenario_path("spline"), 1.0, (0.4, 0.3), None),
    "expression": (lambda: _scenario_path("parametric"), 1.0, (0.0, -0.5), None),
    "surface": (lambda: _scenario_path("surface"), 1.0, (0.5, 0.0), None),
}


def _start(name):
    make, speed, (e1, e2), s0 = BUILT_IN[name]
    path = make()
    return path, speed, initial_state(path, e1, e2, s=s0)


@pytest.mark.parametrize("name", list(BUILT_IN))
def test_observer_controller_meets_objective_5_on_every_built_in_path(name):
    path, speed, x0 = _start(name)
    ctrl = ObserverController(path, crazyflie(), GAINS, speed, 0.002)
    r = simulate(path, ctrl, 20.0, x0, record_every=5)
    m = summarize(r, transient=10.0)
    print(f"{name}: after 10 s dist <= {100 * m['max_dist_after_transient']:.3f} cm, "
          f"|sigma' - V*| <= {100 * m['max_speed_error_after_transient'] / speed:.3f} % V*, "
          f"yaw <= {math.degrees(m['max_yaw_error_after_transient']):.3f} deg, "
          f"settled {m['settling_time']:.2f} s")
    assert m["max_dist"] == pytest.approx(0.5, abs=1e-9)  # the 0.5 m start offset
    assert m["objective_5_met"], m
    assert m["max_dist_after_transient"] <= 0.02
    assert m["max_speed_error_after_transient"] <= 0.02 * speed
    assert m["max_yaw_error_after_transient"] <= math.radians(1.0)
    assert m["rotor_saturation_time"] == 0.0
    assert set(r.meta["status_counts"]) == {0}
    assert set(COLUMNS) <= set(r.columns)


# Robustness: bounds reached with the default gains on the circle (V* = 1 m/s) and the
# figure-eight (V* = 0.45 m/s), from the 0.5 m offset, Crazyflie with rotor limits.
ROBUST_BOUNDS = {
    ("circle", "noise"): (0.0008, 0.011, 0.05),  # reached: 0.049 cm, 0.73 %, 0.030 deg
    ("circle", "noise 1 mm"): (0.0015, 0.019, 0.1),  # 0.096 cm, 1.45 %, 0.061 deg
    ("circle", "wind"): (0.0006, 0.0005, 0.02),  # 0.035 cm, 0.023 %, 0.013 deg
    ("circle", "mass+20%"): (0.0002, 0.0002, 0.01),  # 0.000 cm, 0.000 %, 0.000 deg
    ("circle", "mass-20%"): (0.0002, 0.0002, 0.01),  # 0.000 cm, 0.000 %, 0.000 deg
    ("circle", "all"): (0.0011, 0.011, 0.045),  # 0.070 cm, 0.70 %, 0.028 deg
    ("figure-eight", "all"): (0.0025, 0.025, 0.2),  # 0.15 cm, 1.9 % (of 0.45 m/s), 0.11 deg
}
"""(path, case) -> bounds asserted after the 10 s transient: (max dist in m, max |sigma' - V*| / V*,
max |yaw error| in degrees). Cases: 0.5 mm / 0.5 mrad measurement noise (seed 1), or 1 mm / 1 mrad;
a 2.5 m/s wind step at t = 5 s through linear drag 0.01 N s/m (0.025 N, 8.5 % of the weight);
plant mass +-20 % of the controller's model; "all" = 0.5 mm noise + wind + 20 % heavier."""


def _robust_setup(case, vehicle):
    noise = plant = None
    wind = dist.Wind(dist.Step([2.5, 0.0, 0.0], t_step=5.0), drag=0.01)  # 2.5 m/s from t = 5 s
    if case in ("noise", "all"):
        noise = dist.MeasurementNoise(position=0.0005, yaw=0.0005, seed=1)
    if case == "noise 1 mm":
        noise = dist.MeasurementNoise(position=0.001, yaw=0.001, seed=1)
    if case == "wind":
        plant = Plant(vehicle, external_force=wind)
    if case == "mass+20%":
        plant = Plant(dist.ParameterMismatch(mass=1.2).apply(vehicle))
    if case == "mass-20%":
        plant = Plant(dist.ParameterMismatch(mass=0.8).apply(vehicle))
    if case == "all":
        plant = Plant(dist.ParameterMismatch(mass=1.2).apply(vehicle), external_force=wind)
    return noise, plant


@pytest.mark.parametrize("key", list(ROBUST_BOUNDS), ids=lambda k: f"{k[0]}-{k[1]}")
def test_robustness_bounds(key):
    name, case = key
    path, speed, x0 = _start(name)
    vehicle = crazyflie()
    noise, plant = _robust_setup(case, vehicle)
    ctrl = ObserverController(path, vehicle, GAINS, speed, 0.002)
    r = simulate(path, ctrl, 20.0, x0, plant=plant, noise=noise)
    m = summarize(r, transient=10.0)
    d, v, y = ROBUST_BOUNDS[key]
    print(f"{name} {case}: dist <= {100 * m['max_dist_after_transient']:.3f} cm "
          f"(rms {100 * m['rms_dist_after_transient']:.3f} cm), speed error <= "
          f"{100 * m['max_speed_error_after_transient'] / speed:.3f} %, yaw <= "
          f"{math.degrees(m['max_yaw_error_after_transient']):.3f} deg, rotor saturation "
          f"{m['rotor_saturation_time']:.3f} s")
    assert m["max_dist_after_transient"] <= d
    assert m["max_speed_error_after_transient"] <= v * speed
    assert m["max_yaw_error_after_transient"] <= math.radians(y)


def test_noise_is_what_limits_the_observer_gain():
    """The same noise with k = 60 instead of the default 30 gives a much larger path error: the
    estimates of the higher derivatives amplify noise roughly like k^4 (Khalil, extended high-gain observers), and
    the rotor forces swing into their limits."""
    path, speed, _ = _start("circle")
    errors = []
    for k in (30.0, 60.0):
        gains = default_gains(k=k)
        ctrl = ObserverController(path, crazyflie(), gains, speed, 0.002)
        noise = dist.MeasurementNoise(position=0.0005, yaw=0.0005, seed=1)
        r = simulate(path, ctrl, 12.0, initial_state(path, 0.0, 0.0), noise=noise, record_every=5)
        errors.append(summarize(r, transient=6.0)["rms_dist_after_transient"])
    print(f"rms path error with 0.5 mm noise: k = 30 {100 * errors[0]:.3f} cm, "
          f"k = 60 {100 * errors[1]:.3f} cm")
    assert errors[1] > 3.0 * errors[0]


def test_saturation_levels_inside_the_noise_band_turn_noise_into_error():
    """sat_N levels that clip the noise-driven part of U (the earlier N = (100, 1000, 30, 30))
    bias the loop: 0.5 mm of noise then costs several times the path error of the defaults."""
    path, speed, _ = _start("circle")
    errors = []
    for N in (default_gains().N, (100.0, 1000.0, 30.0, 30.0)):
        ctrl = ObserverController(path, crazyflie(), default_gains(N=N), speed, 0.002)
        noise = dist.MeasurementNoise(position=0.0005, yaw=0.0005, seed=1)
        r = simulate(path, ctrl, 12.0, initial_state(path, 0.0, 0.0), noise=noise, record_every=5)
        errors.append(summarize(r, transient=6.0)["max_dist_after_transient"])
    print(f"max path error with 0.5 mm noise: default N {100 * errors[0]:.3f} cm, "
          f"N = (100, 1000, 30, 30) {100 * errors[1]:.3f} cm")
    assert errors[1] > 5.0 * errors[0]


def test_simulation_rejects_bad_input():
    path, speed, x0 = _start("circle")
    ctrl = ObserverController(path, crazyflie(), GAINS, speed, 0.002)
    with pytest.raises(ValueError, match="duration"):
        simulate(path, ctrl, -1.0, x0)
    with pytest.raises(ValueError, match="state0"):
        simulate(path, ctrl, 1.0, x0[:6])
    with pytest.raises(ValueError, match="mode"):
        simulate(path, ctrl, 1.0, x0, mode="exact")
    with pytest.raises(ValueError, match="mode"):
        simulate(path, ctrl, 1.0, x0, mode="continuous")
    with pytest.raises(ValueError, match="dt"):
        simulate(path, ctrl, 1.0, x0, dt=0.0015)
    with pytest.raises(ValueError, match="controller"):
        simulate(Circle(2.0), ctrl, 1.0, x0)
    with pytest.raises(ValueError, match="offset_e1"):
        initial_state(path, math.nan)


def test_result_columns_and_csv(tmp_path):
    path, speed, _ = _start("helix")
    ctrl = ObserverController(path, crazyflie(), GAINS, speed, 0.002)
    r = simulate(path, ctrl, 1.0, initial_state(path, 0.2, 0.1), record_every=10)
    assert len(r) == 51 and r["t"][-1] == pytest.approx(1.0)
    assert r["dist"][0] == pytest.approx(math.hypot(0.2, 0.1), abs=1e-9)
    assert np.allclose(np.hypot(r["e1"], r["e2"]), r["dist"], atol=1e-12)
    assert r.meta["controller"] == "ObserverController" and r.meta["Fmax"] == crazyflie().Fmax
    out = tmp_path / "timeseries.csv"
    r.to_csv(out)
    header = out.read_text().splitlines()[0].split(",")
    assert header == [*COLUMNS, "v_target", "v_governor"]  # the observer law's targets follow the base columns
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (51, len(COLUMNS) + 2)
    with pytest.raises(KeyError, match="no column"):
        r["nope"]


def test_yaw_reference_frame_remark_2():
    """A designer yaw reference (Remark 2): fly the circle with the yaw 0.2 rad off the tangent
    heading (phi_ref(s) = s + pi/2 + 0.2). The yaw-reference frame needs h(phi_ref) never
    parallel to the tangent, so a constant yaw on a circle would not do."""
    from quadpath.paths import with_yaw_reference

    def yaw(s):
        return [s + math.pi / 2 + 0.2, 1.0, 0.0, 0.0, 0.0]

    path = with_yaw_reference(Circle(1.5, (0.0, 0.0, 1.0)), yaw)
    ctrl = ObserverController(path, crazyflie(), GAINS, 1.0, 0.002)
    r = simulate(path, ctrl, 12.0, initial_state(path, 0.3, 0.0), record_every=5)
    m = summarize(r, transient=6.0)
    assert m["objective_5_met"], m
    late = r["t"] > 6.0
    heading = r["s"][late] + math.pi / 2
    yaw_err = np.angle(np.exp(1j * (r["yaw"][late] - heading - 0.2)))
    assert np.max(np.abs(yaw_err)) < math.radians(1.0)
    sf = StateFeedbackController(path, crazyflie(), GAINS, 1.0, dt=0.002)
    r = simulate(path, sf, 6.0, initial_state(path, 0.3, 0.0), record_every=5)
    assert summarize(r, transient=4.0)["objective_5_met"]


def test_summary_of_a_synthetic_flight():
    from quadpath.simulate import SimulationResult

    t = np.arange(0.0, 10.0001, 0.01)
    dist_col = 0.5 * np.exp(-t)  # <= 2 cm from t = ln(25) = 3.22 s
    cols = {"t": t, "dist": dist_col, "sigma_dot": np.full_like(t, 1.0),
            "dyaw": np.zeros_like(t)}
    for i in range(1, 5):
        cols[f"F{i}"] = np.full_like(t, 0.07)
    cols["F3"][(t >= 2.0) & (t < 2.5)] = 0.144  # at Fmax for 0.5 s
    r = SimulationResult(columns=cols, meta={"speed": 1.0, "Fmax": 0.144})
    m = summarize(r, transient=5.0)
    assert m["settling_time"] == pytest.approx(3.22, abs=0.01)
    assert m["objective_5_met"] and m["transient_s"] == 5.0
    assert m["max_dist"] == 0.5 and m["max_dist_after_transient"] == pytest.approx(0.5 * math.exp(-5))
    assert m["rotor_saturation_time"] == pytest.approx(0.5, abs=1e-9)
    assert m["thresholds"]["dist_max"] == 0.02
    cols["dyaw"][-1] = math.radians(2.0)  # a yaw excursion at the very end
    m = summarize(r, transient=5.0)
    assert not m["objective_5_met"] and m["settling_time"] is None
    m = summarize(r, transient=5.0, yaw_error_max_deg=3.0)
    assert m["objective_5_met"]
    r.meta["Fmax"] = None
    assert summarize(r)["rotor_saturation_time"] == 0.0
    with pytest.raises(ValueError, match="transient"):
        summarize(r, transient=20.0)
    with pytest.raises(ValueError, match="dist_max"):
        summarize(r, dist_max=0.0)


def test_first_order_hold_closes_the_loop_at_k_dt_one_half():
    """k = 250 at 500 Hz (k dt = 0.5), exact measurements: the circle meets objective (5)."""
    path, speed, x0 = _start("circle")
    ctrl = ObserverController(path, crazyflie(), default_gains(k=250.0), speed, 0.002)
    m = summarize(simulate(path, ctrl, 12.0, x0, record_every=5), transient=6.0)
    print(f"circle, k = 250: dist <= {100 * m['max_dist_after_transient']:.4f} cm")
    assert m["objective_5_met"], m


def test_figure_eight_at_1_m_s_needs_no_faster_observer():
    """With the default k = 30 the figure-eight at 1 m/s meets objective (5): the law feeds forward
    the lumped terms of the reference flight (its flat state), so the observer estimates only the
    residual. A faster observer, k = 250 (k dt = 0.5), meets it too with exact measurements, but
    20 micrometres of position noise already destabilise it: measurement noise is what keeps the
    default at k = 30 (test_robustness_bounds)."""
    x0 = initial_state(FIG8, 0.4, 0.3)
    out = {}
    for k, noise in ((30.0, None), (250.0, None), (250.0, 2e-5)):
        ctrl = ObserverController(FIG8, crazyflie(), default_gains(k=k), 1.0, 0.002)
        nz = None if noise is None else dist.MeasurementNoise(position=noise, yaw=noise, seed=1)
        r = simulate(FIG8, ctrl, 16.0, x0, noise=nz, record_every=5)
        out[k, noise] = m = summarize(r, transient=8.0)
        print(f"figure-eight 1 m/s, k = {k:g}, noise {noise}: dist <= "
              f"{100 * m['max_dist_after_transient']:.3f} cm, yaw <= "
              f"{math.degrees(m['max_yaw_error_after_transient']):.3f} deg")
    assert out[30.0, None]["objective_5_met"], out[30.0, None]
    assert out[250.0, None]["objective_5_met"], out[250.0, None]
    assert out[250.0, 2e-5]["max_dist_after_transient"] > 1.0
