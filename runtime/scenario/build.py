"""From a validated :class:`quadpath.scenario.spec.Scenario` to runtime objects: the path, the
vehicles, the gains and controller, the disturbances, the initial state.

Constructors below raise ``ValueError("name: ...")``; :func:`scenario_error` turns that into a
one-line :class:`ScenarioError` naming the scenario field. The type registries of the schema map
onto constructors through :data:`PATH_BUILDERS`, :data:`WIND_PROFILES` and
:data:`CONTROLLER_BUILDERS` (same names as :mod:`quadpath.scenario.schema`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import replace
from typing import Any

from quadpath.scenario.reader import ScenarioError
from quadpath.scenario.schema import CONTROLLER_TYPES, PATH_TYPES, WIND_TYPES, section
from quadpath.scenario.spec import ControllerSpec, PathSpec, Scenario

__all__ = [
    "CONTROLLER_BUILDERS",
    "PATH_BUILDERS",
    "WIND_PROFILES",
    "build_controller",
    "build_external_force",
    "build_gains",
    "build_initial_state",
    "build_noise",
    "build_path",
    "build_vehicles",
    "controller_key",
    "scenario_error",
]


def scenario_error(exc: Exception, source: str, section_name: str, keys: Iterable[str] = ()
                   ) -> ScenarioError:
    """A constructor's ``ValueError("name: ...")`` as ``source: section.name: ...`` (one line)."""
    message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    head, sep, rest = message.partition(": ")
    if sep and head in set(keys):
        return ScenarioError(f"{source}: {section_name}.{head}: {rest}")
    if sep and (head == section_name or head.startswith(section_name + ".")):
        return ScenarioError(f"{source}: {message}")
    return ScenarioError(f"{source}: {section_name}: {message}")


# --------------------------------------------------------------------------------------- path
def _line(p: dict[str, Any], yaw: str | None):
    from quadpath.paths import Line

    return Line(p["start"], p["end"])


def _circle(p: dict[str, Any], yaw: str | None):
    from quadpath.paths import Circle

    return Circle(p["radius"], center=p["center"], normal=p["normal"])


def _helix(p: dict[str, Any], yaw: str | None):
    from quadpath.paths import Helix

    return Helix(p["radius"], p["pitch"], turns=p["turns"], center=p["center"])


def _figure_eight(p: dict[str, Any], yaw: str | None):
    from quadpath.paths import FigureEight

    return FigureEight(a=p["a"], b=p["b"], height=p["height"], center=p["center"])


def _viviani(p: dict[str, Any], yaw: str | None):
    from quadpath.paths import Viviani

    return Viviani(a=p["a"], center=p["center"])


def _spline(p: dict[str, Any], yaw: str | None):
    from quadpath.paths.spline import SplinePath

    return SplinePath(p["waypoints"], closed=p["closed"])


def _parametric(p: dict[str, Any], yaw: str | None):
    from quadpath.paths.expression import ExpressionPath

    return ExpressionPath(p["x"], p["y"], p["z"], s_range=p["s_range"], closed=p["closed"], yaw=yaw)


def _surface(p: dict[str, Any], yaw: str | None):
    from quadpath.paths.surface import SurfacePath

    return SurfacePath(p["surface1"], p["surface2"], start=p["start"], s_range=p["s_range"],
                       direction=p["direction"])


PATH_BUILDERS: dict[str, Callable[[dict[str, Any], str | None], Any]] = {
    "line": _line,
    "circle": _circle,
    "helix": _helix,
    "figure-eight": _figure_eight,
    "viviani": _viviani,
    "spline": _spline,
    "parametric": _parametric,
    "surface": _surface,
}
"""Path type -> constructor(params, yaw text) (the parametric type takes the yaw itself)."""
assert set(PATH_BUILDERS) == set(PATH_TYPES)


def build_path(spec: PathSpec, source: str = "scenario.toml"):
    """The :class:`quadpath.paths.Path` for ``[path]``, with the yaw reference attached
    and the frame checks of Remark 2 applied (``path.vertical_limit_deg`` without a yaw
    reference, ``path.yaw_offset_limit_deg`` with one).

    Raises :class:`ScenarioError` naming the field when the curve is invalid (an expression
    that does not parse or cannot be differentiated, coinciding waypoints, a vertical tangent).
    """
    from quadpath import paths as curves
    from quadpath.scenario.smoothness import check_expression

    keys = {f.key for f in section("path").fields_for(spec.type)}
    try:
        for key, text in _expressions_in_s(spec):
            check_expression(text, key, spec.params["s_range"])
        path = PATH_BUILDERS[spec.type](spec.params, spec.yaw)
        if spec.yaw is not None and not path.has_yaw_reference:
            from quadpath.paths.expression import ExpressionYaw

            check_expression(spec.yaw, "yaw", path.s_range)
            path = curves.with_yaw_reference(path, ExpressionYaw(spec.yaw))
        curves.check_vertical_tangent(path, spec.vertical_limit_deg)
    except (ValueError, ArithmeticError, TypeError, NameError, RecursionError) as exc:
        # ValueError: the constructors' own message; the others: an expression SymPy cannot
        # differentiate or evaluate (named after the section, the message says what failed).
        raise scenario_error(exc, source, "path", keys) from None
    if path.has_yaw_reference:
        _check_yaw_frame(path, spec.yaw_offset_limit_deg, source)
    return path


