"""From TOML to a validated :class:`quadpath.scenario.spec.Scenario`, driven by the schema.

Each section of :data:`quadpath.scenario.schema.SCHEMA` is read field by field with the field's
kind; unknown keys are errors (naming the variant they belong to, if any); then the checks that
involve several fields run. Every failure is a one-line :class:`ScenarioError` naming the field::

    scenario.toml: reference.speed: expected a positive number in m/s, got -1
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path as FilePath
from typing import Any

from quadpath.flight.faults import Fault
from quadpath.scenario.reader import ScenarioError, Table, describe, read_toml
from quadpath.scenario.schema import SCHEMA, Section, section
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

__all__ = ["MAX_PLANT_STEPS", "MAX_SAMPLES", "load_scenario", "parse_scenario"]

MAX_SAMPLES = 500_000
"""Most controller samples (recorded rows) one flight may have: about 300 MB of columns."""
MAX_PLANT_STEPS = 5_000_000
"""Most plant RK4 steps one flight may take (a few minutes of wall time)."""


def _values(t: Table, sec: Section) -> dict[str, Any]:
    """The values of ``sec``'s fields in table ``t`` (its variant's too)."""
    values: dict[str, Any] = {}
    kind = None
    if sec.variants:
        f = sec.type_field()
        kind = values["type"] = f.kind.read(t, f.key, f.default)
    for f in sec.fields_for(kind):
        values[f.key] = f.kind.read(t, f.key, f.default, f.unit)
    return values


def _read(t: Table, sec: Section) -> dict[str, Any]:
    """:func:`_values`, then any key left unread is refused (naming its variant, if any)."""
    values = _values(t, sec)
    kind = values.get("type")
    for key in t.unknown():
        owners = sec.owners(key)
        if owners:
            used = ", ".join(f'"{o}"' for o in owners)
            raise t.error(key, f'unknown key for {t.field("type")} = "{kind}" (only used with {used})')
        known = sorted(t.used)
        hint = f" (known keys: {', '.join(known)})" if known else ""
        raise t.error(key, f"unknown key{hint}")
    return values


def _check_path(t: Table, v: dict[str, Any]) -> None:
    if v["type"] == "line" and v["start"] == v["end"]:
        raise t.error("end", "expected a point different from path.start")
    if v["type"] == "circle" and not any(v["normal"]):
        raise t.error("normal", "expected a non-zero vector, got [0, 0, 0]")
    if v["type"] == "spline" and v["closed"] and len(v["waypoints"]) < 3:
        raise t.error("waypoints", "expected at least 3 points for a closed spline")
    if v["type"] == "surface" and v["s_range"] is not None:
        a, b = v["s_range"]
        if not a <= 0.0 <= b:
            raise t.error(
                "s_range", f"expected [a, b] with a <= 0 <= b (m from start), got [{a:g}, {b:g}]"
            )
    if v["yaw"] is None and t.has("yaw_offset_limit_deg"):
        raise t.error("yaw_offset_limit_deg", "only used with path.yaw")


def _check_vehicle(t: Table, v: dict[str, Any]) -> None:
    if v["Fmax"] is not None and not v["rotor_limits"]:
        raise t.error("Fmax", "given while vehicle.rotor_limits = false")


def _check_controller(t: Table, v: dict[str, Any]) -> None:
    if v["poles"] is not None and v["gamma"] is not None:
        raise t.error("gamma", "give either controller.poles or controller.gamma, not both")


def _check_simulation(t: Table, v: dict[str, Any]) -> None:
    if v["dt"] > v["duration"]:
        raise t.error(
            "dt",
            f"expected a step no longer than simulation.duration ({v['duration']:g} s), "
            f"got {v['dt']:g}",
        )


def _check_wind(t: Table, v: dict[str, Any]) -> None:
    force, velocity = v["force"], v["velocity"]
    if (force is None) == (velocity is None):
        raise t.error("force", "give exactly one of force (N) or velocity (m/s, with drag)")
    if velocity is not None and v["drag"] is None:
        raise t.error("drag", "required with velocity (linear drag coefficient in N s/m)")
    if force is not None and v["drag"] is not None:
        raise t.error("drag", "only used with velocity")
    if v["type"] == "gust" and any(x < 0 for x in force or velocity):
        name = "force" if force is not None else "velocity"
        raise t.error(name, "expected standard deviations >= 0 per axis for a gust")


_CHECKS: dict[str, Callable[[Table, dict[str, Any]], None]] = {
    "path": _check_path,
    "vehicle": _check_vehicle,
    "controller": _check_controller,
    "simulation": _check_simulation,
    "disturbances.wind": _check_wind,
}
"""Checks over several fields of one section, after each field is valid on its own."""


def _section(top: Table, name: str) -> dict[str, Any]:
    sec = section(name)
    t = top.sub(name, required=sec.required)
    values = _read_nested(t, sec)
    _CHECKS.get(name, lambda *_: None)(t, values)
    return values


def _read_nested(t: Table, sec: Section) -> dict[str, Any]:
    """``sec``'s values plus, under their last name, the arrays of tables nested in it."""
    nested = {}
    for inner in SCHEMA:
        head, _, key = inner.name.rpartition(".")
        if inner.array and head == sec.name:
            nested[key] = _read_array(t, key, inner)
    values = _read(t, sec)
    return values | nested


