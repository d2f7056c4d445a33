"""Scenario files: TOML in, validated plain data out, and the flight they describe.

A scenario says which path to fly (``[path]``), how fast (``[reference]``), on which vehicle
(``[vehicle]``), with which controller (``[controller]``), for how long and at which rates
(``[simulation]``), from where (``[initial]``), under which disturbances (``[disturbances]``)
and what counts as success (``[objective]``: the thresholds of the paper's objective, eq. 5).

Every field is checked when the file is read; a bad value raises :class:`ScenarioError` (a
``ValueError``) whose one-line message names the file and the field, for example::

    scenario.toml: reference.speed: expected a positive number in m/s, got -1

Unknown keys are errors too, so a typo never passes silently.

Schema (defaults in brackets; "required" keys have none)::

    name = "..."  description = "..."          # optional; name defaults to the file stem
    [path]
    type = "line" | "circle" | "helix" | "figure-eight" | "viviani" | "spline"
         | "parametric" | "surface"                                   (required)
    ...the type's keys, see PATH_PARAMETERS (e.g. parametric: x, y, z strings in s,
       s_range = [a, b], closed [false]; surface: surface1, surface2 strings in x, y, z,
       start = [x, y, z], s_range [closed curve], direction [1])
    yaw = "expression in s"            designer yaw reference phi_ref(s), rad (Remark 2)
                                       [none: yaw follows the tangent heading alpha(s)]
    vertical_limit_deg                 refuse tangents this close to vertical without yaw [5]
    yaw_offset_limit_deg               with yaw: refuse phi_ref further than this from the
                                       tangent heading (Remark 2's frame degenerates) [45]
    [reference]
    speed                              V*, m/s along the path (required)
    [vehicle]
    preset = "crazyflie" | "one_kg"    ["crazyflie"]
    m, l_arm, J0, Jpsi, C_rho          overrides of the preset (kg, m, kg m^2, rad s^-2 N^-1)
    Fmax                               rotor force limit, N [the preset's]
    rotor_limits                       clip rotor forces to [0, Fmax] [true]
    [controller]
    type = "state" | "observer"        eq. 21 or the observer-based law ["observer"]
    rate                               Hz [500]
    poles | gamma = [g1, g2, g3, g4]   all closed-loop poles at -poles, or gamma [tuning default]
    k, a = [a1..a5], saturation        observer gain (1/s), a(p) [(p+1)^5], sat_N level(s)
    l                                  thrust saturation level of Statement 1, in (0, 1) [0.5]
    [simulation]
    duration                           s (required)
    dt                                 plant RK4 step, s [0.001]; 1/rate must be a multiple
    mode = "sampled" | "continuous"    ZOH at controller.rate, or eq. 21 inside the integrator
    [initial]
    offset_e1, offset_e2               m along n1 and n2 from eta(s) (required)
    s                                  start parameter [start of the range]
    yaw_offset                         rad added to the heading reference [0]
    [disturbances]
    [[disturbances.wind]]              any number of entries:
      type = "constant" | "step" | "sinusoid" | "gust"
      force = [fx, fy, fz] (N)  or  velocity = [wx, wy, wz] (m/s) with drag (N s/m)
      start (step, s), frequency (sinusoid, Hz), phase [0], time_constant (gust, s) [0.5], seed
    mass_mismatch, inertia_mismatch    plant = (1 + mismatch) x model, fractions [0]
    noise_position, noise_yaw, seed    Gaussian measurement noise std, m and rad [0]
    [objective]
    dist_max                           m [0.02]
    speed_error_max                    fraction of V* [0.02]
    yaw_error_max_deg                  degrees [1]
    transient                          s: conditions checked from here on [min(10, duration/2)]

:func:`load_scenario` / :func:`parse_scenario` parse and validate; :func:`build_path`,
:func:`build_vehicles`, :func:`build_controller` ... turn a :class:`Scenario` into runtime
objects, and :func:`run_scenario` flies it and summarizes it against objective (5).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

__all__ = [
    "PATH_PARAMETERS",
    "PATH_TYPES",
    "SUMMARY_KEYS",
    "TIMESERIES_COLUMNS",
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
    "build_noise",
    "build_path",
    "build_vehicles",
    "default_scenario_path",
    "example_scenario_paths",
    "load_scenario",
    "parse_scenario",
    "path_points",
    "run_scenario",
]


class ScenarioError(ValueError):
    """A scenario file that cannot be read or has an invalid field (message names the field)."""


# ---------------------------------------------------------------------------------------------
# Small typed readers over a TOML table that remember the dotted field name and the keys used.
# ---------------------------------------------------------------------------------------------

_MISSING = object()


def _describe(value: Any) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        text = (
            "["
            + ", ".join(_describe(v) for v in value[:6])
            + (", ..." if len(value) > 6 else "")
            + "]"
        )
        return text
    return str(value)


class _Table:
    """Reader over one TOML table: typed getters, field names in errors, unknown-key check."""

    def __init__(self, data: Any, name: str, source: str) -> None:
        self.name = name
        self.source = source
        if not isinstance(data, dict):
            raise self.error_at(name, f"expected a table, got {_describe(data)}")
        self.data = data
        self.used: set[str] = set()

    def field(self, key: str) -> str:
        return f"{self.name}.{key}" if self.name else key

    def error_at(self, field_name: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {field_name}: {message}")

    def error(self, key: str, message: str) -> ScenarioError:
        return self.error_at(self.field(key), message)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        self.used.add(key)
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise self.error(key, "missing (required)")
        return default

    def sub(self, key: str, required: bool = False) -> _Table:
        value = self.raw(key, _MISSING if required else {})
        return _Table(value, self.field(key), self.source)

    def number(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        unit: str = "",
        positive: bool = False,
        nonnegative: bool = False,
        below: float | None = None,
        at_most: float | None = None,
    ) -> float:
        value = self.raw(key, default)
        if value is None:
            return value
        unit_text = f" in {unit}" if unit else ""
        if positive:
            kind = "a positive number"
        elif nonnegative:
            kind = "a non-negative number"
        else:
            kind = "a number"
        if below is not None:
            kind += f" below {below:g}"
        if at_most is not None:
            kind += f" at most {at_most:g}"
        bad = (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
            or (positive and value <= 0)
            or (nonnegative and value < 0)
            or (below is not None and value >= below)
            or (at_most is not None and value > at_most)
        )
        if bad:
            raise self.error(key, f"expected {kind}{unit_text}, got {_describe(value)}")
        return float(value)

    def integer(self, key: str, default: Any = _MISSING, *, minimum: int = 0) -> int:
        value = self.raw(key, default)
        if value is None:
            return value
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.error(key, f"expected an integer >= {minimum}, got {_describe(value)}")
        return int(value)

    def boolean(self, key: str, default: Any = _MISSING) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {_describe(value)}")
        return value

    def string(self, key: str, default: Any = _MISSING, *, what: str = "a string") -> str:
        value = self.raw(key, default)
        if value is None:
            return value
        if not isinstance(value, str) or not value.strip():
            raise self.error(key, f"expected {what}, got {_describe(value)}")
        return value.strip()

    def choice(self, key: str, choices: tuple[str, ...], default: Any = _MISSING) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str) or value not in choices:
            options = ", ".join(f'"{c}"' for c in choices)
            raise self.error(key, f"expected one of {options}, got {_describe(value)}")
        return value

    def vector(
        self,
        key: str,
        length: int,
        default: Any = _MISSING,
        *,
        unit: str = "",
        positive: bool = False,
    ) -> tuple[float, ...]:
        value = self.raw(key, default)
        if value is None:
            return value
        unit_text = f" in {unit}" if unit else ""
        kind = "positive numbers" if positive else "numbers"
        ok = (
            isinstance(value, (list, tuple))
            and len(value) == length
            and all(
                isinstance(v, (int, float))
                and not isinstance(v, bool)
                and math.isfinite(v)
                and (v > 0 or not positive)
                for v in value
            )
        )
        if not ok:
            raise self.error(
                key, f"expected a list of {length} {kind}{unit_text}, got {_describe(value)}"
            )
        return tuple(float(v) for v in value)

    def scalar_or_vector(
        self, key: str, length: int, default: Any = _MISSING, *, unit: str = ""
    ) -> tuple[float, ...]:
        """A positive number (used for every channel) or a list of ``length`` positive numbers."""
        value = self.raw(key, default)
        if value is None:
            return value
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if math.isfinite(value) and value > 0:
                return (float(value),) * length
        elif isinstance(value, list):
            return self.vector(key, length, unit=unit, positive=True)
        unit_text = f" in {unit}" if unit else ""
        raise self.error(
            key,
            f"expected a positive number or a list of {length} positive numbers{unit_text}, "
            f"got {_describe(value)}",
        )

    def interval(self, key: str, default: Any = _MISSING) -> tuple[float, float]:
        value = self.raw(key, default)
        if value is None:
            return value
        ok = (
            isinstance(value, list)
            and len(value) == 2
            and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in value
            )
            and value[0] < value[1]
        )
        if not ok:
            raise self.error(key, f"expected [a, b] with numbers a < b, got {_describe(value)}")
        return (float(value[0]), float(value[1]))

    def points(self, key: str, minimum: int) -> tuple[tuple[float, float, float], ...]:
        value = self.raw(key)
        ok = (
            isinstance(value, list)
            and len(value) >= minimum
            and all(
                isinstance(p, list)
                and len(p) == 3
                and all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                    for v in p
                )
                for p in value
            )
        )
        if not ok:
            raise self.error(
                key,
                f"expected a list of at least {minimum} points [x, y, z] in m, got {_describe(value)}",
            )
        return tuple((float(p[0]), float(p[1]), float(p[2])) for p in value)

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            known = sorted(self.used)
            hint = f" (known keys: {', '.join(known)})" if known else ""
            raise self.error(unknown[0], f"unknown key{hint}")


# ---------------------------------------------------------------------------------------------
# The validated scenario.
# ---------------------------------------------------------------------------------------------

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

PATH_TYPES = (
    "line",
    "circle",
    "helix",
    "figure-eight",
    "viviani",
    "spline",
    "parametric",
    "surface",
)

# Per path type: key -> (kind, default, meaning); default None means required. The kinds are
# checked by _read_param; the keys map onto the path constructors in build_path.
PATH_PARAMETERS: dict[str, dict[str, tuple[str, Any, str]]] = {
    "line": {
        "start": ("point", (0.0, 0.0, 1.0), "start point [x, y, z], m"),
        "end": ("point", (30.0, 0.0, 1.0), "end point [x, y, z], m"),
    },
    "circle": {
        "radius": ("length", 1.5, "radius, m"),
        "center": ("point", (0.0, 0.0, 1.0), "centre [x, y, z], m"),
        "normal": ("point", (0.0, 0.0, 1.0), "plane normal; travel counter-clockwise about it"),
    },
    "helix": {
        "radius": ("length", 1.5, "radius, m"),
        "pitch": ("signed_length", 0.5, "climb per turn, m (negative: descending)"),
        "turns": ("positive", 4.0, "number of turns"),
        "center": ("point", (0.0, 0.0, 1.0), "centre of the start of the helix [x, y, z], m"),
    },
    "figure-eight": {
        "a": ("length", 2.0, "half-width along x, m"),
        "b": ("length", 2.0, "width along y, m (y = (b/2) sin 2s)"),
        "height": ("length", 0.5, "altitude amplitude, m (the lobes cross at different heights)"),
        "center": ("point", (0.0, 0.0, 1.5), "centre [x, y, z], m"),
    },
    "viviani": {
        "a": ("length", 1.0, "cylinder radius, m (sphere radius 2a)"),
        "center": ("point", (0.0, 0.0, 1.0), "centre of the sphere [x, y, z], m"),
    },
    "spline": {
        "waypoints": ("points", None, "points [[x, y, z], ...], m (at least 2 open, 3 closed)"),
        "closed": ("bool", False, "closed (periodic) spline through the points"),
    },
    "parametric": {
        "x": ("expr_s", None, "x(s), an expression in s, m"),
        "y": ("expr_s", None, "y(s), an expression in s, m"),
        "z": ("expr_s", None, "z(s), an expression in s, m"),
        "s_range": ("interval", None, "[a, b], the parameter range"),
        "closed": ("bool", False, "the curve is closed with period b - a"),
    },
    "surface": {
        "surface1": ("expr_xyz", None, "first surface f1(x, y, z) = 0, an expression in x, y, z"),
        "surface2": ("expr_xyz", None, "second surface f2(x, y, z) = 0, an expression in x, y, z"),
        "start": ("point", None, "a point on or near the intersection [x, y, z], m"),
        "s_range": (
            "interval?",
            None,
            "[a, b], a <= 0 <= b: an open piece around start (default: the closed curve)",
        ),
        "direction": ("sign", 1, "+1 or -1: direction of travel along grad f1 x grad f2"),
    },
}

COMMON_PATH_KEYS = {
    "type": "one of " + ", ".join(PATH_TYPES),
    "yaw": "designer yaw reference phi_ref(s) in rad, an expression in s (Remark 2); "
    "default: the tangent heading alpha(s)",
    "vertical_limit_deg": "refuse a path whose tangent comes within this angle of vertical "
    "unless path.yaw is given (default 5)",
    "yaw_offset_limit_deg": "with path.yaw: refuse a yaw reference further than this angle "
    "from the tangent heading (default 45)",
}


@dataclass(frozen=True)
class PathSpec:
    """``[path]``: the curve to follow. ``params`` holds the type's keys of PATH_PARAMETERS."""

    type: str
    params: dict[str, Any]
    yaw: str | None = None
    vertical_limit_deg: float = 5.0
    yaw_offset_limit_deg: float = 45.0