def _expressions_in_s(spec: PathSpec) -> list[tuple[str, str]]:
    """(key, text) of the fields that are expressions in s over ``params["s_range"]``."""
    if spec.type != "parametric":
        return []
    keys = ("x", "y", "z") + (("yaw",) if spec.yaw is not None else ())
    return [(k, spec.yaw if k == "yaw" else spec.params[k]) for k in keys]


def _check_yaw_frame(path, limit_deg: float, source: str) -> None:
    """Remark 2's frame needs the lateral axis h = (-sin phi_ref, cos phi_ref, 0) transverse to
    the tangent: it is undefined where h is parallel to t (e.g. a constant yaw reference on a
    closed horizontal loop), and b becomes singular before that (seen: a state-feedback flight
    with h 15 degrees from t). Refuse a yaw reference whose largest offset from the tangent
    (:func:`quadpath.paths.frames.max_yaw_offset`) exceeds ``limit_deg``
    (path.yaw_offset_limit_deg)."""
    from quadpath.paths.frames import max_yaw_offset

    s, offset = max_yaw_offset(path)
    if offset > limit_deg:
        raise ScenarioError(
            f"{source}: path.yaw: at s = {s:.6g} the yaw reference is {offset:.3g} deg off "
            f"the tangent (limit path.yaw_offset_limit_deg = {limit_deg:g}): its lateral axis "
            "h = (-sin phi_ref, cos phi_ref, 0) nears the tangent, where the deviation frame of "
            "Remark 2 and b degenerate; let phi_ref follow the heading more closely"
        )


# ----------------------------------------------------------------------------------- vehicle
_VEHICLE_KEYS = ("m", "l_arm", "J0", "Jpsi", "C_rho", "Fmax")


def build_vehicles(scenario: Scenario):
    """``(model, plant_vehicle, limit_forces)``: the controller's vehicle model (preset plus
    ``[vehicle]`` overrides), the plant's vehicle (the model with the mass and inertia mismatch
    of ``[disturbances]`` applied) and whether the plant clips rotor forces to [0, Fmax]."""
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
        raise scenario_error(exc, source, "vehicle", _VEHICLE_KEYS) from None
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


# -------------------------------------------------------------------------------- controller
_GAIN_KEYS = {"gamma": "gamma", "a": "a", "k": "k", "N": "saturation", "poles": "poles",
              "lam": "poles", "sensor_noise": "sensor_noise", "along_path": "along_path",
              "kf_s": "along_path", "kc_s": "along_path", "nu_s": "along_path"}


