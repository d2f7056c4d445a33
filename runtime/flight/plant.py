"""The quadcopter plant of eqs. 4 and 8 driven by rotor forces, and a fixed-step RK4 integrator.

State (12, SI, rad): ``(x, y, z, vx, vy, vz, phi, theta, psi, phi', theta', psi')`` with
phi = yaw, theta = pitch, psi = roll (docs/architecture.md).

    P' = V
    V' = r(Theta) (F1 + F2 + F3 + F4) / m - (0, 0, g) + f_ext(t, P, V) / m          (eq. 8)
    r  = (c_phi s_th c_psi + s_phi s_psi, s_phi s_th c_psi - c_phi s_psi, c_th c_psi)
    (phi'', theta'', psi'') = (u2, u3, u4) from the mixing of eq. 4 (quadpath.flight.vehicle)

``f_ext`` is an optional external force in newtons (wind, gusts: :mod:`quadpath.flight.disturbances`).
With ``limit_forces`` and a vehicle ``Fmax`` each commanded rotor force is clipped to
``[0, Fmax]`` before it acts. The arithmetic is scalar Python (``math``), not numpy, so that one
RK4 step costs a few microseconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from quadpath.flight.vehicle import G, Mixing, Vehicle

ExternalForce = Callable[[float, Sequence[float], Sequence[float]], tuple[float, float, float]]
"""``f(t, P, V) -> (fx, fy, fz)`` in newtons, world frame."""

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "yaw", "pitch", "roll",
               "yaw_rate", "pitch_rate", "roll_rate")


class Plant:
    """Eqs. 4 and 8 with rotor forces as input.

    Args:
        vehicle: the plant's true parameters (may differ from the controller's model).
        g: gravity (m s^-2).
        limit_forces: clip each rotor force to [0, vehicle.Fmax] when the vehicle has Fmax.
        external_force: optional ``f(t, P, V) -> (fx, fy, fz)`` in N.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        g: float = G,
        limit_forces: bool = True,
        external_force: ExternalForce | None = None,
    ) -> None:
        if not isinstance(vehicle, Vehicle):
            raise ValueError(f"vehicle: expected a quadpath.flight.vehicle.Vehicle, got {type(vehicle)}")
        if not (isinstance(g, (int, float)) and math.isfinite(g) and g > 0):
            raise ValueError(f"g: expected a positive finite number, got {g!r}")
        if external_force is not None and not callable(external_force):
            raise ValueError("external_force: expected a callable f(t, P, V) -> (fx, fy, fz)")
        self.vehicle = vehicle
        self.g = float(g)
        self.fmax = vehicle.Fmax if limit_forces else None
        self.external_force = external_force
        self.mixing = Mixing(vehicle)  # eq. 4 for this vehicle (also read by the C flight engine)
        self._inv_m = self.mixing.inv_m

    def clip(self, F: Sequence[float]) -> tuple[float, float, float, float]:
        """Rotor forces after the per-rotor limits [0, Fmax] (unchanged without limits), as Python
        floats (numpy scalars, e.g. from an array of forces, would make every plant operation a
        numpy one: the same numbers, several times slower)."""
        f1, f2, f3, f4 = F
        f1, f2, f3, f4 = float(f1), float(f2), float(f3), float(f4)
        fmax = self.fmax
        if fmax is None:
            return (f1, f2, f3, f4)
        # 0 below 0, Fmax above Fmax, NaN through (as min(max(f, 0), Fmax) and qp_plant_clip)
        return (0.0 if f1 < 0.0 else min(f1, fmax), 0.0 if f2 < 0.0 else min(f2, fmax),
                0.0 if f3 < 0.0 else min(f3, fmax), 0.0 if f4 < 0.0 else min(f4, fmax))

    def accelerations(self, F: Sequence[float]) -> tuple[float, float, float, float]:
        """(d, u2, u3, u4) of eq. 4 for already-limited forces; d = u1 + g = sum(F)/m."""
        return self.mixing.controls(*F)

    def derivative(self, t: float, state: Sequence[float], F: Sequence[float]) -> list[float]:
        """State derivative (eqs. 4, 8) for already-limited forces F."""
        return self._derivative(t, state, self.accelerations(F))

    def _derivative(self, t: float, s: Sequence[float], acc: tuple) -> list[float]:
        d, u2, u3, u4 = acc
        cph = math.cos(s[6])
        sph = math.sin(s[6])
        cth = math.cos(s[7])
        sth = math.sin(s[7])
        cps = math.cos(s[8])
        sps = math.sin(s[8])
        ax = (cph * sth * cps + sph * sps) * d
        ay = (sph * sth * cps - cph * sps) * d
        az = cth * cps * d - self.g
        if self.external_force is not None:
            fx, fy, fz = self.external_force(t, s[0:3], s[3:6])
            ax += fx * self._inv_m
            ay += fy * self._inv_m
            az += fz * self._inv_m
        return [s[3], s[4], s[5], ax, ay, az, s[9], s[10], s[11], u2, u3, u4]

    def step(self, t: float, state: Sequence[float], F: Sequence[float], h: float) -> list[float]:
        """One classical RK4 step of length h with the rotor forces F held (clipped first)."""
        return self.steps(t, state, F, h, 1)

    def steps(self, t: float, state: Sequence[float], F: Sequence[float], h: float,
              n: int) -> list[float]:
        """``n`` RK4 steps of length h from time t with the rotor forces F held (zero-order
        hold; clipped once).

        The classical RK4 written out for eqs. 4 and 8: with F held the angular accelerations
        (u2, u3, u4) are constant, so the stage angles and rates are explicit and only the
        thrust direction is evaluated per stage (same stages as :meth:`derivative` would give).
        A deliberate twin of :meth:`steps_generic` (this one is the fast path; tests compare them).
        """
        d, u2, u3, u4 = self.accelerations(self.clip(F))
        g = self.g
        ext = self.external_force
        inv_m = self._inv_m
        cos, sin = math.cos, math.sin
        h2 = 0.5 * h
        h6 = h / 6.0
        x, y, z, vx, vy, vz, ph, th, ps, wph, wth, wps = state

        def acc(ph, th, ps):
            cph, sph, cth, sth, cps, sps = cos(ph), sin(ph), cos(th), sin(th), cos(ps), sin(ps)
            return ((cph * sth * cps + sph * sps) * d, (sph * sth * cps - cph * sps) * d,
                    cth * cps * d - g)

        for i in range(n):
            ti = t + i * h
            # stage rates (constant angular accelerations): w2 = w3 = w + h/2 u, w4 = w + h u
            wph2, wth2, wps2 = wph + h2 * u2, wth + h2 * u3, wps + h2 * u4
            ax1, ay1, az1 = acc(ph, th, ps)
            ax2, ay2, az2 = acc(ph + h2 * wph, th + h2 * wth, ps + h2 * wps)
            ax3, ay3, az3 = acc(ph + h2 * wph2, th + h2 * wth2, ps + h2 * wps2)
            ax4, ay4, az4 = acc(ph + h * wph2, th + h * wth2, ps + h * wps2)
            if ext is not None:
                fx, fy, fz = ext(ti, (x, y, z), (vx, vy, vz))
                ax1, ay1, az1 = ax1 + fx * inv_m, ay1 + fy * inv_m, az1 + fz * inv_m
                vx2, vy2, vz2 = vx + h2 * ax1, vy + h2 * ay1, vz + h2 * az1
                fx, fy, fz = ext(ti + h2, (x + h2 * vx, y + h2 * vy, z + h2 * vz), (vx2, vy2, vz2))
                ax2, ay2, az2 = ax2 + fx * inv_m, ay2 + fy * inv_m, az2 + fz * inv_m
                vx3, vy3, vz3 = vx + h2 * ax2, vy + h2 * ay2, vz + h2 * az2
                fx, fy, fz = ext(ti + h2, (x + h2 * vx2, y + h2 * vy2, z + h2 * vz2), (vx3, vy3, vz3))
                ax3, ay3, az3 = ax3 + fx * inv_m, ay3 + fy * inv_m, az3 + fz * inv_m
                vx4, vy4, vz4 = vx + h * ax3, vy + h * ay3, vz + h * az3
                fx, fy, fz = ext(ti + h, (x + h * vx3, y + h * vy3, z + h * vz3), (vx4, vy4, vz4))
                ax4, ay4, az4 = ax4 + fx * inv_m, ay4 + fy * inv_m, az4 + fz * inv_m
            else:
                vx2, vy2, vz2 = vx + h2 * ax1, vy + h2 * ay1, vz + h2 * az1
                vx3, vy3, vz3 = vx + h2 * ax2, vy + h2 * ay2, vz + h2 * az2
                vx4, vy4, vz4 = vx + h * ax3, vy + h * ay3, vz + h * az3
            x += h6 * (vx + 2.0 * (vx2 + vx3) + vx4)
            y += h6 * (vy + 2.0 * (vy2 + vy3) + vy4)
            z += h6 * (vz + 2.0 * (vz2 + vz3) + vz4)
            vx += h6 * (ax1 + 2.0 * (ax2 + ax3) + ax4)
            vy += h6 * (ay1 + 2.0 * (ay2 + ay3) + ay4)
            vz += h6 * (az1 + 2.0 * (az2 + az3) + az4)
            ph += h6 * (wph + 2.0 * (wph2 + wph2) + (wph + h * u2))
            th += h6 * (wth + 2.0 * (wth2 + wth2) + (wth + h * u3))
            ps += h6 * (wps + 2.0 * (wps2 + wps2) + (wps + h * u4))
            wph += h6 * (u2 + 2.0 * (u2 + u2) + u2)
            wth += h6 * (u3 + 2.0 * (u3 + u3) + u3)
            wps += h6 * (u4 + 2.0 * (u4 + u4) + u4)
        return [x, y, z, vx, vy, vz, ph, th, ps, wph, wth, wps]

    def steps_generic(self, t: float, state: Sequence[float], F: Sequence[float], h: float,
                      n: int) -> list[float]:
        """:meth:`steps` through the generic :meth:`derivative`: its deliberate twin, the reference
        the tests compare it with."""
        acc = self.accelerations(self.clip(F))
        f = self._derivative
        h2 = 0.5 * h
        h6 = h / 6.0
        x = list(state)
        for i in range(n):
            ti = t + i * h
            k1 = f(ti, x, acc)
            k2 = f(ti + h2, [a + h2 * b for a, b in zip(x, k1)], acc)
            k3 = f(ti + h2, [a + h2 * b for a, b in zip(x, k2)], acc)
            k4 = f(ti + h, [a + h * b for a, b in zip(x, k3)], acc)
            x = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
        return x


def hover_state(x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> list[float]:
    """A state at rest, level, at the given position and yaw."""
    return [float(x), float(y), float(z), 0.0, 0.0, 0.0, float(yaw), 0.0, 0.0, 0.0, 0.0, 0.0]
