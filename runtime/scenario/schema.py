"""The scenario schema: one table of sections, fields and type registries.

Every field of a scenario file is a :class:`Field` here (key, value kind, default, unit,
meaning). Sections whose content depends on a ``type`` key (path, controller, wind) carry a
registry of :class:`Variant` s. The parser walks this table (:mod:`quadpath.scenario.parse`),
``quadpath schema`` prints it (:func:`format_schema`), and the builders
(:mod:`quadpath.scenario.build`) map the registries' names onto runtime objects.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from quadpath.flight import faults
from quadpath.flight.vehicle import PRESETS
from quadpath.results import metrics
from quadpath.scenario.reader import (
    REQUIRED,
    Boolean,
    Choice,
    Integer,
    Interval,
    Kind,
    Number,
    Points,
    ScalarOrVector,
    Sign,
    Text,
    Vector,
)

__all__ = [
    "CONTROLLER_TYPES",
    "FAULT_TYPES",
    "PATH_TYPES",
    "SCHEMA",
    "WIND_TYPES",
    "Field",
    "Section",
    "Variant",
    "format_schema",
    "section",
]


@dataclass(frozen=True)
class Field:
    """One key: its value kind, default (``REQUIRED``, or None for "absent"), unit and meaning."""

    key: str
    kind: Kind
    default: Any = REQUIRED
    unit: str = ""
    doc: str = ""


@dataclass(frozen=True)
class Variant:
    """One entry of a type registry (a path type, a wind profile, a controller law)."""

    doc: str
    fields: tuple[Field, ...] = ()


@dataclass(frozen=True)
class Section:
    """A table of the scenario file. ``variants`` (chosen by its ``type`` key, default
    ``type_default``) add their own fields to the ``fields`` common to all; ``array``: an array of
    tables (``[[name]]``, or one table)."""

    name: str
    doc: str
    fields: tuple[Field, ...] = ()
    required: bool = False
    variants: dict[str, Variant] = field(default_factory=dict)
    type_default: Any = REQUIRED
    array: bool = False

    def type_field(self) -> Field:
        return Field("type", Choice(tuple(self.variants)), self.type_default, doc="see below")

    def fields_for(self, kind: str | None) -> tuple[Field, ...]:
        """The fields of this section for variant ``kind`` (None: a section without variants)."""
        return self.fields + (self.variants[kind].fields if kind is not None else ())

    def owners(self, key: str) -> list[str]:
        """The variants that have ``key`` (for "only used with ..." messages)."""
        return [name for name, v in self.variants.items() if any(f.key == key for f in v.fields)]


_M = "m"
_POINT = Vector(3)
_LENGTH = Number(positive=True)
_EXPR_S = Text("an expression in s (a string)")
_EXPR_XYZ = Text("an expression in x, y, z (a string)")
_SEED = Integer(0, 2**32 - 1)

PATH_TYPES: dict[str, Variant] = {
    "line": Variant(
        "straight segment from start to end (s: arc length)",
        (
            Field("start", _POINT, (0.0, 0.0, 1.0), _M, "start point"),
            Field("end", _POINT, (30.0, 0.0, 1.0), _M, "end point (different from start)"),
        ),
    ),
    "circle": Variant(
        "circle, counter-clockwise about its normal",
        (
            Field("radius", _LENGTH, 1.5, _M, "radius"),
            Field("center", _POINT, (0.0, 0.0, 1.0), _M, "centre"),
            Field("normal", _POINT, (0.0, 0.0, 1.0), "", "plane normal (non-zero)"),
        ),
    ),
    "helix": Variant(
        "helix about the vertical through center",
        (
            Field("radius", _LENGTH, 1.5, _M, "radius"),
            Field("pitch", Number(), 0.5, _M, "climb per turn (negative: descending)"),
            Field("turns", Number(positive=True), 4.0, "", "number of turns"),
            Field("center", _POINT, (0.0, 0.0, 1.0), _M, "centre of the start of the helix"),
        ),
    ),
    "figure-eight": Variant(
        "3D figure-eight whose lobes cross at different heights",
        (
            Field("a", _LENGTH, 2.0, _M, "half-width along x"),
            Field("b", _LENGTH, 2.0, _M, "width along y (y = (b/2) sin 2s)"),
            Field("height", _LENGTH, 0.5, _M, "altitude amplitude"),
            Field("center", _POINT, (0.0, 0.0, 1.5), _M, "centre"),
        ),
    ),
    "viviani": Variant(
        "Viviani's curve (sphere of radius 2a cut by a cylinder of radius a)",
        (
            Field("a", _LENGTH, 1.0, _M, "cylinder radius"),
            Field("center", _POINT, (0.0, 0.0, 1.0), _M, "centre of the sphere"),
        ),
    ),
    "spline": Variant(
        "degree-7 (C^6) spline through waypoints",
        (
            Field("waypoints", Points(2), REQUIRED, _M, "points (at least 3 when closed)"),
            Field("closed", Boolean(), False, "", "closed (periodic) spline through the points"),
        ),
    ),
    "parametric": Variant(
        "curve eta(s) = (x(s), y(s), z(s)) from expressions",
        (
            Field("x", _EXPR_S, REQUIRED, _M, "x(s)"),
            Field("y", _EXPR_S, REQUIRED, _M, "y(s)"),
            Field("z", _EXPR_S, REQUIRED, _M, "z(s)"),
            Field("s_range", Interval(), REQUIRED, "", "the parameter range [a, b]"),
            Field("closed", Boolean(), False, "", "the curve is closed with period b - a"),
        ),
    ),
    "surface": Variant(
        "intersection of two surfaces f1 = 0, f2 = 0 (Remark 1); s: arc length from start",
        (
            Field("surface1", _EXPR_XYZ, REQUIRED, "", "first surface f1(x, y, z) = 0"),
            Field("surface2", _EXPR_XYZ, REQUIRED, "", "second surface f2(x, y, z) = 0"),
            Field("start", _POINT, REQUIRED, _M, "a point on or near the intersection"),
            Field(
                "s_range", Interval(), None, _M,
                "[a, b] with a <= 0 <= b: an open piece around start (absent: the closed curve)",
            ),
            Field("direction", Sign(), 1, "", "direction of travel along grad f1 x grad f2"),
        ),
    ),
}
"""Path types and their keys (the builders: :data:`quadpath.scenario.build.PATH_BUILDERS`)."""

WIND_TYPES: dict[str, Variant] = {
    "constant": Variant("the vector, constant in time"),
    "step": Variant(
        "zero before start, the vector after",
        (Field("start", Number(nonnegative=True), REQUIRED, "s", "time of the step"),),
    ),
    "sinusoid": Variant(
        "vector x sin(2 pi frequency t + phase)",
        (
            Field("frequency", Number(positive=True), REQUIRED, "Hz", "frequency"),
            Field("phase", Number(), 0.0, "rad", "phase"),
        ),
    ),
    "gust": Variant(
        "seeded random, first-order filtered; the vector is the standard deviation per axis",
        (
            Field("time_constant", Number(positive=True), 0.5, "s", "correlation time"),
            Field("seed", _SEED, 0, "", "random seed"),
        ),
    ),
}
"""Time profiles of a ``[[disturbances.wind]]`` entry (:mod:`quadpath.flight.disturbances`)."""

CONTROLLER_TYPES: dict[str, Variant] = {
    "state": Variant("the state feedback of eq. 21 with the exact q and b (reads the true state)"),
    "observer": Variant(
        "the realizable law: extended high-gain observers on x, y, z and yaw, control through b0 "
        "with sat_N",
        (
            Field("k", Number(positive=True), None, "1/s", "observer gain: observer poles at -k a(p)"),
            Field("a", Vector(5, positive=True), None, "", "a1..a5 of a(p) [(p + 1)^5]"),
            Field(
                "saturation", ScalarOrVector(4), None, "",
                "sat_N level per channel v1..v4 (one number: all four) [tuning default]",
            ),
            Field("inertia_estimate", Boolean(), True, "",
                  "estimate the attitude input gain (inertia factor) online and scale b0 by it "
                  "(beyond the paper, step 9b)"),
            Field("max_heading_rate", Number(positive=True), None, "rad/s",
                  "speed governor: heading-rate bound V kappa [4 rad/s, the rigid vehicle of eq. 4; "
                  "RotorPy: from its motor lag]"),
            Field("sensor_noise", Number(nonnegative=True), None, "m",
                  "position noise (RMS) the default gains are tuned for: above 0.5 mm the observer k "
                  "and the poles are scaled by r = 0.5 mm / sensor_noise, r >= 0.6 (beyond the paper) "
                  "[the scenario's disturbances.noise_position]"),
            Field("along_path", Choice(("auto", "law", "lqg")), "auto", "",
                  "the along-path channel: \"law\" the paper's law alone, \"lqg\" its LQG beside the law "
                  "(R16, beyond the paper, quadpath.control.along_path), \"auto\" the LQG with the default "
                  "gains where the sensor is at most 0.5 mm and the vehicle's rotors can afford its noise"),
        ),
    ),
}
"""Controller laws (:mod:`quadpath.control`)."""

_FAULT_FIELDS = {
    "offset": Field("offset", Vector(3), REQUIRED, _M, "[dx, dy, dz]"),
    "duration": Field("duration", Number(positive=True), REQUIRED, "s", "how long it lasts"),
    "step": Field("step", Number(), REQUIRED, "s", "timestamp jump (negative: back)"),
}
FAULT_TYPES: dict[str, Variant] = {
    name: Variant(doc, tuple(_FAULT_FIELDS[k] for k in faults.FAULT_TYPES[name]))
    for name, doc in (
        ("teleport", "the true position jumps by offset"),
        ("measurement_offset", "the measured position is biased by offset from time on"),
        ("outlier", "one measurement (the sample at time) is off by offset"),
        ("dropout", "the measurements are NaN for duration"),
        ("clock_step", "the controller's timestamps jump by step from time on"),
        ("clock_freeze", "the controller's timestamps are held for duration"),
        ("restart", "the controller is re-initialised (the vehicle flies on as it is)"),
    )
}
"""Faults in mid-flight (:mod:`quadpath.flight.faults`)."""

SCHEMA: tuple[Section, ...] = (
    Section(
        "",
        "top level",
        (
            Field("name", Text(), None, "", "scenario name [the file name without .toml]"),
            Field("description", Text(), None, "", "one line shown by `quadpath scenarios`"),
        ),
    ),
    Section(
        "path",
        "the curve to follow",
        (
            Field("yaw", Text("an expression in s (a string), the yaw reference in rad"), None,
                  "", "designer yaw reference phi_ref(s) (Remark 2) [the tangent heading]"),
            Field("vertical_limit_deg", Number(nonnegative=True, below=90.0), 5.0, "degrees",
                  "without path.yaw: refuse tangents this close to vertical"),
            Field("yaw_offset_limit_deg", Number(positive=True, below=90.0), 45.0, "degrees",
                  "with path.yaw: refuse phi_ref further than this from the tangent heading"),
        ),
        required=True,
        variants=PATH_TYPES,
    ),
    Section(
        "reference",
        "the along-path reference sigma*(t) = sigma(0) + V* t",
        (Field("speed", Number(positive=True), REQUIRED, "m/s", "V*, speed along the path"),),
        required=True,
    ),
    Section(
        "vehicle",
        "the vehicle model of eq. 4 (a preset and overrides of its parameters)",
        (
            Field("preset", Choice(tuple(PRESETS)), "crazyflie", "", "parameter set"),
            Field("m", Number(positive=True), None, "kg", "mass"),
            Field("l_arm", Number(positive=True), None, "m", "moment arm about pitch and roll"),
            Field("J0", Number(positive=True), None, "kg m^2", "pitch moment of inertia"),
            Field("Jpsi", Number(positive=True), None, "kg m^2", "roll moment of inertia"),
            Field("C_rho", Number(positive=True), None, "rad s^-2 N^-1", "the paper's C/rho"),
            Field("Fmax", Number(positive=True), None, "N", "rotor force limit [the preset's]"),
            Field("rotor_limits", Boolean(), True, "", "clip rotor forces to [0, Fmax]"),
        ),
    ),
    Section(
        "controller",
        "the control law, its rate and gains (optional: every key has a default)",
        (
            Field("rate", Number(positive=True), 500.0, "Hz", "sample rate"),
            Field("poles", Number(positive=True), None, "1/s",
                  "one number: every closed-loop pole at -poles (eq. 21) [tuning default]"),
            Field("gamma", Vector(4, positive=True), None, "",
                  "g1..g4 of p^4 + g4 p^3 + g3 p^2 + g2 p + g1 (instead of poles)"),
            Field("l", Number(positive=True, below=1.0), None, "",
                  "thrust saturation level of Statement 1 [observer: min(0.87 T/W - 1, 0.7) of the "
                  "model vehicle; state: 0.5]"),
        ),
        variants=CONTROLLER_TYPES,
        type_default="observer",
    ),
    Section(
        "simulation",
        "flight length and integration",
        (
            Field("duration", Number(positive=True), REQUIRED, "s", "flight duration"),
            Field("dt", Number(positive=True), 0.001, "s",
                  "plant RK4 step (1/controller.rate a whole multiple)"),
            Field("mode", Choice(("sampled", "continuous")), "sampled", "",
                  "zero-order hold at controller.rate, or eq. 21 inside the integrator"),
            Field("engine", Choice(("python", "c")), "python", "",
                  "the sampled loop in Python (the reference) or in C (quadpath.flight.engine; "
                  "observer controller)"),
            Field("plant", Choice(("quadpath", "rotorpy")), "quadpath", "",
                  "the paper's model (eq. 4) or RotorPy's Crazyflie through the RotorPy adapter "
                  "(quadpath.adapters.rotorpy.scenario; wind velocities mapped to RotorPy wind)"),
        ),
        required=True,
    ),
    Section(
        "initial",
        "the start: at rest at eta(s) + offset_e1 n1 + offset_e2 n2",
        (
            Field("offset_e1", Number(), REQUIRED, "m", "offset along n1"),
            Field("offset_e2", Number(), REQUIRED, "m", "offset along n2"),
            Field("s", Number(), None, "", "start parameter [start of the range]"),
            Field("yaw_offset", Number(above=-math.pi, below=math.pi), 0.0, "rad",
                  "added to the heading reference"),
        ),
        required=True,
    ),
    Section(
        "disturbances",
        "plant/model mismatch (plant = (1 + mismatch) x model) and measurement noise",
        (
            Field("mass_mismatch", Number(above=-0.9, at_most=2.0), 0.0, "", "fraction"),
            Field("inertia_mismatch", Number(above=-0.9, at_most=5.0), 0.0, "", "fraction"),
            Field("noise_position", Number(nonnegative=True), 0.0, "m",
                  "Gaussian noise std on x, y, z"),
            Field("noise_yaw", Number(nonnegative=True), 0.0, "rad", "Gaussian noise std on yaw"),
            Field("seed", _SEED, 0, "", "noise seed"),
        ),
    ),
    Section(
        "disturbances.wind",
        "external forces, any number of entries; exactly one of force or velocity (with drag)",
        (
            Field("force", Vector(3), None, "N", "external force, world frame"),
            Field("velocity", Vector(3), None, "m/s", "wind velocity, acting as drag (w - V)"),
            Field("drag", Number(positive=True), None, "N s/m", "linear drag coefficient"),
        ),
        variants=WIND_TYPES,
        array=True,
    ),
    Section(
        "faults",
        "faults in mid-flight, any number of entries, from the first sample at or after time",
        (Field("time", Number(nonnegative=True), REQUIRED, "s", "when it happens"),),
        variants=FAULT_TYPES,
        array=True,
    ),
    Section(
        "objective",
        "thresholds of objective (5), checked from the transient on",
        (
            Field("dist_max", Number(positive=True), metrics.DEFAULT_OBJECTIVE.dist_max, "m",
                  "distance to the path"),
            Field("speed_error_max", Number(positive=True), metrics.DEFAULT_OBJECTIVE.speed_error_max,
                  "", "|sigma' - V*| as a fraction of V* (reference.speed)"),
            Field("yaw_error_max_deg", Number(positive=True), metrics.DEFAULT_OBJECTIVE.yaw_error_max_deg,
                  "degrees", "yaw error"),
            Field("transient", Number(nonnegative=True), None, "s",
                  "conditions checked from here on (before simulation.duration) "
                  "[quadpath.results.metrics' default]"),
        ),
    ),
)
"""Every section of a scenario file, in file order."""


def section(name: str) -> Section:
    """The :class:`Section` called ``name`` ("" for the top level)."""
    for s in SCHEMA:
        if s.name == name:
            return s
    raise KeyError(name)


def _default_text(f: Field) -> str:
    if f.default is REQUIRED:
        return "required"
    if f.default is None:
        return "optional"
    value = f.default
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = f'"{value}"'
    elif isinstance(value, tuple):
        text = "[" + ", ".join(f"{v:g}" for v in value) + "]"
    else:
        text = f"{value:g}"
    return f"default {text}"


def _field_lines(fields: tuple[Field, ...], indent: str) -> Iterator[str]:
    for f in fields:
        unit = f" ({f.unit})" if f.unit else ""
        yield f"{indent}{f.key} = {f.kind.doc}{unit}; {_default_text(f)}. {f.doc}".rstrip()


def format_schema() -> str:
    """The whole schema as text (what ``quadpath schema`` prints)."""
    lines = ["# quadpath scenario schema: TOML tables and keys; units in parentheses.", ""]
    for s in SCHEMA:
        head = "(top level)" if not s.name else (f"[[{s.name}]]" if s.array else f"[{s.name}]")
        need = " (required)" if s.required else ""
        lines.append(f"{head}{need}  # {s.doc}")
        if s.variants:
            lines.extend(_field_lines((s.type_field(),), "  "))
        lines.extend(_field_lines(s.fields, "  "))
        for name, v in s.variants.items():
            lines.append(f'  type = "{name}": {v.doc}')
            lines.extend(_field_lines(v.fields, "    "))
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"
