"""[simulation] plant = "rotorpy": a scenario flown on RotorPy's Crazyflie through the adapter."""

import math

import numpy as np
import pytest

pytest.importorskip("rotorpy")

from quadpath.scenario import parse_scenario
from quadpath.scenario.reader import ScenarioError
from quadpath.scenario.run import SUMMARY_KEYS, TIMESERIES_COLUMNS, run_scenario

BASE = """
name = "rotorpy-circle"
[path]
type = "circle"
radius = 1.5
center = [0.0, 0.0, 1.0]
[reference]
speed = 1.0
[simulation]
duration = {duration}
plant = "rotorpy"
[initial]
offset_e1 = 0.0
offset_e2 = 0.0
[objective]
transient = 1.0
{extra}
"""


def _scenario(duration=2.0, extra=""):
    return parse_scenario(BASE.format(duration=duration, extra=extra), "rotorpy.toml")


def test_scenario_flies_on_rotorpy_with_the_same_outputs():
    """2 s on the circle in a 3 m/s step wind from t = 1 s (mapped to RotorPy's wind): the
    timeseries has every column, the summary every key, the flight stays near the path, the
    wind entry reached RotorPy (the drag moves the vehicle: not the same flight as calm air)."""
    wind = """
[[disturbances.wind]]
type = "step"
velocity = [3.0, 0.0, 0.0]
drag = 0.01  # used by the quadpath plant; RotorPy applies its own rotor drag
start = 1.0
"""
    windy = run_scenario(_scenario(extra=wind))
    calm = run_scenario(_scenario())
    for flight in (windy, calm):
        ts = flight.timeseries
        for c in TIMESERIES_COLUMNS:
            assert c in ts and len(ts[c]) == len(ts["t"]) and np.all(np.isfinite(ts[c])), c
        for k in SUMMARY_KEYS:
            assert k in flight.summary, k
        assert flight.summary["plant"] == "rotorpy"
        assert flight.summary["rotorpy"]["exit"] == "ok"
        assert math.isclose(ts["t"][-1], 2.0)
        assert flight.summary["max_dist"] < 0.1
    assert np.max(np.abs(windy.timeseries["x"] - calm.timeseries["x"])) > 1e-3


@pytest.mark.parametrize("extra, field", [
    ("[[disturbances.wind]]\ntype = \"constant\"\nforce = [0.01, 0.0, 0.0]", "disturbances.wind[0].force"),
    ("[disturbances]\nmass_mismatch = 0.2", "disturbances.mass_mismatch"),
    ("[vehicle]\nm = 0.05", "vehicle.m"),
    ("[controller]\ntype = \"state\"", "controller.type"),
])
def test_what_rotorpy_cannot_fly_is_refused_naming_the_field(extra, field):
    with pytest.raises(ScenarioError, match=field.replace("[", r"\[").replace("]", r"\]")):
        run_scenario(_scenario(extra=extra))


def test_controller_inertia_estimate_reaches_the_adapter():
    """[controller] inertia_estimate is the adapter's too: off, no estimate in the summary's gains."""
    on = run_scenario(_scenario(duration=1.5))
    off = run_scenario(_scenario(duration=1.5, extra="[controller]\ninertia_estimate = false"))
    assert "inertia_estimate" in on.result.meta["gains"] and "inertia_estimate" not in off.result.meta["gains"]
