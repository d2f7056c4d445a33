"""Simplified tuning of the paper's controller (eq. 21 and the observer of the output-feedback law).

* ``gamma = (g1, g2, g3, g4)`` of ``p^4 + g4 p^3 + g3 p^2 + g2 p + g1`` from the desired
  closed-loop poles of each channel (default: all four at ``-lam``, i.e. ``(p + lam)^4``).
* Observer coefficients ``a = (a1..a5)`` of ``p^5 + a1 p^4 + ... + a5``, default ``(p + 1)^5``;
  with the gain ``k`` the observer poles are ``k`` times the roots of a(p) (all at ``-k``).
* ``N``: level of ``sat_N`` per channel (v1, v2, v3, v4).

:func:`default_gains` gives values that work unchanged on every built-in path
(tests/test_closed_loop.py): closed-loop poles at -4 rad/s, observer poles at -k = -30 rad/s
(k dt = 0.06 at 500 Hz), ``N = (1e4, 1e4, 1e3, 1e3)`` for (v1 in m s^-4, v2 = 4th derivative of
yaw in rad s^-4, v3 = theta'' and v4 = psi'' in rad s^-2).

Why these values (figures in tests/test_closed_loop.py and scenarios/figure-eight.toml):

* ``N`` sits well above what the law needs on the built-in paths (|v1| < 100, |v2| < 800,
  |v3|, |v4| < 10 from the 0.5 m offset) *and* above the noise the observer passes to U (with
  0.5 mm / 0.5 mrad of measurement noise at k = 30: standard deviations about 165, 170, 17, 17,
  peaks 600, 600, 70, 70). A level inside the noise band (the earlier N = (100, 1000, 30, 30))
  clips the noise asymmetrically and turns it into a bias: 0.5 mm of noise then gave 4.7 mm
  of path error at k = 20 and destabilised k = 40, against 0.5 mm of path error with these
  levels. Observer peaking is small here because the observer starts at the measured
  deviations with the vehicle at rest, so sat_N seldom acts.
* ``k``: a faster observer tracks fast-varying lumped terms better (the heading of the
  figure-eight: with exact measurements k = 250, k dt = 0.5, flies it at 1 m/s), but the
  estimates of the higher derivatives amplify position noise roughly like k^4 to k^5 and the
  rotor forces with them: at 0.5 mm of noise the forces swing by +-20 % of hover at k = 30,
  +-40 % at k = 40 and saturate at k = 60. k = 30 keeps objective (5) with up to 1 mm of noise
  and flies the figure-eight at 0.45 m/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def _poly_from_roots(name: str, poles, degree: int) -> np.ndarray:
    p = np.asarray(poles, dtype=complex)
    if p.shape != (degree,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: expected {degree} finite poles, got {poles!r}")
    if np.any(p.real >= 0):
        raise ValueError(f"{name}: every pole must have a negative real part, got {poles!r}")
    c = np.poly(p)
    if np.max(np.abs(c.imag)) > 1e-9 * np.max(np.abs(c)):
        raise ValueError(f"{name}: complex poles must come in conjugate pairs, got {poles!r}")
    return c.real


def gamma_from_poles(poles: Sequence[complex] | None = None, lam: float | None = None) -> tuple:
    """``(g1, g2, g3, g4)`` with ``p^4 + g4 p^3 + g3 p^2 + g2 p + g1 = prod(p - pole)`` (eq. 21).

    Give either four ``poles`` (negative real parts, complex in conjugate pairs) or ``lam > 0``
    for all four at ``-lam``.
    """
    if (poles is None) == (lam is None):
        raise ValueError("poles, lam: give exactly one of them")
    if lam is not None:
        lam = float(lam)
        if not math.isfinite(lam) or lam <= 0:
            raise ValueError(f"lam: expected a positive finite number, got {lam!r}")
        poles = [-lam] * 4
    c = _poly_from_roots("poles", poles, 4)  # [1, g4, g3, g2, g1]
    return (float(c[4]), float(c[3]), float(c[2]), float(c[1]))


def observer_coefficients(poles: Sequence[complex] | None = None) -> tuple:
    """``(a1..a5)`` of ``p^5 + a1 p^4 + ... + a5 = prod(p - pole)``; default ``(p + 1)^5``,
    i.e. (5, 10, 10, 5, 1). The observer's poles are then ``k * poles``."""
    if poles is None:
        poles = [-1.0] * 5
    c = _poly_from_roots("poles", poles, 5)
    return tuple(float(v) for v in c[1:])


