"""Closed-loop behaviour of the robust observer law (the default controller): faults in flight,
model mismatch, speed and noise, flown through the scenario layer as a user would.

Targets: after each fault the vehicle is back within 2 cm of the path within 5 s of the fault's
end and stays there, forces always in [0, Fmax]; objective (5) under +-40 % mass, the reachable
inertia range (x0.6..x1.5: the gain-ratio window of tests/test_robust_law.py excludes x0.5 and
x2) and, with the online inertia estimate (controller.inertia_estimate, the default), x0.5..x3; the circle and
the helix at 3 m/s, the figure-eight at 1 and 1.5 m/s (1 m/s also with 1 mm / 1 mrad of noise),
governed and tracked at 1.5 m/s behind a lower heading-rate bound; no divergence at any requested speed (the governor).
The flights are short and some differ on purpose from the shipped scenarios (other radii,
speeds, fault times and directions).
"""

from __future__ import annotations

import math
import tomllib
from copy import deepcopy
from functools import cache

import numpy as np
import pytest
from quadpath.control.reference import rejoin_factor
from quadpath.paths import project_points
from quadpath.scenario import ScenarioError, example_scenario_paths, parse_scenario, run_scenario

from bench.robust import _normals, _teleport, recovery

SCENARIOS = {p.stem: p for p in example_scenario_paths()}


@cache
def _data(name: str) -> dict:
    return tomllib.loads(SCENARIOS[name].read_text())


def fly(name: str, *, speed=None, duration=None, transient=None, path=None, faults=None,
        disturbances=None, vehicle=None, engine="python", controller=None):
    data = deepcopy(_data(name))
    data.setdefault("controller", {}).update(controller or {})
    data["simulation"]["engine"] = engine
    if speed is not None:
        data["reference"]["speed"] = speed
    if duration is not None:
        data["simulation"]["duration"] = duration
        data.setdefault("objective", {})["transient"] = transient if transient is not None else duration / 2
    data["path"].update(path or {})
    data.setdefault("disturbances", {}).update(disturbances or {})
    data.setdefault("vehicle", {}).update(vehicle or {})
    if faults:
        data["faults"] = faults
    return run_scenario(parse_scenario(data, f"{name}.toml"))


def _forces(result):
    return np.stack([result[f"F{i}"] for i in range(1, 5)], axis=1)


def _assert_forces_in_range(flight):
    F = _forces(flight.result)
    assert np.all(np.isfinite(F)) and F.min() >= 0.0 and F.max() <= flight.rotor_max


def _fault_end(fault) -> float:
    return fault["time"] + fault.get("duration", 0.0)


# (path, speed, fault time, 1 m teleport direction): the helix as in the targets, the
# figure-eight at another fault time and direction.
FAULT_FLIGHTS = {"helix": (1.0, 8.0, (1.0, 0.0, 0.0)), "figure-eight": (None, 7.3, (0.0, 0.6, -0.8))}
FAULTS = {
    "teleport": lambda t, d: {"type": "teleport", "time": t, "offset": list(d)},
    "outlier": lambda t, d: {"type": "outlier", "time": t, "offset": [0.0, 1000.0, 0.0]},
    "dropout": lambda t, d: {"type": "dropout", "time": t, "duration": 3.0},
    "clock+1": lambda t, d: {"type": "clock_step", "time": t, "step": 1.0},
    "clock-1": lambda t, d: {"type": "clock_step", "time": t, "step": -1.0},
    "freeze": lambda t, d: {"type": "clock_freeze", "time": t, "duration": 0.2},
    "restart": lambda t, d: {"type": "restart", "time": t},
    "offset": lambda t, d: {"type": "measurement_offset", "time": t, "offset": [0.5, 0.0, 0.0]},
}


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["python", "c"])
@pytest.mark.parametrize("fault", list(FAULTS))
@pytest.mark.parametrize("name", list(FAULT_FLIGHTS))
def test_fault_recovery(name, fault, engine):
    """The heavy sweep: every fault on both paths, Python controller and the C twin (C engine)."""
    speed, t_fault, direction = FAULT_FLIGHTS[name]
    entry = FAULTS[fault](t_fault, direction)
    t_back = _fault_end(entry) + 5.0
    flight = fly(name, speed=speed, duration=t_back + 2.0, faults=[entry], engine=engine)
    r = flight.result
    t = r["t"]
    _assert_forces_in_range(flight)
    after = t >= t_back
    if fault == "offset":
        # the controller follows the measurement: the measured position is back on the path
        Pm = np.stack([r["x_meas"], r["y_meas"], r["z_meas"]], axis=1)[after]
        s, _ = project_points(flight.path, Pm, s_guess=r["s_controller"][after])
        dist = np.linalg.norm(Pm - flight.path.jet(s)[:, 0, :], axis=1)
        assert np.max(r["dist"]) < 0.6  # no divergence: the true position is off by the offset
    else:
        dist = r["dist"][after]
    assert np.max(dist) <= 0.02, f"{fault}: {np.max(dist):.4f} m from the path after {t_back} s"
    counts = flight.summary["degraded"]
    if fault in ("teleport", "offset", "dropout"):
        assert counts["reacquired"] >= 1
    if fault in ("outlier", "teleport", "offset"):
        assert counts["rejected"] >= 1
    if fault.startswith("clock") or fault == "freeze":
        assert counts["timestamp_faults"] >= 1


