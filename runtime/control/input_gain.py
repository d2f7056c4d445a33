"""The observer's input gain b0 at the reference flight state, the hover-thrust estimate it is
scaled by, and Statement 1's default level l (beyond the paper).

The paper takes ``b0 = b`` on the path, level, at hover thrust. The sampled observer loop is
stable only while the eigenvalues ``c`` of ``b b0^-1`` stay inside a window (0.513 .. 1.803 for
the default gains, tests/test_robust_flight.py): at +30 % mass the thrust channel's
``sech^2(ubar1 / (l g)) / mu`` leaves it, tilted flight at 3 m/s rotates it, 1 m off the path the
tube factor leaves it. ``b0`` is therefore the generated normal form's ``b`` at the state the
reference flight needs (attitude and thrust for the path's acceleration at the reference speed, at
the measured position and yaw), divided by the estimated hover-thrust ratio ``mu``
(docs/architecture.md "Observer-based controller step", steps 7a and 7d).

Inertia mismatch scales the attitude columns' ``c`` by 1/factor, so x0.5 .. x3 (c from 2 to 0.33)
cannot fit that window with any fixed ``b0``. :class:`AttitudeGainEstimate` (optional, step 9b)
estimates the factor online and scales the attitude columns by it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from quadpath.control.linalg import clamp, finite
from quadpath.derive.contract import DIMENSIONS, ROBUST
from quadpath.flight.vehicle import G, Vehicle

TAU_H = ROBUST["TAU_H"][0]
MU_MIN = ROBUST["MU_MIN"][0]
MU_MAX = ROBUST["MU_MAX"][0]
SECH2_MIN = ROBUST["SECH2_MIN"][0]
_TMAX = math.sqrt(1 - SECH2_MIN)

# Default l = min(L_TW_FACTOR T/W - 1, L_MAX): (1 + l) g must stay below about 0.87 of the rotors'
# thrust to leave room for the attitude torques (l = 0.9 clipped the Crazyflie's rotors at 3 m/s);
# l = 0.7 is the largest level measured to pass the mass range +-40 % and the speed targets.
L_TW_FACTOR = 0.87
L_MAX = 0.7
L_MIN = 0.2


def default_level(vehicle: Vehicle, g: float = G) -> float:
    """Statement 1's level ``l`` from the vehicle's thrust/weight: ``min(0.87 T/W - 1, 0.7)``
    (0.7 for both presets; 0.7 without a force limit)."""
    tw = vehicle.thrust_to_weight(g)
    if tw is None:
        return L_MAX
    l = min(L_TW_FACTOR * tw - 1.0, L_MAX)
    if not l >= L_MIN:
        raise ValueError(f"l: the vehicle's thrust/weight {tw:.3g} leaves no thrust margin for the default level "
                         f"(needs T/W >= {(1 + L_MIN) / L_TW_FACTOR:.3g}); give l explicitly")
    return l


class HoverEstimate:
    """``d_f``: the specific thrust ``d = l g tanh(ubar1 / (l g)) + g`` scaled to level flight,
    ``g d / dn`` with ``dn`` the specific thrust the reference flight needs (:func:`reference_thrust`),
    low-passed with ``TAU_H``; ``mu = d_f / g`` (clamped) estimates the plant's mass over the
    model's (step 7a). Without the scaling mu would also absorb the tilt of a turn, which b0 then
    counts twice (circle R 1.5 m at 3.3 m/s: sech^2 floored, gain ratio 2.2, a growing thrust
    oscillation)."""

    def __init__(self, g: float, l: float, dt: float) -> None:
        self.g, self.lg, self.kh = g, l * g, dt / TAU_H
        self.reset()

    def reset(self) -> None:
        self.d_f = self.g

    def update(self, ubar1: float, dn: float) -> float:
        """One sample with the extension's ``ubar1`` before its update and the reference flight's
        ``dn``; returns ``mu``."""
        d = self.lg * math.tanh(ubar1 / self.lg) + self.g
        self.d_f = self.d_f + self.kh * (self.g * (d / dn) - self.d_f)
        return clamp(self.d_f / self.g, MU_MIN, MU_MAX)


def reference_thrust(jet: Sequence[float], vr: float, ar: float, g: float) -> tuple[float, float, float, float]:
    """``f = ar T + vr^2 d^2 eta / d sigma^2 + (0, 0, g)``, the specific force the reference flight
    needs at the jet's point, and ``dn = |f|`` (step 7a)."""
    sp2 = jet[3] * jet[3] + jet[4] * jet[4] + jet[5] * jet[5]
    sp = math.sqrt(sp2)
    cd = (jet[3] * jet[6] + jet[4] * jet[7] + jet[5] * jet[8]) / sp2
    vv = vr * vr
    f0 = ar * (jet[3] / sp) + vv * ((jet[6] - cd * jet[3]) / sp2)
    f1 = ar * (jet[4] / sp) + vv * ((jet[7] - cd * jet[4]) / sp2)
    f2 = ar * (jet[5] / sp) + vv * ((jet[8] - cd * jet[5]) / sp2) + g
    return f0, f1, f2, math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)


