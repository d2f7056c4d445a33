"""Fly a scenario: build everything it describes, simulate, summarize against objective (5).

:func:`run_scenario` is the one walk of a scenario through the runtime: scenario -> build
(:mod:`quadpath.scenario.build`) -> :func:`quadpath.simulate.simulate` -> results
(:func:`quadpath.results.metrics.summarize`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from quadpath.scenario.build import (
    build_controller,
    build_external_force,
    build_initial_state,
    build_noise,
    build_path,
    build_vehicles,
)
from quadpath.scenario.spec import Scenario

__all__ = ["SUMMARY_KEYS", "TIMESERIES_COLUMNS", "Flight", "path_points", "run_scenario"]

TIMESERIES_COLUMNS = (
    "t",
    "x",
    "y",
    "z",
    "vx",
    "vy",
    "vz",
    "yaw",
    "pitch",
    "roll",
    "s",
    "sigma",
    "e1",
    "e2",
    "dyaw",
    "dist",
    "sigma_dot",
    "F1",
    "F2",
    "F3",
    "F4",
)
"""Columns of ``timeseries.csv`` (SI units, angles in rad): time, plant position, velocity and
attitude (yaw phi, pitch theta, roll psi), closest-point parameter s, arc length sigma(s),
deviations e1, e2 (eq. 7 rows 2, 3), yaw error dyaw = phi - phi*(s) wrapped to (-pi, pi],
distance to the path, along-path speed sigma' = |eta'| s' and the rotor forces F1..F4 (N)."""

SUMMARY_KEYS = (
    "max_dist",
    "max_dist_after_transient",
    "rms_dist",
    "max_speed_error_after_transient",
    "max_yaw_error_after_transient",
    "settling_time",
    "transient_s",
    "objective_5_met",
    "thresholds",
    "rotor_saturation_time",
)
"""Keys every ``summary.json`` carries (:func:`quadpath.results.metrics.summarize` adds a few more)."""

@dataclass
class Flight:
    """One simulated scenario: the :class:`quadpath.simulate.SimulationResult`, its objective
    (5) summary (:func:`quadpath.results.metrics.summarize` with the scenario's thresholds), the
    path and points along it for plots, and the rotor limit in force (N, or None)."""

    scenario: Scenario
    result: Any
    summary: dict[str, Any]
    path: Any
    path_points: Any
    rotor_max: float | None

    @property
    def timeseries(self) -> dict[str, Any]:
        """Column name -> 1-D array; includes every name of :data:`TIMESERIES_COLUMNS`."""
        return self.result.columns


def path_points(path, samples: int = 2000):
    """(samples, 3) points eta(s) over the path's parameter range (for plots)."""
    import numpy as np

    a, b = path.s_range
    return path.position(np.linspace(a, b, int(samples)))


def run_scenario(scenario: Scenario, progress: bool = False) -> Flight:
    """Build everything the scenario describes and fly it (:func:`quadpath.simulate.simulate`).

    ``progress`` shows a tqdm bar (on stderr) for runs of more than 2000 steps. Bad values that
    only the built objects reveal (a vertical tangent, a curve that cannot be evaluated, a rotor
    limit below hover, a start whose closest point is elsewhere) raise :class:`ScenarioError`
    naming the field, before anything is flown.
    """
    from quadpath.flight.plant import Plant
    from quadpath.simulate import simulate

    source = scenario.source
    path = build_path(scenario.path, source)
    if scenario.simulation.plant == "rotorpy":
        return _flight(scenario, path, *_fly_rotorpy(scenario, path, progress))
    model, plant_vehicle, limit = build_vehicles(scenario)
    controller = build_controller(scenario, path, model)
    plant = Plant(plant_vehicle, limit_forces=limit, external_force=build_external_force(scenario))
    state0 = build_initial_state(scenario, path, getattr(controller, "pos_limit", float("inf")))
    sim = scenario.simulation
    steps = sim.duration * (scenario.controller.rate if sim.mode == "sampled" else 1.0 / sim.dt)
    result = simulate(
        path,
        controller,
        sim.duration,
        state0,
        plant=plant,
        dt=sim.dt,
        mode=sim.mode,
        noise=build_noise(scenario),
        engine=sim.engine,
        faults=scenario.faults,
        progress=bool(progress) and steps > 2000,
    )
    return _flight(scenario, path, result, plant.fmax)


def _fly_rotorpy(scenario: Scenario, path, progress: bool):
    """The RotorPy build hook: (result, rotor force limit) of the flight on RotorPy."""
    from quadpath.adapters.rotorpy.scenario import fly_scenario

    result = fly_scenario(scenario, path, build_initial_state(scenario, path), progress=progress)
    return result, result.meta["Fmax"]


def _flight(scenario: Scenario, path, result, rotor_max) -> Flight:
    """Summarize a flown scenario against objective (5)."""
    from quadpath.results import metrics

    obj = scenario.objective
    summary = {
        "scenario": scenario.name,
        "path": scenario.path.type,
        "controller": scenario.controller.type,
        "reference_speed": scenario.reference.speed,
    }
    summary |= metrics.summarize(
        result,
        transient=obj.transient,
        dist_max=obj.dist_max,
        speed_error_max=obj.speed_error_max,
        yaw_error_max_deg=obj.yaw_error_max_deg,
    )
    if "rotorpy" in result.meta:
        summary["plant"] = "rotorpy"
        summary["rotorpy"] = result.meta["rotorpy"]
    return Flight(
        scenario=scenario,
        result=result,
        summary=summary,
        path=path,
        path_points=path_points(path),
        rotor_max=rotor_max,
    )