@pytest.mark.parametrize("t_fault", [5.5, 6.0, 11.25])
def test_a_3_s_dropout_through_the_figure_eight_lobes_recovers(t_fault):
    """Blind for 3 s through a 0.45 m lobe end (these start times diverged before the path
    feed-forward: the frozen lumped terms let the dead reckoning drift like t^4, 1.8 m after 3 s):
    back within 2 cm 5 s after the gap, having been re-acquired, on the C engine."""
    flight = fly("figure-eight", duration=t_fault + 8.5, transient=t_fault,
                 faults=[{"type": "dropout", "time": t_fault, "duration": 3.0}], engine="c")
    r = flight.result
    after = r["t"] >= t_fault + 3.0 + 5.0
    assert not flight.summary["diverged"]
    assert np.max(r["dist"][after]) <= 0.02, np.max(r["dist"][after])
    assert flight.summary["degraded"]["reacquired"] >= 1
    _assert_forces_in_range(flight)


@pytest.mark.parametrize("name, mass", [("circle", -0.4), ("circle", 0.4), ("helix", -0.4),
                                        ("helix", 0.4), ("figure-eight", -0.4), ("figure-eight", 0.35)])
def test_mass_mismatch_meets_objective_5(name, mass):
    flight = fly(name, duration=16.0, transient=9.0, disturbances={"mass_mismatch": mass})
    assert flight.summary["objective_5_met"], flight.summary
    _assert_forces_in_range(flight)


@pytest.mark.parametrize("name, inertia", [("circle", -0.4), ("circle", 0.5), ("figure-eight", -0.4),
                                           ("helix", 0.45)])
def test_reachable_inertia_mismatch_meets_objective_5(name, inertia):
    flight = fly(name, duration=16.0, transient=9.0, disturbances={"inertia_mismatch": inertia})
    assert flight.summary["objective_5_met"], flight.summary


@pytest.mark.parametrize("name, inertia", [("circle", -0.5), ("helix", 2.0), ("figure-eight", 1.0),
                                           ("circle", 1.0), ("helix", -0.5), ("figure-eight", 2.0)])
def test_inertia_estimate_meets_objective_5_outside_the_fixed_window(name, inertia):
    """x0.5 (gain ratio 2), x2 (0.5) and x3 (0.33) leave the window of any fixed b0; the estimate
    brings beta to 1 / factor and the flight meets objective (5)."""
    flight = fly(name, duration=16.0, transient=9.0, disturbances={"inertia_mismatch": inertia})
    assert flight.summary["objective_5_met"], flight.summary
    beta = flight.result.meta["inertia_estimate"]["beta"]
    assert abs(beta * (1.0 + inertia) - 1.0) < 0.1, beta
    _assert_forces_in_range(flight)


@pytest.mark.parametrize("name, inertia, noise", [("circle", 1.0, 5e-4), ("helix", 2.0, 1e-4),
                                                  ("figure-eight", 2.0, 1e-4), ("figure-eight", 1.0, 5e-4),
                                                  ("viviani", 2.0, 1e-4), ("spline", 1.0, 1e-4)])