def build_gains(spec: ControllerSpec, source: str = "scenario.toml", noise: float = 0.0, vehicle=None,
                path=None, speed: float = 0.0):
    """:class:`quadpath.control.tuning.Gains` from ``[controller]``: gamma explicit or from
    ``poles`` (all closed-loop poles at -poles, eq. 21), observer ``a`` (default (p+1)^5), ``k``
    and ``saturation`` N; missing values come from :func:`quadpath.control.tuning.default_gains`.
    The observer law's default bandwidth (neither ``k`` nor ``poles`` nor ``gamma`` given) is scaled for the sensor:
    ``controller.sensor_noise``, else ``noise`` (the scenario's position noise), through
    :func:`quadpath.control.bandwidth.bandwidth_scale` (observer k r, poles r); with the model
    ``vehicle`` given and ``along_path = "auto"``, the along-path channel then gets its LQG where the
    vehicle affords it and the highest heading rate of ``path`` flown at ``speed`` is within its bound
    (R16, :func:`quadpath.control.along_path.along_path_gains`); ``"lqg"`` gives it
    always (its filter designed for the declared noise, at least 0.5 mm), ``"law"`` never."""
    from quadpath.control import tuning
    from quadpath.control.along_path import along_path_gains, design, turn_rate
    from quadpath.control.bandwidth import DESIGN_NOISE, bandwidth_scale
    from quadpath.control.reference import as_heading_rate

    try:
        r = 1.0
        kf_s = kc_s = nu_s = None
        if spec.along_path not in ("auto", "law", "lqg"):
            raise ValueError(f"along_path: expected 'auto', 'law' or 'lqg', got {spec.along_path!r}")
        default_bandwidth = spec.type == "observer" and spec.k is None and spec.poles is None and spec.gamma is None
        if default_bandwidth:
            declared = spec.sensor_noise if spec.sensor_noise is not None else noise
            r = bandwidth_scale(declared)
        defaults = tuning.default_gains(lam=tuning.DEFAULT_LAMBDA * r, k=tuning.DEFAULT_K * r)
        if spec.type == "observer" and spec.along_path == "lqg":
            declared = spec.sensor_noise if spec.sensor_noise is not None else noise
            kf_s, kc_s, nu_s = design(1.0 / spec.rate, max(declared, DESIGN_NOISE))
        elif spec.along_path == "auto" and default_bandwidth and vehicle is not None and spec.a is None:
            turn = 0.0 if path is None else turn_rate(path, speed, as_heading_rate(spec.max_heading_rate))
            kf_s, kc_s, nu_s, _cost = along_path_gains(vehicle, declared, r, 1.0 / spec.rate, turn)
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
            kf_s=kf_s, kc_s=kc_s, nu_s=nu_s,
        )
    except ValueError as exc:
        head, sep, rest = str(exc).splitlines()[0].partition(": ")
        if sep and head in _GAIN_KEYS:
            raise ScenarioError(f"{source}: controller.{_GAIN_KEYS[head]}: {rest}") from None
        raise scenario_error(exc, source, "controller") from None


def _observer(scenario: Scenario, path, model, gains):
    from quadpath.control import ObserverController

    spec = scenario.controller
    return ObserverController(path, model, gains, scenario.reference.speed, 1.0 / spec.rate,
                              l=spec.l, limit_forces=scenario.vehicle.rotor_limits,
                              inertia_estimate=spec.inertia_estimate, max_heading_rate=spec.max_heading_rate)


def _state(scenario: Scenario, path, model, gains):
    from quadpath.control import StateFeedbackController

    spec = scenario.controller
    dt = None if scenario.simulation.mode == "continuous" else 1.0 / spec.rate
    level = {} if spec.l is None else {"l": spec.l}
    return StateFeedbackController(path, model, gains, scenario.reference.speed, dt, **level,
                                   limit_forces=scenario.vehicle.rotor_limits)


CONTROLLER_BUILDERS: dict[str, Callable[..., Any]] = {"observer": _observer, "state": _state}
"""Controller type -> constructor(scenario, path, model, gains)."""
assert set(CONTROLLER_BUILDERS) == set(CONTROLLER_TYPES)


def controller_key(scenario: Scenario) -> str:
    """Everything :func:`build_controller` reads besides the path object, as one string: ``[path]``,
    ``[vehicle]`` (the model; the mismatch changes the plant only), ``[controller]``, ``[reference]``
    and the simulation mode. Scenarios with equal keys get equal controllers on the same path."""
    return repr((scenario.source, scenario.path, scenario.vehicle, scenario.controller, scenario.reference,
                 scenario.simulation.mode))


def build_controller(scenario: Scenario, path, model):
    """The controller of ``[controller]`` on ``path`` with the vehicle ``model``:
    :class:`quadpath.control.ObserverController` (the observer-based law) or
    :class:`quadpath.control.StateFeedbackController` (eq. 21)."""
    gains = build_gains(scenario.controller, scenario.source, scenario.disturbances.noise_position, model, path,
                        scenario.reference.speed)
    try:
        return CONTROLLER_BUILDERS[scenario.controller.type](scenario, path, model, gains)
    except ValueError as exc:
        raise scenario_error(exc, scenario.source, "controller") from None


# ------------------------------------------------------------------------------ disturbances
WIND_PROFILES: dict[str, Callable[..., Any]] = {
    "constant": lambda dist, v, w, duration: dist.Constant(v),
    "step": lambda dist, v, w, duration: dist.Step(v, w.start),
    "sinusoid": lambda dist, v, w, duration: dist.Sinusoid(v, w.frequency, phase=w.phase),
    "gust": lambda dist, v, w, duration: dist.Gust(v, w.time_constant, duration, seed=w.seed),
}
"""Wind type -> profile(disturbances module, vector, WindSpec, duration)."""
assert set(WIND_PROFILES) == set(WIND_TYPES)