def reference_state(P: Sequence[float], yaw: float, f: Sequence[float], mu: float, g: float,
                    lg: float) -> list[float]:
    """The extended state x (16) of step 7d: at ``P`` and ``yaw``, the attitude along ``f =
    (f0, f1, f2, dn)`` of :func:`reference_thrust` and the model thrust ``mu dn``, its ``sech^2``
    floored at ``SECH2_MIN``; velocities, rates and rho1, u2, rho2 zero (b does not depend on them)."""
    f0, f1, f2, dn = f
    cy, sy = math.cos(yaw), math.sin(yaw)
    bx = (cy * f0 + sy * f1) / dn
    by = (-sy * f0 + cy * f1) / dn
    bz = f2 / dn
    psi = -math.asin(clamp(by, -1.0, 1.0))
    theta = math.atan2(bx, bz)
    th = clamp((mu * dn - g) / lg, -_TMAX, _TMAX)
    ub = lg * math.atanh(th)
    return [P[0], P[1], P[2], 0.0, 0.0, 0.0, yaw, theta, psi, 0.0, 0.0, 0.0, ub, 0.0, 0.0, 0.0]


def scale_columns(b_ref: Sequence[float], mu: float, beta: float = 1.0) -> list[float] | None:
    """``b0`` from ``b_ref`` (column-major): columns 0, 2, 3 times ``1 / mu``, then the attitude
    columns 1, 2, 3 times ``beta`` (:class:`AttitudeGainEstimate`; 1 leaves them bit for bit);
    None when an entry is not finite (the caller falls back to the nominal b0)."""
    im = 1 / mu
    b0 = [v * im for v in b_ref[0:4]] + list(b_ref[4:8]) + [v * im for v in b_ref[8:16]]
    if beta != 1.0:  # the estimate is off (or at 1): skip the pass on the step's hot path
        b0 = [v if i < 4 else v * beta for i, v in enumerate(b0)]
    return b0 if finite(b0) else None


# Attitude input-gain estimate (step 9b, beyond the paper; the C twin: qp_inertia_estimate)
BETA_MIN = ROBUST["BETA_MIN"][0]
BETA_MAX = ROBUST["BETA_MAX"][0]
TAU_HP = ROBUST["TAU_HP"][0]  # s, second-order washout of the regression (removes the path's slow lumped terms)
TAU_LP = ROBUST["TAU_LP"][0]  # s, third-order low-pass after the washout (keeps the observer's noise out of Y)
TAU_W = ROBUST["TAU_W"][0]  # s, exponential window of the least squares
TAU_B = ROBUST["TAU_B"][0]  # s, low-pass of beta towards the least-squares value
X_MIN = ROBUST["X_MIN"][0]  # (rad/s^2)^2, excitation floor of the window: below it beta is frozen
RHO2_MIN = ROBUST["RHO2_MIN"][0]  # correlation gate: below it Y is not the input gain's signature
RHO2_DOWN = ROBUST["RHO2_DOWN"][0]  # the gate of a move down (what biases the slope biases it up)
_LAGS = 5
_LOWPASS = DIMENSIONS["LOWPASS"][0]