def test_inertia_underestimate_with_measurement_noise_meets_objective_5(name, inertia, noise):
    """x2 at 0.1-0.5 mm / mrad of noise and x3 at 0.1 mm: each diverged or missed while z5's amplified noise held the
    regression's squared correlation near 0.01 and beta at 1; with the low-pass after the washout
    and the looser gate of a move down (RHO2_DOWN) beta finds 1 / factor (C engine)."""
    flight = fly(name, engine="c", disturbances={"inertia_mismatch": inertia, "noise_position": noise,
                                                 "noise_yaw": noise})
    assert flight.summary["objective_5_met"] and not flight.summary["diverged"], flight.summary
    beta = flight.result.meta["inertia_estimate"]["beta"]
    assert abs(beta * (1.0 + inertia) - 1.0) < 0.2, beta
    _assert_forces_in_range(flight)


def test_without_the_inertia_estimate_x3_diverges():
    flight = fly("circle", duration=16.0, transient=9.0, disturbances={"inertia_mismatch": 2.0},
                 controller={"inertia_estimate": False})
    assert not flight.summary["objective_5_met"] and flight.summary["diverged"]
    assert "inertia_estimate" not in flight.result.meta


@pytest.mark.parametrize("name", ["circle", "figure-eight"])
def test_inertia_estimate_does_not_drift_in_calm_flight(name):
    """Nominal vehicle: beta stays near 1, and after the start-up transient it is frozen (the same
    value at 12 s and 20 s: the window's excitation is below its floor or the estimate agrees)."""
    betas = [fly(name, duration=d, transient=d / 2).result.meta["inertia_estimate"]["beta"]
             for d in (12.0, 20.0)]
    assert all(0.9 < b < 1.1 for b in betas), betas
    assert abs(betas[1] - betas[0]) < 0.01 * betas[0], betas


@pytest.mark.parametrize("name, disturbances", [
    ("circle", {"noise_position": 1e-3, "noise_yaw": 1e-3}),
    ("helix", {"mass_mismatch": 0.4}),
    ("figure-eight", {"mass_mismatch": -0.4}),
])
def test_inertia_estimate_keeps_noise_and_mass_mismatch_within_objective_5(name, disturbances):
    flight = fly(name, disturbances=disturbances)
    assert flight.summary["objective_5_met"], flight.summary
    _assert_forces_in_range(flight)


GUST = [{"type": "gust", "velocity": [3.0, 3.0, 3.0], "drag": 0.0102, "time_constant": 0.5, "seed": 3}]


@pytest.mark.parametrize("name, disturbances", [
    ("circle", {"wind": GUST}),
    ("helix", {"wind": GUST}),
    ("figure-eight", {"noise_position": 1e-3, "noise_yaw": 1e-3}),
])
def test_inertia_estimate_is_not_biased_by_what_the_attitude_inputs_cancel(name, disturbances):
    """A 3 m/s gust (drag 0.34 N s/m per kg) or 1 mm / 1 mrad of noise on the nominal vehicle: the
    attitude inputs cancel it, so U correlates with the path term and the slope alone read a gain
    (the circle's gust drove beta to 2.1 and the flight diverged); the correlation gate keeps beta
    near 1 and the flight as good as without the estimate (C engine)."""
    on, off = (fly(name, disturbances=disturbances, engine="c", controller={"inertia_estimate": e})
               for e in (True, False))
    beta = on.result.meta["inertia_estimate"]["beta"]
    assert abs(beta - 1.0) < 0.06, beta
    assert not on.summary["diverged"]
    dist_on, dist_off = (f.summary["max_dist_after_transient"] for f in (on, off))
    assert dist_on <= 1.05 * dist_off + 1e-4, (dist_on, dist_off)


def test_inertia_estimate_flies_in_the_c_engine_like_python():
    """The C engine has step 9b too (params.inertia_estimate): x3 on the circle meets objective (5)
    there, with the Python engine's beta."""
    flights = [fly("circle", duration=16.0, transient=9.0, disturbances={"inertia_mismatch": 2.0},
                   engine=engine) for engine in ("c", "python")]
    assert flights[0].summary["objective_5_met"], flights[0].summary
    betas = [f.result.meta["inertia_estimate"]["beta"] for f in flights]
    assert abs(betas[0] - betas[1]) <= 1e-9 and abs(3.0 * betas[0] - 1.0) < 0.1, betas


