"""Scenario files: validation messages name the field, unknown keys are errors, examples parse."""

from __future__ import annotations

import math
import tomllib

import pytest
from quadpath.scenario import (
    PATH_TYPES,
    ScenarioError,
    build_external_force,
    build_gains,
    build_path,
    build_vehicles,
    default_scenario_path,
    example_scenario_paths,
    load_scenario,
    parse_scenario,
)

MINIMAL = """
[path]
type = "parametric"
x = "cos(s)"
y = "sin(s)"
z = "1 + 0.1*s"
s_range = [0, 12]

[reference]
speed = 1.0

[simulation]
duration = 5.0

[controller]
type = "observer"

[initial]
offset_e1 = 0.5
offset_e2 = -0.25
"""


def _with(**tables: dict) -> dict:
    """MINIMAL as a dict with some tables' keys replaced (value None deletes the key)."""
    data = tomllib.loads(MINIMAL)
    for name, changes in tables.items():
        section = data.setdefault(name, {})
        for key, value in changes.items():
            if value is None:
                section.pop(key, None)
            else:
                section[key] = value
    return data


def _error(data) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, source="scenario.toml")
    message = str(info.value)
    assert "\n" not in message
    return message


def test_minimal_scenario_has_the_required_meanings():
    sc = parse_scenario(MINIMAL)
    assert sc.path.type == "parametric"
    assert sc.path.params["x"] == "cos(s)"
    assert sc.path.params["s_range"] == (0.0, 12.0)
    assert sc.reference.speed == 1.0
    assert sc.simulation.duration == 5.0
    assert sc.controller.type == "observer"
    assert (sc.initial.offset_e1, sc.initial.offset_e2) == (0.5, -0.25)
    # Defaults that the rest of the runtime relies on.
    assert sc.controller.rate == 500.0
    assert sc.simulation.dt == 0.001
    assert sc.objective.dist_max == 0.02
    assert sc.objective.yaw_error_max_deg == 1.0
    assert sc.objective.transient is None  # the default of quadpath.results.metrics.summarize
    assert sc.vehicle.preset == "crazyflie"
    assert sc.disturbances.wind == ()


def test_negative_speed_names_the_field_and_the_unit():
    message = _error(_with(reference={"speed": -1}))
    assert message == "scenario.toml: reference.speed: expected a positive number in m/s, got -1"


@pytest.mark.parametrize(
    ("tables", "field", "fragment"),
    [
        ({"simulation": {"duration": 0}}, "simulation.duration", "positive number in s"),
        ({"simulation": {"duration": "10"}}, "simulation.duration", "got '10'"),
        ({"controller": {"type": "pid"}}, "controller.type", '"state", "observer"'),
        ({"initial": {"offset_e1": None}}, "initial.offset_e1", "missing"),
        ({"initial": {"offset_e2": True}}, "initial.offset_e2", "expected a number in m"),
        ({"path": {"s_range": [3, 1]}}, "path.s_range", "a < b"),
        ({"path": {"x": 5}}, "path.x", "expression in s"),
        ({"path": {"type": "helx"}}, "path.type", "figure-eight"),
        ({"controller": {"rate": -500}}, "controller.rate", "positive number in Hz"),
        ({"controller": {"gamma": [1, 2, 3]}}, "controller.gamma", "list of 4 positive"),
        ({"controller": {"l": 1.5}}, "controller.l", "below 1"),
        ({"vehicle": {"preset": "f450"}}, "vehicle.preset", "crazyflie"),
        ({"vehicle": {"m": -0.03}}, "vehicle.m", "positive number in kg"),
        ({"disturbances": {"mass_mismatch": 1.2}}, "disturbances.mass_mismatch", "below 1"),
        (
            {"disturbances": {"noise_position": -0.01}},
            "disturbances.noise_position",
            "non-negative",
        ),
        ({"objective": {"dist_max": 0}}, "objective.dist_max", "positive number in m"),
        ({"objective": {"transient": 9.0}}, "objective.transient", "before the end"),
        ({"path": {"yaw": 0.3}}, "path.yaw", "expression in s"),
        ({"reference": {"yaw": "s"}}, "reference.yaw", "unknown key"),
    ],
)
def test_bad_values_name_the_field(tables, field, fragment):
    message = _error(_with(**tables))
    assert message.startswith(f"scenario.toml: {field}: "), message
    assert fragment in message, message


