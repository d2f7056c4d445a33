"""The validated scenario: one frozen dataclass per section of the file (plain data, no
runtime objects; :mod:`quadpath.scenario.build` turns them into paths, vehicles, controllers)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from quadpath.flight.faults import Fault
from quadpath.results import metrics

__all__ = [
    "ControllerSpec",
    "DisturbanceSpec",
    "InitialSpec",
    "ObjectiveSpec",
    "PathSpec",
    "ReferenceSpec",
    "Scenario",
    "SimulationSpec",
    "VehicleSpec",
    "WindSpec",
]


@dataclass(frozen=True)
class PathSpec:
    """``[path]``: the curve to follow. ``params`` holds the keys of its type
    (:data:`quadpath.scenario.schema.PATH_TYPES`)."""

    type: str
    params: dict[str, Any]
    yaw: str | None = None
    vertical_limit_deg: float = 5.0
    yaw_offset_limit_deg: float = 45.0


@dataclass(frozen=True)
class ReferenceSpec:
    """``[reference]``: the along-path speed V* (m/s): sigma*(t) = sigma(0) + V* t."""

    speed: float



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
    Statement 1. None means the tuning module's default. ``inertia_estimate``: the observer law's
    online attitude input-gain estimate (step 9b, both engines; on by default). ``max_heading_rate``: the
    observer law's governor bound (rad/s; None: ``R_MAX``, on RotorPy the motor-lag value).
    ``sensor_noise``: the position noise (m RMS) the default gains are tuned for (None: the scenario's
    ``disturbances.noise_position``; :mod:`quadpath.control.bandwidth`). ``along_path``:
    "auto" (the along-path LQG by the rule of :mod:`quadpath.control.along_path` with the default
    gains, R16), "law" (the paper's law alone) or "lqg" (the LQG beside the law, whatever the gains).
    """

    type: str = "observer"
    rate: float = 500.0
    poles: float | None = None
    gamma: tuple[float, ...] | None = None
    k: float | None = None
    a: tuple[float, ...] | None = None
    saturation: tuple[float, ...] | None = None
    l: float | None = None
    inertia_estimate: bool = True
    max_heading_rate: float | None = None
    sensor_noise: float | None = None
    along_path: str = "auto"


@dataclass(frozen=True)
class SimulationSpec:
    """``[simulation]``: duration (s), plant RK4 step dt (s), ``mode`` "sampled" (controller at its
    own rate, zero-order hold) or "continuous" (controller inside the integrator), ``engine``
    "python" or "c" (the sampled loop in C, quadpath.flight.engine), ``plant`` "quadpath" (eq. 4)
    or "rotorpy" (quadpath.adapters.rotorpy.scenario)."""

    duration: float
    dt: float = 0.001
    mode: str = "sampled"
    engine: str = "python"
    plant: str = "quadpath"


@dataclass(frozen=True)
class InitialSpec:
    """``[initial]``: start at parameter ``s`` (default: start of the range) offset by
    ``offset_e1`` along n1 and ``offset_e2`` along n2 (m), at rest, with yaw = path heading +
    ``yaw_offset`` (rad)."""

    offset_e1: float
    offset_e2: float
    s: float | None = None
    yaw_offset: float = 0.0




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
    |yaw error| <= ``yaw_error_max_deg`` (degrees). ``transient`` None: the default of
    :func:`quadpath.results.metrics.summarize`."""

    dist_max: float = metrics.DEFAULT_OBJECTIVE.dist_max
    speed_error_max: float = metrics.DEFAULT_OBJECTIVE.speed_error_max
    yaw_error_max_deg: float = metrics.DEFAULT_OBJECTIVE.yaw_error_max_deg
    transient: float | None = None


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
    faults: tuple[Fault, ...] = ()  # [[faults]] entries (quadpath.flight.faults)
