"""The loop's bandwidth from the sensor's position noise: a tuning rule for the default gains
(beyond the paper; docs/robustness.md "1 mm of noise in calm air").

The observer gain k and the closed-loop poles trade the disturbance the law rejects against the
measurement noise it passes into the control. The default gains (k = 30, poles -4) are designed for
position noise of ``DESIGN_NOISE`` = 0.5 mm RMS (the Monte Carlo campaign's sensor). For a noisier
sensor the whole designed loop is slowed down by ``r``: observer ``k r`` and poles ``r`` times the
designed ones (``quadpath.control.tuning.default_gains(lam r, k r)``), a time scaling that keeps the observer's
separation from the poles. Measured (C engine, 1 mm noise, 8 seeds): the speed error the noise causes
grows like ``noise r^beta`` with beta = 1.1 on the circle and 1.6 on the figure-eight, whereas
lowering k alone leaves a floor set by the poles (figure-eight at k = 15, poles -4: 1.8..3.0 % of V*;
at k = 15, poles -2: 0.9..1.2 %). Holding the error at its design level on every path takes
``r = DESIGN_NOISE / noise`` (beta >= 1), never above 1 (a quieter sensor keeps the designed gains)
and never below ``R_MIN`` = 0.6: the slower loop also recovers more slowly from faults, and with 1 mm
of noise the fault matrix's 5 s recovery (teleport 1 m, measurement offset 0.5 m) takes 4.1..4.7 s at
r = 0.6 and 4.9..5.7 s at r = 1/2 (1.9..2.4 s at r = 1), while the figure-eight's 2 % speed bound holds
at 0.6 on 24 of 24 noise seeds (worst 1.86 %).

The rule is static: the gains are chosen once from the declared noise, as a Kalman filter takes
its measurement covariance. Switching the gains in flight from an online noise estimate was tried
and dropped: the k = 30 estimates of a noisy measurement carry large, gain-specific noise in the
higher states (the lumped estimate's k^5 a5), and the same states under another gain's tables make
a transient (figure-eight, 1 m/s, 1 mm: one switch from k = 30 to 25.2 put the vehicle 5.5 cm off
the path; noise-free, the same switch 0.3 mm).
"""

from __future__ import annotations

import math

DESIGN_NOISE = 5.0e-4  # m RMS: the position noise the default gains are designed for
R_MIN = 0.6  # the slowest scaling


def bandwidth_scale(noise: float, design_noise: float = DESIGN_NOISE) -> float:
    """``r = min(1, max(R_MIN, design_noise / noise))`` for a sensor of position noise ``noise`` (m RMS)."""
    try:
        v = float(noise)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and v >= 0.0):
        raise ValueError(f"sensor_noise: expected a position noise RMS >= 0 in m, got {noise!r}")
    if v <= design_noise:
        return 1.0
    return max(R_MIN, design_noise / v)