def test_wind_entries_are_validated_with_their_index():
    data = _with(
        disturbances={
            "wind": [
                {"type": "step", "force": [0.01, 0, 0], "start": 5.0},
                {"type": "sinusoid", "force": [0, 0.01, 0]},
            ]
        }
    )
    message = _error(data)
    assert message.startswith("scenario.toml: disturbances.wind[1].frequency: missing")
    data["disturbances"]["wind"][1]["frequency"] = 0.5
    sc = parse_scenario(data)
    assert [w.type for w in sc.disturbances.wind] == ["step", "sinusoid"]
    assert sc.disturbances.wind[0].start == 5.0
    assert sc.disturbances.wind[1].frequency == 0.5


@pytest.mark.parametrize(
    ("tables", "field"),
    [
        ({"reference": {"sped": 1.0}}, "reference.sped"),
        ({"path": {"radius": 2.0}}, "path.radius"),  # a key of another path type
        ({"controller": {"gains": [1, 2, 3, 4]}}, "controller.gains"),
        ({"simulaton": {"duration": 3}}, "simulaton"),
        (
            {"disturbances": {"wind": {"type": "constant", "force": [0, 0, 0], "freq": 1}}},
            "disturbances.wind[0].freq",
        ),
    ],
)
def test_unknown_keys_are_rejected(tables, field):
    message = _error(_with(**tables))
    assert message.startswith(f"scenario.toml: {field}: unknown key"), message


def test_observer_only_keys_with_state_feedback_are_rejected():
    message = _error(_with(controller={"type": "state", "k": 40.0}))
    assert message.startswith("scenario.toml: controller.k: ")


def test_toml_syntax_error_is_one_line_naming_the_file():
    message = _error("[path\ntype = 'line'\n")
    assert message.startswith("scenario.toml: TOML syntax error")


