"""Scenario files: TOML in, validated plain data out, and the flight they describe.

A scenario says which path to fly (``[path]``), how fast (``[reference]``), on which vehicle
(``[vehicle]``), with which controller (``[controller]``), for how long and at which rates
(``[simulation]``), from where (``[initial]``), under which disturbances (``[disturbances]``)
and what counts as success (``[objective]``: the thresholds of the paper's objective, eq. 5).
The keys, kinds, units and defaults are the table :data:`quadpath.scenario.schema.SCHEMA`;
``quadpath schema`` prints it.

The modules, in the order a scenario flows through them:

- :mod:`~quadpath.scenario.reader`: TOML text and typed values, :class:`ScenarioError`;
- :mod:`~quadpath.scenario.schema`: the sections, fields and type registries;
- :mod:`~quadpath.scenario.parse`: :func:`load_scenario` / :func:`parse_scenario` walk the schema
  into the dataclasses of :mod:`~quadpath.scenario.spec`;
- :mod:`~quadpath.scenario.library`: the shipped scenarios by name;
- :mod:`~quadpath.scenario.build`: paths, vehicles, controllers, disturbances, the start;
- :mod:`~quadpath.scenario.run`: :func:`run_scenario` flies it and summarizes objective (5).

Every bad value raises :class:`ScenarioError` (a ``ValueError``) whose one-line message names
the file and the field, for example::

    scenario.toml: reference.speed: expected a positive number in m/s, got -1
"""

from quadpath.scenario.build import (
    build_controller,
    build_external_force,
    build_gains,
    build_initial_state,
    build_noise,
    build_path,
    build_vehicles,
)
from quadpath.scenario.library import (
    builtin_names,
    default_scenario_path,
    example_scenario_paths,
    resolve_scenario,
)
from quadpath.scenario.parse import load_scenario, parse_scenario
from quadpath.scenario.reader import ScenarioError
from quadpath.scenario.run import SUMMARY_KEYS, TIMESERIES_COLUMNS, Flight, path_points, run_scenario
from quadpath.scenario.schema import CONTROLLER_TYPES, PATH_TYPES, SCHEMA, WIND_TYPES, format_schema
from quadpath.scenario.spec import (
    ControllerSpec,
    DisturbanceSpec,
    InitialSpec,
    ObjectiveSpec,
    PathSpec,
    ReferenceSpec,
    Scenario,
    SimulationSpec,
    VehicleSpec,
    WindSpec,
)

__all__ = [
    "CONTROLLER_TYPES",
    "PATH_TYPES",
    "SCHEMA",
    "SUMMARY_KEYS",
    "TIMESERIES_COLUMNS",
    "WIND_TYPES",
    "ControllerSpec",
    "DisturbanceSpec",
    "Flight",
    "InitialSpec",
    "ObjectiveSpec",
    "PathSpec",
    "ReferenceSpec",
    "Scenario",
    "ScenarioError",
    "SimulationSpec",
    "VehicleSpec",
    "WindSpec",
    "build_controller",
    "build_external_force",
    "build_gains",
    "build_initial_state",
    "build_noise",
    "build_path",
    "build_vehicles",
    "builtin_names",
    "default_scenario_path",
    "example_scenario_paths",
    "format_schema",
    "load_scenario",
    "parse_scenario",
    "path_points",
    "resolve_scenario",
    "run_scenario",
]
