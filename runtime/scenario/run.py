"""Fly a scenario: build everything it describes, simulate, summarize against objective (5).

:func:`run_scenario` is the one walk of a scenario through the runtime: scenario -> build
(:mod:`quadpath.scenario.build`) -> :func:`quadpath.simulate.simulate` -> results
(:func:`quadpath.results.metrics.summarize`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from quadpath.scenario.build import (
    build_controller,
    build_external_force,
    build_initial_state,
    build_noise,
    build_path,
    build_vehicles,
    controller_key,
)
from quadpath.scenario.spec import Scenario

__all__ = [
    "DIVERGED_DISTANCE",
    "SUMMARY_KEYS",
    "SUMMARY_UNITS",
    "TIMESERIES_COLUMNS",
    "Flight",
    "Prepared",
    "SharedBuilds",
    "fly",
    "path_points",
    "prepare",
    "run_scenario",
]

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
    "diverged",
    "units",
)
"""Keys every ``summary.json`` carries (docs/outputs.md lists them all with their units)."""

DIVERGED_DISTANCE = 1.0
"""A flight that ends farther than this from the path (m) counts as diverged."""

SUMMARY_UNITS = {
    "reference_speed": "m/s",
    "max_dist": "m",
    "max_dist_after_transient": "m",
    "rms_dist": "m",
    "rms_dist_after_transient": "m",
    "final_dist": "m",
    "max_speed_error_after_transient": "m/s",
    "max_speed_error_after_transient_pct": "% of reference_speed",
    "max_yaw_error_after_transient": "rad",
    "max_yaw_error_after_transient_deg": "deg",
    "settling_time": "s",
    "transient_s": "s",
    "rotor_saturation_time": "s",
    "rotor_saturation_fraction": "1",
    "duration": "s",
    "samples": "1",
    "thresholds.dist_max": "m",
    "thresholds.speed_error_max": "1 (fraction of reference_speed)",
    "thresholds.speed_error_max_abs": "m/s",
    "thresholds.yaw_error_max_deg": "deg",
    "gains.gamma": "g1 s^-4, g2 s^-3, g3 s^-2, g4 s^-1",
    "gains.k": "1/s",
    "gains.a": "1 (coefficients of a(p), p in units of k)",
    "gains.N": "v1 m s^-4, v2 rad s^-4, v3 rad s^-2, v4 rad s^-2",
    "gains.along_path_kf": "per m of innovation: y 1, y' s^-1, y'' s^-2, y^(3) s^-3, d s^-2",
    "gains.along_path_nu": "m^2 (the LQG's innovation variance at its design noise)",
    "gains.along_path_kc": "u (m s^-4) per unit of y s^-4, y' s^-3, y'' s^-2, y^(3) s^-1, d s^-2",
    "gains.l": "1 (fraction of g)",
    "gains.max_heading_rate": "rad/s",
    "gains.rate": "Hz",
}
"""Unit of every numeric summary key (``units`` in summary.json)."""

@dataclass
class Prepared:
    """Everything a scenario builds before it flies (:func:`prepare`); with
    ``simulation.plant = "rotorpy"`` only the path and the start (controller, plant and noise
    None: :mod:`quadpath.adapters.rotorpy.scenario` builds RotorPy's)."""

    scenario: Scenario
    path: Any
    controller: Any
    plant: Any
    state0: list[float]
    noise: Any


@dataclass
class Flight:
    """One simulated scenario: the :class:`quadpath.simulate.SimulationResult`, its summary
    (objective (5) from :func:`quadpath.results.metrics.summarize` with the scenario's thresholds,
    plus ``diverged``, units, gains and seeds), the path (``path_points``: points along it for
    plots, computed on first use), the rotor limit in force (N, or None) and the disturbances
    flown (external force f(t, P, V), measurement noise; None when absent)."""

    scenario: Scenario
    result: Any
    summary: dict[str, Any]
    path: Any
    rotor_max: float | None
    external_force: Any = None
    noise: Any = None

    @cached_property
    def path_points(self) -> Any:
        """(2000, 3) points along the path (:func:`path_points`)."""
        return path_points(self.path)

    @property
    def timeseries(self) -> dict[str, Any]:
        """Column name -> 1-D array; includes every name of :data:`TIMESERIES_COLUMNS`."""
        return self.result.columns


def path_points(path, samples: int = 2000):
    """(samples, 3) points eta(s) over the path's parameter range (for plots)."""
    import numpy as np

    a, b = path.s_range
    return path.position(np.linspace(a, b, int(samples)))


class SharedBuilds:
    """What many flights of the same base scenario share, built once and reused by
    :func:`prepare` (a campaign keeps one per worker process): the path per distinct ``[path]``;
    the controller per path and :func:`quadpath.scenario.build.controller_key` (its observer
    tables and, for the C engine, its compiled C twin: :func:`quadpath.simulate.simulate` resets
    a controller before every flight, so a reused one flies as a new one); the projector that
    checks the start, per path. What a flight draws (plant mismatch, wind, noise, start, faults)
    is built afresh for every flight."""

    def __init__(self) -> None:
        self.paths: dict[str, Any] = {}
        self._controllers: dict[tuple[int, str], Any] = {}
        self._projectors: dict[int, Any] = {}

    def path(self, scenario: Scenario) -> Any:
        """The path of ``scenario.path`` (:func:`build_path` on first use)."""
        key = repr(scenario.path)
        if key not in self.paths:
            self.paths[key] = build_path(scenario.path, scenario.source)
        return self.paths[key]

    def controller(self, scenario: Scenario, path: Any, model: Any) -> Any:
        """The controller of ``scenario`` on ``path`` (:func:`build_controller` on first use; kept
        with a reference to ``path``, so the path's id identifies it while cached)."""
        key = (id(path), controller_key(scenario))
        if key not in self._controllers:
            self._controllers[key] = build_controller(scenario, path, model)
        return self._controllers[key]

    def projector(self, path: Any) -> Any:
        """A :class:`quadpath.paths.projection.Projector` of ``path``."""
        from quadpath.paths.projection import Projector

        if id(path) not in self._projectors:
            self._projectors[id(path)] = Projector(path)
        return self._projectors[id(path)]


def prepare(scenario: Scenario, path: Any = None, shared: SharedBuilds | None = None) -> Prepared:
    """Build the path (unless given, from :func:`build_path`), vehicles, controller, plant, noise
    and start of ``scenario``; with ``shared``, take the path, controller and start projector
    from it (:class:`SharedBuilds`). Bad values
    that only the built objects reveal (a vertical tangent, a curve that cannot be evaluated, a
    rotor limit below hover, a start whose closest point is elsewhere) raise
    :class:`ScenarioError` naming the field, before anything is flown."""
    from quadpath.flight.plant import Plant

    if path is None:
        path = build_path(scenario.path, scenario.source) if shared is None else shared.path(scenario)
    projector = None if shared is None else shared.projector(path)
    if scenario.simulation.plant == "rotorpy":  # the RotorPy build hook: RotorPy's own vehicle
        from quadpath.adapters.rotorpy.scenario import check_scenario

        check_scenario(scenario)
        return Prepared(scenario, path, None, None, build_initial_state(scenario, path, projector=projector),
                        None)
    model, plant_vehicle, limit = build_vehicles(scenario)
    controller = (build_controller(scenario, path, model) if shared is None
                  else shared.controller(scenario, path, model))
    plant = Plant(plant_vehicle, limit_forces=limit, external_force=build_external_force(scenario))
    state0 = build_initial_state(scenario, path, getattr(controller, "pos_limit", math.inf), projector)
    return Prepared(scenario, path, controller, plant, state0, build_noise(scenario))


def _diverged(columns: dict[str, Any]) -> str:
    """Why the flight diverged ("" when it did not): a non-finite state, a sample outside the
    tube of the path (no regular closest point), or an end farther than DIVERGED_DISTANCE."""
    import numpy as np

    state = np.column_stack([columns[c] for c in ("x", "y", "z", "dist")])
    if not np.all(np.isfinite(state)):
        return "non-finite state"
    outside = np.flatnonzero(np.asarray(columns["tube_ok"]) < 0.5)
    if outside.size:
        return f"left the tube of the path at t = {columns['t'][outside[0]]:.3g} s"
    if columns["dist"][-1] > DIVERGED_DISTANCE:
        return f"ended {columns['dist'][-1]:.3g} m from the path (more than {DIVERGED_DISTANCE:g} m)"
    return ""


def _provenance(scenario: Scenario, controller: Any, meta: dict[str, Any]) -> dict[str, Any]:
    """The gains, the governor's heading-rate bound (from the flight's ``meta``: the RotorPy
    adapter's is its own) and the seeds a flight used."""
    gains = getattr(controller, "gains", None)
    used: dict[str, Any] = {"rate": scenario.controller.rate, "l": scenario.controller.l}
    governor = meta.get("gains", meta).get("governor", {})
    if "max_heading_rate" in governor:
        used["max_heading_rate"] = governor["max_heading_rate"]
    if gains is not None:
        used |= {"gamma": list(gains.gamma), "k": gains.k, "a": list(gains.a), "N": list(gains.N)}
        if hasattr(gains, "lqg"):
            used["along_path"] = "lqg" if gains.lqg else "law"
            if gains.lqg:
                used |= {"along_path_kf": list(gains.kf_s), "along_path_kc": list(gains.kc_s),
                         "along_path_nu": gains.nu_s}
    d = scenario.disturbances
    seeds = {"noise": d.seed} | {
        f"wind[{i}]": w.seed for i, w in enumerate(d.wind) if w.type == "gust"
    }
    return {"gains": used, "seeds": seeds}


def fly(prepared: Prepared, progress: bool = False) -> Flight:
    """Fly a prepared scenario (:func:`quadpath.simulate.simulate`) and summarize it.

    ``progress`` shows a tqdm bar (on stderr) for runs of more than 2000 steps.
    """
    from quadpath.results import metrics
    from quadpath.simulate import simulate

    scenario = prepared.scenario
    sim = scenario.simulation
    steps = sim.duration * (scenario.controller.rate if sim.mode == "sampled" else 1.0 / sim.dt)
    if sim.plant == "rotorpy":
        from quadpath.adapters.rotorpy.scenario import fly_scenario

        result = fly_scenario(scenario, prepared.path, prepared.state0,
                              progress=bool(progress) and steps > 2000)
    else:
        result = simulate(
            prepared.path,
            prepared.controller,
            sim.duration,
            prepared.state0,
            plant=prepared.plant,
            dt=sim.dt,
            mode=sim.mode,
            noise=prepared.noise,
            progress=bool(progress) and steps > 2000,
            engine=sim.engine,
            faults=list(scenario.faults) or None,
        )
    obj = scenario.objective
    summary: dict[str, Any] = {
        "scenario": scenario.name,
        "path": scenario.path.type,
        "controller": scenario.controller.type,
        "engine": sim.engine,
        "plant": sim.plant,
        "reference_speed": scenario.reference.speed,
    }
    summary |= metrics.summarize(
        result,
        transient=obj.transient,
        dist_max=obj.dist_max,
        speed_error_max=obj.speed_error_max,
        yaw_error_max_deg=obj.yaw_error_max_deg,
    )
    reason = _diverged(result.columns)
    speed_error = summary["max_speed_error_after_transient"]
    summary |= {
        "max_speed_error_after_transient_pct": 100.0 * speed_error / scenario.reference.speed,
        "max_yaw_error_after_transient_deg": math.degrees(summary["max_yaw_error_after_transient"]),
        "final_dist": float(result.columns["dist"][-1]),
        "diverged": bool(reason),
        "diverged_reason": reason,
        **_provenance(scenario, prepared.controller, result.meta),
        "units": SUMMARY_UNITS,
    }
    if "rotorpy" in result.meta:  # the RotorPy flight's exit, filter rejections, bad statuses
        summary["rotorpy"] = result.meta["rotorpy"]
    return Flight(
        scenario=scenario,
        result=result,
        summary=summary,
        path=prepared.path,
        rotor_max=result.meta["Fmax"] if prepared.plant is None else prepared.plant.fmax,
        external_force=None if prepared.plant is None else prepared.plant.external_force,
        noise=prepared.noise,
    )


def run_scenario(scenario: Scenario, progress: bool = False, path: Any = None,
                 shared: SharedBuilds | None = None) -> Flight:
    """Build everything the scenario describes (:func:`prepare`; ``path``: one already built
    from ``scenario.path``; ``shared``: the builds many flights share, :class:`SharedBuilds`) and
    fly it (:func:`fly`)."""
    return fly(prepare(scenario, path, shared), progress=progress)