def build_external_force(scenario: Scenario):
    """The plant's external force ``f(t, P, V)`` (N) from ``[[disturbances.wind]]``, or None."""
    from quadpath.flight import disturbances as dist

    forces = []
    for i, w in enumerate(scenario.disturbances.wind):
        vector = w.force if w.force is not None else w.velocity
        try:
            profile = WIND_PROFILES[w.type](dist, vector, w, scenario.simulation.duration)
            forces.append(dist.ForceDisturbance(profile) if w.force is not None
                          else dist.Wind(profile, w.drag))
        except ValueError as exc:
            raise scenario_error(exc, scenario.source, f"disturbances.wind[{i}]") from None
    return dist.combine(*forces)


def build_noise(scenario: Scenario):
    """:class:`quadpath.flight.disturbances.MeasurementNoise` or None when there is no noise."""
    from quadpath.flight.disturbances import MeasurementNoise

    d = scenario.disturbances
    if d.noise_position == 0.0 and d.noise_yaw == 0.0:
        return None
    return MeasurementNoise(position=d.noise_position, yaw=d.noise_yaw, seed=d.seed)


# ----------------------------------------------------------------------------------- initial
_INITIAL = "initial.offset_e1, initial.offset_e2"


def build_initial_state(scenario: Scenario, path, pos_limit: float = math.inf, projector: Any = None
                        ) -> list[float]:
    """The plant state (12,) at rest at ``eta(s) + offset_e1 n1 + offset_e2 n2``, after checking
    that the start is one the controller can fly from:

    - ``initial.s`` inside the path's parameter range;
    - its closest point is unique and is eta(s) itself, inside the tube 1 - kappa e > 0
      (otherwise the controller's global search locks onto another part of the path, e.g. the
      next coil of a helix, or the circle's centre has no closest point at all);
    - within ``pos_limit`` (m) of the origin, the controller's measurement limit;
    - an open path long enough for V* x duration of arc length from the start.

    ``projector``: a :class:`quadpath.paths.projection.Projector` of ``path`` to check the start
    with (default: a new one).
    """
    from quadpath.paths.projection import ProjectionStatus, Projector
    from quadpath.simulate import initial_state

    init, source = scenario.initial, scenario.source
    a, b = path.s_range
    if init.s is not None and not path.closed and not a <= init.s <= b:
        raise ScenarioError(f"{source}: initial.s: expected a parameter in the path's range "
                            f"[{a:.6g}, {b:.6g}], got {init.s:g}")
    try:
        state0 = initial_state(path, init.offset_e1, init.offset_e2, s=init.s,
                               yaw_offset=init.yaw_offset)
    except ValueError as exc:
        raise scenario_error(exc, source, "initial", {f.key for f in section("initial").fields}
                             ) from None
    P0 = state0[:3]
    if math.hypot(*P0) > pos_limit:
        raise ScenarioError(f"{source}: {_INITIAL}: the start point is {math.hypot(*P0):.3g} m from "
                            f"the origin, beyond the controller's position limit of {pos_limit:g} m")
    offset = math.hypot(init.offset_e1, init.offset_e2)
    s0 = a if init.s is None else init.s
    if offset > 0.0:
        if projector is None:
            projector = Projector(path)
        elif projector.path is not path:
            raise ValueError("projector: expected a Projector of the scenario's path, got one of another path")
        found = projector.global_search(P0, s_reference=s0)
        if found.status == ProjectionStatus.NOT_UNIQUE:
            raise ScenarioError(
                f"{source}: {_INITIAL}: the start point, {offset:.3g} m from the path at s = "
                f"{s0:.6g}, is equally close to the path at s = "
                + ", ".join(f"{c:.6g}" for c in (found.s, *found.candidates[:3]))
                + ": its closest point is not unique (e.g. the centre of a circle); use another "
                "offset"
            )
        if found.distance < offset * (1.0 - 1e-6) or found.status == ProjectionStatus.TUBE_LIMIT:
            raise ScenarioError(
                f"{source}: {_INITIAL}: the start point, {offset:.3g} m from the path at s = "
                f"{s0:.6g}, is {found.distance:.3g} m from the path at s = {found.s:.6g}: its "
                "closest point is elsewhere (another part of the path, or beyond the local "
                "radius of curvature); use a smaller offset or another initial.s"
            )
    if not path.closed:
        remaining = path.length - float(path.arc_length(s0))
        needed = scenario.reference.speed * scenario.simulation.duration
        if needed > remaining:
            raise ScenarioError(
                f"{source}: simulation.duration: the flight needs reference.speed x duration = "
                f"{needed:.3g} m of path, the open path has {remaining:.3g} m from the start; "
                "shorten the flight (simulation.duration, reference.speed) or lengthen the path"
            )
    return state0