def _read_array(t: Table, key: str, sec: Section) -> list[dict[str, Any]]:
    raw = t.raw(key, [])
    if isinstance(raw, dict):
        raw = [raw]
    if not isinstance(raw, list):
        raise t.error(key, f"expected a table or an array of tables, got {describe(raw)}")
    entries = []
    for i, entry in enumerate(raw):
        inner = Table(entry, f"{t.field(key)}[{i}]", t.source)
        values = _read(inner, sec)
        _CHECKS.get(sec.name, lambda *_: None)(inner, values)
        entries.append(values)
    return entries


def _check_flight(source: str, sim: SimulationSpec, ctrl: ControllerSpec, dist: DisturbanceSpec,
                  obj: ObjectiveSpec) -> None:
    """Checks across sections: modes, rates, sample counts, the objective's window."""

    def fail(field: str, message: str) -> ScenarioError:
        return ScenarioError(f"{source}: {field}: {message}")

    if sim.mode == "continuous" and ctrl.type != "state":
        raise fail("simulation.mode", '"continuous" needs controller.type = "state" '
                   "(the observer is a sampled controller)")
    period = 1.0 / ctrl.rate if sim.mode == "sampled" else sim.dt
    if sim.mode == "sampled":
        substeps = round(period / sim.dt)
        if substeps < 1 or abs(substeps * sim.dt - period) > 1e-9 * period:
            raise fail(
                "controller.rate",
                "expected 1/(n simulation.dt) Hz for a whole number n of plant steps per "
                f"controller sample (simulation.dt = {sim.dt:g} s), got {ctrl.rate:g}",
            )
    samples = sim.duration / period
    if samples < 2:
        raise fail("simulation.duration", f"expected at least two samples of {period:g} s, "
                   f"got {sim.duration:g} s")
    if samples > MAX_SAMPLES:
        raise fail("simulation.duration", f"{sim.duration:g} s at a sample period of {period:g} s "
                   f"(controller.rate) is {samples:.3g} samples, more than the {MAX_SAMPLES} a "
                   "flight may record; shorten the flight or lower the rate")
    if sim.duration / sim.dt > MAX_PLANT_STEPS:
        raise fail("simulation.dt", f"{sim.duration:g} s in steps of {sim.dt:g} s is "
                   f"{sim.duration / sim.dt:.3g} plant steps, more than {MAX_PLANT_STEPS}; "
                   "use a larger step or a shorter simulation.duration")
    if obj.transient is not None and obj.transient > sim.duration - period:
        raise fail("objective.transient", f"expected a time before the end of simulation.duration "
                   f"({sim.duration:g} s, last sample excluded), got {obj.transient:g}")
    if ctrl.type == "state":
        for key in ("noise_position", "noise_yaw"):
            if getattr(dist, key) > 0.0:
                raise fail(f"disturbances.{key}", 'measurement noise needs controller.type = '
                           '"observer" (the state feedback reads the true state)')