@dataclass(frozen=True)
class ReferenceSpec:
    """``[reference]``: the along-path speed V* (m/s): sigma*(t) = sigma(0) + V* t."""

    speed: float


VEHICLE_PRESETS = ("crazyflie", "one_kg")
"""Names accepted by ``vehicle.preset`` (:data:`quadpath.flight.vehicle.PRESETS`)."""

VEHICLE_OVERRIDES = {
    "m": "kg",
    "l_arm": "m",
    "J0": "kg m^2",
    "Jpsi": "kg m^2",
    "C_rho": "rad s^-2 N^-1",
}
"""Vehicle parameters a scenario may override (:class:`quadpath.flight.vehicle.Vehicle` fields, eq. 4)."""


@dataclass(frozen=True)
class VehicleSpec:
    """``[vehicle]``: a preset and overrides of its parameters (eq. 4: m, l_arm, J0, Jpsi, C/rho).

    ``Fmax`` is the per-rotor force limit in N (None: the preset's value); ``rotor_limits =
    false`` turns the [0, Fmax] clipping off altogether.
    """

    preset: str = "crazyflie"
    overrides: dict[str, float] = field(default_factory=dict)
    Fmax: float | None = None
    rotor_limits: bool = True


@dataclass(frozen=True)
class ControllerSpec:
    """``[controller]``: eq. 21 ("state") or the observer-based law ("observer").

    Gains: ``gamma`` explicitly (eq. 21, coefficients g1..g4 of p^4 + g4 p^3 + g3 p^2 + g2 p + g1)
    or all closed-loop poles at ``-poles``; observer ``k`` with ``a`` (a1..a5, default from
    (p+1)^5); ``saturation`` N per channel (sat_N); ``l`` the thrust saturation level of
    Statement 1. None means the tuning module's default.
    """

    type: str = "observer"
    rate: float = 500.0
    poles: float | None = None
    gamma: tuple[float, ...] | None = None
    k: float | None = None
    a: tuple[float, ...] | None = None
    saturation: tuple[float, ...] | None = None
    l: float = 0.5


