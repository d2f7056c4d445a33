"""Disturbances: external force and wind, parameter mismatch, measurement noise.

None of these is in the paper's model (eqs. 4, 8); they test the robustness the paper claims
for the observer-based output-feedback law.

Time profiles (world-frame 3-vectors of t): :class:`Constant`, :class:`Step`, :class:`Sinusoid`,
:class:`Gust` (seeded random, first-order filtered noise, piecewise linear in t so that it is a
deterministic function of time inside an RK4 step).

Forces on the plant (``f(t, P, V) -> (fx, fy, fz)`` in N, see :mod:`quadpath.flight.plant`):
:class:`ForceDisturbance` (a profile in N) and :class:`Wind` (a profile of wind velocity in m/s
acting through linear drag, ``f = drag (w(t) - V)``); :func:`combine` adds several.

Parameter mismatch: :class:`ParameterMismatch` scales the plant's mass and inertia relative to
the controller's model. Measurement noise: :class:`MeasurementNoise` adds seeded Gaussian noise
to the measured x, y, z and yaw.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from quadpath.flight.vehicle import Vehicle

Vector3 = tuple[float, float, float]


def _vec3(name: str, value) -> Vector3:
    a = np.asarray(value, dtype=float)
    if a.shape == ():
        raise ValueError(f"{name}: expected a 3-vector, got a scalar {value!r}")
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected a finite 3-vector, got {value!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


def _nonneg(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}") from None
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
    return v


class Constant:
    """``p(t) = value``."""

    def __init__(self, value: Sequence[float]) -> None:
        self.value = _vec3("value", value)

    def __call__(self, t: float) -> Vector3:
        return self.value


class Step:
    """``p(t) = before`` for ``t < t_step``, ``value`` from ``t_step`` on."""

    def __init__(self, value: Sequence[float], t_step: float, before: Sequence[float] = (0, 0, 0)):
        self.value = _vec3("value", value)
        self.before = _vec3("before", before)
        self.t_step = _nonneg("t_step", t_step)

    def __call__(self, t: float) -> Vector3:
        return self.value if t >= self.t_step else self.before


class Sinusoid:
    """``p(t) = offset + amplitude sin(2 pi frequency t + phase)`` (frequency in Hz)."""

    def __init__(self, amplitude: Sequence[float], frequency: float, phase: float = 0.0,
                 offset: Sequence[float] = (0, 0, 0)) -> None:
        self.amplitude = _vec3("amplitude", amplitude)
        self.offset = _vec3("offset", offset)
        self.omega = 2.0 * math.pi * _nonneg("frequency", frequency)
        if not math.isfinite(float(phase)):
            raise ValueError(f"phase: expected a finite number, got {phase!r}")
        self.phase = float(phase)

    def __call__(self, t: float) -> Vector3:
        s = math.sin(self.omega * t + self.phase)
        a, o = self.amplitude, self.offset
        return (o[0] + a[0] * s, o[1] + a[1] * s, o[2] + a[2] * s)


class Gust:
    """Seeded random gust: each axis is first-order filtered white noise (Ornstein-Uhlenbeck)
    with standard deviation ``std`` and correlation time ``tau``, sampled every ``dt`` on
    ``[0, duration]`` and linearly interpolated (held after ``duration``), plus ``mean``."""

    def __init__(self, std: Sequence[float], tau: float, duration: float, seed: int = 0,
                 dt: float = 0.01, mean: Sequence[float] = (0, 0, 0)) -> None:
        std3 = np.array(_vec3("std", std))
        if np.any(std3 < 0):
            raise ValueError(f"std: expected components >= 0, got {std!r}")
        tau = _nonneg("tau", tau)
        duration = _nonneg("duration", duration)
        dt = _nonneg("dt", dt)
        if tau <= 0 or dt <= 0:
            raise ValueError("tau, dt: expected positive numbers")
        self.mean = _vec3("mean", mean)
        self.dt = dt
        n = math.ceil(duration / dt) + 2
        rng = np.random.default_rng(seed)
        a = math.exp(-dt / tau)
        w = rng.standard_normal((n, 3)) * std3 * math.sqrt(1.0 - a * a)
        x0 = rng.standard_normal(3) * std3
        x = np.empty((n, 3))
        for j in range(3):  # x[i] = a x[i-1] + w[i], one axis at a time in Python floats
            xi = float(x0[j])
            column = [xi]
            for wi in w[1:, j].tolist():
                xi = a * xi + wi
                column.append(xi)
            x[:, j] = column
        self.samples = x + np.array(self.mean)
        """(n, 3) the gust at ``t = i dt`` (read-only)."""
        self.samples.flags.writeable = False
        self._samples = list(map(tuple, self.samples.tolist()))

    def __call__(self, t: float) -> Vector3:
        u = max(t, 0.0) / self.dt
        i = int(u)
        if i >= len(self._samples) - 1:
            return self._samples[-1]
        f = u - i
        a, b = self._samples[i], self._samples[i + 1]
        return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]))


Profile = Callable[[float], Vector3]


class ForceDisturbance:
    """External force ``f(t, P, V) = profile(t)`` in newtons (world frame)."""

    def __init__(self, profile: Profile) -> None:
        if not callable(profile):
            raise ValueError("profile: expected a callable t -> 3-vector")
        self.profile = profile

    def __call__(self, t: float, P: Sequence[float], V: Sequence[float]) -> Vector3:
        return self.profile(t)


class Wind:
    """Wind of velocity ``profile(t)`` (m/s) acting through linear drag:
    ``f = drag (w(t) - V)`` in newtons, ``drag`` in N s/m (isotropic)."""

    def __init__(self, profile: Profile, drag: float) -> None:
        if not callable(profile):
            raise ValueError("profile: expected a callable t -> 3-vector")
        self.profile = profile
        self.drag = _nonneg("drag", drag)

    def __call__(self, t: float, P: Sequence[float], V: Sequence[float]) -> Vector3:
        w = self.profile(t)
        c = self.drag
        return (c * (w[0] - V[0]), c * (w[1] - V[1]), c * (w[2] - V[2]))


def combine(*forces: Callable) -> Callable | None:
    """Sum of several force disturbances (None when given none)."""
    forces = tuple(f for f in forces if f is not None)
    if not forces:
        return None
    if len(forces) == 1:
        return forces[0]

    def total(t: float, P: Sequence[float], V: Sequence[float]) -> Vector3:
        fx = fy = fz = 0.0
        for f in forces:
            a, b, c = f(t, P, V)
            fx += a
            fy += b
            fz += c
        return (fx, fy, fz)

    total.parts = forces  # the entries, for engines that tabulate them (quadpath.flight.tables)
    return total


@dataclass(frozen=True)
class ParameterMismatch:
    """Plant parameters relative to the controller's model: ``m_plant = mass m_model``,
    ``J0, Jpsi`` scaled by ``inertia``, yaw inertia scaled by ``yaw_inertia``
    (so C/rho scaled by 1/yaw_inertia)."""

    mass: float = 1.0
    inertia: float = 1.0
    yaw_inertia: float = 1.0

    def __post_init__(self) -> None:
        for name in ("mass", "inertia", "yaw_inertia"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a positive finite scale factor, got {v!r}")

    def apply(self, model: Vehicle) -> Vehicle:
        """The plant's vehicle for the controller's model ``model``."""
        return model.scaled(mass=self.mass, inertia=self.inertia, yaw=1.0 / self.yaw_inertia)


class MeasurementNoise:
    """Seeded zero-mean Gaussian noise on the measured (x, y, z) (std ``position``, m) and
    yaw (std ``yaw``, rad)."""

    def __init__(self, position: float = 0.0, yaw: float = 0.0, seed: int = 0) -> None:
        self.position = _nonneg("position", position)
        self.yaw = _nonneg("yaw", yaw)
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._buf: list[float] = []

    def reset(self) -> None:
        """Restart the random sequence from the seed."""
        self._rng = np.random.default_rng(self.seed)
        self._buf = []

    def __call__(self, x: float, y: float, z: float, yaw: float) -> tuple[float, float, float, float]:
        if not self._buf:
            self._buf = self._rng.standard_normal(4 * 1024).tolist()
        b = self._buf
        nyaw, nz, ny, nx = b.pop(), b.pop(), b.pop(), b.pop()
        p = self.position
        return (x + p * nx, y + p * ny, z + p * nz, yaw + self.yaw * nyaw)
