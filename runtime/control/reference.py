"""The feasible along-path reference and its speed governor (beyond the paper).

The paper's reference ``sigma*(t) = sigma(0) + V* t`` starts at full speed with the vehicle at
rest and reads the measurement's clock. Here the reference ``ref = (sigma*, sigma*', sigma*'',
sigma*''')`` is the state of a critically damped third-order filter ``(p + OMEGA_R)^3`` driven by
its snap from rest to the target speed ``v_t`` (times the rejoin factor, R13), advanced on the controller's own sample clock
(exact zero-order hold of the snap), so clock faults cannot reach it. The governor lowers ``v_t``
below V* ahead of curvature the vehicle's thrust/tilt envelope (``a_lat``) or its attitude
bandwidth (the heading-rate bound, per vehicle: ``R_MAX`` for the rigid vehicle of eq. 4, lower
behind a motor lag, :func:`quadpath.adapters.rotorpy.lag.lag_heading_rate`) cannot sustain (docs/architecture.md
"Observer-based controller step", steps 7b, 7c, 9).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from quadpath.derive.contract import ROBUST

OMEGA_R = ROBUST["OMEGA_R"][0]
A_LAT_MARGIN = ROBUST["A_LAT_MARGIN"][0]
R_MAX = ROBUST["R_MAX"][0]
LOOK = ROBUST["LOOK"][0]
GOV_SAMPLES = ROBUST["GOV_SAMPLES"][0]
GOV_EVERY = ROBUST["GOV_EVERY"][0]
GOV_HOLD = ROBUST["GOV_HOLD"][0]
REJOIN_D0 = ROBUST["REJOIN_D0"][0]
REJOIN_D1 = ROBUST["REJOIN_D1"][0]
REJOIN_POLE = ROBUST["REJOIN_POLE"][0]

_C3 = OMEGA_R * OMEGA_R * OMEGA_R
_C2 = 3 * OMEGA_R * OMEGA_R
_C1 = 3 * OMEGA_R


def rejoin_factor(e1: float, e2: float) -> float:
    """Step 7c, R13 (beyond the paper): the share of the governed target speed the reference is
    driven to, from the cross-track deviations ``(e1, e2)`` (m): 1 within ``REJOIN_D0`` of the path,
    0 beyond ``REJOIN_D1``, ``1 - smoothstep`` between. Far off a curved path the projection's rates
    are ``1 / (1 - kappa e)`` times the vehicle's and the exact linearization asks for the flight of
    the faster frame (a 0.3 m jump inward on the figure-eight's 0.45 m lobe at 1 m/s flipped the
    vehicle); a vehicle that slows down while it rejoins the path flies benign coordinates."""
    d = math.sqrt(e1 * e1 + e2 * e2)
    if d <= REJOIN_D0:
        return 1.0
    if d >= REJOIN_D1:
        return 0.0
    x = (d - REJOIN_D0) / (REJOIN_D1 - REJOIN_D0)
    return 1.0 - x * x * (3.0 - 2.0 * x)


class CrossTrackReference:
    """R14 (beyond the paper): references ``rc[j] = (r, r', r'', r''')`` of the cross-track deviations
    e1, e2 that the law tracks instead of 0 (steps 6 and 7f). Taken over from the deviation at the
    start (the vehicle at rest, as the observer starts), they decay as the chain
    ``(p + REJOIN_POLE)^4``, advanced like :class:`Reference` (exact zero-order hold of their snap).
    With the paper's law the cross-track error is the whole offset, and its poles -4 transient adds to the
    observer's own start: a vehicle 40 % heavier than its model, 0.5 m below the parametric path at the
    start, held the thrust at the level l for 2.1 s (the extension's ubar1 wound up to 46 l g), then
    flipped; with the references the thrust touches l for 0.3 s and the flight meets objective (5). The
    chain at 3 rad/s asks for (3/4)^2 of the acceleration of the poles -4 from an offset at rest. Taken
    over through every control hold as well (after a jump, a gap), measured and not kept: the fault
    sweep's jumps did not gain (docs/robustness.md). On the path (r = 0) the law is the paper's."""

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self._h2 = dt * dt / 2
        self._h3 = dt * dt * dt / 6
        self._h4 = dt * dt * dt * dt / 24
        lam = REJOIN_POLE
        self._c = (((lam * lam) * lam) * lam, 4.0 * ((lam * lam) * lam), 6.0 * (lam * lam), 4.0 * lam)
        self.reset()

    def reset(self) -> None:
        """Both references at 0 (on the path)."""
        self.rc = [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]
        self.snaps = [0.0, 0.0]

    def take_over(self, xi1: Sequence[float], Z: Sequence[Sequence[float]]) -> None:
        """The references at the deviations ``xi1[1], xi1[2]`` with the estimated rates ``Z[j][1..3]``."""
        self.rc = [[float(xi1[j]), float(Z[j][1]), float(Z[j][2]), float(Z[j][3])] for j in (1, 2)]

    def set_snaps(self) -> list[float]:
        """Step 7f: the snaps of e1, e2, ``-(c1 r + c2 r' + c3 r'' + c4 r''')`` of each reference."""
        c1, c2, c3, c4 = self._c
        self.snaps = [-(((c1 * r[0] + c2 * r[1]) + c3 * r[2]) + c4 * r[3]) for r in self.rc]
        return self.snaps

    def propagate(self) -> None:
        """Step 9: exact zero-order hold of each reference's snap (of :meth:`set_snaps`) over one sample."""
        for r, sn in zip(self.rc, self.snaps):
            zoh_step(r, sn, self.dt, self._h2, self._h3, self._h4)


def lateral_acceleration_bound(g: float, l: float) -> float:
    """``a_lat = A_LAT_MARGIN g sqrt((1 + l)^2 - 1)``: the share of the lateral acceleration that
    Statement 1's thrust cap ``(1 + l) g`` allows which the governor lets the path demand."""
    return A_LAT_MARGIN * g * math.sqrt((1 + l) * (1 + l) - 1)


def curvature(jet) -> float:
    """``|eta' x eta''| / |eta'|^3`` from a flat jet (``jet[3 k + i]``)."""
    a0, a1, a2, b0, b1, b2 = jet[3], jet[4], jet[5], jet[6], jet[7], jet[8]
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    p = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    n, d = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), (p * p) * p
    if d == 0.0:  # a zero tangent: Inf or NaN as in C (the governor skips a NaN)
        return math.inf if n > 0.0 else math.nan
    return n / d


