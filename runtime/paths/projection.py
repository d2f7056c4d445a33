"""Closest-point projection Sigma(P) onto a path: the parameter s of the point of the curve
nearest to P (eq. 7 with the exact closest point), implemented once for the controllers, the
truth columns of a flight, the scenario checks and the benchmarks.

Scalar functions (the controller step, docs/architecture.md "Observer-based controller step";
the C controller's ``qp_step`` is their twin, same constants and operation order):

- :func:`newton_steps` / :func:`newton` (step 3): Newton on ``g(s) = (P - eta(s)).eta'(s)``
  with ``g'(s) = (P - eta).eta'' - |eta'|^2`` from a warm start, until
  ``|ds| < 1e-12 (1 + |s|)``; it fails as soon as ``g' >= 0`` (outside the tube) or after 20
  iterations. No wrapping: on a closed path s runs on past the period (unwrapped).
- :func:`sample_grid`, :func:`nearest_sample`, :func:`global_search` (step 2): the nearest of
  ``samples`` parameters ``s_min + i (s_max - s_min) / n`` (closed, i < n) or ``/ (n - 1)``
  (open), then Newton.
- :func:`arc_increment` (step 4): the arc length between two parameters by 4-point
  Gauss-Legendre.

Array functions (truth columns, benchmarks): :func:`project_points` (Newton per row from a
guess or from the dense grid) and :func:`arc_lengths` (the arc-increment rule accumulated along
samples). :class:`Projector` adds the diagnosed global search: every sampled local minimum
within reach of the best refined by Newton and a flag when the closest point is not unique.

Tube margin: ``tube_margin = -g'(s) / |eta'(s)|^2 = 1 - (P - eta) . eta'' / |eta'|^2``; at the
closest point this is 1 - kappa e_n with e_n the offset along the principal normal, so it lies in
(0, 1] for offsets toward the centre of curvature inside the tube (> 1 outward). The closest
point is a strict local minimum (and s(P) smooth, s' = (eta'.V)/(-g')) iff the margin is > 0.

Status of a :class:`ProjectionResult` (``ProjectionStatus``, an IntEnum): OK = 0,
NOT_UNIQUE = 1, TUBE_LIMIT = 2, NO_CONVERGENCE = 3, OUT_OF_RANGE = 4 (open path: the closest
point is an end point, or Newton left s_range; s and distance then refer to the curve's
continuation or the end point).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np
from quadpath.derive.contract import GL4_NODES, GL4_WEIGHTS, NEWTON_MAX_ITER, NEWTON_TOL, SEARCH_SAMPLES
from quadpath.paths.base import Path, as_point

__all__ = [
    "GL4_NODES", "GL4_WEIGHTS", "NEWTON_MAX_ITER", "NEWTON_TOL", "SEARCH_SAMPLES",
    "ProjectionResult", "ProjectionStatus", "Projector", "arc_increment", "arc_lengths",
    "global_search", "nearest_sample", "newton", "newton_points", "newton_steps", "project_points",
    "sample_grid",
]

_D012 = slice(0, 3)  # the jet rows eta, eta', eta'' (Newton)

# Newton tolerance and iterations (step 3), search samples (step 2), 4-point Gauss-Legendre on
# [-1, 1] (step 4): the controller contract shared with the C controller.


class ProjectionStatus(IntEnum):
    OK = 0
    NOT_UNIQUE = 1
    TUBE_LIMIT = 2
    NO_CONVERGENCE = 3
    OUT_OF_RANGE = 4


_OK, _TUBE_LIMIT, _NO_CONVERGENCE = ProjectionStatus.OK, ProjectionStatus.TUBE_LIMIT, ProjectionStatus.NO_CONVERGENCE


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
    px, py, pz = as_point(P, "P").tolist()
    return px, py, pz


# --------------------------------------------------------------------------- scalar (controller)
def newton_steps(path, P: Sequence[float], s: float, jet_at_s: Sequence[float] | None = None,
                 max_iter: int = NEWTON_MAX_ITER, min_margin: float = 0.0
                 ) -> tuple[float, ProjectionStatus, int]:
    """Newton on ``g(s) = (P - eta(s)).eta'(s)`` from ``s`` (step 3): ``(s, status, iterations)``.

    Status OK when ``|ds| < 1e-12 (1 + |s_new|)`` with a finite s; TUBE_LIMIT (s at that
    iteration's start) as soon as ``g' >= -min_margin |eta'|^2`` (tube margin at or below
    ``min_margin``); NO_CONVERGENCE after ``max_iter`` iterations or on a non-finite s.
    ``jet_at_s``: the flat (18,) jet at the starting s when the caller has it already.
    """
    px, py, pz = P
    jet2 = path.jet2  # rows eta, eta', eta'' of the jet as lists (the same numbers)
    margin = min_margin != 0.0
    for it in range(max_iter):
        if it == 0 and jet_at_s is not None:
            e0, e1, e2, t0, t1, t2, k0, k1, k2 = jet_at_s[0:9]
        else:
            (e0, e1, e2), (t0, t1, t2), (k0, k1, k2) = jet2(s)
        d0x, d0y, d0z = px - e0, py - e1, pz - e2
        g = d0x * t0 + d0y * t1 + d0z * t2
        sp2 = t0 * t0 + t1 * t1 + t2 * t2
        gp = d0x * k0 + d0y * k1 + d0z * k2 - sp2
        if not gp < (-min_margin * sp2 if margin else 0.0):
            return s, _TUBE_LIMIT, it + 1
        ds = -g / gp
        s = s + ds
        if abs(ds) < NEWTON_TOL * (1.0 + abs(s)):
            if math.isfinite(s):
                return s, _OK, it + 1
            return s, _NO_CONVERGENCE, it + 1
    return s, _NO_CONVERGENCE, max_iter


def newton(path, P: Sequence[float], s: float,
           jet_at_s: Sequence[float] | None = None) -> float | None:
    """Step 3: the closest-point parameter by :func:`newton_steps` from ``s``; None when it
    fails (outside the tube, non-finite, no convergence in 20 iterations)."""
    s, status, _ = newton_steps(path, P, s, jet_at_s)
    return s if status is _OK else None


def sample_grid(path, samples: int = SEARCH_SAMPLES) -> np.ndarray:
    """The global search's parameters: ``s_min + i (s_max - s_min) / n`` (closed path, i < n)
    or ``/ (n - 1)`` (open path)."""
    a, b = path.s_range
    step = (b - a) / samples if path.closed else (b - a) / (samples - 1)
    return a + step * np.arange(samples, dtype=float)


def nearest_sample(path, P: Sequence[float], samples: int = SEARCH_SAMPLES) -> float:
    """The first nearest of the :func:`sample_grid` parameters to ``P``."""
    s = sample_grid(path, samples)
    return _nearest(s, path.position(s), P)


def _nearest(s: np.ndarray, points: np.ndarray, P: Sequence[float]) -> float:
    d = np.asarray(P, dtype=float) - points
    d2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]
    return float(s[int(np.argmin(d2))])


def global_search(path, P: Sequence[float], samples: int = SEARCH_SAMPLES) -> float | None:
    """Step 2: :func:`nearest_sample`, then :func:`newton`; None when Newton fails."""
    return newton(path, P, nearest_sample(path, P, samples))


def arc_increment(path, a: float, b: float) -> float:
    """Step 4: integral of ``|eta'(u)|`` over ``[a, b]`` by 4-point Gauss-Legendre."""
    half = 0.5 * (b - a)
    mid = 0.5 * (a + b)
    acc = 0.0
    jet2 = path.jet2
    for x, w in zip(GL4_NODES, GL4_WEIGHTS):
        dx, dy, dz = jet2(mid + half * x)[1]
        acc += w * math.sqrt(dx * dx + dy * dy + dz * dz)
    return acc * half