@pytest.mark.parametrize("name, speed, path", [("circle", 3.0, {}), ("helix", 3.0, {"turns": 6.0}),
                                               ("circle", 3.3, {}), ("circle", 2.6, {"radius": 1.2})])
def test_fast_flight_meets_objective_5(name, speed, path):
    flight = fly(name, speed=speed, duration=16.0, transient=9.0, path=path)
    assert flight.summary["objective_5_met"], flight.summary
    assert flight.summary["governor"]["active_fraction"] == 0.0
    _assert_forces_in_range(flight)


def test_tight_turns_meet_objective_5():
    """The figure-eight (radius of curvature down to 0.45 m) at 1 m/s, ungoverned: the path
    feed-forward leaves the k = 30 observer only the residual of the lumped terms."""
    flight = fly("figure-eight", speed=1.0, duration=16.0, transient=9.0)
    assert flight.summary["objective_5_met"], flight.summary
    assert flight.summary["governor"]["active_fraction"] == 0.0
    _assert_forces_in_range(flight)


@pytest.mark.parametrize("engine", ["python", "c"])
def test_tight_turns_at_1_5_m_s_meet_objective_5_with_the_default_bound(engine):
    """The figure-eight at 1.5 m/s: its 0.45 m turns need 3.3 rad/s of heading rate, within the
    default bound R_MAX (the rigid vehicle of eq. 4): ungoverned and within objective (5)."""
    flight = fly("figure-eight", speed=1.5, duration=16.0, transient=9.0, engine=engine)
    s = flight.summary
    assert s["objective_5_met"], s
    assert s["governor"]["active_fraction"] == 0.0
    _assert_forces_in_range(flight)


@pytest.mark.parametrize("engine", ["python", "c"])
def test_tight_turns_above_the_heading_rate_bound_are_governed_and_tracked(engine):
    """With [controller] max_heading_rate = 2.5 rad/s (what a 72 ms motor lag allows) the 1.5 m/s
    figure-eight's turns are governed down to 2.5 x 0.45 m, and the path is still tracked within
    objective (5)'s distance bound."""
    flight = fly("figure-eight", speed=1.5, duration=16.0, transient=9.0, engine=engine,
                 controller={"max_heading_rate": 2.5})
    s = flight.summary
    assert flight.summary["gains"]["max_heading_rate"] == 2.5
    assert s["governor"]["active_fraction"] > 0.3
    assert s["governor"]["min_target_speed"] == pytest.approx(2.5 * 0.45, rel=0.02)
    assert not s["diverged"] and s["max_dist_after_transient"] <= 0.02
    _assert_forces_in_range(flight)


@pytest.mark.parametrize("engine", ["python", "c"])
def test_partly_governed_tight_turns_meet_objective_5(engine):
    """At 1.9 m/s the figure-eight's look-ahead holds a 0.45 m turn only most of the time: the governor
    holds the lowered target between the turns, so the reference settles at it and the flight meets
    (5) against it (a target rising between the turns was averaged by the reference, which then flew
    the turns above the bound: 4.4 % speed error against the target)."""
    flight = fly("figure-eight", speed=1.9, duration=20.0, transient=10.0, engine=engine)
    s = flight.summary
    assert s["governor"]["active_fraction"] > 0.9
    assert s["objective_5_met"], s
    _assert_forces_in_range(flight)


@pytest.mark.parametrize("bad", [0.0, -2.0, "fast"])
def test_max_heading_rate_is_validated_by_name(bad):
    data = deepcopy(_data("figure-eight"))
    data["controller"]["max_heading_rate"] = bad
    with pytest.raises(ScenarioError, match="controller.max_heading_rate"):
        parse_scenario(data, "figure-eight.toml")


