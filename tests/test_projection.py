"""Closest-point projection: agreement with an independent dense brute-force search on every
built-in path, warm-started tracking across the seam of closed curves (unwrapped s), detection
of non-unique closest points, behaviour at the tube limit, open-path ends, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadpath.paths import Circle, FigureEight, Helix, Line, Path, Viviani
from quadpath.paths.expression import ExpressionPath
from quadpath.paths.projection import ProjectionStatus, Projector
from quadpath.paths.spline import SplinePath
from quadpath.paths.surface import SurfacePath
from scipy.optimize import minimize_scalar

WAYPOINTS = [
    [0.0, 0.0, 1.0],
    [2.0, 0.5, 1.2],
    [3.0, 2.0, 1.5],
    [1.5, 3.5, 1.3],
    [-0.5, 2.5, 1.0],
    [-1.0, 1.0, 0.8],
]

PATHS: dict[str, Path] = {
    "line": Line((0.0, 0.0, 1.0), (3.0, 1.0, 2.0)),
    "circle": Circle(1.5, center=(0.0, 0.0, 1.0)),
    "helix": Helix(1.5, 0.5, turns=2.0, center=(0.0, 0.0, 1.0)),
    "figure-eight": FigureEight(2.0, 2.0, 0.5, center=(0.0, 0.0, 1.5)),
    "viviani": Viviani(1.0, center=(0.0, 0.0, 1.0)),
    "spline-open": SplinePath(WAYPOINTS, closed=False),
    "spline-closed": SplinePath(WAYPOINTS, closed=True),
    "expression": ExpressionPath(
        "2*cos(s)", "sin(s)*(1 + 0.3*cos(s))", "1 + 0.2*sin(3*s)", [0, 2 * math.pi], closed=True
    ),
    "surface": SurfacePath("x**2 + y**2 - 2.25", "z - 0.3*x - 1", (1.5, 0.0, 1.45)),
}

_PROJECTORS = {name: Projector(p) for name, p in PATHS.items()}
_DENSE: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def _brute_force(name: str, point: np.ndarray) -> float:
    """Independent reference: 100k-point grid, then Brent's method on the best bracket."""
    path = PATHS[name]
    if name not in _DENSE:
        grid = np.linspace(*path.s_range, 100_001)
        _DENSE[name] = (grid, path.position(grid))
    grid, pts = _DENSE[name]
    d = np.linalg.norm(pts - point, axis=1)
    i = int(np.argmin(d))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = minimize_scalar(
        lambda u: float(np.linalg.norm(path.position(float(u)) - point)),
        bounds=(lo, hi), method="bounded", options={"xatol": 1e-13},
    )
    return min(float(res.fun), float(d[i]))


def _max_curvature(path: Path) -> float:
    jets = path.jet(np.linspace(*path.s_range, 4001))
    d1, d2 = jets[:, 1], jets[:, 2]
    return float(np.max(np.linalg.norm(np.cross(d1, d2), axis=1) / np.linalg.norm(d1, axis=1) ** 3))