def test_missing_file_names_the_file(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.toml")


def test_yaw_offset_range():
    message = _error(_with(initial={"yaw_offset": 4.0}))
    assert message.startswith("scenario.toml: initial.yaw_offset: ")
    sc = parse_scenario(_with(initial={"yaw_offset": 0.3}))
    assert math.isclose(sc.initial.yaw_offset, 0.3)


def test_every_example_scenario_parses_and_covers_every_path_type():
    files = example_scenario_paths()
    names = {f.stem for f in files}
    assert "default" in names
    types = set()
    for f in files:
        sc = load_scenario(f)
        types.add(sc.path.type)
    assert types == set(PATH_TYPES)


def test_default_scenario_is_observer_on_a_nontrivial_path_with_half_metre_offset():
    sc = load_scenario(default_scenario_path())
    assert sc.controller.type == "observer"
    assert sc.path.type in ("figure-eight", "helix", "viviani", "spline", "surface")
    assert math.hypot(sc.initial.offset_e1, sc.initial.offset_e2) == pytest.approx(0.5)


# ---------------------------------------------------------------------------------------------
# Cross-field checks and building the runtime objects.
# ---------------------------------------------------------------------------------------------


def test_rate_must_be_a_whole_number_of_plant_steps():
    message = _error(_with(controller={"rate": 300.0}))
    assert message.startswith("scenario.toml: controller.rate: ")
    sc = parse_scenario(_with(controller={"rate": 250.0}, simulation={"dt": 0.002}))
    assert sc.controller.rate == 250.0


def test_noise_with_state_feedback_is_rejected():
    message = _error(_with(controller={"type": "state"}, disturbances={"noise_position": 0.001}))
    assert message.startswith("scenario.toml: disturbances.noise_position: ")


def test_continuous_mode_needs_state_feedback():
    message = _error(_with(simulation={"mode": "continuous"}))
    assert message.startswith("scenario.toml: simulation.mode: ")
    sc = parse_scenario(_with(simulation={"mode": "continuous"}, controller={"type": "state"}))
    assert sc.simulation.mode == "continuous"


def test_vertical_tangent_is_refused_without_a_yaw_reference():
    vertical = {"x": "0.5*sin(s)", "y": "0", "z": "1 + s", "s_range": [0, 3]}
    sc = parse_scenario(_with(path=vertical))
    with pytest.raises(ScenarioError) as info:
        build_path(sc.path, "scenario.toml")
    assert str(info.value).startswith("scenario.toml: path: ")
    assert "vertical" in str(info.value)
    sc = parse_scenario(_with(path={**vertical, "yaw": "0.1*s"}))
    path = build_path(sc.path)
    assert path.has_yaw_reference
    assert path.yaw_jet(1.0)[0] == pytest.approx(0.1)


def test_curve_errors_keep_the_field_name():
    sc = parse_scenario(_with(path={"y": "sin(s"}))
    with pytest.raises(ScenarioError, match=r"^scenario\.toml: path\.y: "):
        build_path(sc.path, "scenario.toml")
    spline = {"type": "spline", "waypoints": [[0, 0, 1], [0, 0, 1], [1, 0, 1]]}
    data = _with(path={k: None for k in ("x", "y", "z", "s_range")})
    data["path"].update(spline)
    sc = parse_scenario(data)
    with pytest.raises(ScenarioError, match=r"^scenario\.toml: path\.waypoints: "):
        build_path(sc.path, "scenario.toml")


def test_vehicle_overrides_mismatch_and_rotor_limit():
    sc = parse_scenario(
        _with(vehicle={"preset": "one_kg", "m": 1.0}, disturbances={"mass_mismatch": 0.2})
    )
    model, plant_vehicle, limits = build_vehicles(sc)
    assert model.m == 1.0 and plant_vehicle.m == pytest.approx(1.2)
    assert plant_vehicle.J0 == model.J0 and limits
    too_weak = parse_scenario(_with(vehicle={"Fmax": 0.05}))  # Crazyflie hover needs 0.074 N
    with pytest.raises(ScenarioError, match=r"^scenario\.toml: vehicle\.Fmax: "):
        build_vehicles(too_weak)
    free = parse_scenario(_with(vehicle={"rotor_limits": False}))
    model, _, limits = build_vehicles(free)
    assert model.Fmax is None and not limits


def test_gains_from_poles_and_defaults():
    sc = parse_scenario(_with(controller={"poles": 1.0, "k": 30.0, "saturation": 20.0}))
    gains = build_gains(sc.controller)
    assert gains.gamma == pytest.approx((1.0, 4.0, 6.0, 4.0))  # (p + 1)^4
    assert gains.k == 30.0 and gains.N == (20.0,) * 4
    assert gains.a == pytest.approx((5.0, 10.0, 10.0, 5.0, 1.0))
    message = _error(_with(controller={"poles": 1.0, "gamma": [1, 4, 6, 4]}))
    assert message.startswith("scenario.toml: controller.gamma: ")
    sc = parse_scenario(_with(controller={"gamma": [1.0, 1.0, 1.0, 1.0]}))  # not Hurwitz
    with pytest.raises(ScenarioError, match=r"^scenario\.toml: controller\.gamma: "):
        build_gains(sc.controller)


def test_wind_profiles_act_as_configured():
    data = _with(
        disturbances={
            "wind": [
                {"type": "step", "force": [0.01, 0.0, 0.0], "start": 2.0},
                {"type": "constant", "velocity": [0.0, 1.0, 0.0], "drag": 0.02},
            ]
        }
    )
    force = build_external_force(parse_scenario(data))
    assert force(1.0, (0, 0, 0), (0, 0, 0)) == pytest.approx((0.0, 0.02, 0.0))
    assert force(2.5, (0, 0, 0), (0, 0.5, 0)) == pytest.approx((0.01, 0.01, 0.0))
    assert build_external_force(parse_scenario(MINIMAL)) is None
    both = _with(
        disturbances={"wind": {"type": "constant", "force": [0, 0, 0], "velocity": [1, 0, 0]}}
    )
    assert _error(both).startswith("scenario.toml: disturbances.wind[0].force: give exactly one")


def test_surface_range_must_contain_the_start():
    data = _with(path={k: None for k in ("x", "y", "z", "closed")})
    data["path"].update(
        {
            "type": "surface",
            "surface1": "x**2 + y**2 - 1",
            "surface2": "z - 1",
            "start": [1, 0, 1],
            "s_range": [0.5, 2.0],
        }
    )
    assert _error(data).startswith("scenario.toml: path.s_range: expected [a, b] with a <= 0 <= b")


def test_yaw_reference_far_from_the_heading_is_refused():
    """A constant yaw on a horizontal loop turns h parallel to the tangent somewhere: Remark 2's
    frame degenerates (b singular), so the scenario is refused, naming path.yaw."""
    loop = {
        "x": "2.5*cos(s)",
        "y": "2.0*sin(s)",
        "z": "1.5",
        "s_range": [0, 2 * math.pi],
        "closed": True,
    }
    sc = parse_scenario(_with(path={**loop, "yaw": "0.5"}))
    with pytest.raises(ScenarioError, match=r"^scenario\.toml: path\.yaw: .* off the tangent"):
        build_path(sc.path, "scenario.toml")
    ok = build_path(parse_scenario(_with(path={**loop, "yaw": "s + pi/2"})).path)
    assert ok.has_yaw_reference
    message = _error(_with(path={"yaw_offset_limit_deg": 30.0}))
    assert message.startswith("scenario.toml: path.yaw_offset_limit_deg: only used with path.yaw")


def test_sinusoid_and_gust_winds():
    data = _with(
        disturbances={
            "wind": [
                {"type": "sinusoid", "force": [0.0, 0.0, 0.02], "frequency": 0.25},
                {"type": "gust", "velocity": [0.5, 0.5, 0.0], "drag": 0.01, "seed": 3},
            ]
        }
    )
    sc = parse_scenario(data)
    force = build_external_force(sc)
    again = build_external_force(sc)
    f1 = force(1.0, (0, 0, 0), (0, 0, 0))  # sin(2 pi 0.25 1) = 1 on z, gust on x, y
    assert f1[2] == pytest.approx(0.02)
    assert f1 == again(1.0, (0, 0, 0), (0, 0, 0))  # seeded: the same gust every build
    assert f1[0] != 0.0 and f1[1] != 0.0
    bad = _with(disturbances={"wind": {"type": "gust", "force": [-0.1, 0, 0]}})
    assert _error(bad).startswith("scenario.toml: disturbances.wind[0].force: expected standard")


def test_faults_and_engine_reach_the_flight():
    """[[faults]] entries and simulation.engine go to quadpath.simulate (both engines apply the
    same fault schedule; tests/test_engine.py checks them against each other)."""
    from quadpath.scenario import run_scenario

    text = MINIMAL.replace("duration = 5.0", "duration = 1.0") + """
[objective]
transient = 0.5

[[faults]]
type = "dropout"
time = 0.4
duration = 0.05

[[faults]]
type = "clock_step"
time = 0.6
step = 0.01
"""
    sc = parse_scenario(text)
    assert [f.type for f in sc.faults] == ["dropout", "clock_step"]
    assert sc.faults[0].duration == 0.05 and sc.simulation.engine == "python"
    flight = run_scenario(sc)
    assert [e["type"] for e in flight.result.meta["faults"]] == ["dropout", "clock_step"]
    assert flight.summary["engine"] == "python"
    message = _error(text.replace("duration = 0.05", "duration = -1"))
    assert message.startswith("scenario.toml: faults[0].duration: expected a positive number")
