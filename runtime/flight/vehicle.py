"""Vehicle parameters, presets and the rotor-force mixing of eq. 4 and Statement 2.

The paper's mixing (eq. 4) maps rotor forces ``F = (F1, F2, F3, F4)`` to the virtual controls

    (u1, u2, u3, u4) = M A F - (g, 0, 0, 0),
    M = diag(1/m, C/rho, l_arm/J0, l_arm/Jpsi),
    A = [[1, 1, 1, 1], [1, -1, 1, -1], [-1, -1, 1, 1], [-1, 1, 1, -1]],

with ``u1 + g`` the specific thrust, ``u2 = phi''`` (yaw), ``u3 = theta''`` (pitch) and
``u4 = psi''`` (roll). Because ``A A^T = 4 I`` its inverse (Statement 2) is

    F = A^T M^-1 (u1 + g, u2, u3, u4) / 4.

Rotor numbering implied by A (body x forward, y left, z up; positive pitch tilts the thrust
towards +x, positive roll towards -y, see eq. 8): rotor 1 front-right, 2 front-left, 3 rear-left,
4 rear-right; rotors 1 and 3 turn the same way and positive ``F1 - F2 + F3 - F4`` accelerates the
yaw positively. ``l_arm`` is the moment arm about the pitch and roll axes (for an X frame the arm
length divided by sqrt 2). ``C_rho`` is the paper's C/rho: yaw angular acceleration per newton of
``F1 - F2 + F3 - F4``, i.e. (rotor torque/thrust ratio) / Izz, in rad s^-2 N^-1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from quadpath.paths.base import as_number

G = 9.81
"""Gravity (m s^-2), the project's default ``g``."""

MIXING = np.array(
    [[1.0, 1.0, 1.0, 1.0], [1.0, -1.0, 1.0, -1.0], [-1.0, -1.0, 1.0, 1.0], [-1.0, 1.0, 1.0, -1.0]]
)
"""The matrix A of eq. 4 (rows: thrust, yaw, pitch, roll)."""


@dataclass(frozen=True)
class Vehicle:
    """Rigid quadcopter parameters of eq. 4 (SI units).

    Attributes:
        m: mass (kg).
        l_arm: moment arm of the rotors about the pitch and roll axes (m).
        J0: pitch moment of inertia (kg m^2).
        Jpsi: roll moment of inertia (kg m^2).
        C_rho: yaw acceleration per newton of ``F1 - F2 + F3 - F4`` (rad s^-2 N^-1), the paper's C/rho.
        Fmax: optional upper limit of each rotor force (N); ``None`` means unlimited (forces may
            then also go negative).
        name: label used in metadata.
    """

    m: float
    l_arm: float
    J0: float
    Jpsi: float
    C_rho: float
    Fmax: float | None = None
    name: str = "custom"

    def __post_init__(self) -> None:
        for field in ("m", "l_arm", "J0", "Jpsi", "C_rho"):
            object.__setattr__(self, field, as_number(getattr(self, field), field, positive=True))
        if self.Fmax is not None:
            object.__setattr__(self, "Fmax", as_number(self.Fmax, "Fmax", positive=True))
        if not isinstance(self.name, str):
            raise ValueError(f"name: expected a string, got {self.name!r}")

    @property
    def M(self) -> np.ndarray:
        """The diagonal of M in eq. 4: (1/m, C/rho, l_arm/J0, l_arm/Jpsi)."""
        return np.array([1.0 / self.m, self.C_rho, self.l_arm / self.J0, self.l_arm / self.Jpsi])

    def hover_force(self, g: float = G) -> float:
        """Force of each rotor in hover, m g / 4 (N)."""
        return self.m * g / 4.0

    def thrust_to_weight(self, g: float = G) -> float | None:
        """4 Fmax / (m g), or None without a force limit."""
        return None if self.Fmax is None else 4.0 * self.Fmax / (self.m * g)

    def scaled(self, mass: float = 1.0, inertia: float = 1.0, yaw: float = 1.0) -> Vehicle:
        """Copy with m scaled by ``mass``, J0 and Jpsi by ``inertia`` and C_rho by ``yaw``.

        Used for parameter mismatch between the controller's model and the plant
        (:mod:`quadpath.flight.disturbances`). A yaw inertia scaled by c corresponds to ``yaw = 1/c``.
        """
        return replace(
            self,
            m=self.m * as_number(mass, "mass", positive=True),
            J0=self.J0 * as_number(inertia, "inertia", positive=True),
            Jpsi=self.Jpsi * as_number(inertia, "inertia", positive=True),
            C_rho=self.C_rho * as_number(yaw, "yaw", positive=True),
            name=f"{self.name} (scaled)",
        )


