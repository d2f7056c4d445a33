"""The controller contract that :func:`quadpath.simulate.simulate` and the RotorPy adapter fly.

Any object with these members is a controller: the observer-based law, the state feedback
(eq. 21), the generated C controller (:mod:`quadpath.control.c_controller`) or a user's own.
Nothing checks the class; :func:`simulate` reads only what is declared here.

Status codes returned by ``step`` (the C controller's ``qp_status`` values, defined once in
:mod:`quadpath.derive.contract`): 0 ok, 1 bad measurement (observer propagated with zero
innovation), 2 projection failed, 3 not initialised (hover forces), 4 rejected by the innovation
gate (zero innovation), 5 re-acquired (observer re-initialised), 6 state reset (non-finite internal
state; hover forces), 7 timestamp fault (sample used, timestamp not).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, Protocol, runtime_checkable

from quadpath.derive.contract import (
    STATUS_BAD_MEASUREMENT,
    STATUS_NOT_INITIALISED,
    STATUS_OK,
    STATUS_PROJECTION_FAILED,
    STATUS_REACQUIRED,
    STATUS_REJECTED,
    STATUS_STATE_RESET,
    STATUS_TIMESTAMP_FAULT,
)

__all__ = [
    "STATUS_BAD_MEASUREMENT", "STATUS_NOT_INITIALISED", "STATUS_OK", "STATUS_PROJECTION_FAILED",
    "STATUS_REACQUIRED", "STATUS_REJECTED", "STATUS_STATE_RESET", "STATUS_TIMESTAMP_FAULT",
    "ContinuousController", "Controller", "Measures", "ObserverEstimates",
]

Measures = Literal["position_yaw", "state"]


@runtime_checkable
class Controller(Protocol):
    """A sampled path-following controller ending in rotor forces.

    Attributes (read by ``simulate``; plain attributes or properties):
        path: the Path it follows (``simulate`` checks it is the flown path object).
        vehicle: the :class:`quadpath.flight.vehicle.Vehicle` model it uses (default plant).
        speed, g, l: V* (m/s), gravity (m/s^2) and the thrust saturation level of eq. 10.
        limit_forces: whether its forces are clipped to [0, Fmax] (default plant does the same).
        dt: sample period (s); None for a controller without one (continuous use only).
        measures: ``"position_yaw"``: ``step(t, x, y, z, yaw)`` with the yaw wrapped to
            (-pi, pi]; ``"state"``: ``step(t, state12)`` with the true plant state (12,).
        initialised: True once a valid sample fixed ``s`` (global search done).
        s: path parameter of the last step's closest point (meaningful when initialised).
        sigma: arc length flown along the path at the last valid sample (sigma(0) = 0).
        ext_sample: extension (ubar1, rho1, u2, rho2) of eq. 10 that the last forces came from.
    """

    path: Any
    vehicle: Any
    speed: float
    g: float
    l: float
    limit_forces: bool
    dt: float | None
    measures: Measures
    initialised: bool
    s: float
    sigma: float
    ext_sample: Sequence[float]

    def reset(self) -> None:
        """Back to the uninitialised state (``simulate`` calls it before flying)."""

    def step(self, t: float, *measurement: Any) -> tuple[Sequence[float], int]:
        """One sample: the measurement (see ``measures``) in, rotor forces (F1..F4) and a
        status code out."""

    def gains_summary(self) -> dict[str, Any]:
        """JSON-ready description of the gains (e.g. ``{"gamma": [...], "k": ..., "a": [...],
        "N": [...]}``), merged into ``SimulationResult.meta``."""


@runtime_checkable
class ObserverEstimates(Protocol):
    """A ``"position_yaw"`` controller that exposes the extended observer of the paper's
    output-feedback law (one per regulated output); the RotorPy adapter's attitude
    reconstruction reads it.

    Attributes:
        z: (4, 5) observer state after the last step: row i estimates xi~1..xi~4 of output i
            and the lumped disturbance (column 4).
    """

    z: Any


@runtime_checkable
class ContinuousController(Controller, Protocol):
    """A state-feedback controller that can also be evaluated inside the integrator
    (``simulate(mode="continuous")``): the extension is integrated with the plant."""

    def start(self, t: float, P: Sequence[float]) -> float:
        """Global search of ``s`` for position ``P`` (3,); sigma = 0, t0 = t. Returns s;
        ValueError when ``P`` has no regular closest point."""

    def control(self, t: float, x16: Sequence[float], s: float, sigma: float) -> list[float]:
        """Virtual control U (4,) at the extended state x16 with closest point s, arc length sigma."""

    def forces(self, x16: Sequence[float], U: Sequence[float]) -> Sequence[float]:
        """Rotor forces from the extension part of x16 and U (Statement 2)."""