@dataclass(frozen=True)
class SimulationSpec:
    """``[simulation]``: duration (s), plant RK4 step dt (s), ``mode`` "sampled" (controller at its
    own rate, zero-order hold) or "continuous" (controller inside the integrator)."""

    duration: float
    dt: float = 0.001
    mode: str = "sampled"


@dataclass(frozen=True)
class InitialSpec:
    """``[initial]``: start at parameter ``s`` (default: start of the range) offset by
    ``offset_e1`` along n1 and ``offset_e2`` along n2 (m), at rest, with yaw = path heading +
    ``yaw_offset`` (rad)."""

    offset_e1: float
    offset_e2: float
    s: float | None = None
    yaw_offset: float = 0.0


WIND_TYPES = ("constant", "step", "sinusoid", "gust")


@dataclass(frozen=True)
class WindSpec:
    """One ``[[disturbances.wind]]`` entry (:mod:`quadpath.flight.disturbances`).

    Exactly one of ``force`` (an external force, N, world frame) or ``velocity`` (a wind
    velocity, m/s, acting through linear drag ``f = drag (w - V)`` with ``drag`` in N s/m).
    The vector is shaped in time by ``type``: ``constant``; ``step`` (from ``start``, s);
    ``sinusoid`` (vector x sin(2 pi ``frequency`` t + ``phase``)); ``gust`` (seeded random,
    first-order filtered, the vector being the standard deviation per axis, correlation time
    ``time_constant``).
    """

    type: str
    force: tuple[float, float, float] | None = None
    velocity: tuple[float, float, float] | None = None
    drag: float | None = None
    start: float = 0.0
    frequency: float = 0.0
    phase: float = 0.0
    time_constant: float = 0.5
    seed: int = 0


