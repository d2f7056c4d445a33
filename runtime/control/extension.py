"""The dynamic extension of Statement 1 (eq. 10) that both controllers act through:
``ubar1'' = v1``, ``u2'' = v2``, ``u3 = v3``, ``u4 = v4`` with ``u1 = l g tanh(ubar1 / (l g))``,
its exact zero-order-hold step and the rotor forces it commands (Statement 2, clipped to
``[0, Fmax]`` with rotor limits); plus the validation of the model arguments both share."""

from __future__ import annotations

import math
from collections.abc import Sequence

from quadpath.flight.vehicle import Mixing, Vehicle
from quadpath.paths.base import as_number


def check_model(path, vehicle, speed, g, l) -> tuple[float, float, float]:
    """The arguments every controller shares, validated: ``(speed, g, l)`` as floats."""
    if not (hasattr(path, "jet") and hasattr(path, "s_range")):
        raise ValueError("path: expected a quadpath.paths.base.Path")
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle: expected a quadpath.flight.vehicle.Vehicle, got {type(vehicle)}")
    speed = as_number(speed, "speed")
    g = as_number(g, "g", positive=True)
    l = as_number(l, "l")
    if not 0.0 < l < 1.0:
        raise ValueError(f"l: expected the thrust saturation level in (0, 1), got {l!r}")
    return speed, g, l


class ExtensionForces:
    """Rotor forces from the dynamic extension (eq. 10, ``u1 = l g tanh(ubar1 / (l g))``) by
    Statement 2 (:class:`quadpath.flight.vehicle.Mixing`) with the controller's model of the
    vehicle, plus the rotor limits."""

    def __init__(self, vehicle: Vehicle, g: float, l: float, limit_forces: bool) -> None:
        self._forces = Mixing(vehicle).forces
        self.fmax = vehicle.Fmax if limit_forces else None
        self.g = g
        self.lg = l * g

    def forces(self, u1: float, u2: float, u3: float, u4: float) -> tuple[float, float, float, float]:
        """``F = A^T M^-1 (u1 + g, u2, u3, u4) / 4``, clipped to [0, Fmax] (NaN -> 0)."""
        F = self._forces(u1 + self.g, u2, u3, u4)
        fmax = self.fmax
        if fmax is None:
            return F
        f1, f2, f3, f4 = F
        return (min(f1, fmax) if f1 >= 0.0 else 0.0, min(f2, fmax) if f2 >= 0.0 else 0.0,
                min(f3, fmax) if f3 >= 0.0 else 0.0, min(f4, fmax) if f4 >= 0.0 else 0.0)

    def from_extension(self, ext: Sequence[float], u3: float, u4: float) -> tuple:
        """Forces from the extension state (ubar1, rho1, u2, rho2) and u3 = v3, u4 = v4."""
        return self.forces(self.lg * math.tanh(ext[0] / self.lg), ext[2], u3, u4)


def propagate_extension(ext: list[float], v1: float, v2: float, dt: float) -> None:
    """Exact zero-order-hold update of the double integrators of eq. 10 (step 9)."""
    ext[0] += ext[1] * dt + v1 * dt * dt / 2.0
    ext[1] += v1 * dt
    ext[2] += ext[3] * dt + v2 * dt * dt / 2.0
    ext[3] += v2 * dt