# --------------------------------------------------------------------------- arrays (truth)
def project_points(path, P: np.ndarray, s_guess: np.ndarray | None = None,
                   samples: int = SEARCH_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """Closest-point parameters (N,) of the rows of ``P`` (N, 3) and whether each is regular
    (Newton converged with ``g' < 0``). Newton (:func:`newton_points` over the rows with a
    finite ``s_guess``; :func:`newton_steps` for the others) starts at ``s_guess`` where it is
    finite, else at the row's :func:`nearest_sample`; a failed row keeps its start."""
    P = np.asarray(P, dtype=float)
    start = np.full(len(P), np.nan) if s_guess is None else np.asarray(s_guess, dtype=float)
    s_out, regular = newton_points(path, P, start)
    grid = points = None
    for i in np.flatnonzero(~regular).tolist():
        p, s0 = P[i].tolist(), float(start[i])
        if not math.isfinite(s0):
            if grid is None:
                grid = sample_grid(path, samples)
                points = path.position(grid)
            s0 = _nearest(grid, points, p)
        s, status, _ = newton_steps(path, p, s0)
        regular[i] = status == ProjectionStatus.OK
        s_out[i] = s if regular[i] else s0
    return s_out, regular


def newton_points(path, P: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`newton_steps` (``min_margin`` 0) for every row of ``P`` (N, 3) from ``s`` (N,) at
    once, its vectorized twin (the same per-row arithmetic): ``(s, ok)``; rows with a non-finite
    start are not iterated (ok False), a row stops at its first TUBE_LIMIT or convergence."""
    s = np.array(s, dtype=float)
    ok = np.zeros(len(s), dtype=bool)
    active = np.isfinite(s)
    for _ in range(NEWTON_MAX_ITER):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        J = path.jet(s[idx], _D012)
        e, d1, d2 = J[:, 0, :], J[:, 1, :], J[:, 2, :]
        d0 = P[idx] - e
        g = d0[:, 0] * d1[:, 0] + d0[:, 1] * d1[:, 1] + d0[:, 2] * d1[:, 2]
        sp2 = d1[:, 0] * d1[:, 0] + d1[:, 1] * d1[:, 1] + d1[:, 2] * d1[:, 2]
        gp = d0[:, 0] * d2[:, 0] + d0[:, 1] * d2[:, 1] + d0[:, 2] * d2[:, 2] - sp2
        inside = gp < 0.0
        active[idx[~inside]] = False
        idx, g, gp = idx[inside], g[inside], gp[inside]
        ds = -g / gp
        s[idx] = s[idx] + ds
        done = np.abs(ds) < NEWTON_TOL * (1.0 + np.abs(s[idx]))
        ok[idx[done]] = np.isfinite(s[idx[done]])
        active[idx[done]] = False
    return s, ok


def arc_lengths(path, s: np.ndarray) -> np.ndarray:
    """Arc length from s[0] to every s[i]: :func:`arc_increment`'s rule between consecutive
    samples, accumulated (its vectorized twin)."""
    if s.size < 2:
        return np.zeros_like(s)
    x, w = np.array(GL4_NODES), np.array(GL4_WEIGHTS)
    half = 0.5 * np.diff(s)
    mid = 0.5 * (s[1:] + s[:-1])
    nodes = mid[:, None] + half[:, None] * x[None, :]
    speed = path.speed(nodes)
    # the weighted sum in arc_increment's order (a BLAS matrix-vector product would start threads
    # that cost more CPU than the sum on a flight's (N, 4) nodes)
    acc = ((w[0] * speed[:, 0] + w[1] * speed[:, 1]) + w[2] * speed[:, 2]) + w[3] * speed[:, 3]
    return np.concatenate(([0.0], np.cumsum(half * acc)))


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
        """Warm-started Newton (:func:`newton_steps`) from ``s_prev``; TUBE_LIMIT at a tube
        margin <= ``min_tube_margin``, OUT_OF_RANGE when it left an open path's range."""
        p = _point(P)
        s0 = float(s_prev)
        if not math.isfinite(s0):
            raise ValueError(f"s_prev: expected a finite parameter, got {s_prev!r}")
        s, status, it = newton_steps(self.path, p, s0, max_iter=self.max_iterations,
                                     min_margin=self.min_tube_margin)
        lo, hi = self.path.s_range
        if status == ProjectionStatus.OK and not self.path.closed and not lo <= s <= hi:
            status = ProjectionStatus.OUT_OF_RANGE
        _, gp, dist, sp2 = self._g(s, p)
        return ProjectionResult(s, dist, status, -gp / sp2, it)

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
        found: list[tuple[float, float, float, bool, bool]] = []  # s, dist, margin, conv, end
        for i in idx.tolist():
            if not path.closed and (i == 0 or i == n - 1):
                g_end = self._g(float(grid[i]), p)[0]
                inward_decreasing = (g_end > 0.0) if i == 0 else (g_end < 0.0)
                if not inward_decreasing:  # minimum at the end point itself
                    _, gp, dist, sp2 = self._g(float(grid[i]), p)
                    found.append((float(grid[i]), dist, -gp / sp2, True, True))
                    continue
            s, status, _ = newton_steps(path, p, float(grid[i]), max_iter=self.max_iterations)
            conv = status == ProjectionStatus.OK
            if not conv:
                s = float(grid[i])
            _, gp, dist, sp2 = self._g(s, p)
            margin = -gp / sp2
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