def _look_ahead(path, s: float, sp: float, speed: float, i: int) -> float:
    """Parameters ``s + i ds``, ``ds = ((V* LOOK) / |eta'|) / GOV_SAMPLES``, clamped to an open
    path's range."""
    si = s + i * (((speed * LOOK) / sp) / GOV_SAMPLES)
    if not path.closed:
        lo, hi = path.s_range
        si = min(max(si, lo), hi)
    return si


def as_heading_rate(value: float | None) -> float:
    """The governor's heading-rate bound (rad/s): ``value``, or ``R_MAX`` (the default of a
    vehicle without a motor-lag model, the rigid vehicle of eq. 4) when it is None."""
    if value is None:
        return R_MAX
    try:
        r = float(value)
    except (TypeError, ValueError):
        r = math.nan
    if not (math.isfinite(r) and r > 0.0):
        raise ValueError(f"max_heading_rate: expected a positive heading-rate bound in rad/s, got {value!r}")
    return r


def speed_limit(K: float, speed: float, a_lat: float, r_max: float) -> float:
    """``min(V*, sqrt(a_lat / K), r_max / K)``; V* unless ``K > 0``."""
    if not K > 0.0:
        return speed
    return min(min(speed, math.sqrt(a_lat / K)), r_max / K)


def governor(path, s: float, jet: Sequence[float], speed: float, a_lat: float, r_max: float) -> float:
    """Target speed at ``s`` (step 7b): V* unless the largest curvature ``K`` over the next
    ``LOOK`` seconds of path at V* needs more than ``a_lat`` of lateral acceleration or more than
    ``r_max`` of heading rate (:func:`as_heading_rate`): :func:`speed_limit`."""
    sp = math.sqrt(jet[3] * jet[3] + jet[4] * jet[4] + jet[5] * jet[5])
    K = 0.0
    for i in range(GOV_SAMPLES + 1):
        kap = curvature(jet if i == 0 else path.jet_flat(_look_ahead(path, s, sp, speed, i)))
        if kap > K:  # noqa: PLR1730 (a NaN curvature is skipped, as in the C twin)
            K = kap
    return speed_limit(K, speed, a_lat, r_max)


def zoh_step(r: list[float], sn: float, dt: float, h2: float, h3: float, h4: float) -> None:
    """Exact zero-order hold of the snap ``sn`` over one sample for the chain ``r`` (a value and its first
    three time derivatives) in place (step 9; ``h2, h3, h4 = dt^2 / 2, dt^3 / 6, dt^4 / 24``), in the C
    twin's order."""
    r[0] += ((r[1] * dt + r[2] * h2) + r[3] * h3) + sn * h4
    r[1] += (r[2] * dt + r[3] * h2) + sn * h3
    r[2] += r[3] * dt + sn * h2
    r[3] += sn * dt


class Reference:
    """``ref = (sigma*, sigma*', sigma*'', sigma*''')`` and the snap of the current sample."""

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self._h2 = dt * dt / 2
        self._h3 = dt * dt * dt / 6
        self._h4 = dt * dt * dt * dt / 24
        self.reset()

    def reset(self) -> None:
        """At rest at the origin of the arc length."""
        self.ref = [0.0, 0.0, 0.0, 0.0]
        self.snap = 0.0

    def set_snap(self, v_t: float) -> float:
        """Step 7c: ``snap = OMEGA_R^3 (v_t - ref') - 3 OMEGA_R^2 ref'' - 3 OMEGA_R ref'''``."""
        r = self.ref
        self.snap = (_C3 * (v_t - r[1]) - _C2 * r[2]) - _C1 * r[3]
        return self.snap

    def propagate(self) -> None:
        """Step 9: exact zero-order hold of the snap over one sample."""
        zoh_step(self.ref, self.snap, self.dt, self._h2, self._h3, self._h4)