@dataclass(frozen=True)
class DisturbanceSpec:
    """``[disturbances]``: wind forces, plant/model mismatch (plant value = (1 + mismatch) x model
    value), Gaussian measurement noise on x, y, z (m) and yaw (rad), and the noise seed."""

    wind: tuple[WindSpec, ...] = ()
    mass_mismatch: float = 0.0
    inertia_mismatch: float = 0.0
    noise_position: float = 0.0
    noise_yaw: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class ObjectiveSpec:
    """``[objective]``: thresholds of objective (5), checked for t >= ``transient`` (s):
    dist(P, S) <= ``dist_max`` (m), |sigma' - V*| <= ``speed_error_max`` x V* (a fraction),
    |yaw error| <= ``yaw_error_max_deg`` (degrees)."""

    dist_max: float = 0.02
    speed_error_max: float = 0.02
    yaw_error_max_deg: float = 1.0
    transient: float = 10.0


@dataclass(frozen=True)
class Scenario:
    """A validated scenario file."""

    name: str
    description: str
    path: PathSpec
    reference: ReferenceSpec
    vehicle: VehicleSpec
    controller: ControllerSpec
    simulation: SimulationSpec
    initial: InitialSpec
    disturbances: DisturbanceSpec
    objective: ObjectiveSpec
    source: str = "scenario.toml"


# ---------------------------------------------------------------------------------------------
# Parsing.
# ---------------------------------------------------------------------------------------------


def _read_param(t: _Table, key: str, kind: str, default: Any) -> Any:
    d = _MISSING if default is None else default
    if kind == "point":
        return t.vector(key, 3, d, unit="m")
    if kind == "positive":
        return t.number(key, d, positive=True)
    if kind == "length":
        return t.number(key, d, unit="m", positive=True)
    if kind == "signed_length":
        return t.number(key, d, unit="m")
    if kind == "bool":
        return t.boolean(key, d)
    if kind == "points":
        return t.points(key, 2)
    if kind == "interval":
        return t.interval(key, d)
    if kind == "interval?":
        return t.interval(key, None)
    if kind == "sign":
        value = t.raw(key, default)
        if isinstance(value, bool) or value not in (1, -1):
            raise t.error(key, f"expected 1 or -1, got {_describe(value)}")
        return int(value)
    if kind == "expr_s":
        return t.string(key, d, what="an expression in s (a string)")
    if kind == "expr_xyz":
        return t.string(key, d, what="an expression in x, y, z (a string)")
    raise AssertionError(kind)  # pragma: no cover - schema and readers out of step


def _parse_path(t: _Table) -> PathSpec:
    kind = t.choice("type", PATH_TYPES)
    params = {
        key: _read_param(t, key, k, default)
        for key, (k, default, _meaning) in PATH_PARAMETERS[kind].items()
    }
    if kind == "line" and params["start"] == params["end"]:
        raise t.error("end", "expected a point different from path.start")
    if kind == "surface" and params["s_range"] is not None:
        a, b = params["s_range"]
        if not a <= 0.0 <= b:
            raise t.error(
                "s_range", f"expected [a, b] with a <= 0 <= b (m from start), got [{a:g}, {b:g}]"
            )
    if kind == "circle" and all(v == 0.0 for v in params["normal"]):
        raise t.error("normal", "expected a non-zero vector, got [0, 0, 0]")
    yaw = t.string("yaw", None, what="an expression in s (a string), the yaw reference in rad")
    limit = t.number("vertical_limit_deg", 5.0, unit="degrees", nonnegative=True, below=90.0)
    yaw_limit = t.number("yaw_offset_limit_deg", 45.0, unit="degrees", positive=True, below=90.0)
    if yaw is None and t.has("yaw_offset_limit_deg"):
        raise t.error("yaw_offset_limit_deg", "only used with path.yaw")
    t.finish()
    return PathSpec(
        type=kind, params=params, yaw=yaw, vertical_limit_deg=limit, yaw_offset_limit_deg=yaw_limit
    )


def _parse_reference(t: _Table) -> ReferenceSpec:
    speed = t.number("speed", unit="m/s", positive=True)
    t.finish()
    return ReferenceSpec(speed=speed)


def _parse_vehicle(t: _Table) -> VehicleSpec:
    preset = t.choice("preset", VEHICLE_PRESETS, "crazyflie")
    overrides = {}
    for key, unit in VEHICLE_OVERRIDES.items():
        value = t.number(key, None, unit=unit, positive=True)
        if value is not None:
            overrides[key] = value
    fmax = t.number("Fmax", None, unit="N", positive=True)
    rotor_limits = t.boolean("rotor_limits", True)
    if fmax is not None and not rotor_limits:
        raise t.error("Fmax", "given while vehicle.rotor_limits = false")
    t.finish()
    return VehicleSpec(preset=preset, overrides=overrides, Fmax=fmax, rotor_limits=rotor_limits)