def _check_faults(source: str, faults: tuple[Fault, ...], sim: SimulationSpec,
                  ctrl: ControllerSpec) -> None:
    """[[faults]] and simulation.engine against the flight: within it, sampled, and measurement
    faults (all but teleport and restart) only for the observer controller, which measures."""
    if sim.engine == "c" and ctrl.type != "observer":
        raise ScenarioError(f'{source}: simulation.engine: "c" flies the observer controller only '
                            f'(controller.type = "{ctrl.type}" has no C twin); use "python"')
    for i, f in enumerate(faults):
        if f.time > sim.duration:
            raise ScenarioError(f"{source}: faults[{i}].time: expected a time within the flight "
                                f"(simulation.duration = {sim.duration:g} s), got {f.time:g}")
        if sim.mode != "sampled":
            raise ScenarioError(f'{source}: faults[{i}]: faults need simulation.mode = "sampled"')
        if ctrl.type != "observer" and f.type not in ("teleport", "restart"):
            raise ScenarioError(f'{source}: faults[{i}].type: "{f.type}" acts on the measurement, '
                                'which needs controller.type = "observer" (the state feedback '
                                "reads the true state)")


def parse_scenario(data: dict[str, Any] | str, source: str = "scenario.toml") -> Scenario:
    """Validate a scenario given as TOML text or as the dict ``tomllib`` returns.

    ``source`` is the file name used in error messages. Raises :class:`ScenarioError`.
    """
    if isinstance(data, str):
        data = read_toml(data, source)
    top = Table(data, "", source)
    head = _values(top, section(""))
    tables = {s.name: _read_array(top, s.name, s) if s.array else _section(top, s.name)
              for s in SCHEMA if s.name and "." not in s.name}
    for key in top.unknown():
        known = ", ".join(s.name for s in SCHEMA if "." not in s.name and s.name)
        raise top.error(key, f"unknown key (tables: {known}; keys: name, description)")
    p, v, d = tables["path"], tables["vehicle"], tables["disturbances"]
    path = PathSpec(
        type=p.pop("type"),
        yaw=p.pop("yaw"),
        vertical_limit_deg=p.pop("vertical_limit_deg"),
        yaw_offset_limit_deg=p.pop("yaw_offset_limit_deg"),
        params=p,
    )
    vehicle = VehicleSpec(
        preset=v.pop("preset"),
        Fmax=v.pop("Fmax"),
        rotor_limits=v.pop("rotor_limits"),
        overrides={k: x for k, x in v.items() if x is not None},
    )
    disturbances = DisturbanceSpec(**(d | {"wind": tuple(WindSpec(**w) for w in d["wind"])}))
    simulation = SimulationSpec(**tables["simulation"])
    controller = ControllerSpec(**tables["controller"])
    objective = ObjectiveSpec(**tables["objective"])
    _check_flight(source, simulation, controller, disturbances, objective)
    faults = tuple(Fault(**f) for f in tables["faults"])
    _check_faults(source, faults, simulation, controller)
    return Scenario(
        name=head["name"] or FilePath(source).stem or "scenario",
        description=head["description"] or "",
        path=path,
        reference=ReferenceSpec(**tables["reference"]),
        vehicle=vehicle,
        controller=controller,
        simulation=simulation,
        initial=InitialSpec(**tables["initial"]),
        disturbances=disturbances,
        objective=objective,
        source=source,
        faults=faults,
    )


def load_scenario(file: str | FilePath) -> Scenario:
    """Read and validate a scenario file. Raises :class:`ScenarioError` (missing file, bad TOML,
    invalid field), the message naming the file and the field."""
    file = FilePath(file)
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{file}: no such scenario file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{file}: is a directory, expected a scenario file (.toml)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{file}: cannot read: {exc}") from None
    return parse_scenario(text, source=str(file))
