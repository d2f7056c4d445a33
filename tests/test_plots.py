"""Figures of a flight: returned as matplotlib Figures, saved at 200 dpi, thresholds named as
in the scenario, a disturbance panel when the flight had wind or noise."""

from __future__ import annotations

import struct

import pytest
from matplotlib.figure import Figure
from quadpath.results import plots
from quadpath.scenario import parse_scenario, run_scenario

DISTURBED = """
name = "windy"
[path]
type = "circle"
[reference]
speed = 1.0
[simulation]
duration = 1.0
[initial]
offset_e1 = 0.1
offset_e2 = 0.0
[objective]
transient = 0.5
dist_max = 0.03
[disturbances]
noise_position = 0.0005
[[disturbances.wind]]
type = "step"
force = [0.005, 0.0, 0.0]
start = 0.4
"""


@pytest.fixture(scope="module")
def flight():
    return run_scenario(parse_scenario(DISTURBED))


def _legend_texts(fig: Figure) -> list[str]:
    texts = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    for ax in fig.axes:
        if ax.get_legend() is not None:
            texts += [t.get_text() for t in ax.get_legend().get_texts()]
    return texts


def test_plot_functions_return_figures_with_named_thresholds(flight):
    ts = flight.timeseries
    dev = plots.plot_deviations(ts, dist_max=0.03, transient=0.5)
    assert isinstance(dev, Figure)
    assert "objective.dist_max = 0.03 m" in _legend_texts(dev)
    speed = plots.plot_attitude_and_speed(ts, 1.0, speed_error_max=0.02, yaw_error_max_deg=1.0,
                                          transient=0.5)
    texts = _legend_texts(speed)
    assert any(t.startswith("objective.speed_error_max") for t in texts)
    assert any(t.startswith("objective.yaw_error_max_deg") for t in texts)
    assert all("[" in ax.get_ylabel() for ax in speed.axes)  # every axis says its unit
    three_d = plots.plot_path_3d(ts, flight.path_points)
    assert {"reference path $S$", r"flown $P(t)$"} <= set(_legend_texts(three_d))
    disturbances = plots.plot_disturbances(ts, flight.external_force, flight.noise)
    assert len(disturbances.axes) == 3  # force, position noise, yaw noise
    with pytest.raises(ValueError, match="external_force, noise"):
        plots.plot_disturbances(ts)


def test_write_plots_saves_every_figure_at_200_dpi(flight, tmp_path):
    files = plots.write_plots(flight, tmp_path)
    assert [f.name for f in files] == ["path_3d.png", "deviations.png", "speed_attitude.png",
                                       "rotor_forces.png", "disturbances.png"]
    for f in files:
        data = f.read_bytes()
        width = struct.unpack(">I", data[16:20])[0]
        fig_width_in = {"path_3d.png": 7.5}.get(f.name, 8.5)
        assert width == round(fig_width_in * plots.DPI), f.name
    with pytest.raises(ValueError, match="fmt"):
        plots.write_plots(flight, tmp_path, fmt="jpg")