def _parse_controller(t: _Table) -> ControllerSpec:
    kind = t.choice("type", ("state", "observer"), "observer")
    rate = t.number("rate", 500.0, unit="Hz", positive=True)
    poles = t.number("poles", None, unit="1/s (all closed-loop poles at -poles)", positive=True)
    gamma = t.vector("gamma", 4, None, positive=True)
    if poles is not None and gamma is not None:
        raise t.error("gamma", "give either controller.poles or controller.gamma, not both")
    k = t.number("k", None, unit="1/s (observer gain)", positive=True)
    a = t.vector("a", 5, None, positive=True)
    saturation = t.scalar_or_vector("saturation", 4, None)
    level = t.number("l", 0.5, positive=True, below=1.0)
    if kind == "state":
        for key in ("k", "a", "saturation"):
            if t.has(key):
                raise t.error(key, 'only used with controller.type = "observer"')
    t.finish()
    return ControllerSpec(
        type=kind, rate=rate, poles=poles, gamma=gamma, k=k, a=a, saturation=saturation, l=level
    )


def _parse_simulation(t: _Table) -> SimulationSpec:
    duration = t.number("duration", unit="s", positive=True)
    dt = t.number("dt", 0.001, unit="s", positive=True)
    mode = t.choice("mode", ("sampled", "continuous"), "sampled")
    if dt > duration:
        raise t.error(
            "dt", f"expected a step no longer than simulation.duration ({duration:g} s), got {dt:g}"
        )
    t.finish()
    return SimulationSpec(duration=duration, dt=dt, mode=mode)


def _parse_initial(t: _Table) -> InitialSpec:
    e1 = t.number("offset_e1", unit="m")
    e2 = t.number("offset_e2", unit="m")
    s = t.number("s", None)
    yaw_offset = t.number("yaw_offset", 0.0, unit="rad", below=math.pi)
    if yaw_offset <= -math.pi:
        raise t.error("yaw_offset", f"expected a number in rad in (-pi, pi), got {yaw_offset:g}")
    t.finish()
    return InitialSpec(offset_e1=e1, offset_e2=e2, s=s, yaw_offset=yaw_offset)


def _parse_wind(t: _Table) -> WindSpec:
    kind = t.choice("type", WIND_TYPES)
    force = t.vector("force", 3, None, unit="N")
    velocity = t.vector("velocity", 3, None, unit="m/s")
    drag = t.number("drag", None, unit="N s/m", positive=True)
    if (force is None) == (velocity is None):
        raise t.error("force", "give exactly one of force (N) or velocity (m/s, with drag)")
    if velocity is not None and drag is None:
        raise t.error("drag", "required with velocity (linear drag coefficient in N s/m)")
    if force is not None and drag is not None:
        raise t.error("drag", "only used with velocity")
    vector = force if force is not None else velocity
    if kind == "gust" and any(v < 0 for v in vector):
        name = "force" if force is not None else "velocity"
        raise t.error(name, "expected standard deviations >= 0 per axis for a gust")
    extra: dict[str, Any] = {}
    if kind == "step":
        extra["start"] = t.number("start", unit="s", nonnegative=True)
    if kind == "sinusoid":
        extra["frequency"] = t.number("frequency", unit="Hz", positive=True)
        extra["phase"] = t.number("phase", 0.0, unit="rad")
    if kind == "gust":
        extra["time_constant"] = t.number("time_constant", 0.5, unit="s", positive=True)
        extra["seed"] = t.integer("seed", 0)
    t.finish()
    return WindSpec(type=kind, force=force, velocity=velocity, drag=drag, **extra)


def _parse_disturbances(t: _Table) -> DisturbanceSpec:
    raw_wind = t.raw("wind", [])
    if isinstance(raw_wind, dict):
        raw_wind = [raw_wind]
    if not isinstance(raw_wind, list):
        raise t.error("wind", f"expected a table or an array of tables, got {_describe(raw_wind)}")
    winds = []
    for i, entry in enumerate(raw_wind):
        winds.append(_parse_wind(_Table(entry, f"{t.field('wind')}[{i}]", t.source)))
    mass = t.number("mass_mismatch", 0.0, below=1.0)
    inertia = t.number("inertia_mismatch", 0.0, below=1.0)
    for key, value in (("mass_mismatch", mass), ("inertia_mismatch", inertia)):
        if value <= -1.0:
            raise t.error(key, f"expected a fraction in (-1, 1), got {value:g}")
    noise_position = t.number("noise_position", 0.0, unit="m", nonnegative=True)
    noise_yaw = t.number("noise_yaw", 0.0, unit="rad", nonnegative=True)
    seed = t.integer("seed", 0)
    t.finish()
    return DisturbanceSpec(
        wind=tuple(winds),
        mass_mismatch=mass,
        inertia_mismatch=inertia,
        noise_position=noise_position,
        noise_yaw=noise_yaw,
        seed=seed,
    )


def _parse_objective(t: _Table, duration: float) -> ObjectiveSpec:
    dist_max = t.number("dist_max", 0.02, unit="m", positive=True)
    speed = t.number("speed_error_max", 0.02, unit="(fraction of reference.speed)", positive=True)
    yaw = t.number("yaw_error_max_deg", 1.0, unit="degrees", positive=True)
    transient = t.number("transient", min(10.0, 0.5 * duration), unit="s", nonnegative=True)
    if transient >= duration:
        raise t.error(
            "transient",
            f"expected a time before the end of simulation.duration ({duration:g} s), got {transient:g}",
        )
    t.finish()
    return ObjectiveSpec(
        dist_max=dist_max, speed_error_max=speed, yaw_error_max_deg=yaw, transient=transient
    )