def _tube_points(path: Path, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random points at distance < 0.6 / kappa_max (and < 0.4 m) from random path points."""
    rng = np.random.default_rng(seed)
    rmax = min(0.6 / max(_max_curvature(path), 1e-9), 0.4)
    s = rng.uniform(*path.s_range, n)
    jets = path.jet(s)
    pts = []
    for j in jets:
        t = j[1] / np.linalg.norm(j[1])
        v = rng.normal(size=3)
        v -= (v @ t) * t
        pts.append(j[0] + v / np.linalg.norm(v) * rmax * rng.uniform(0.0, 1.0))
    return s, np.array(pts)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_global_search_matches_brute_force(name: str) -> None:
    path, proj = PATHS[name], _PROJECTORS[name]
    _, pts = _tube_points(path, 25, seed=sum(map(ord, name)))
    for p in pts:
        r = proj.global_search(p)
        ref = _brute_force(name, p)
        assert r.status == ProjectionStatus.OK, (name, p, r)
        assert abs(r.distance - ref) <= 1e-9, (name, p, r.distance, ref)
        # the returned s is a true closest point: distance recomputed from the path
        assert np.linalg.norm(path.position(r.s) - p) == pytest.approx(r.distance, abs=1e-12)
        assert r.tube_margin > 0.0
        # and tracking from a nearby warm start finds the same point
        t = proj.track(p, r.s + 0.02 * (path.s_range[1] - path.s_range[0]) / (2 * math.pi))
        assert t.ok and abs(t.s - r.s) < 1e-9 and t.iterations <= 20


def test_points_far_from_the_path_also_match_brute_force() -> None:
    rng = np.random.default_rng(7)
    for name in ("figure-eight", "viviani", "spline-closed", "helix"):
        for p in rng.uniform(-3.0, 3.0, size=(10, 3)) + np.array([0.0, 0.0, 1.0]):
            r = _PROJECTORS[name].global_search(p)
            assert r.status in (ProjectionStatus.OK, ProjectionStatus.OUT_OF_RANGE)
            assert abs(r.distance - _brute_force(name, p)) <= 1e-9, (name, p)


@pytest.mark.parametrize("name", ["circle", "figure-eight", "spline-closed", "surface"])
def test_tracking_across_the_seam_keeps_s_unwrapped(name: str) -> None:
    path, proj = PATHS[name], _PROJECTORS[name]
    a, per = path.s_range[0], path.period
    # fly 2.3 laps starting just before the seam, 0.1 m off the path along the normal
    s_true = np.linspace(a + per - 0.3 * per / 10, a + per + 2.3 * per, 600)
    first = path.jet(float(s_true[0]))
    start = first[0] + 0.1 * np.cross(first[1], [0.0, 0.0, 1.0]) / np.linalg.norm(first[1])
    s_prev = proj.global_search(start, s_reference=float(s_true[0])).s
    assert abs(s_prev - s_true[0]) < 1e-6
    track = []
    for st in s_true.tolist():
        j = path.jet(st)
        n = np.cross(j[1], [0.0, 0.0, 1.0])
        p = j[0] + 0.1 * n / np.linalg.norm(n)
        r = proj.track(p, s_prev)
        assert r.ok, (st, r)
        track.append(r.s)
        s_prev = r.s
    track = np.array(track)
    # the horizontal offset is not along the exact normal for a non-planar curve, so compare
    # with the brute-force-consistent global search, unwrapped to the tracked value
    assert np.all(np.diff(track) > 0.0)
    assert track[-1] > a + 3.0 * per  # kept counting laps
    for st, sr in list(zip(s_true.tolist(), track.tolist()))[::37]:
        j = path.jet(st)
        n = np.cross(j[1], [0.0, 0.0, 1.0])
        g = proj.global_search(j[0] + 0.1 * n / np.linalg.norm(n), s_reference=sr)
        assert abs(g.s - sr) < 1e-9
    # unwrapped s gives continuous arc length: laps counted
    sig = path.arc_length(track)
    assert np.all(np.diff(sig) > 0.0)
    assert sig[-1] - sig[0] == pytest.approx(
        path.arc_length(track[-1]) - path.arc_length(track[0]), rel=1e-12
    )


def test_circle_offsets_track_exactly() -> None:
    c, proj = PATHS["circle"], _PROJECTORS["circle"]
    for s in (0.0, 1.0, 6.2, 6.3, 13.0):
        p = np.array([1.2 * math.cos(s), 1.2 * math.sin(s), 1.3])
        r = proj.track(p, s + 0.1)
        assert r.ok and r.s == pytest.approx(s, abs=1e-12)
        assert r.distance == pytest.approx(math.hypot(0.3, 0.3), abs=1e-12)
        assert r.tube_margin == pytest.approx(1.2 / 1.5, abs=1e-12)  # 1 - kappa e
        assert c.arc_length(r.s) == pytest.approx(1.5 * s, abs=1e-10)


def test_non_unique_closest_point_is_flagged() -> None:
    r = _PROJECTORS["circle"].global_search((0.0, 0.0, 1.0))  # centre of the circle
    assert r.status == ProjectionStatus.NOT_UNIQUE and not r.unique and r.candidates
    r = _PROJECTORS["circle"].global_search((0.0, 0.0, 3.0))  # on the axis, above
    assert r.status == ProjectionStatus.NOT_UNIQUE
    # figure-eight: the centre is 0.5 m from both lobes (altitudes 2.0 and 1.0)
    r = _PROJECTORS["figure-eight"].global_search((0.0, 0.0, 1.5))
    assert r.status == ProjectionStatus.NOT_UNIQUE
    assert r.distance == pytest.approx(0.5, abs=1e-12)
    ss = sorted([r.s % (2 * math.pi)] + [c % (2 * math.pi) for c in r.candidates])
    assert any(abs(x) < 1e-6 or abs(x - 2 * math.pi) < 1e-6 for x in ss)
    assert any(abs(x - math.pi) < 1e-6 for x in ss)
    # slightly off the tie the answer is unique again and picks the nearer lobe
    r = _PROJECTORS["figure-eight"].global_search((0.0, 0.0, 1.6))
    assert r.ok and r.s == pytest.approx(0.0, abs=1e-9) and r.distance == pytest.approx(0.4)


def test_tube_limit() -> None:
    proj = _PROJECTORS["circle"]
    # deep inside the tube, near the centre: still a strict minimum, margin 1 - kappa e small
    p = np.array([1e-3, 0.0, 1.0])
    r = proj.track(p, 0.2)
    assert r.ok and r.s == pytest.approx(0.0, abs=1e-12)
    assert r.tube_margin == pytest.approx(1e-3 / 1.5, rel=1e-9)
    g = proj.global_search(p)
    assert g.ok and g.s == pytest.approx(0.0, abs=1e-9)
    # at the centre (focal point, g' = 0) and beyond it from a stale warm start: refused
    r = proj.track((0.0, 0.0, 1.0), 0.3)
    assert r.status == ProjectionStatus.TUBE_LIMIT and not r.ok
    r = proj.track((-0.5, -0.1, 1.0), 0.0)  # past the centre as seen from s = 0
    assert r.status == ProjectionStatus.TUBE_LIMIT and r.tube_margin < 0.0
    # a figure-eight point outside the tube seen from a stale warm start
    r = _PROJECTORS["figure-eight"].track((0.3, 0.2, 1.8), 1.0)
    assert r.status == ProjectionStatus.TUBE_LIMIT and r.tube_margin < 0.0
    # a custom margin refuses earlier
    strict = Projector(PATHS["circle"], min_tube_margin=0.1)
    assert strict.track((0.1, 0.0, 1.0), 0.1).status == ProjectionStatus.TUBE_LIMIT
    assert strict.track((0.5, 0.0, 1.0), 0.1).ok


def test_open_path_ends() -> None:
    proj = _PROJECTORS["line"]
    r = proj.global_search((-1.0, -1.0, 1.0))
    assert r.status == ProjectionStatus.OUT_OF_RANGE and r.s == 0.0
    assert r.distance == pytest.approx(math.sqrt(2.0))
    r = proj.track((5.0, 2.0, 3.0), 3.0)
    assert r.status == ProjectionStatus.OUT_OF_RANGE and r.s > PATHS["line"].s_range[1]
    r = _PROJECTORS["spline-open"].global_search((-2.0, -1.0, 1.0))
    assert r.status == ProjectionStatus.OUT_OF_RANGE


def test_open_surface_curve_near_its_ends() -> None:
    line = SurfacePath("x - 0.5*z", "y - 2", (0.0, 2.0, 0.0), s_range=(-1.0, 3.0))
    proj = Projector(line)
    d = np.array([0.5, 0.0, 1.0]) / math.sqrt(1.25)
    normal = np.array([0.0, 1.0, 0.0])
    for s in (-0.98, 0.0, 2.97):
        p = np.array([0.0, 2.0, 0.0]) + s * d + 0.3 * normal
        r = proj.track(p, s + 0.05)
        assert r.ok and r.s == pytest.approx(s, abs=1e-10) and r.distance == pytest.approx(0.3)
        g = proj.global_search(p)
        assert g.ok and g.s == pytest.approx(s, abs=1e-10)
    r = proj.track(np.array([0.0, 2.0, 0.0]) + 3.5 * d, 2.9)  # beyond the end, on the margin
    assert r.status == ProjectionStatus.OUT_OF_RANGE and r.s == pytest.approx(3.5, abs=1e-9)


def test_no_convergence_is_reported() -> None:
    proj = Projector(PATHS["circle"], max_iterations=1)
    r = proj.track((1.2 * math.cos(0.5), 1.2 * math.sin(0.5), 1.0), 0.0)
    assert r.status == ProjectionStatus.NO_CONVERGENCE and r.iterations == 1


def test_bad_input() -> None:
    proj = _PROJECTORS["circle"]
    with pytest.raises(ValueError, match="^P:"):
        proj.track((0.0, float("nan"), 1.0), 0.0)
    with pytest.raises(ValueError, match="^P:"):
        proj.global_search((0.0, 1.0))
    with pytest.raises(ValueError, match="^s_prev:"):
        proj.track((1.0, 0.0, 1.0), float("inf"))
    with pytest.raises(ValueError, match="^path:"):
        Projector("circle")
    with pytest.raises(ValueError, match="^samples:"):
        Projector(PATHS["circle"], samples=3)