class AttitudeGainEstimate:
    """``beta``: the plant's attitude input gain over the model's (1 / the inertia factor), one
    number for the yaw, pitch and roll inputs U1..U3, estimated online from what the observer law
    has (step 9b).

    With ``b0``'s attitude columns scaled by ``beta`` and the plant's gain ``g`` times the model's,
    the lumped-term estimate carries ``(g - beta) b0 U`` seen through the observer's lag ``G``
    (``1 / (1 + s/k)^5`` for ``a = (p + 1)^5``). So in input coordinates
    ``Y = beta (b0^-1 z5)_j + G[beta U_j] = g G[U_j] + (the path's lumped term)``: ``g`` is the
    least-squares slope of ``Y`` on ``phi = G[U_j]`` after a second-order washout (``TAU_HP``)
    that removes the slow path terms and a third-order low-pass (``TAU_LP``) that removes the
    observer's amplified measurement noise (``z5`` carries it almost unfiltered: 0.1 mm of noise
    held the squared correlation near 0.01 and beta frozen at 1 while inertia x2 diverged; the
    same filter on both sides keeps the slope), pooled over the three inputs, windowed with ``TAU_W``; ``beta``
    follows it (``TAU_B``) projected into ``[BETA_MIN, BETA_MAX]``, and is frozen while the window's
    excitation ``sum phi^2`` is below ``X_MIN`` (calm flight: no drift) or its squared correlation
    ``sxy^2 / (sxx syy)`` is below ``RHO2_MIN`` (a move up) or ``RHO2_DOWN`` (a move down): a force
    disturbance or measurement noise that the attitude inputs cancel makes ``U`` correlate with the path
    term, which biased beta upwards (3 m/s gust on the circle: 2.1, the flight diverged); such ``Y`` is not
    explained by ``phi``. The bias is upwards only, so a move down has the looser gate (inertia x2, x3
    start outside the loop's window and must move down under noise; not looser than 0.85: a motor lag the
    model lacks reads as a lower gain, and on RotorPy's Crazyflie 0.7 let beta fall to 0.71 and the
    figure-eight's wind flight grow from 8 to 58 mm RMS). A model error of ``G``
    enters with ``g - beta`` only, so the fixed point ``beta = g`` does not depend on it."""

    def __init__(self, k: float, dt: float) -> None:
        self.ag = math.exp(-k * dt)
        self.ah, self.al, self.aw, self.ab = dt / TAU_HP, dt / TAU_LP, dt / TAU_W, dt / TAU_B
        self.reset()

    def reset(self) -> None:
        self.beta = 1.0
        self.phi = [[0.0] * 3 for _ in range(_LAGS)]  # G[U_j], five lags
        self.chi = [[0.0] * 3 for _ in range(_LAGS)]  # G[beta U_j]
        self.hp = [[0.0] * 6 for _ in range(2)]  # washout states of (Y, phi)
        self.lp = [[0.0] * 6 for _ in range(_LOWPASS)]  # low-pass states after the washout
        self.started = False
        self.sxy = self.sxx = self.syy = 0.0

    def state(self) -> list[float]:
        """Every internal number (for the non-finite state check)."""
        out = [self.beta, self.sxy, self.sxx, self.syy]
        for rows in (self.phi, self.chi, self.hp, self.lp):
            for row in rows:
                out.extend(row)
        return out

    def update(self, r: Sequence[float] | None, U: Sequence[float]) -> None:
        """One good sample: ``r = b0^-1 z5`` (z5 after step 6, b0 of step 7d; None if singular)
        and the step's ``U``; afterwards ``beta`` is the value for the next step's ``b0``."""
        beta = self.beta
        if r is not None:
            x = [beta * r[1] + self.chi[4][0], beta * r[2] + self.chi[4][1], beta * r[3] + self.chi[4][2],
                 self.phi[4][0], self.phi[4][1], self.phi[4][2]]
            hp0, hp1 = self.hp
            if not self.started:
                hp0[:] = x
                self.started = True
            ah, al = self.ah, self.al
            for i in range(6):
                hp0[i] = hp0[i] + ah * (x[i] - hp0[i])
                u = x[i] - hp0[i]
                hp1[i] = hp1[i] + ah * (u - hp1[i])
                x[i] = u - hp1[i]
                for stage in self.lp:
                    stage[i] = stage[i] + al * (x[i] - stage[i])
                    x[i] = stage[i]
            xy = (x[0] * x[3] + x[1] * x[4]) + x[2] * x[5]
            xx = (x[3] * x[3] + x[4] * x[4]) + x[5] * x[5]
            yy = (x[0] * x[0] + x[1] * x[1]) + x[2] * x[2]
            self.sxy = self.sxy + self.aw * (xy - self.sxy)
            self.sxx = self.sxx + self.aw * (xx - self.sxx)
            self.syy = self.syy + self.aw * (yy - self.syy)
        ag, bg = self.ag, 1.0 - self.ag
        for rows, scale in ((self.phi, 1.0), (self.chi, beta)):
            for i in range(_LAGS - 1, 0, -1):
                rows[i] = [ag * rows[i][j] + bg * rows[i - 1][j] for j in range(3)]
            rows[0] = [ag * rows[0][j] + bg * (scale * U[j + 1]) for j in range(3)]
        if r is not None and self.sxx > X_MIN:
            target = clamp(self.sxy / self.sxx, BETA_MIN, BETA_MAX)
            if self.sxy * self.sxy > (RHO2_DOWN if target < beta else RHO2_MIN) * (self.sxx * self.syy):
                self.beta = beta + self.ab * (target - beta)
