"""The C flight engine (quadpath.flight.engine) against the Python engine (quadpath.simulate), and
the [[faults]] schedule (quadpath.flight.faults) in both engines."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadpath.control import ObserverController
from quadpath.control.c_controller import CController
from quadpath.flight import engine
from quadpath.flight.disturbances import MeasurementNoise
from quadpath.flight.faults import fault_schedule, parse_faults
from quadpath.flight.plant import Plant
from quadpath.flight.tables import noise_table
from quadpath.scenario import (
    build_controller,
    build_external_force,
    build_noise,
    build_path,
    build_vehicles,
    example_scenario_paths,
    load_scenario,
)
from quadpath.simulate import initial_state, simulate

SCENARIOS = {p.stem: p for p in example_scenario_paths()}


def _setup(name: str):
    sc = load_scenario(SCENARIOS[name])
    path = build_path(sc.path, sc.source)
    model, plant_vehicle, limit = build_vehicles(sc)
    controller = build_controller(sc, path, model)
    plant = Plant(plant_vehicle, limit_forces=limit, external_force=build_external_force(sc))
    i = sc.initial
    x0 = initial_state(path, i.offset_e1, i.offset_e2, s=i.s, yaw_offset=i.yaw_offset)
    return sc, path, controller, plant, x0


def _fly(name: str, engine_name: str, duration: float | None = None, faults=None):
    sc, path, controller, plant, x0 = _setup(name)
    return simulate(path, controller, duration or sc.simulation.duration, x0, plant=plant,
                    dt=sc.simulation.dt, noise=build_noise(sc), faults=faults, engine=engine_name)


def _positions(result) -> np.ndarray:
    return np.stack([result["x"], result["y"], result["z"]], axis=1)


OBSERVER_SCENARIOS = sorted(n for n in SCENARIOS if load_scenario(SCENARIOS[n]).controller.type == "observer")


@pytest.mark.parametrize("name", OBSERVER_SCENARIOS)
def test_c_engine_flies_every_scenario_like_the_python_engine(name):
    py = _fly(name, "python")
    c = _fly(name, "c")
    assert len(c) == len(py)
    assert np.max(np.abs(_positions(c) - _positions(py))) <= 1e-9
    assert np.array_equal(c["status"], py["status"])
    assert c.meta["engine"] == "c" and py.meta["engine"] == "python"


def test_every_scenario_is_covered_or_refused_by_name():
    state = sorted(set(SCENARIOS) - set(OBSERVER_SCENARIOS))
    assert len(OBSERVER_SCENARIOS) + len(state) == len(SCENARIOS)
    for name in state:  # eq. 21 has no C twin: refused, naming the engine
        with pytest.raises(ValueError, match="engine"):
            _fly(name, "c", duration=0.1)


FAULTS = [
    {"type": "teleport", "time": 0.6, "offset": [0.05, -0.02, 0.01]},
    {"type": "measurement_offset", "time": 0.8, "offset": [0.01, 0.0, -0.01]},
    {"type": "dropout", "time": 1.0, "duration": 0.05},
    {"type": "clock_step", "time": 1.2, "step": 0.01},
    {"type": "clock_freeze", "time": 1.4, "duration": 0.02},
    {"type": "restart", "time": 1.6},
    {"type": "outlier", "time": 1.8, "offset": [2.0, 0.0, 0.0]},
]


@pytest.mark.parametrize(("name", "faults", "estimate"), [
    ("circle-disturbed", FAULTS, False),
    ("circle-disturbed", FAULTS, True),
    ("default", [{"type": "teleport", "time": 0.5, "offset": [-1.5, 0.0, 0.0]}], False),  # lost: status 2
    ("default", [{"type": "outlier", "time": 0.5, "offset": [1000.0, 0.0, 0.0]}], False),
], ids=["all-faults-disturbed", "all-faults-disturbed-inertia-estimate", "teleport-inward", "outlier-1km"])
def test_c_engine_is_bit_identical_given_the_python_jets(name, faults, estimate):
    """With the path's Python jet (callback provider) every operation is the Python engine's:
    mismatch, noise, wind, every fault type, failing flights, the inertia estimate (step 9b);
    all columns equal to the bit."""
    sc, path, controller, plant, x0 = _setup(name)
    controller.inertia_estimate = estimate
    c_ctrl = CController(path, controller.vehicle, controller.gains, controller.speed, controller.dt,
                         g=controller.g, l=controller.l, limit_forces=controller.limit_forces,
                         provider="callback", inertia_estimate=estimate,
                         extra_sources=engine.ENGINE_SOURCES, extra_include_dirs=[engine.ENGINE_DIR])
    args = {"plant": plant, "dt": sc.simulation.dt, "faults": faults}
    py = simulate(path, controller, 2.0, x0, noise=build_noise(sc), **args)
    est = controller.inertia
    regression = (est.beta, est.sxy, est.sxx, est.syy)
    engine._controllers[controller] = c_ctrl
    try:
        c = simulate(path, controller, 2.0, x0, noise=build_noise(sc), engine="c", **args)
    finally:
        del engine._controllers[controller]
    for column in py.columns:
        assert np.array_equal(py[column], c[column], equal_nan=True), column
    if estimate:  # the estimate's regression ran, to the same bit in both engines
        cc = c_ctrl._c
        assert c.meta["inertia_estimate"]["beta"] == py.meta["inertia_estimate"]["beta"] == regression[0]
        assert (cc.beta, cc.ie_sxy, cc.ie_sxx, cc.ie_syy) == regression
        assert regression[2] > 0.0 and regression[3] > 0.0


def test_c_engine_is_bit_identical_through_the_rejoin_and_a_capped_re_sync():
    """R13 in both engines: the circle at 3 m/s, 0.6 m inward at 6 s (0.9 m from the centre: the
    projection's along-path rate is 4.4 m/s, above the 3.48 m/s the curvature allows, so the re-sync
    is capped) and the rejoin factor while the vehicle is off the path; all columns to the bit."""
    sc, path, controller, plant, x0 = _setup("circle")
    py_ctrl = ObserverController(path, controller.vehicle, controller.gains, 3.0, controller.dt, g=controller.g,
                                 l=controller.l, limit_forces=controller.limit_forces)
    c_ctrl = CController(path, controller.vehicle, controller.gains, 3.0, controller.dt, g=controller.g,
                         l=controller.l, limit_forces=controller.limit_forces, provider="callback",
                         extra_sources=engine.ENGINE_SOURCES, extra_include_dirs=[engine.ENGINE_DIR])
    args = {"plant": plant, "dt": sc.simulation.dt,
            "faults": [{"type": "teleport", "time": 6.0, "offset": [-0.3211, -0.5068, 0.0]}]}  # 0.6 m inward
    py = simulate(path, py_ctrl, 7.0, x0, **args)
    engine._controllers[py_ctrl] = c_ctrl
    try:
        c = simulate(path, py_ctrl, 7.0, x0, engine="c", **args)
    finally:
        del engine._controllers[py_ctrl]
    for column in py.columns:
        assert np.array_equal(py[column], c[column], equal_nan=True), column
    after = py["t"] >= 6.0
    assert np.min(py["v_target"][after] / py["v_governor"][after]) < 0.5  # the rejoin factor acted
    assert np.max(py["sigma_dot"][after]) > 4.5  # the projection's rate the re-sync (4.4 m/s) was capped from
    assert np.max(py["dist"][py["t"] >= 6.8]) < 0.6  # and it rejoins


def test_noise_table_is_the_measurement_noise_stream():
    noise = MeasurementNoise(position=1e-3, yaw=2e-3, seed=7)
    table = noise_table(noise, 2500)
    noise.reset()
    direct = np.array([noise(0.0, 0.0, 0.0, 0.0) for _ in range(2500)])
    assert np.array_equal(table, direct)


# ----------------------------------------------------------------------------- faults
DT = 0.002


def _k(t: float) -> int:
    return round(t / DT)


@pytest.fixture(scope="module")
def reference():
    return {e: _fly("helix", e, duration=1.0) for e in ("python", "c")}


@pytest.mark.parametrize("engine_name", ["python", "c"])
@pytest.mark.parametrize("fault", [
    {"type": "teleport", "time": 0.5, "offset": [0.1, -0.05, 0.02]},
    {"type": "measurement_offset", "time": 0.5, "offset": [0.2, 0.0, -0.1]},
    {"type": "outlier", "time": 0.5, "offset": [7.0, 0.0, 0.0]},
    {"type": "dropout", "time": 0.5, "duration": 0.1},
    {"type": "clock_step", "time": 0.5, "step": -0.1},
    {"type": "clock_step", "time": 0.5, "step": 0.2},
    {"type": "clock_freeze", "time": 0.5, "duration": 0.04},
    {"type": "restart", "time": 0.5},
], ids=lambda f: f["type"] + str(f.get("step", "")))
def test_each_fault_changes_the_flight_as_specified(engine_name, fault, reference):
    ref = reference[engine_name]
    r = _fly("helix", engine_name, duration=1.0, faults=[fault])
    k0 = _k(0.5)
    before = slice(0, k0)
    # nothing changes before the fault
    assert np.array_equal(_positions(r)[before], _positions(ref)[before])
    meas = np.stack([r["x_meas"], r["y_meas"], r["z_meas"]], axis=1)
    true = _positions(r)
    kind = fault["type"]
    if kind == "teleport":
        assert np.allclose(true[k0] - _positions(ref)[k0], fault["offset"], atol=1e-15)
        assert np.allclose(meas[k0], true[k0], atol=0)
    elif kind == "measurement_offset":
        assert np.allclose(meas[k0:] - true[k0:], fault["offset"], atol=1e-12)
        assert np.array_equal(meas[:k0], true[:k0])
    elif kind == "outlier":
        assert np.allclose(meas[k0] - true[k0], fault["offset"], atol=1e-12)
        assert np.array_equal(meas[k0 + 1:], true[k0 + 1:])
    elif kind == "dropout":
        k1 = _k(0.6)
        assert np.all(np.isnan(meas[k0:k1])) and np.all(np.isfinite(meas[k1:]))
        assert np.all(r["status"][k0:k1] == 1)
    elif kind == "clock_step":
        assert np.allclose(r["t_meas"][k0:] - r["t"][k0:], fault["step"], atol=1e-12)
        assert np.array_equal(r["t_meas"][:k0], r["t"][:k0])
    elif kind == "clock_freeze":
        k1 = _k(0.54)
        assert np.all(r["t_meas"][k0:k1] == r["t"][k0])
        assert np.array_equal(r["t_meas"][k1:], r["t"][k1:])
    else:  # restart: the extension starts again from 0 at the restart sample
        ext = np.stack([r[c] for c in ("ubar1", "rho1", "u2", "rho2")], axis=1)
        assert np.any(ext[k0 - 1] != 0) and np.all(ext[k0] == 0)
        assert not np.array_equal(true[k0 + 1:], _positions(ref)[k0 + 1:])
    assert r.meta["faults"][0]["type"] == kind


@pytest.mark.parametrize(("entry", "field"), [
    ({"type": "warp", "time": 1.0}, r"faults\[0\]\.type"),
    ({"type": "teleport", "offset": [0, 0, 0]}, r"faults\[0\]\.time"),
    ({"type": "teleport", "time": -1.0, "offset": [0, 0, 0]}, r"faults\[0\]\.time"),
    ({"type": "teleport", "time": 1.0}, r"faults\[0\]\.offset"),
    ({"type": "outlier", "time": 1.0, "offset": [1, 2]}, r"faults\[0\]\.offset"),
    ({"type": "measurement_offset", "time": 1.0, "offset": [1, "a", 0]}, r"faults\[0\]\.offset"),
    ({"type": "dropout", "time": 1.0, "duration": 0.0}, r"faults\[0\]\.duration"),
    ({"type": "clock_freeze", "time": 1.0}, r"faults\[0\]\.duration"),
    ({"type": "clock_step", "time": 1.0, "step": math.inf}, r"faults\[0\]\.step"),
    ({"type": "restart", "time": 1.0, "offset": [0, 0, 0]}, r"faults\[0\]\.offset"),
    ({"type": "restart", "time": True}, r"faults\[0\]\.time"),
    ("restart", r"faults\[0\]"),
])
def test_bad_fault_entries_fail_naming_the_field(entry, field):
    with pytest.raises(ValueError, match=field):
        parse_faults([entry])


def test_fault_after_the_flight_fails_naming_its_time():
    with pytest.raises(ValueError, match=r"faults\[1\]\.time"):
        fault_schedule([{"type": "restart", "time": 1.0}, {"type": "restart", "time": 5.0}], 500, DT)


def test_fault_schedule_samples_and_composition():
    s = fault_schedule([{"type": "clock_step", "time": 0.01, "step": 0.5},
                        {"type": "clock_freeze", "time": 0.004, "duration": 0.01},
                        {"type": "dropout", "time": 0.0031, "duration": 0.0001}], 10, DT)
    t = np.arange(11) * DT
    expect = t + np.where(np.arange(11) >= 5, 0.5, 0.0)
    expect[2:7] = expect[2]  # frozen from 0.004 s for 0.01 s, after the step was applied
    assert np.array_equal(s.clock, expect)
    assert s.dropout.tolist() == [k == 2 for k in range(11)]  # 3.1 ms -> sample 2 (4 ms), one sample
    assert [e[2] for e in s.events] == [5, 2, 2]


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_codegen_curve_emits_strict_c99_for_every_path_kind(name, tmp_path):
    import shutil
    import subprocess

    from quadpath import cli
    from quadpath.control.c_controller import GENERATED_DIR, STRICT_FLAGS

    assert cli.main(["codegen-curve", str(SCENARIOS[name]), "--out", str(tmp_path)]) == 0
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    (source,) = tmp_path.glob("*.c")
    for define in ((), ("-DQP_SINGLE",)):
        subprocess.run([cc, *STRICT_FLAGS, *define, f"-I{GENERATED_DIR}", f"-I{tmp_path}", "-c", str(source),
                        "-o", str(tmp_path / "curve.o")], check=True)


@pytest.mark.parametrize("profile", [
    "constant", "step", "sinusoid", "gust",
])
def test_force_table_is_the_profile_at_the_stage_times(profile):
    from quadpath.flight import disturbances as d
    from quadpath.flight.tables import force_table

    p = {"constant": d.Constant((1.0, -2.0, 0.5)), "step": d.Step((2.5, 0.0, 0.1), 0.0105),
         "sinusoid": d.Sinusoid((0.3, 0.2, 0.0), 1.7, phase=0.3), "gust": d.Gust((1.0, 0.5, 0.2), 0.5, 0.03, seed=3)}[profile]
    force = d.combine(d.Wind(p, 0.01), d.ForceDisturbance(p))
    drag, table = force_table(force, 21, 0.002, 2, 0.001)  # past the gust's 0.03 s: held
    assert drag.tolist() == [0.01, -1.0]
    for step, (k, i) in enumerate((k, i) for k in range(20) for i in range(2)):
        ti = k * 0.002 + i * 0.001
        for stage, t in enumerate((ti, ti + 0.0005, ti + 0.001)):
            assert tuple(table[0, step, stage]) == p(t) == tuple(table[1, step, stage])


SCENARIO = """
[path]
type = "helix"
radius = 1.5
pitch = 1.5
turns = 3.0
center = [0.0, 0.0, 1.0]
[reference]
speed = 1.0
[controller]
type = "{controller}"
[simulation]
duration = 1.0
engine = "{engine}"
[initial]
offset_e1 = 0.1
offset_e2 = 0.0
[[faults]]
type = "teleport"
time = 0.5
offset = [0.05, 0.0, 0.0]
[[faults]]
{fault}
"""


def test_scenario_faults_and_engine_keys_fly_in_both_engines():
    from quadpath.scenario import parse_scenario, run_scenario

    flights = {}
    for e in ("python", "c"):
        sc = parse_scenario(SCENARIO.format(controller="observer", engine=e,
                                            fault='type = "clock_step"\ntime = 0.6\nstep = -0.1'))
        assert sc.simulation.engine == e and [f.type for f in sc.faults] == ["teleport", "clock_step"]
        flights[e] = run_scenario(sc).result
    k = _k(0.6)
    for r in flights.values():
        assert r["t_meas"][k] == pytest.approx(r["t"][k] - 0.1)
    assert np.max(np.abs(_positions(flights["c"]) - _positions(flights["python"]))) <= 1e-9


@pytest.mark.parametrize(("controller", "engine_name", "fault", "field"), [
    ("observer", "c", 'type = "dropout"\ntime = 0.5', r"faults\[1\]\.duration"),
    ("observer", "c", 'type = "outlier"\ntime = 0.5\noffset = [1, 2]', r"faults\[1\]\.offset"),
    ("observer", "c", 'type = "restart"\ntime = 0.5\nstep = 1.0', r"faults\[1\]\.step"),
    ("observer", "c", 'type = "restart"\ntime = 2.0', r"faults\[1\]\.time"),
    ("observer", "c", 'type = "freeze"\ntime = 0.5', r"faults\[1\]\.type"),
    ("observer", "fortran", 'type = "restart"\ntime = 0.5', r"simulation\.engine"),
    ("state", "c", 'type = "restart"\ntime = 0.5', r"simulation\.engine"),
    ("state", "python", 'type = "outlier"\ntime = 0.5\noffset = [1, 0, 0]', r"faults\[1\]\.type"),
])
def test_bad_scenario_faults_and_engine_fail_naming_the_field(controller, engine_name, fault, field):
    from quadpath.scenario import ScenarioError, parse_scenario

    with pytest.raises(ScenarioError, match=field):
        parse_scenario(SCENARIO.format(controller=controller, engine=engine_name, fault=fault))


@pytest.mark.parametrize("path_table", [
    'type = "circle"\nradius = 1.5\ncenter = [0.0, 0.0, 1.0]\nyaw = "s + pi/2 + 0.1*sin(s)"',
    'type = "viviani"\na = 1.0\ncenter = [0.0, 0.0, 1.0]\nyaw = "0.5*s"',
])
def test_builtin_curve_with_a_yaw_reference_gets_c_jets(path_table):
    from quadpath.flight.engine.jets import SymbolicCurve, c_jet_path
    from quadpath.scenario import parse_scenario

    text = SCENARIO.replace('type = "helix"\nradius = 1.5\npitch = 1.5\nturns = 3.0\ncenter = [0.0, 0.0, 1.0]',
                            path_table)
    sc = parse_scenario(text.format(controller="observer", engine="c", fault='type = "restart"\ntime = 0.7'))
    path = build_path(sc.path, sc.source)
    assert isinstance(c_jet_path(path), SymbolicCurve) and path.has_yaw_reference
    model = build_vehicles(sc)[0]
    controller = build_controller(sc, path, model)
    x0 = initial_state(path, 0.1, 0.0)
    r = {e: simulate(path, controller, 1.0, x0, engine=e) for e in ("python", "c")}
    assert engine.engine_controller(controller).provider == "curve"
    assert np.max(np.abs(_positions(r["c"]) - _positions(r["python"]))) <= 1e-9
    assert np.max(np.abs(r["c"]["dyaw"] - r["python"]["dyaw"])) <= 1e-9


@pytest.mark.parametrize("engine_name", ["python", "c"])
def test_v_target_is_the_governed_target_the_controller_held(engine_name):
    """v_target is the target each step drove the reference to: the governor at the step's s every
    GOV_EVERY samples from the first initialised one (a rise only once the lowered target has been held
    GOV_HOLD), held between, times the rejoin factor; below V* in the figure-eight's tight turns at 1.5 m/s with a heading-rate bound of
    2.5 rad/s (the controller's max_heading_rate, in C qp_params')."""
    from quadpath.control.reference import GOV_EVERY, GOV_HOLD, governor, rejoin_factor

    sc, path, base, plant, x0 = _setup("figure-eight")
    controller = type(base)(path, base.vehicle, base.gains, 1.5, base.dt, g=base.g, l=base.l,
                            limit_forces=base.limit_forces, max_heading_rate=2.5)
    r = simulate(path, controller, 3.0, x0, plant=plant, dt=sc.simulation.dt, engine=engine_name)
    v, s = r["v_target"], r["s_controller"]
    k0 = int(np.argmax(np.isfinite(s)))
    assert np.all(v[:k0] == 1.5)
    a_lat = controller.gains_summary()["governor"]["a_lat"]
    n_hold, want, hold, held = math.floor(GOV_HOLD / (GOV_EVERY * base.dt) + 0.5), 1.5, 0, 0
    for k in range(k0, len(v)):
        if (k - k0) % GOV_EVERY == 0:
            g = governor(path, float(s[k]), path.jet(float(s[k])).ravel().tolist(), 1.5, a_lat, 2.5)
            if g <= want:
                want, hold = g, n_hold
            elif hold > 0:
                hold, held = hold - 1, held + 1
            else:
                want = g
        # times the rejoin factor (R13) of the cross-track deviations (noise-free: the measured ones)
        assert v[k] == pytest.approx(want * rejoin_factor(r["e1"][k], r["e2"][k]), rel=1e-9, abs=1e-12), k
    assert np.min(v) < 1.5 and held > 0
    assert np.max(np.hypot(r["e1"][k0:], r["e2"][k0:])) > 0.1  # the start's offset: the rejoin factor acted