def test_tight_turns_with_noise_meet_objective_5():
    flight = fly("figure-eight", speed=1.0, duration=16.0, transient=9.0,
                 disturbances={"noise_position": 1e-3, "noise_yaw": 1e-3})
    assert flight.summary["objective_5_met"], flight.summary
    _assert_forces_in_range(flight)


@pytest.mark.parametrize("name, speed, path", [("circle", 6.0, {}), ("helix", 6.0, {"turns": 12.0}),
                                               ("figure-eight", 2.5, {})])
def test_governor_prevents_divergence(name, speed, path):
    """Requested above what the envelope or the heading-rate bound allows, each path is flown at
    the governed target within objective (5) (judged against that target): on the figure-eight
    every look-ahead window holds a 0.45 m turn, so the target is steady and the reference
    follows it."""
    flight = fly(name, speed=speed, duration=14.0, transient=8.0, path=path)
    s = flight.summary
    gov = s["governor"]
    assert gov["active_fraction"] > 0.5 and gov["min_target_speed"] < speed
    assert s["objective_5_met"], s
    _assert_forces_in_range(flight)
    # where governed, the speed is judged against the governed target, not V*
    r = flight.result
    late = r["t"] >= 8.0
    assert np.max(np.abs(r["sigma_dot"][late] - speed)) > s["max_speed_error_after_transient"]


@pytest.mark.parametrize("name", ["circle", "helix", "figure-eight"])
def test_noise_1mm_1mrad(name):
    """Issue 9's noise target: objective (5) at the scenario speed with 1 mm / 1 mrad of noise, every
    seed tried (at k = 30, poles -4 the helix missed by 2.55 % and the figure-eight by 2.8-3.8 %);
    the default gains are those of the sensor rule (k = 18, poles -2.4 at 1 mm)."""
    for seed in (0, 5):
        flight = fly(name, engine="c", disturbances={"noise_position": 1e-3, "noise_yaw": 1e-3, "seed": seed})
        s = flight.summary
        assert s["objective_5_met"], (seed, s)
        assert s["gains"]["k"] == pytest.approx(18.0)
        assert np.allclose(s["gains"]["gamma"], [2.4**4, 4 * 2.4**3, 6 * 2.4**2, 4 * 2.4], rtol=1e-12)
        _assert_forces_in_range(flight)


# Beyond the fault matrix (bench.robust sweep): cases that diverged before the law's fixes, on the C
# engine (the C twin runs the same law as Python bit for bit, tests/test_c_controller.py).
SWEEP_CASES = [
    # a restart in flight (R1b start in motion): diverged at every fault time and speed swept
    ("figure-eight", 1.0, {"type": "restart", "time": 6.0}, None),
    ("figure-eight", 0.8, {"type": "restart", "time": 11.0}, None),
    ("circle", 1.0, {"type": "restart", "time": 4.0}, None),
    ("viviani", 2.0, {"type": "restart", "time": 5.0}, None),
    ("line", 3.0, {"type": "restart", "time": 7.0}, {"end": [60.0, 16.0, 7.0]}),
    # a 0.3 m jump at 3 m/s: the gate's growing bound accepted it as a step (G1, now a jump)
    ("line", 3.0, {"type": "teleport", "time": 7.0, "offset": [0.0, 0.0, -0.3]}, {"end": [60.0, 16.0, 7.0]}),
    ("spline", 3.0, {"type": "teleport", "time": 5.0, "offset": [0.0, 0.0, 0.3]}, None),
    ("surface", 3.0, {"type": "teleport", "time": 6.0, "offset": [0.0, 0.3, 0.0]}, None),
    # 1 m up onto the next coil (1.5 m apart): re-acquired there, the reference takes the along-path jump (R9)
    ("default", 1.0, {"type": "teleport", "time": 6.0, "offset": [0.0, 0.0, 1.0]}, None),
]


@pytest.mark.parametrize("name, speed, entry, path", SWEEP_CASES)
def test_faults_beyond_the_matrix_recover(name, speed, entry, path):
    t_back = _fault_end(entry) + 5.0
    flight = fly(name, speed=speed, duration=t_back + 2.0, transient=entry["time"], faults=[entry], path=path,
                 engine="c")
    r = flight.result
    assert np.max(r["dist"][r["t"] >= t_back]) <= 0.02, np.max(r["dist"][r["t"] >= t_back])
    jump = float(np.linalg.norm(entry.get("offset", [0.0, 0.0, 0.0])))
    assert np.max(r["dist"][r["t"] >= entry["time"]]) < 0.2 + jump  # no excursion on the way back
    _assert_forces_in_range(flight)
    if entry["type"] == "teleport":
        assert flight.summary["degraded"]["reacquired"] >= 1