def crazyflie() -> Vehicle:
    """Crazyflie 2.x class vehicle, RotorPy 3.0.0's ``crazyflie_params``.

    m 0.030 kg, arm 0.043 m at 45 degrees (0.0304 m per axis), Ixx = Iyy = 1.43e-5 kg m^2,
    Izz = 2.89e-5 kg m^2, torque/thrust ratio k_m/k_eta = 0.0339 m, 0.144 N per rotor
    (thrust/weight 1.96).
    """
    return Vehicle(
        m=0.030, l_arm=0.0304, J0=1.43e-5, Jpsi=1.43e-5, C_rho=0.0339 / 2.89e-5, Fmax=0.144,
        name="crazyflie",
    )


def one_kg() -> Vehicle:
    """About 1 kg class vehicle (typical published parameters): m 1.2 kg, arm 0.16 m in an X frame
    (0.16/sqrt 2 m per axis), Ixx = Iyy = 0.0123, Izz = 0.0224 kg m^2, torque/thrust 0.0152 m,
    9.18 N per rotor (thrust/weight 3.1)."""
    return Vehicle(
        m=1.2, l_arm=0.16 / math.sqrt(2.0), J0=0.0123, Jpsi=0.0123, C_rho=0.0152 / 0.0224,
        Fmax=9.18, name="one_kg",
    )


PRESETS = {"crazyflie": crazyflie, "one_kg": one_kg}
"""Preset constructors by name."""


def preset(name: str) -> Vehicle:
    """Vehicle preset by name (``"crazyflie"`` or ``"one_kg"``)."""
    try:
        return PRESETS[name]()
    except (KeyError, TypeError):
        raise ValueError(f"vehicle: expected one of {sorted(PRESETS)}, got {name!r}") from None


class Mixing:
    """Eq. 4 and Statement 2 for one vehicle in scalar form (the controller step and the plant
    use this one; :func:`forces_to_controls` and :func:`controls_to_forces` wrap it for arrays)."""

    __slots__ = ("a_pitch", "a_roll", "c_rho", "inv_m", "m")

    def __init__(self, vehicle: Vehicle) -> None:
        self.m = vehicle.m
        self.inv_m = 1.0 / vehicle.m
        self.c_rho = vehicle.C_rho
        self.a_pitch = vehicle.l_arm / vehicle.J0
        self.a_roll = vehicle.l_arm / vehicle.Jpsi

    def controls(self, f1: float, f2: float, f3: float, f4: float
                 ) -> tuple[float, float, float, float]:
        """Eq. 4: ``(d, u2, u3, u4)`` with ``d = u1 + g = (F1 + F2 + F3 + F4) / m``."""
        return (
            (f1 + f2 + f3 + f4) * self.inv_m,
            self.c_rho * (f1 - f2 + f3 - f4),
            self.a_pitch * (-f1 - f2 + f3 + f4),
            self.a_roll * (-f1 + f2 + f3 - f4),
        )

    def forces(self, d: float, u2: float, u3: float, u4: float
               ) -> tuple[float, float, float, float]:
        """Statement 2: ``F = A^T M^-1 (d, u2, u3, u4) / 4`` with ``d = u1 + g``."""
        w0 = d * self.m
        w1 = u2 / self.c_rho
        w2 = u3 / self.a_pitch
        w3 = u4 / self.a_roll
        return ((w0 + w1 - w2 - w3) / 4.0, (w0 - w1 - w2 + w3) / 4.0,
                (w0 + w1 + w2 + w3) / 4.0, (w0 - w1 + w2 - w3) / 4.0)


def _four(name: str, value) -> list[float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (4,):
        raise ValueError(f"{name}: expected shape (4,), got {arr.shape}")
    return arr.tolist()


def forces_to_controls(vehicle: Vehicle, F, g: float = G) -> np.ndarray:
    """Eq. 4: (u1, u2, u3, u4) = M A F - (g, 0, 0, 0)."""
    d, u2, u3, u4 = Mixing(vehicle).controls(*_four("F", F))
    return np.array([d - g, u2, u3, u4])


def controls_to_forces(vehicle: Vehicle, u, g: float = G) -> np.ndarray:
    """Statement 2: F = A^T M^-1 (u1 + g, u2, u3, u4) / 4."""
    u1, u2, u3, u4 = _four("u", u)
    return np.array(Mixing(vehicle).forces(u1 + g, u2, u3, u4))