def parse_scenario(data: dict[str, Any] | str, source: str = "scenario.toml") -> Scenario:
    """Validate a scenario given as TOML text or as the dict ``tomllib`` returns.

    ``source`` is the file name used in error messages. Raises :class:`ScenarioError`.
    """
    if isinstance(data, str):
        try:
            data = tomllib.loads(data)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{source}: TOML syntax error: {exc}") from None
    top = _Table(data, "", source)
    name = top.string("name", FilePath(source).stem or "scenario")
    description = top.raw("description", "")
    if not isinstance(description, str):
        raise top.error("description", f"expected a string, got {_describe(description)}")
    path = _parse_path(top.sub("path", required=True))
    reference = _parse_reference(top.sub("reference", required=True))
    simulation = _parse_simulation(top.sub("simulation", required=True))
    controller = _parse_controller(top.sub("controller", required=True))
    initial = _parse_initial(top.sub("initial", required=True))
    vehicle = _parse_vehicle(top.sub("vehicle"))
    disturbances = _parse_disturbances(top.sub("disturbances"))
    objective = _parse_objective(top.sub("objective"), simulation.duration)
    if simulation.mode == "continuous" and controller.type != "state":
        raise ScenarioError(
            f'{source}: simulation.mode: "continuous" needs controller.type = "state" '
            "(the observer is a sampled controller)"
        )
    if simulation.mode == "sampled":
        period = 1.0 / controller.rate
        substeps = round(period / simulation.dt)
        if substeps < 1 or abs(substeps * simulation.dt - period) > 1e-9 * period:
            raise ScenarioError(
                f"{source}: controller.rate: expected 1/(n simulation.dt) Hz for a whole number n "
                f"of plant steps per controller sample (simulation.dt = {simulation.dt:g} s), "
                f"got {controller.rate:g}"
            )
    if controller.type == "state":
        for key in ("noise_position", "noise_yaw"):
            if getattr(disturbances, key) > 0.0:
                raise ScenarioError(
                    f"{source}: disturbances.{key}: measurement noise needs controller.type = "
                    '"observer" (the state feedback reads the true state)'
                )
    top.finish()
    return Scenario(
        name=name,
        description=description,
        path=path,
        reference=reference,
        vehicle=vehicle,
        controller=controller,
        simulation=simulation,
        initial=initial,
        disturbances=disturbances,
        objective=objective,
        source=source,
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


def _scenario_dir() -> FilePath:
    """The shipped scenarios: package data (quadpath/scenarios) or the repository's scenarios/."""
    here = FilePath(__file__).resolve().parent.parent
    for candidate in (here / "scenarios", here.parent / "scenarios"):
        if (candidate / "default.toml").is_file():
            return candidate
    raise ScenarioError(
        "default scenario not found: expected scenarios/default.toml next to the quadpath package"
    )


def default_scenario_path() -> FilePath:
    """Path of the shipped ``default.toml`` (observer controller, 3D figure-eight, 0.5 m offset)."""
    return _scenario_dir() / "default.toml"


def example_scenario_paths() -> list[FilePath]:
    """All shipped example scenarios, sorted by name."""
    return sorted(_scenario_dir().glob("*.toml"))


# ---------------------------------------------------------------------------------------------
# From a validated scenario to runtime objects.
# ---------------------------------------------------------------------------------------------


def _reraise(exc: ValueError, source: str, section: str, keys: Any = ()) -> ScenarioError:
    """A constructor's ``ValueError("name: ...")`` as ``source: section.name: ...``."""
    message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    head, sep, rest = message.partition(": ")
    if sep and head in keys:
        return ScenarioError(f"{source}: {section}.{head}: {rest}")
    if sep and (head == section or head.startswith(section + ".")):
        return ScenarioError(f"{source}: {message}")
    return ScenarioError(f"{source}: {section}: {message}")


def build_path(spec: PathSpec, source: str = "scenario.toml"):
    """The :class:`quadpath.paths.curves.Path` for ``[path]``, with the yaw reference attached and the
    vertical-tangent check of Remark 2 applied (``path.vertical_limit_deg``).

    Raises :class:`ScenarioError` naming the field when the curve is invalid (e.g. an
    expression that does not parse, a spline with coinciding waypoints, a vertical tangent).
    """
    from quadpath.paths import curves as paths

    p = spec.params
    keys = set(p) | {"yaw"}
    try:
        if spec.type == "line":
            path = paths.Line(p["start"], p["end"])
        elif spec.type == "circle":
            path = paths.Circle(p["radius"], center=p["center"], normal=p["normal"])
        elif spec.type == "helix":
            path = paths.Helix(p["radius"], p["pitch"], turns=p["turns"], center=p["center"])
        elif spec.type == "figure-eight":
            path = paths.FigureEight(a=p["a"], b=p["b"], height=p["height"], center=p["center"])
        elif spec.type == "viviani":
            path = paths.Viviani(a=p["a"], center=p["center"])
        elif spec.type == "spline":
            from quadpath.paths.spline import SplinePath

            path = SplinePath(p["waypoints"], closed=p["closed"])
        elif spec.type == "parametric":
            from quadpath.paths.expression import ExpressionPath

            path = ExpressionPath(
                p["x"], p["y"], p["z"], s_range=p["s_range"], closed=p["closed"], yaw=spec.yaw
            )
        elif spec.type == "surface":
            from quadpath.paths.surface import SurfacePath

            path = SurfacePath(
                p["surface1"],
                p["surface2"],
                start=p["start"],
                s_range=p["s_range"],
                direction=p["direction"],
            )
        else:  # pragma: no cover - PATH_TYPES and this switch out of step
            raise AssertionError(spec.type)
        if spec.yaw is not None and not path.has_yaw_reference:
            from quadpath.paths.expression import ExpressionYaw

            path = paths.with_yaw_reference(path, ExpressionYaw(spec.yaw))
    except ValueError as exc:
        raise _reraise(exc, source, "path", keys) from None
    try:
        paths.check_vertical_tangent(path, spec.vertical_limit_deg)
    except ValueError as exc:
        raise _reraise(exc, source, "path", keys) from None
    if path.has_yaw_reference:
        _check_yaw_frame(path, spec.yaw_offset_limit_deg, source)
    return path


def _check_yaw_frame(path, limit_deg: float, source: str, samples: int = 4001) -> None:
    """Remark 2's frame needs the lateral axis h = (-sin phi_ref, cos phi_ref, 0) transverse to
    the tangent t: n1 = (h - (h.t) t)/|h - (h.t) t| is undefined where h is parallel to t (e.g.
    a constant yaw reference on a closed horizontal loop), and b becomes singular before that
    (seen: a state-feedback flight with h 15 degrees from t). Refuse a yaw reference whose
    offset from the tangent, 90 deg - angle(h, t) (= |phi_ref - alpha| on a level path), exceeds
    ``limit_deg`` (path.yaw_offset_limit_deg)."""
    import numpy as np

    a, b = path.s_range
    grid = np.linspace(a, b, samples)
    d1 = path.jet(grid)[:, 1, :]
    t = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
    phi = np.array([path.yaw_jet(float(si))[0] for si in grid])
    cos_angle = np.abs(-np.sin(phi) * t[:, 0] + np.cos(phi) * t[:, 1])
    i = int(np.argmax(cos_angle))
    offset = 90.0 - math.degrees(math.acos(min(1.0, float(cos_angle[i]))))
    if offset > limit_deg:
        raise ScenarioError(
            f"{source}: path.yaw: at s = {grid[i]:.6g} the yaw reference is {offset:.3g} deg off "
            f"the tangent (limit path.yaw_offset_limit_deg = {limit_deg:g}): its lateral axis "
            "h = (-sin phi_ref, cos phi_ref, 0) nears the tangent, where the deviation frame of "
            "Remark 2 and b degenerate; let phi_ref follow the heading more closely"
        )


def build_vehicles(scenario: Scenario):
    """``(model, plant_vehicle, limit_forces)``: the controller's vehicle model (preset plus
    ``[vehicle]`` overrides), the plant's vehicle (the model with the mass and inertia mismatch
    of ``[disturbances]`` applied) and whether the plant clips rotor forces to [0, Fmax]."""
    from dataclasses import replace

    from quadpath.flight.disturbances import ParameterMismatch
    from quadpath.flight.vehicle import preset

    spec, source = scenario.vehicle, scenario.source
    try:
        model = preset(spec.preset)
        changes: dict[str, Any] = dict(spec.overrides)
        if spec.Fmax is not None:
            changes["Fmax"] = spec.Fmax
        if not spec.rotor_limits:
            changes["Fmax"] = None
        if changes:
            model = replace(model, **changes)
    except ValueError as exc:
        raise _reraise(exc, source, "vehicle", set(VEHICLE_OVERRIDES) | {"Fmax"}) from None
    d = scenario.disturbances
    mismatch = ParameterMismatch(
        mass=1.0 + d.mass_mismatch,
        inertia=1.0 + d.inertia_mismatch,
        yaw_inertia=1.0 + d.inertia_mismatch,
    )
    plant_vehicle = mismatch.apply(model)
    if model.Fmax is not None:
        hover = plant_vehicle.hover_force()
        if hover >= model.Fmax:
            raise ScenarioError(
                f"{source}: vehicle.Fmax: {model.Fmax:g} N per rotor cannot hold the vehicle "
                f"(hover needs {hover:.4g} N per rotor)"
            )
    return model, plant_vehicle, spec.rotor_limits


def build_gains(spec: ControllerSpec, source: str = "scenario.toml"):
    """:class:`quadpath.control.tuning.Gains` from ``[controller]``: gamma explicit or from
    ``poles`` (all closed-loop poles at -poles, eq. 21), observer ``a`` (default (p+1)^5), ``k``
    and ``saturation`` N; missing values come from :func:`quadpath.control.tuning.default_gains`."""
    from quadpath.control import tuning

    defaults = tuning.default_gains()
    try:
        if spec.gamma is not None:
            gamma = spec.gamma
        elif spec.poles is not None:
            gamma = tuning.gamma_from_poles(lam=spec.poles)
        else:
            gamma = defaults.gamma
        return tuning.Gains(
            gamma=gamma,
            a=spec.a if spec.a is not None else defaults.a,
            k=spec.k if spec.k is not None else defaults.k,
            N=spec.saturation if spec.saturation is not None else defaults.N,
        )
    except ValueError as exc:
        keys = {"gamma": "gamma", "a": "a", "k": "k", "N": "saturation", "poles": "poles"}
        message = str(exc)
        head, sep, rest = message.partition(": ")
        if sep and head in keys:
            raise ScenarioError(f"{source}: controller.{keys[head]}: {rest}") from None
        raise ScenarioError(f"{source}: controller: {message}") from None


def build_external_force(scenario: Scenario):
    """The plant's external force ``f(t, P, V)`` (N) from ``[[disturbances.wind]]``, or None."""
    from quadpath.flight import disturbances as dist

    forces = []
    for i, w in enumerate(scenario.disturbances.wind):
        vector = w.force if w.force is not None else w.velocity
        try:
            if w.type == "constant":
                profile = dist.Constant(vector)
            elif w.type == "step":
                profile = dist.Step(vector, w.start)
            elif w.type == "sinusoid":
                profile = dist.Sinusoid(vector, w.frequency, phase=w.phase)
            else:
                profile = dist.Gust(
                    vector, w.time_constant, scenario.simulation.duration, seed=w.seed
                )
            force = (
                dist.ForceDisturbance(profile)
                if w.force is not None
                else dist.Wind(profile, w.drag)
            )
        except ValueError as exc:
            raise _reraise(exc, scenario.source, f"disturbances.wind[{i}]") from None
        forces.append(force)
    return dist.combine(*forces)


def build_noise(scenario: Scenario):
    """:class:`quadpath.flight.disturbances.MeasurementNoise` or None when there is no noise."""
    from quadpath.flight.disturbances import MeasurementNoise

    d = scenario.disturbances
    if d.noise_position == 0.0 and d.noise_yaw == 0.0:
        return None
    return MeasurementNoise(position=d.noise_position, yaw=d.noise_yaw, seed=d.seed)


def build_controller(scenario: Scenario, path, model):
    """The controller of ``[controller]`` on ``path`` with the vehicle ``model``:
    :class:`quadpath.control.controllers.ObserverController` (the realizable law, eq. U_sat) or
    :class:`quadpath.control.controllers.StateFeedbackController` (eq. 21)."""
    from quadpath.control.controllers import ObserverController, StateFeedbackController

    spec = scenario.controller
    gains = build_gains(spec, scenario.source)
    limit = scenario.vehicle.rotor_limits
    try:
        if spec.type == "observer":
            return ObserverController(
                path,
                model,
                gains,
                scenario.reference.speed,
                1.0 / spec.rate,
                l=spec.l,
                limit_forces=limit,
            )
        dt = None if scenario.simulation.mode == "continuous" else 1.0 / spec.rate
        return StateFeedbackController(
            path, model, gains, scenario.reference.speed, dt, l=spec.l, limit_forces=limit
        )
    except ValueError as exc:
        raise _reraise(exc, scenario.source, "controller") from None


def _check_path_length(path, scenario: Scenario) -> None:
    """An open path must be long enough for the flight: V* x duration of arc length from the
    start, otherwise the reference runs past the end, where the path only extrapolates."""
    if path.closed:
        return
    s0 = path.s_range[0] if scenario.initial.s is None else scenario.initial.s
    remaining = path.length - float(path.arc_length(s0))
    needed = scenario.reference.speed * scenario.simulation.duration
    if needed > remaining:
        raise ScenarioError(
            f"{scenario.source}: simulation.duration: the flight needs reference.speed x "
            f"duration = {needed:.3g} m of path, the open path has {remaining:.3g} m from the "
            "start; shorten the flight or lengthen the path"
        )


def _check_initial_projection(path, init: InitialSpec, P0, source: str, samples: int = 4001):
    """The start point is eta(s0) + offset_e1 n1 + offset_e2 n2; its closest point on the path
    must be eta(s0) itself, otherwise the controller's global search (architecture step 2)
    locks onto another part of the path (e.g. the next coil of a helix) or the start is outside
    the tube 1 - kappa e > 0. Refuse such a start, naming initial.offset_e1/e2."""
    import numpy as np

    offset = math.hypot(init.offset_e1, init.offset_e2)
    if offset == 0.0:
        return
    a, b = path.s_range
    grid = np.linspace(a, b, samples)
    d = np.linalg.norm(path.position(grid) - np.asarray(P0, dtype=float), axis=1)
    i = int(np.argmin(d))
    if d[i] < offset * (1.0 - 1e-6):
        s0 = a if init.s is None else init.s
        raise ScenarioError(
            f"{source}: initial.offset_e1, initial.offset_e2: the start point, {offset:.3g} m "
            f"from the path at s = {s0:.6g}, is {d[i]:.3g} m from the path at s = {grid[i]:.6g}: "
            "its closest point is elsewhere (another part of the path, or beyond the local "
            "radius of curvature); use a smaller offset or another initial.s"
        )


@dataclass
class Flight:
    """One simulated scenario: the :class:`quadpath.simulate.SimulationResult`, its objective
    (5) summary (:func:`quadpath.results.metrics.summarize` with the scenario's thresholds), the path
    and points along it for plots, and the rotor limit in force (N, or None)."""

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


def run_scenario(scenario: Scenario, progress: bool = False, path=None) -> Flight:
    """Build everything the scenario describes and fly it (:func:`quadpath.simulate.simulate`).

    ``path``: the :func:`build_path` of ``scenario.path`` built earlier (a campaign builds each
    base's path once per worker); None builds it here.

    ``progress`` shows a tqdm bar (on stderr) for runs of more than 2000 steps. Bad values that
    only the runtime can detect (a vertical tangent, a curve that cannot be evaluated, a rotor
    limit below hover) raise :class:`ScenarioError` naming the field.
    """
    from quadpath.flight.plant import Plant
    from quadpath.results import metrics
    from quadpath.simulate import initial_state, simulate

    source = scenario.source
    if path is None:
        path = build_path(scenario.path, source)
    model, plant_vehicle, limit = build_vehicles(scenario)
    controller = build_controller(scenario, path, model)
    plant = Plant(plant_vehicle, limit_forces=limit, external_force=build_external_force(scenario))
    init = scenario.initial
    try:
        state0 = initial_state(
            path, init.offset_e1, init.offset_e2, s=init.s, yaw_offset=init.yaw_offset
        )
    except ValueError as exc:
        raise _reraise(
            exc, source, "initial", {"s", "offset_e1", "offset_e2", "yaw_offset"}
        ) from None
    _check_initial_projection(path, init, state0[:3], source)
    _check_path_length(path, scenario)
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
        progress=bool(progress) and steps > 2000,
    )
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
    return Flight(
        scenario=scenario,
        result=result,
        summary=summary,
        path=path,
        path_points=path_points(path),
        rotor_max=plant.fmax,
    )
