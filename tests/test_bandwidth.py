"""The sensor rule of the default gains (quadpath.control.bandwidth): observer k and poles scaled by
r = 0.5 mm / noise, 0.6 <= r <= 1."""

import tomllib

import numpy as np
import pytest
from quadpath.control.bandwidth import DESIGN_NOISE, R_MIN, bandwidth_scale
from quadpath.control.tuning import default_gains, gamma_from_poles
from quadpath.scenario import ScenarioError, example_scenario_paths, parse_scenario
from quadpath.scenario.build import build_gains


def load_builtin_scenario(name: str) -> dict:
    paths = {p.stem: p for p in example_scenario_paths()}
    return tomllib.loads(paths[name].read_text())


def test_scale_is_one_up_to_the_design_noise_then_inverse_then_floored():
    assert bandwidth_scale(0.0) == bandwidth_scale(DESIGN_NOISE) == 1.0
    assert bandwidth_scale(7.5e-4) == pytest.approx(2.0 / 3.0)
    assert bandwidth_scale(8e-4) == pytest.approx(0.625)
    assert bandwidth_scale(1e-3) == 0.6 == R_MIN
    assert bandwidth_scale(5e-3) == R_MIN


@pytest.mark.parametrize("bad", [-1e-3, float("nan"), float("inf"), "x", None])
def test_a_bad_noise_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="sensor_noise"):
        bandwidth_scale(bad)


def _controller(noise, **controller):
    data = load_builtin_scenario("circle")
    data.setdefault("disturbances", {})["noise_position"] = noise
    data.setdefault("controller", {}).update(controller)
    sc = parse_scenario(data, "circle.toml")
    return build_gains(sc.controller, sc.source, sc.disturbances.noise_position)


def test_scenario_noise_sets_the_default_gains_and_explicit_gains_are_kept():
    base = default_gains()
    assert _controller(5e-4).k == base.k and tuple(_controller(0.0).gamma) == tuple(base.gamma)
    g = _controller(1e-3)
    assert g.k == pytest.approx(18.0) and np.allclose(g.gamma, gamma_from_poles(lam=2.4), rtol=1e-12)
    assert _controller(1e-3, sensor_noise=5e-4).k == base.k  # the declared sensor wins
    assert _controller(0.0, sensor_noise=1e-3).k == pytest.approx(18.0)
    assert _controller(1e-3, k=30.0).k == 30.0 and _controller(1e-3, poles=4.0).k == 30.0


def test_sensor_noise_key_is_validated_by_name():
    data = load_builtin_scenario("circle")
    data.setdefault("controller", {})["sensor_noise"] = -1.0
    with pytest.raises(ScenarioError, match="controller.sensor_noise"):
        parse_scenario(data, "circle.toml")
