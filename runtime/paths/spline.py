"""Smooth spline path through user waypoints (degree 7, C^6), with its piecewise-polynomial table.

``SplinePath(waypoints, closed=False, parameterization="chord")`` interpolates the waypoints
with a degree-7 B-spline (scipy.interpolate.make_interp_spline): C^6 everywhere, so the jet up
to the 5th derivative, and with it q of the normal form, is continuous. The knots are the
waypoint parameters.

- Open: "natural" septic end conditions, d^4 eta = d^5 eta = d^6 eta = 0 at both ends. Beyond
  the range the end pieces extrapolate (polynomial continuation).
- Closed: periodic spline (C^6 across the seam as well); the first waypoint is repeated at the
  end internally (give it once; a repeated last point equal to the first is accepted and dropped).
- Parameter: cumulative chord length between waypoints ("chord", so |eta'| is about 1 and s is
  close to arc length), centripetal (sqrt of chord, "centripetal"), or explicit ``s_values``
  (strictly increasing; for a closed path one more value than waypoints, closing the loop).

Piecewise-polynomial table (for the C controller's spline jet provider):

- ``breakpoints``: (m + 1,) increasing, the waypoint parameters;
- ``coefficients``: (m, 8, 3), power basis in the local variable w = s - breakpoints[i], ascending:
  ``eta(s) = sum_{j=0}^{7} coefficients[i, j] * w**j`` for breakpoints[i] <= s < breakpoints[i+1].
  So ``coefficients[i, j] = eta^(j)(breakpoints[i]+) / j!``. Outside the range an open path uses
  piece 0 (s < breakpoints[0]) or piece m - 1 (s >= breakpoints[m]); a closed path first wraps s
  into [breakpoints[0], breakpoints[m]).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from math import comb, factorial
from typing import Any

import numpy as np
from quadpath.paths.base import JET_ORDER, Path
from scipy.interpolate import make_interp_spline

__all__ = ["DEGREE", "PiecewisePolynomialPath", "SplinePath"]

DEGREE = 7


def _taylor_shift(d: np.ndarray, shift: float) -> np.ndarray:
    """Derivatives d[j] (j = 0..7, shape (8, 3)) at a point m -> power coefficients about m + shift.

    p(s) = sum_j d_j/j! (s - m)^j; with w = s - (m + shift): s - m = w + shift.
    """
    out = np.zeros_like(d)
    for k in range(DEGREE + 1):
        for j in range(k, DEGREE + 1):
            out[k] += d[j] / factorial(j) * comb(j, k) * shift ** (j - k)
    return out


class PiecewisePolynomialPath(Path):
    """A path given by a piecewise-polynomial table (see the module docstring):
    ``breakpoints`` (m + 1,), ``coefficients`` (m, degree + 1, 3) in the local power basis
    w = s - breakpoints[i], ascending. Used by ``SplinePath`` (degree 7) and by
    ``quadpath.paths.surface.SurfacePath`` (degree 13 Hermite pieces). The jet is exact for the
    table (polynomial differentiation)."""

    def __init__(self, breakpoints: np.ndarray, coefficients: np.ndarray, closed: bool) -> None:
        brk = np.asarray(breakpoints, dtype=float)
        coef = np.asarray(coefficients, dtype=float)
        if brk.ndim != 1 or brk.size < 2 or np.any(np.diff(brk) <= 0.0):
            raise ValueError("breakpoints: expected at least 2 strictly increasing values")
        if coef.ndim != 3 or coef.shape[0] != brk.size - 1 or coef.shape[2] != 3:
            raise ValueError(
                f"coefficients: expected shape ({brk.size - 1}, degree + 1, 3), got {coef.shape}"
            )
        if not (np.all(np.isfinite(brk)) and np.all(np.isfinite(coef))):
            raise ValueError("coefficients: expected finite numbers")
        super().__init__((float(brk[0]), float(brk[-1])), closed=closed)
        self.breakpoints = brk
        self.coefficients = coef
        self.degree = coef.shape[1] - 1
        m, n = coef.shape[0], coef.shape[1]
        # D[i, k, p, :] = coefficient of w^p in d^k eta/ds^k on piece i.
        dtab = np.zeros((m, JET_ORDER + 1, n, 3))
        for k in range(JET_ORDER + 1):
            for p in range(n - k):
                dtab[:, k, p, :] = coef[:, p + k, :] * (factorial(p + k) / factorial(p))
        self._dtab = dtab
        self._brk = brk.tolist()
        self._exponents = np.arange(n)

    def _piece(self, s: float) -> tuple[int, float]:
        if self.closed:
            a = self._brk[0]
            s = a + (s - a) % self.period
        i = bisect.bisect_right(self._brk, s) - 1
        i = min(max(i, 0), len(self._brk) - 2)
        return i, s - self._brk[i]

    def _powers(self, w: float) -> np.ndarray:
        if self.degree == DEGREE:
            w2 = w * w
            w4 = w2 * w2
            return np.array((1.0, w, w2, w2 * w, w4, w4 * w, w4 * w2, w4 * w2 * w))
        return w**self._exponents

    def _jet_scalar(self, s: float) -> np.ndarray:
        i, w = self._piece(s)
        return self._powers(w) @ self._dtab[i]

    def jet2(self, s: float) -> list[list[float]]:
        i, w = self._piece(s)
        return (self._powers(w) @ self._dtab[i, :3]).tolist()

    def _jet_array(self, s: np.ndarray) -> np.ndarray:
        return self._jet_rows(s, slice(None))

    def _jet_rows(self, s: np.ndarray, rows: slice) -> np.ndarray:
        # only the asked rows of the piece tables are gathered (N x rows x (degree + 1) x 3)
        flat = s.reshape(-1)
        if self.closed:
            a = self.breakpoints[0]
            flat = a + np.mod(flat - a, self.period)
        idx = np.clip(np.searchsorted(self.breakpoints, flat, side="right") - 1, 0,
                      self.breakpoints.size - 2)
        w = flat - self.breakpoints[idx]
        powers = w[:, None] ** self._exponents
        tab = self._dtab[:, rows]
        out = np.einsum("np,nkpd->nkd", powers, tab[idx])
        return out.reshape(s.shape + (tab.shape[1], 3))

    def _arc_breakpoints(self) -> np.ndarray:
        sv = self.breakpoints
        sub = 8
        frac = np.arange(sub) / sub
        inner = (sv[:-1, None] + np.diff(sv)[:, None] * frac[None, :]).reshape(-1)
        return np.concatenate((inner, sv[-1:]))


class SplinePath(PiecewisePolynomialPath):
    """Degree-7 interpolating spline through ``waypoints`` (n, 3); see the module docstring."""

    def __init__(
        self,
        waypoints: Any,
        closed: bool = False,
        parameterization: str = "chord",
        s_values: Sequence[float] | None = None,
    ) -> None:
        try:
            pts = np.asarray(waypoints, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError("waypoints: expected an (n, 3) array of finite numbers") from exc
        if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
            raise ValueError(
                f"waypoints: expected an (n, 3) array of finite numbers, got shape {pts.shape}"
            )
        closed = bool(closed)
        if closed and pts.shape[0] >= 2 and np.array_equal(pts[0], pts[-1]):
            pts = pts[:-1]
        need = 3 if closed else 2
        if pts.shape[0] < need:
            raise ValueError(
                f"waypoints: a {'closed' if closed else 'open'} spline needs at least {need} "
                f"distinct waypoints, got {pts.shape[0]}"
            )
        nodes = np.vstack([pts, pts[:1]]) if closed else pts
        chords = np.linalg.norm(np.diff(nodes, axis=0), axis=1)
        if np.any(chords <= 1e-12 * max(1.0, float(np.max(np.abs(nodes))))):
            i = int(np.argmin(chords))
            raise ValueError(f"waypoints: consecutive waypoints {i} and {i + 1} coincide")
        if s_values is not None:
            try:
                sv = np.asarray(s_values, dtype=float)
            except (TypeError, ValueError) as exc:
                raise ValueError("s_values: expected increasing finite numbers") from exc
            if sv.shape != (nodes.shape[0],):
                raise ValueError(
                    f"s_values: expected {nodes.shape[0]} values (one per waypoint"
                    f"{', plus one closing the loop' if closed else ''}), got shape {sv.shape}"
                )
            if not np.all(np.isfinite(sv)) or np.any(np.diff(sv) <= 0.0):
                raise ValueError("s_values: expected strictly increasing finite numbers")
        elif parameterization == "chord":
            sv = np.concatenate(([0.0], np.cumsum(chords)))
        elif parameterization == "centripetal":
            sv = np.concatenate(([0.0], np.cumsum(np.sqrt(chords))))
        else:
            raise ValueError(
                f"parameterization: expected 'chord' or 'centripetal', got {parameterization!r}"
            )
        if closed:
            spline = make_interp_spline(sv, nodes, k=DEGREE, bc_type="periodic")
        else:
            z = np.zeros(3)
            natural = [(4, z), (5, z), (6, z)]
            spline = make_interp_spline(sv, nodes, k=DEGREE, bc_type=(natural, natural))
        m = sv.size - 1
        coeffs = np.empty((m, DEGREE + 1, 3))
        for i in range(m):
            mid = 0.5 * (sv[i] + sv[i + 1])
            d = np.array([spline(mid, nu=j) for j in range(DEGREE + 1)])
            coeffs[i] = _taylor_shift(d, sv[i] - mid)
        super().__init__(sv, coeffs, closed=closed)
        self.waypoints = pts
        self.spline = spline
        self._check_regular(name="waypoints")

    def __repr__(self) -> str:
        return (
            f"SplinePath({self.waypoints.shape[0]} waypoints, closed={self.closed}, "
            f"s_range=({self.s_range[0]:.6g}, {self.s_range[1]:.6g}))"
        )