# R13: jumps far off a curved path at the scenario speeds (and one at 3 m/s), where the projection's
# rates are 1 / (1 - kappa e) times the vehicle's; each diverged before the rejoin factor and the capped
# along-path re-sync after a jump (bench.robust sweep). Direction: the path's principal normal where the
# calm flight is at the fault time ("in": towards the centre of curvature).
REJOIN_CASES = [
    ("figure-eight", 0.45, "in", 0.6, 5.0),  # past the 0.45 m lobe's centre of curvature
    ("figure-eight", 1.0, "in", 0.3, 6.0),
    ("figure-eight", 1.0, "out", 1.0, 4.0),
    ("viviani", 1.0, "in", 1.0, 4.0),
    ("circle-disturbed", 1.0, "in", 1.0, 6.0),  # 0.5 m from the centre, with noise, wind, +20 % mass
    ("circle", 3.0, "in", 0.6, 6.0),
]


@pytest.mark.parametrize("name, speed, direction, size, t_fault", REJOIN_CASES)
def test_a_jump_far_off_a_curved_path_rejoins_it(name, speed, direction, size, t_fault):
    calm = fly(name, speed=speed, duration=t_fault + 1.0, engine="c")
    entry = _teleport(direction, size)(t_fault, _normals(calm, [t_fault])[t_fault])
    flight = fly(name, speed=speed, duration=t_fault + 7.0, transient=t_fault, faults=[entry], engine="c")
    r = flight.result
    assert np.max(r["dist"][r["t"] >= t_fault + 5.0]) <= 0.02, np.max(r["dist"][r["t"] >= t_fault + 5.0])
    assert np.max(r["dist"][r["t"] >= t_fault]) < size + 0.2  # no excursion on the way back
    assert not flight.summary["diverged"] or flight.summary["diverged_reason"].startswith("left the tube")
    _assert_forces_in_range(flight)
    # the reference slowed while the vehicle was off the path: a lowered target, reported as the rejoin's
    window = (r["t"] >= t_fault) & (r["t"] <= t_fault + 1.0)
    expected = rejoin_factor(0.9 * size, 0.0)  # the factor at 90 % of the jump
    assert np.min(r["v_target"][window] / r["v_governor"][window]) <= expected
    rejoin = flight.summary["rejoin"]
    assert rejoin["min_factor"] <= expected and any(t0 >= t_fault for t0, _t1, _f in rejoin["intervals"])
    assert flight.summary["degraded"]["reacquired"] >= 1


@pytest.mark.parametrize("engine", ["c", "python"])
def test_a_heavier_vehicle_rejoins_from_its_start_offset_within_its_thrust(engine):
    """R14: 40 % more mass than the model and the parametric path's start 0.5 m below it: the
    cross-track references fly the offset in at (p + 3)^4. With the error at the whole offset (the
    paper's poles -4 on top of the observer's start) the thrust sat at the level l for 2.1 s, the
    extension wound up and the vehicle flipped (1.3 km away at 20 s)."""
    flight = fly("parametric", engine=engine, disturbances={"mass_mismatch": 0.4})
    assert flight.summary["objective_5_met"] and not flight.summary["diverged"]
    r = flight.result
    assert np.max(r["dist"]) < 0.56  # no excursion beyond the start's offset
    _assert_forces_in_range(flight)
    u1 = r["ubar1"]
    assert np.max(u1) < 3.0 * 0.7 * 9.81  # the extension's ubar1 stays within 3 l g (46 l g before)

def test_restart_in_flight_with_noise_recovers():
    entry = {"type": "restart", "time": 8.0}
    flight = fly("figure-eight", speed=1.0, duration=15.0, transient=8.0, faults=[entry], engine="c",
                 disturbances={"noise_position": 1e-3, "noise_yaw": 1e-3})
    r = flight.result
    assert np.max(r["dist"][r["t"] >= 13.0]) <= 0.02
    _assert_forces_in_range(flight)


