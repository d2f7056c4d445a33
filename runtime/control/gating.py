"""Measurement checks of the robust law (beyond the paper): the innovation gate with its
persistent-jump detection, and the timestamp check (docs/architecture.md "Observer-based
controller step", steps 1a and 1b).

A sample far outside what the last accepted one allows (``GATE_POS`` plus a speed bound times the
samples elapsed) is rejected like a bad measurement; ``N_JUMP`` consecutive rejected samples that
agree with each other are a persistent jump and accepted (the law then re-acquires), and so is a sample
the grown bound accepts after rejections when it is farther than one sample's move from the last good
one (a jump of less than ``GATE_POS + v_bound N_JUMP dt``, which the growing bound would otherwise let
into the observer as a step). Timestamps
are not used by the law; a non-finite, frozen, backward or jumped one is only reported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from quadpath.derive.contract import ROBUST
from quadpath.paths.frames import wrap_angle

GATE_POS = ROBUST["GATE_POS"][0]
GATE_YAW = ROBUST["GATE_YAW"][0]
V_BOUND_MIN = ROBUST["V_BOUND_MIN"][0]
V_BOUND_FACTOR = ROBUST["V_BOUND_FACTOR"][0]
YAW_RATE_BOUND = ROBUST["YAW_RATE_BOUND"][0]
N_JUMP = ROBUST["N_JUMP"][0]
N_GAP = ROBUST["N_GAP"][0]
CLOCK_TOL = ROBUST["CLOCK_TOL"][0]

ACCEPT, REJECT, JUMP = 0, 1, 2


def _distance(a: Sequence[float], b: Sequence[float]) -> float:
    dx, dy, dz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


class Gate:
    """Step 1b. ``P_last``, ``yaw_last``: the last good sample; ``n_since``: bad samples since."""

    def __init__(self, speed: float, dt: float) -> None:
        self.v_bound = max(V_BOUND_MIN, V_BOUND_FACTOR * speed)
        self.dt = dt
        self.reset()

    def reset(self) -> None:
        self.P_last = [0.0, 0.0, 0.0]
        self.yaw_last = 0.0
        self.n_since = self.n_rej = 0
        self.P_cand = [0.0, 0.0, 0.0]
        self.has_cand = False

    def check(self, P: Sequence[float], yaw: float) -> int:
        """ACCEPT, REJECT (status 4) or JUMP (accepted: a persistent jump, or the first sample the
        bound accepts after rejections that is farther than one sample's move from the last good one)."""
        m = self.n_since + 1
        dt = self.dt
        dP = _distance(P, self.P_last)
        if (dP <= GATE_POS + self.v_bound * m * dt
                and abs(wrap_angle(yaw - self.yaw_last)) <= GATE_YAW + YAW_RATE_BOUND * m * dt):
            # accepted after rejections only because the bound grew with them: a jump (JUMP)
            verdict = JUMP if self.n_rej > 0 and dP > GATE_POS + self.v_bound * dt else ACCEPT
            self.n_rej = 0
            self.has_cand = False
            return verdict
        if self.has_cand and _distance(P, self.P_cand) <= GATE_POS + self.v_bound * dt:
            self.n_rej += 1
        else:
            self.n_rej = 1
        self.P_cand = [P[0], P[1], P[2]]
        self.has_cand = True
        if self.n_rej >= N_JUMP:
            self.n_rej = 0
            self.has_cand = False
            return JUMP
        return REJECT

    @property
    def gap(self) -> bool:
        """A run of at least ``N_GAP`` bad samples just ended (re-acquire on this accepted one)."""
        return self.n_since >= N_GAP

    def good(self, P: Sequence[float], yaw: float) -> None:
        """A good sample (step 5)."""
        self.P_last = [P[0], P[1], P[2]]
        self.yaw_last = yaw
        self.n_since = 0

    def bad(self) -> None:
        """A bad sample (status 1, 2, 4) of an initialised controller."""
        self.n_since += 1


class Clock:
    """Step 1a: flags a timestamp that is not finite or not ``dt`` (within ``CLOCK_TOL dt``) after
    the previous finite one."""

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self.reset()

    def reset(self) -> None:
        self.t_prev = math.nan

    def check(self, t: float, initialised: bool) -> bool:
        """True: timestamp fault (only on an initialised controller)."""
        t_prev = self.t_prev
        finite = math.isfinite(t)
        fault = initialised and (not finite or (math.isfinite(t_prev)
                                                and not abs((t - t_prev) - self.dt) <= CLOCK_TOL * self.dt))
        if finite:
            self.t_prev = t
        return fault
