"""Closest-point projection Sigma(P) onto a path: the parameter s of the point of the curve
nearest to P (paper eq. 7 with the exact closest point; paper-notes "Deviation coordinates").

``Projector(path)`` offers two calls, both returning a ``ProjectionResult``:

- ``global_search(P, s_reference=None)``: dense sampling of the parameter range (``samples``
  points, computed once), every sampled local minimum of the distance within reach of the best
  one refined by safeguarded Newton, then the best refined candidate. If another candidate is as
  close (within ``tie_tolerance`` relative to max(1, distance)), the closest point is not unique:
  status ``NOT_UNIQUE`` and the alternatives in ``candidates`` (e.g. the centre of a circle, or a
  point equidistant from two branches). For a closed path the returned s is unwrapped to be
  nearest to ``s_reference`` when given (else in [a, a + period)).
- ``track(P, s_prev)``: warm-started Newton along the flight, the contract of
  docs/architecture.md "controller step" item 3: Newton on g(s) = (P - eta(s)) . eta'(s) with
  g'(s) = (P - eta) . eta'' - |eta'|^2, from ``s_prev``, until |ds| < 1e-12 (1 + |s|) or
  ``max_iterations`` (20); status ``TUBE_LIMIT`` as soon as g' >= 0 (more precisely
  tube_margin <= ``min_tube_margin``), ``NO_CONVERGENCE`` otherwise. No wrapping: on a closed
  path s runs on past the period (unwrapped, continuous across the seam), matching the unwrapped
  arc length ``path.arc_length``. It checks only the local minimum, never global uniqueness.

Tube margin: ``tube_margin = -g'(s) / |eta'(s)|^2 = 1 - (P - eta) . eta'' / |eta'|^2``; at the
closest point this is 1 - kappa e_n with e_n the offset along the principal normal, so it lies in
(0, 1] for offsets toward the centre of curvature inside the tube (> 1 outward). The closest
point is a strict local minimum (and s(P) smooth, s' = (eta'.V)/(-g')) iff the margin is > 0.

Status (``ProjectionStatus``, an IntEnum): OK = 0, NOT_UNIQUE = 1, TUBE_LIMIT = 2,
NO_CONVERGENCE = 3, OUT_OF_RANGE = 4 (open path: the closest point is an end point, or Newton
left s_range; s and distance then refer to the curve's continuation or the end point).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np
from quadpath.paths.curves import Path

__all__ = ["ProjectionResult", "ProjectionStatus", "Projector"]


class ProjectionStatus(IntEnum):
    OK = 0
    NOT_UNIQUE = 1
    TUBE_LIMIT = 2
    NO_CONVERGENCE = 3
    OUT_OF_RANGE = 4


@dataclass(frozen=True, slots=True)
class ProjectionResult:
    """s: closest-point parameter; distance: |P - eta(s)|; status: ProjectionStatus;
    tube_margin: -g'/|eta'|^2 (> 0 for a strict local minimum); iterations: Newton steps;
    candidates: other parameters equally close (NOT_UNIQUE only)."""

    s: float
    distance: float
    status: ProjectionStatus
    tube_margin: float
    iterations: int
    candidates: tuple[float, ...] = ()

    @property
    def ok(self) -> bool:
        return self.status == ProjectionStatus.OK

    @property
    def unique(self) -> bool:
        """False when a global search found several equally close points."""
        return self.status != ProjectionStatus.NOT_UNIQUE


def _point(P: Any) -> tuple[float, float, float]:
    try:
        if isinstance(P, np.ndarray):
            px, py, pz = P.tolist()
        else:
            px, py, pz = (float(v) for v in P)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"P: expected 3 finite coordinates, got {P!r}") from exc
    if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(pz)):
        raise ValueError(f"P: expected 3 finite coordinates, got {P!r}")
    return px, py, pz


class Projector:
    """Closest-point projection onto ``path``; see the module docstring.

    samples: grid size of the global search (default 4096); tie_tolerance: relative distance
    difference under which two closest points count as the same distance; min_tube_margin:
    TUBE_LIMIT when the margin is at or below it; max_iterations: Newton limit of ``track``.
    """

    def __init__(
        self,
        path: Path,
        samples: int = 4096,
        tie_tolerance: float = 1e-9,
        min_tube_margin: float = 1e-9,
        max_iterations: int = 20,
    ) -> None:
        if not isinstance(path, Path):
            raise ValueError(f"path: expected a quadpath Path, got {type(path).__name__}")
        if int(samples) < 16:
            raise ValueError(f"samples: expected an integer >= 16, got {samples!r}")
        if not (tie_tolerance >= 0.0 and math.isfinite(tie_tolerance)):
            raise ValueError(f"tie_tolerance: expected a finite number >= 0, got {tie_tolerance!r}")
        if not (min_tube_margin >= 0.0 and math.isfinite(min_tube_margin)):
            raise ValueError(
                f"min_tube_margin: expected a finite number >= 0, got {min_tube_margin!r}"
            )
        if int(max_iterations) < 1:
            raise ValueError(f"max_iterations: expected an integer >= 1, got {max_iterations!r}")
        self.path = path
        self.tie_tolerance = float(tie_tolerance)
        self.min_tube_margin = float(min_tube_margin)
        self.max_iterations = int(max_iterations)
        a, b = path.s_range
        n = int(samples)
        if path.closed:
            self.grid = a + path.period * np.arange(n) / n
        else:
            self.grid = np.linspace(a, b, n)
        self.grid_points = path.position(self.grid)
        self._chord = float(np.max(np.linalg.norm(np.diff(
            np.vstack([self.grid_points, self.grid_points[:1]]) if path.closed
            else self.grid_points, axis=0), axis=1)))

    # ---------------------------------------------------------------- Newton pieces
    def _g(self, s: float, p: tuple[float, float, float]) -> tuple[float, float, float, float]:
        """(g, g', distance, |eta'|^2) at s."""
        (e0x, e0y, e0z), (e1x, e1y, e1z), (e2x, e2y, e2z) = self.path.jet2(s)
        dx, dy, dz = p[0] - e0x, p[1] - e0y, p[2] - e0z
        sp2 = e1x * e1x + e1y * e1y + e1z * e1z
        g = dx * e1x + dy * e1y + dz * e1z
        gp = dx * e2x + dy * e2y + dz * e2z - sp2
        return g, gp, math.sqrt(dx * dx + dy * dy + dz * dz), sp2

    def track(self, P: Any, s_prev: float) -> ProjectionResult:
        """Warm-started Newton from ``s_prev`` (architecture "controller step" item 3)."""
        p = _point(P)
        s = float(s_prev)
        if not math.isfinite(s):
            raise ValueError(f"s_prev: expected a finite parameter, got {s_prev!r}")
        path = self.path
        jet2 = path.jet2
        tol = 1e-12
        for it in range(1, self.max_iterations + 1):
            (e0x, e0y, e0z), (e1x, e1y, e1z), (e2x, e2y, e2z) = jet2(s)
            dx, dy, dz = p[0] - e0x, p[1] - e0y, p[2] - e0z
            sp2 = e1x * e1x + e1y * e1y + e1z * e1z
            g = dx * e1x + dy * e1y + dz * e1z
            gp = dx * e2x + dy * e2y + dz * e2z - sp2
            margin = -gp / sp2
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            if margin <= self.min_tube_margin:
                return ProjectionResult(s, dist, ProjectionStatus.TUBE_LIMIT, margin, it)
            ds = -g / gp
            s += ds
            if abs(ds) < tol * (1.0 + abs(s)):
                status = ProjectionStatus.OK
                if not path.closed and not (path.s_range[0] <= s <= path.s_range[1]):
                    status = ProjectionStatus.OUT_OF_RANGE
                return ProjectionResult(s, dist, status, margin, it)
        g, gp, dist, sp2 = self._g(s, p)
        return ProjectionResult(s, dist, ProjectionStatus.NO_CONVERGENCE, -gp / sp2,
                                self.max_iterations)

    def _refine(self, p: tuple[float, float, float], lo: float, mid: float, hi: float
                ) -> tuple[float, float, float, bool]:
        """Safeguarded Newton for the minimum of |P - eta| near ``mid`` in [lo, hi].
        Returns (s, distance, margin, converged)."""
        g_lo = self._g(lo, p)[0]
        g_hi = self._g(hi, p)[0]
        bracketed = g_lo > 0.0 > g_hi
        s = mid
        for _ in range(100):
            g, gp, dist, sp2 = self._g(s, p)
            if g == 0.0:
                return s, dist, -gp / sp2, True
            if bracketed:
                if g > 0.0:
                    lo = s
                else:
                    hi = s
            new = s - g / gp if gp < 0.0 else math.nan
            if bracketed and not (lo < new < hi):
                new = 0.5 * (lo + hi)
            elif not bracketed and not math.isfinite(new):
                return s, dist, -gp / sp2, False
            step = new - s
            s = new
            if abs(step) < 1e-13 * (1.0 + abs(s)) or (bracketed and hi - lo < 1e-14 * (1.0 + abs(s))):
                g, gp, dist, sp2 = self._g(s, p)
                return s, dist, -gp / sp2, True
        g, gp, dist, sp2 = self._g(s, p)
        return s, dist, -gp / sp2, False

    def global_search(self, P: Any, s_reference: float | None = None,
                      max_candidates: int = 8) -> ProjectionResult:
        """Dense sampling + Newton; detects a non-unique closest point (module docstring)."""
        p = _point(P)
        path = self.path
        diff = self.grid_points - np.array(p)
        d = np.sqrt(np.einsum("ij,ij->i", diff, diff))
        n = d.size
        if path.closed:
            left, right = np.roll(d, 1), np.roll(d, -1)
        else:
            left = np.concatenate(([np.inf], d[:-1]))
            right = np.concatenate((d[1:], [np.inf]))
        is_min = (d <= left) & (d <= right)
        reach = float(np.min(d)) + self._chord
        idx = np.flatnonzero(is_min & (d <= reach))
        idx = idx[np.argsort(d[idx])][:max_candidates]
        grid = self.grid
        a, b = path.s_range
        step = path.period / n if path.closed else None
        found: list[tuple[float, float, float, bool, bool]] = []  # s, dist, margin, conv, end
        for i in idx.tolist():
            if path.closed:
                lo, mid, hi = grid[i] - step, grid[i], grid[i] + step
            else:
                lo, mid, hi = grid[max(i - 1, 0)], grid[i], grid[min(i + 1, n - 1)]
            if not path.closed and (i == 0 or i == n - 1):
                g_end = self._g(float(grid[i]), p)[0]
                inward_decreasing = (g_end > 0.0) if i == 0 else (g_end < 0.0)
                if not inward_decreasing:  # minimum at the end point itself
                    _, gp, dist, sp2 = self._g(float(grid[i]), p)
                    found.append((float(grid[i]), dist, -gp / sp2, True, True))
                    continue
            s, dist, margin, conv = self._refine(p, float(lo), float(mid), float(hi))
            end = (not path.closed) and not (a <= s <= b)
            found.append((s, dist, margin, conv, end))
        found.sort(key=lambda c: c[1])
        s, dist, margin, conv, end = found[0]
        tol = self.tie_tolerance * max(1.0, dist)
        others: list[float] = []
        for c in found[1:]:
            if c[1] - dist > tol:
                break
            if self._separation(c[0], s) > 1e-6 * (1.0 + abs(s)):
                others.append(c[0])
        if path.closed:
            s = path.wrap(s)
            if s_reference is not None:
                ref = float(s_reference)
                if not math.isfinite(ref):
                    raise ValueError(f"s_reference: expected a finite number, got {s_reference!r}")
                s += path.period * round((ref - s) / path.period)
        if others:
            status = ProjectionStatus.NOT_UNIQUE
        elif margin <= self.min_tube_margin:
            status = ProjectionStatus.TUBE_LIMIT
        elif not conv:
            status = ProjectionStatus.NO_CONVERGENCE
        elif end:
            status = ProjectionStatus.OUT_OF_RANGE
        else:
            status = ProjectionStatus.OK
        return ProjectionResult(s, dist, status, margin, 0, tuple(others))

    def _separation(self, s1: float, s2: float) -> float:
        """|s1 - s2|, modulo the period for a closed path."""
        if not self.path.closed:
            return abs(s1 - s2)
        per = self.path.period
        d = (s1 - s2) % per
        return min(d, per - d)
