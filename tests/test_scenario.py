"""Scenario files: validation messages name the field, unknown keys are errors, examples parse."""

from __future__ import annotations

import math
import tomllib

import pytest
from quadpath.scenario import (
    PATH_TYPES,
    ScenarioError,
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
    assert sc.objective.transient < sc.simulation.duration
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
    assert sc.path.type in ("figure-eight", "helix", "viviani", "spline")
    assert math.hypot(sc.initial.offset_e1, sc.initial.offset_e2) == pytest.approx(0.5)