@dataclass(frozen=True)
class Gains:
    """Controller gains shared by the Python and C controllers (docs/architecture.md).

    Attributes:
        gamma: (g1, g2, g3, g4) of eq. 21.
        a: (a1..a5) of the observer polynomial.
        k: observer gain (rad/s); observer gains are k a1, k^2 a2, ..., k^5 a5.
        N: sat_N levels for (v1, v2, v3, v4), in the units of each channel's input.
        kf_s, kc_s, nu_s: the along-path channel's LQG, its Kalman gain, state feedback and
            innovation variance at the design noise (R16, beyond the paper:
            :mod:`quadpath.control.along_path`); None (all): the law alone.
    """

    gamma: tuple
    a: tuple
    k: float
    N: tuple
    kf_s: tuple | None = None
    kc_s: tuple | None = None
    nu_s: float | None = None

    def __post_init__(self) -> None:
        gamma = tuple(float(v) for v in np.asarray(self.gamma, dtype=float).ravel())
        if len(gamma) != 4 or not all(math.isfinite(v) for v in gamma):
            raise ValueError(f"gamma: expected 4 finite numbers, got {self.gamma!r}")
        if np.any(np.roots([1.0, gamma[3], gamma[2], gamma[1], gamma[0]]).real >= 0):
            raise ValueError(f"gamma: p^4 + g4 p^3 + g3 p^2 + g2 p + g1 must be Hurwitz, got {gamma}")
        a = tuple(float(v) for v in np.asarray(self.a, dtype=float).ravel())
        if len(a) != 5 or not all(math.isfinite(v) for v in a):
            raise ValueError(f"a: expected 5 finite numbers, got {self.a!r}")
        if np.any(np.roots([1.0, *a]).real >= 0):
            raise ValueError(f"a: p^5 + a1 p^4 + ... + a5 must be Hurwitz, got {a}")
        k = float(self.k)
        if not math.isfinite(k) or k <= 0:
            raise ValueError(f"k: expected a positive finite number, got {self.k!r}")
        N = np.asarray(self.N, dtype=float).ravel()
        if N.size == 1:
            N = np.repeat(N, 4)
        if N.size != 4 or not np.all(np.isfinite(N)) or np.any(N <= 0):
            raise ValueError(f"N: expected 4 positive finite levels (or one), got {self.N!r}")
        object.__setattr__(self, "gamma", gamma)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "k", k)
        object.__setattr__(self, "N", tuple(float(v) for v in N))
        if not (self.kf_s is None) == (self.kc_s is None) == (self.nu_s is None):
            raise ValueError("kf_s, kc_s, nu_s: expected all three (the along-path LQG) or none")
        if self.nu_s is not None:
            try:
                nu = math.nan if isinstance(self.nu_s, bool) else float(self.nu_s)
            except (TypeError, ValueError):
                nu = math.nan
            if not math.isfinite(nu) or nu <= 0:
                raise ValueError(f"nu_s: expected a positive finite number, got {self.nu_s!r}")
            object.__setattr__(self, "nu_s", nu)
        for name in ("kf_s", "kc_s"):
            value = getattr(self, name)
            if value is not None:
                try:
                    arr = np.asarray(value, dtype=float)
                except (TypeError, ValueError):
                    arr = np.full(0, np.nan)
                v = tuple(float(x) for x in arr.ravel())
                if arr.ndim != 1 or len(v) != 5 or not all(math.isfinite(x) for x in v):
                    raise ValueError(f"{name}: expected 5 finite numbers, got {value!r}")
                object.__setattr__(self, name, v)

    @property
    def lqg(self) -> bool:
        """True when the along-path LQG flies beside the law (R16)."""
        return self.kf_s is not None


DEFAULT_LAMBDA = 4.0
DEFAULT_K = 30.0
DEFAULT_N = (1.0e4, 1.0e4, 1.0e3, 1.0e3)


def default_gains(lam: float = DEFAULT_LAMBDA, k: float = DEFAULT_K, N=DEFAULT_N) -> Gains:
    """Closed-loop poles all at ``-lam``, observer ``(p + 1)^5`` scaled by ``k``, ``sat_N`` at N."""
    return Gains(gamma=gamma_from_poles(lam=lam), a=observer_coefficients(), k=k, N=N)
