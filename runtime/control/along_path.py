"""The along-path channel's own gains (R15, beyond the paper): a faster disturbance estimate for
the speed criterion of objective (5), where the vehicle's rotors can afford the noise it costs.

Every miss of the Monte Carlo campaign's objective (5) is its speed criterion |sigma' - V*| <= 2 % V*
under a random gust (docs/robustness.md "The gust and objective (5)'s speed criterion"). The speed is
the along-path channel's xi^2 alone, so that channel gets its own observer polynomial ``a_s`` (at
the same k) and closed-loop polynomial ``gamma_s``; the cross-track and yaw channels keep the paper's
``(p + 1)^5`` and poles -4, which hold the inertia range and the attitude-rate noise. The gust
design ``GUST_A``, ``GUST_GAMMA`` is design 0 of ``bench.gust_limit.retuned_gains`` (``python -m
bench.gust_limit --retune``): the speed-error RMS under the gust and 0.5 mm of noise minimised in
the linearised loop at the noise cost of ``(p + 1)^5`` at k = 40 (closed-loop poles -2 +- 1.10j,
-2 +- 0.73j).

The cost is the rotor-force fluctuation the measurement noise drives through the channel's input
v1 (the snap of the position; through the attitude on a horizontal path, eq. 4):
``dF / (m g / 4) = v J0 / (l_arm m g^2)`` RMS per rotor, with ``v`` the stationary RMS of v1 for
the declared noise (:func:`snap_noise`, the sampled linear loop with b = b0). At 0.5 mm the gust
design costs 7.5 % of hover on the Crazyflie and 43 % on the 1 kg preset (the law: 2.8 % and
15.9 %); the design is taken when its cost is within ``ROTOR_NOISE_BUDGET`` (20 %), judged at the
declared noise but never below the design noise 0.5 mm, else the channel keeps the law's gains.

In flight the gust design is an addition to the law, scheduled (docs/architecture.md steps 6 and 7f):
the law's observer stays ``z[0]`` (the lag the inertia estimate regresses: the gust design's own lag
biased beta, x0.5 read 2.21) and every robust mode (gate, blind flight, re-acquisition, re-sync) runs on
it; the gust design's along-path observer runs beside it (``dz_gust``), and the along-path control moves
from the law's to the gust design's over ``AP_RAMP`` once ``AP_START`` has passed after the first sample
or a rejoin, on good samples with no hold or re-sync, while the inertia estimate says the model holds
(``|beta - 1| <= AP_BAND``); anything else flies the law's alone. Flown from the start, the gust design
diverged on inertia x0.5 .. x3 with 0.1-0.5 mm of noise before beta had moved (the coupled channels no
longer share one gain-ratio window); with beta at 0.5 the rotor-force noise it drives is twice the
model's; with it as ``z[0]`` the fault sweep failed 186-191 of 5040 flights against the law's 154
(circle-disturbed diverging after dropouts and teleports).
"""

from __future__ import annotations

import math

import numpy as np
from quadpath.control.bandwidth import DESIGN_NOISE
from quadpath.control.observer import discretize_foh
from quadpath.flight.vehicle import G, Vehicle
from scipy.linalg import expm, solve_discrete_lyapunov

GUST_A = (7.211762014592784, 19.73022534233827, 29.604997260479976, 20.86665378595484, 9.47153603992202)
GUST_GAMMA = (23.72993546919208, 39.10220834896084, 25.795707225356033, 8.007477904195897)
ROTOR_NOISE_BUDGET = 0.2  # RMS rotor-force fluctuation from the noise, fraction of the hover force per rotor


def snap_noise(a, k: float, gamma, dt: float) -> float:
    """Stationary RMS of one channel's input v (m s^-4) per m RMS of white measurement noise: the
    sampled loop of a chain of four integrators (v held over the sample), the observer's
    first-order-hold tables (step 6) and ``v = -z5 - g1 y - g2 z2 - g3 z3 - g4 z4`` (eq. 21 on the
    estimates, b = b0); inf when that loop is unstable."""
    Ad, By0, By1, Bu = discretize_foh(a, k, dt)
    g1, g2, g3, g4 = (float(v) for v in gamma)
    M = np.zeros((5, 5))
    M[np.arange(4), np.arange(1, 5)] = 1.0
    E = expm(M * dt)
    Phi, Gam = E[:4, :4], E[:4, 4]
    # S = (x1..x4, z1..z5, y, v); input: the noise n of y
    n = 11
    F = np.zeros((n, n))
    Gn = np.zeros(n)
    F[:4, :4], F[:4, 10] = Phi, Gam
    F[9] = F[0]  # y_{k+1} = x1_{k+1} + n_{k+1}
    Gn[9] = 1.0
    F[4:9, 4:9] = Ad
    F[4:9, 9] += By0
    F[4:9, 10] += Bu
    F[4:9] += np.outer(By1, F[9])
    Gn[4:9] += By1 * Gn[9]
    c = np.zeros(n)
    c[8], c[9], c[5], c[6], c[7] = -1.0, -g1, -g2, -g3, -g4
    F[10], Gn[10] = c @ F, c @ Gn
    if np.max(np.abs(np.linalg.eigvals(F))) >= 1.0:
        return math.inf
    P = solve_discrete_lyapunov(F, np.outer(Gn, Gn))
    return math.sqrt(P[10, 10])


def rotor_noise(vehicle: Vehicle, v_rms: float, g: float = G) -> float:
    """RMS rotor-force fluctuation per rotor, as a fraction of the hover force ``m g / 4``, of a
    horizontal channel's input v of RMS ``v_rms`` (m s^-4): attitude acceleration v / g, torque
    J0 v / g shared by a rotor pair over the arm."""
    return v_rms * vehicle.J0 / (vehicle.l_arm * vehicle.m * g * g)


def along_path_gains(vehicle: Vehicle, noise: float, r: float, k: float, dt: float,
                     g: float = G) -> tuple[tuple | None, tuple | None, float]:
    """``(a_s, gamma_s, cost)`` for the default gains at bandwidth scale ``r`` (observer ``k``
    already scaled, :mod:`quadpath.control.bandwidth`): the gust design when the sensor is the one
    it was designed for (``r = 1``: at most 0.5 mm declared) and its rotor-force cost
    (:func:`rotor_noise` at ``max(noise, DESIGN_NOISE)``) is within ``ROTOR_NOISE_BUDGET``, else
    ``(None, None, cost)``: the law's gains (a noisier sensor slows the whole loop by ``r``; the gust
    design scaled by ``r = 0.6`` diverged after a 3 s dropout and a 0.5 m measurement offset with
    1 mm of noise, where the law recovers)."""
    g1, g2, g3, g4 = GUST_GAMMA
    gamma_s = (g1 * r**4, g2 * r**3, g3 * r**2, g4 * r)
    cost = rotor_noise(vehicle, max(float(noise), DESIGN_NOISE) * snap_noise(GUST_A, k, gamma_s, dt), g)
    if r == 1.0 and cost <= ROTOR_NOISE_BUDGET:
        return GUST_A, gamma_s, cost
    return None, None, cost