def test_restart_in_flight_takes_the_vehicle_s_motion_over_without_a_speed_dip():
    """After a restart at 1 m/s the reference restarts at the vehicle's along-path speed: the speed
    stays within 10 % of V* throughout (initialised at rest, the vehicle pitched past 90 degrees)."""
    entry = {"type": "restart", "time": 8.0}
    flight = fly("figure-eight", speed=1.0, duration=14.0, transient=8.0, faults=[entry], engine="c")
    r = flight.result
    after = r["t"] >= 8.0
    assert np.max(np.abs(r["sigma_dot"][after] - 1.0)) < 0.1
    assert np.max(np.abs(r["pitch"][after])) < math.radians(20)


@pytest.mark.parametrize("engine", ["python", "c"])
@pytest.mark.parametrize("t_fault", [4.0, 8.0])
def test_a_1_s_dropout_with_measurement_noise_recovers(t_fault, engine):
    """R12 blind mode: circle-disturbed (0.5 mm / 0.5 mrad noise, wind from 5 s, +20 % mass and
    inertia) blind for 1 s: the dead reckoning starts from the averaged acceleration, jerk and lumped
    estimates (the k = 30 estimates' noise made it run away, tens of metres), and after the gap the
    along-path channel re-syncs as at a start in motion: back within 2 cm 5 s after the gap."""
    entry = {"type": "dropout", "time": t_fault, "duration": 1.0}
    flight = fly("circle-disturbed", duration=t_fault + 8.0, transient=t_fault, faults=[entry], engine=engine)
    r = flight.result
    after = r["t"] >= t_fault + 1.0 + 5.0
    blind = (r["t"] >= t_fault) & (r["t"] <= t_fault + 1.0)
    assert np.max(r["dist"][blind]) < 0.3  # bounded while blind
    assert np.max(r["dist"][after]) <= 0.02, np.max(r["dist"][after])
    assert flight.summary["degraded"]["reacquired"] >= 1
    _assert_forces_in_range(flight)


@pytest.mark.parametrize("name, engine", [("circle", "c"), ("helix", "c"), ("figure-eight", "c"), ("circle", "python")])
def test_a_3_s_dropout_with_1mm_noise_recovers(name, engine):
    """R12 dead reckoning from the averaged acceleration and jerk with the lumped term at 0 (averages over
    BLIND_K / k): blind for 3 s at 8 s with 1 mm / 1 mrad of noise, back within 2 cm 5 s after the gap
    and no divergence (from the averaged lumped term the dead reckoning drifted 2-8 m and diverged)."""
    entry = {"type": "dropout", "time": 8.0, "duration": 3.0}
    flight = fly(name, speed=1.0 if name == "helix" else None, duration=18.0, transient=8.0, faults=[entry],
                 engine=engine, disturbances={"noise_position": 1e-3, "noise_yaw": 1e-3})
    r = flight.result
    assert np.max(r["dist"][r["t"] >= 16.0]) <= 0.02
    assert not flight.summary["diverged"]
    _assert_forces_in_range(flight)


@pytest.mark.parametrize("label", ["teleport 1 m", "measurement offset 0.5 m"])
def test_fault_recovery_within_5_s_with_1mm_noise(label):
    """With 1 mm of noise the sensor rule slows the loop (r = 0.6): the fault matrix's recovery still holds
    on the figure-eight (4.5..4.7 s; at r = 1/2 it took 5.5..5.7 s)."""
    entry = {"teleport 1 m": {"type": "teleport", "time": 8.0, "offset": [0.0, 1.0, 0.0]},
             "measurement offset 0.5 m": {"type": "measurement_offset", "time": 8.0, "offset": [0.5, 0.0, 0.0]}}[label]
    flight = fly("figure-eight", duration=15.0, transient=8.0, faults=[entry], engine="c",
                 disturbances={"noise_position": 1e-3, "noise_yaw": 1e-3})
    worst, _forces = recovery(flight, entry)  # the measured position's distance for the offset
    assert worst <= 0.02
    _assert_forces_in_range(flight)
