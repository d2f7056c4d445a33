"""Paths: jets against finite differences and symbolic derivatives, arc length against
quadrature, spline smoothness and table, safe expression parsing, surface intersection curves,
vertical-tangent refusal (Remark 2), argument validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from quadpath.paths import (
    Circle,
    FigureEight,
    Helix,
    Line,
    Path,
    Viviani,
    check_vertical_tangent,
    max_tangent_elevation,
    min_angle_from_vertical,
    with_yaw_reference,
)
from quadpath.paths.expression import ExpressionPath, ExpressionYaw, parse_expression
from quadpath.paths.spline import SplinePath
from quadpath.paths.surface import SurfacePath
from scipy.integrate import quad
from scipy.special import ellipe

WAYPOINTS = [
    [0.0, 0.0, 1.0],
    [2.0, 0.5, 1.2],
    [3.0, 2.0, 1.5],
    [1.5, 3.5, 1.3],
    [-0.5, 2.5, 1.0],
    [-1.0, 1.0, 0.8],
]


def _builtin_paths() -> dict[str, Path]:
    return {
        "line": Line((0.0, 0.0, 1.0), (3.0, 1.0, 2.0)),
        "circle": Circle(1.5, center=(0.0, 0.0, 1.0)),
        "circle-tilted": Circle(1.2, center=(1.0, 0.0, 2.0), normal=(0.3, -0.2, 1.0)),
        "helix": Helix(1.5, 0.5, turns=2.0, center=(0.0, 0.0, 1.0)),
        "figure-eight": FigureEight(2.0, 2.0, 0.5, center=(0.0, 0.0, 1.5)),
        "viviani": Viviani(1.0, center=(0.0, 0.0, 1.0)),
        "spline-open": SplinePath(WAYPOINTS, closed=False),
        "spline-closed": SplinePath(WAYPOINTS, closed=True),
        "expression": ExpressionPath(
            "2*cos(s)", "sin(s)*(1 + 0.3*cos(s))", "1 + 0.2*sin(3*s)", [0, 2 * math.pi],
            closed=True,
        ),
        "surface": SurfacePath("x**2 + y**2 - 2.25", "z - 0.3*x - 1", (1.5, 0.0, 1.45)),
    }


PATHS = _builtin_paths()

# The analytic built-ins written as expressions: SymPy differentiates them independently.
SYMBOLIC = {
    "helix": ("1.5*cos(s)", "1.5*sin(s)", "1 + 0.5*s/(2*pi)"),
    "figure-eight": ("2*sin(s)", "2*sin(s)*cos(s)", "1.5 + 0.5*cos(s)"),
    "viviani": ("1 + cos(s)", "sin(s)", "1 + 2*sin(s/2)"),
    "circle": ("1.5*cos(s)", "1.5*sin(s)", "1"),
}


def _sample_s(path: Path, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a, b = path.s_range
    return rng.uniform(a, b, n)


def _fd_derivative(f, s: float, h: float) -> np.ndarray:
    """8th-order central difference of f at s."""
    c = [4 / 5, -1 / 5, 4 / 105, -1 / 280]
    return sum(ck * (f(s + (k + 1) * h) - f(s - (k + 1) * h)) for k, ck in enumerate(c)) / h


@pytest.mark.parametrize("name", sorted(PATHS))
def test_jet_rows_are_derivatives_of_each_other(name: str) -> None:
    path = PATHS[name]
    scale = path.length / (path.s_range[1] - path.s_range[0])  # ~ |eta'|
    h = 2e-3 * (path.s_range[1] - path.s_range[0]) / (2 * math.pi)
    for s in _sample_s(path, 6, seed=1).tolist():
        jet = path.jet(s)
        assert jet.shape == (6, 3)
        for k in range(1, 6):
            fd = _fd_derivative(lambda u, k=k: path.jet(u)[k - 1], s, h)
            mag = max(1.0, float(np.max(np.abs(jet[k]))), scale)
            tol = 1e-8
            assert np.max(np.abs(fd - jet[k])) <= tol * mag, (name, s, k)


@pytest.mark.parametrize("name", sorted(SYMBOLIC))
def test_analytic_jets_match_sympy(name: str) -> None:
    path = PATHS[name]
    ref = ExpressionPath(*SYMBOLIC[name], path.s_range, closed=path.closed)
    for s in _sample_s(path, 20, seed=2).tolist() + [path.s_range[0], 17.3, -4.1]:
        assert np.allclose(path.jet(s), ref.jet(s), rtol=0, atol=1e-12), (name, s)


def test_tilted_circle_geometry() -> None:
    c = PATHS["circle-tilted"]
    s = np.linspace(0, 2 * math.pi, 50)
    j = c.jet(s)
    n = c.normal
    assert np.allclose(np.linalg.norm(j[:, 0] - c.center, axis=1), 1.2, atol=1e-14)
    assert np.allclose((j[:, 0] - c.center) @ n, 0.0, atol=1e-14)
    # counter-clockwise about the normal: (eta - c) x eta' points along n
    cr = np.cross(j[:, 0] - c.center, j[:, 1])
    assert np.all(cr @ n > 0)


def test_spline_matches_scipy_derivatives() -> None:
    for name in ("spline-open", "spline-closed"):
        path = PATHS[name]
        s = np.linspace(*path.s_range, 333)
        jets = path.jet(s)
        for k in range(6):
            assert np.allclose(jets[:, k], path.spline(s, nu=k), rtol=0, atol=1e-10)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_scalar_and_array_jets_agree(name: str) -> None:
    path = PATHS[name]
    s = _sample_s(path, 9, seed=3)
    arr = path.jet(s)
    assert arr.shape == (9, 6, 3)
    for i, si in enumerate(s.tolist()):
        assert np.allclose(arr[i], path.jet(si), rtol=1e-13, atol=1e-13)
        assert np.array_equal(np.array(path.jet2(si)), path.jet(si)[:3])
        flat = path.jet_flat(si)
        assert type(flat) is list and all(type(v) is float for v in flat)
        assert np.array_equal(np.array(flat), path.jet(si).ravel())
    assert path.jet(s.reshape(3, 3)).shape == (3, 3, 6, 3)
    with pytest.raises(ValueError, match="^s: expected a finite parameter"):
        path.jet_flat(math.nan)
    assert np.array_equal(path.jet(np.float64(s[0])), path.jet(float(s[0])))


@pytest.mark.parametrize("name", sorted(PATHS))
def test_jet_rows_equal_the_rows_of_the_full_jet(name: str) -> None:
    path = PATHS[name]
    s = _sample_s(path, 40, seed=5).reshape(8, 5)
    full = path.jet(s)
    for rows in (slice(0, 1), slice(1, 2), slice(1, 3), slice(0, 3), slice(2, 6), slice(0, 6),
                 slice(3, None), slice(1, -1)):
        assert np.array_equal(path.jet(s, rows), full[..., rows, :])
        assert np.array_equal(path.jet(float(s[0, 0]), rows), path.jet(float(s[0, 0]))[rows])
    assert np.array_equal(path.speed(s), np.sqrt(np.sum(full[..., 1, :] ** 2, axis=-1)))
    assert np.array_equal(path.position(s), full[..., 0, :])
    with pytest.raises(ValueError, match="rows"):
        path.jet(s, 1)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_arc_length_against_quadrature(name: str) -> None:
    path = PATHS[name]
    a, b = path.s_range
    for s in _sample_s(path, 4, seed=4).tolist() + [b]:
        ref, _err = quad(lambda u: path.speed(u), a, s, epsabs=1e-13, epsrel=1e-13, limit=400)
        assert abs(path.arc_length(s) - ref) <= 1e-10 * max(1.0, ref), (name, s)
    assert abs(path.length - path.arc_length(b)) <= 1e-12 * path.length
    grid = np.linspace(a - 0.5, b + 0.5, 301)
    sig = path.arc_length(grid)
    assert np.all(np.diff(sig) > 0.0)


@pytest.mark.parametrize("name", [n for n in sorted(PATHS) if PATHS[n].closed])
def test_closed_arc_length_counts_laps(name: str) -> None:
    path = PATHS[name]
    per, length = path.period, path.length
    for s in _sample_s(path, 5, seed=5).tolist():
        for laps in (-1, 1, 2):
            assert abs(path.arc_length(s + laps * per) - (path.arc_length(s) + laps * length)) <= (
                1e-10 * length
            )
        assert np.allclose(path.jet(s + per), path.jet(s), atol=1e-9)
    # continuous at the seam
    eps = 1e-9
    a = path.s_range[0]
    assert abs(path.arc_length(a + per + eps) - path.arc_length(a + per - eps)) < 1e-7


def test_open_arc_length_beyond_the_ends() -> None:
    line = PATHS["line"]
    assert line.arc_length(-1.0) == pytest.approx(-1.0)
    spline = PATHS["spline-open"]
    b = spline.s_range[1]
    ref, _ = quad(lambda u: spline.speed(u), b, b + 0.7, epsabs=1e-13, epsrel=1e-13)
    assert spline.arc_length(b + 0.7) - spline.length == pytest.approx(ref, abs=1e-10)


def test_spline_interpolates_and_is_c6_at_knots() -> None:
    for closed in (False, True):
        path = SplinePath(WAYPOINTS, closed=closed)
        bp, coef = path.breakpoints, path.coefficients
        m = bp.size - 1
        assert coef.shape == (m, 8, 3)
        assert np.allclose(path.position(bp[: len(WAYPOINTS)]), WAYPOINTS, atol=1e-12)
        # documented table form: eta(s) = sum_j coef[i, j] (s - bp[i])^j
        for i in range(m):
            s = bp[i] + 0.37 * (bp[i + 1] - bp[i])
            w = s - bp[i]
            assert np.allclose(sum(coef[i, j] * w**j for j in range(8)), path.position(s),
                               atol=1e-12)
        from math import factorial

        joints = range(1, m + 1) if closed else range(1, m)
        for i in joints:
            h = bp[i] - bp[i - 1]
            left = [sum(coef[i - 1, j] * factorial(j) / factorial(j - k) * h ** (j - k)
                        for j in range(k, 8)) for k in range(7)]
            right = [coef[i % m, k] * factorial(k) for k in range(7)]
            for k in range(7):  # derivatives 0..6 continuous (C^6, so C^5 as required)
                scale = max(1.0, float(np.max(np.abs(right[k]))))
                assert np.max(np.abs(left[k] - right[k])) <= 1e-9 * scale, (closed, i, k)
        # a 7th derivative does jump somewhere (degree 7): the check above is not vacuous
        jumps = [np.max(np.abs(coef[i - 1, 7] - coef[i % m, 7])) for i in joints]
        assert max(jumps) > 1e-6


def test_spline_parameterizations_and_validation() -> None:
    chord = SplinePath(WAYPOINTS)
    cen = SplinePath(WAYPOINTS, parameterization="centripetal")
    assert cen.s_range[1] < chord.s_range[1]
    given = SplinePath(WAYPOINTS, s_values=np.arange(len(WAYPOINTS), dtype=float))
    assert given.s_range == (0.0, len(WAYPOINTS) - 1.0)
    # a closed list that repeats its first point is accepted
    assert SplinePath(WAYPOINTS + [WAYPOINTS[0]], closed=True).waypoints.shape == (6, 3)
    with pytest.raises(ValueError, match="waypoints"):
        SplinePath([[0, 0, 0]])
    with pytest.raises(ValueError, match="waypoints"):
        SplinePath([[0, 0, 0], [1, 1, float("nan")]])
    with pytest.raises(ValueError, match="waypoints"):
        SplinePath([[0, 0, 0], [1, 1, 1], [1, 1, 1]])
    with pytest.raises(ValueError, match="waypoints"):
        SplinePath([[0, 0], [1, 1]])
    with pytest.raises(ValueError, match="parameterization"):
        SplinePath(WAYPOINTS, parameterization="uniformish")
    with pytest.raises(ValueError, match="s_values"):
        SplinePath(WAYPOINTS, s_values=[0, 1, 1, 2, 3, 4])


@pytest.mark.parametrize(
    "text",
    [
        "__import__('os').system('true')",
        "s.__class__",
        "(lambda: s)()",
        "[s][0]",
        "{'a': s}",
        "s if s > 0 else 0",
        "s > 1",
        "'abc'",
        "os",
        "open('x')",
        "sin(s, s)",
        "sin(x=s)",
        "s^2",
        "exp",
        "s ** 1000",
        "True",
        "1j * s",
        "sin(*[s])",
        "",
        "s +",
        "x",
    ],
)
def test_parser_rejects_unsafe_or_invalid(text: str) -> None:
    with pytest.raises(ValueError, match=r"^path\.x: "):
        parse_expression(text, "path.x")


def test_parser_builds_expected_sympy() -> None:
    import sympy as sp
    from quadpath.paths.expression import S

    e = parse_expression("2*cos(s)**2 - sqrt(s) / 3 + pi * E + atan2(s, 1) - -s", "path.y")
    ref = 2 * sp.cos(S) ** 2 - sp.sqrt(S) / 3 + sp.pi * sp.E + sp.atan2(S, 1) + S
    assert sp.simplify(e - ref) == 0
    assert parse_expression("R*s", "path.z", parameters={"R": 2.5}) == 2.5 * S
    x, y, z = sp.symbols("x y z", real=True)
    assert parse_expression("x**2 + y - z", "path.surface1", ("x", "y", "z")) == x**2 + y - z


def test_expression_path_validation_names_fields() -> None:
    with pytest.raises(ValueError, match=r"path\.y"):
        ExpressionPath("cos(s)", "s.real", "0", [0, 1])
    with pytest.raises(ValueError, match=r"path\.closed"):
        ExpressionPath("cos(s)", "sin(s)", "s", [0, 2 * math.pi], closed=True)
    with pytest.raises(ValueError, match=r"path"):
        ExpressionPath("log(s)", "0", "0", [-1, 1])  # not finite / not defined
    with pytest.raises(ValueError, match=r"path"):
        ExpressionPath("s**2", "0", "0", [-1, 1])  # eta'(0) = 0: not regular
    with pytest.raises(ValueError, match=r"path\.s_range"):
        ExpressionPath("s", "0", "0", [1, 0])
    with pytest.raises(ValueError, match=r"path\.yaw"):
        ExpressionPath("s", "0", "0", [0, 1], yaw="import os")
    with pytest.raises(ValueError, match=r"path\.yaw"):  # 0.5 s does not repeat after 2 pi
        ExpressionPath("cos(s)", "sin(s)", "0", [0, 2 * math.pi], closed=True, yaw="0.5*s")
    ExpressionPath("cos(s)", "sin(s)", "0", [0, 2 * math.pi], closed=True, yaw="s + pi/2")


def test_expression_path_exposes_sympy_and_yaw() -> None:
    import sympy as sp
    from quadpath.paths.expression import S

    p = ExpressionPath("cos(s)", "sin(s)", "0.1*s", [0, 6], yaw="s + pi/2")
    assert p.expressions[2] == sp.Float(0.1) * S
    assert len(p.jet_expressions) == 6 and all(len(r) == 3 for r in p.jet_expressions)
    assert sp.simplify(p.jet_expressions[3][0] - sp.sin(S)) == 0
    assert p.has_yaw_reference
    assert np.allclose(p.yaw_jet(1.0), [1.0 + math.pi / 2, 1.0, 0.0, 0.0, 0.0])
    assert ExpressionPath("s", "0", "0", [0, 1]).yaw_jet(0.5) is None


def test_surface_curve_lies_on_both_surfaces_with_unit_speed() -> None:
    path = PATHS["surface"]
    assert path.closed
    s = np.linspace(-2.0, 2.0 * path.period + 1.0, 1501)
    jets = path.jet(s)
    p = jets[:, 0]
    assert np.max(np.abs(p[:, 0] ** 2 + p[:, 1] ** 2 - 2.25)) < 1e-12
    assert np.max(np.abs(p[:, 2] - 0.3 * p[:, 0] - 1.0)) < 1e-12
    assert np.max(np.abs(np.linalg.norm(jets[:, 1], axis=1) - 1.0)) < 1e-12
    # tangent = normalized grad f1 x grad f2
    n = np.cross(np.stack([2 * p[:, 0], 2 * p[:, 1], 0 * p[:, 0]], 1), [-0.3, 0.0, 1.0])
    n /= np.linalg.norm(n, axis=1)[:, None]
    assert np.max(np.abs(n - jets[:, 1])) < 1e-12
    # the cut is an ellipse with semi-axes 1.5 and 1.5 sqrt(1.09): perimeter by elliptic E
    a, b = 1.5 * math.sqrt(1.09), 1.5
    assert path.period == pytest.approx(4 * a * ellipe(1 - b * b / (a * a)), abs=1e-9)
    # parameter is arc length: chord lengths of a fine sampling add up to s
    fine = np.linspace(0.0, 1.0, 20001)
    pts = path.position(fine)
    assert np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)) == pytest.approx(1.0, abs=1e-9)
    assert path.arc_length(2.5) == 2.5
    # exposes the SymPy surfaces
    assert len(path.surface_expressions) == 2 and path.tangent_expression.shape == (3, 1)


def test_surface_sphere_plane_circle_and_open_range() -> None:
    # sphere radius 2 cut by x + y + 2z = 1: circle of radius sqrt(4 - 1/6)
    c = SurfacePath("x**2 + y**2 + z**2 - 4", "x + y + 2*z - 1", (1.0, 1.0, 0.0))
    assert c.period == pytest.approx(2 * math.pi * math.sqrt(4 - 1 / 6), abs=1e-9)
    j = c.jet(1.234)
    kappa = np.linalg.norm(j[2])
    assert kappa == pytest.approx(1 / math.sqrt(4 - 1 / 6), rel=1e-9)
    line = SurfacePath("x - 0.5*z", "y - 2", (0.0, 2.0, 0.0), s_range=(-1.0, 3.0))
    assert not line.closed and line.s_range == (-1.0, 3.0)
    d = np.array([0.5, 0.0, 1.0]) / math.sqrt(1.25)
    assert np.allclose(line.position(2.0), np.array([0.0, 2.0, 0.0]) + 2.0 * d, atol=1e-12)
    assert np.allclose(line.jet(2.0)[2:], 0.0, atol=1e-12)


def test_surface_validation() -> None:
    with pytest.raises(ValueError, match=r"path\.surface1"):
        SurfacePath("x**2 + w", "z", (1, 0, 0))
    with pytest.raises(ValueError, match=r"path\.surface2"):
        SurfacePath("x**2 + y**2 - 1", "z.real", (1, 0, 0))
    with pytest.raises(ValueError, match=r"path\.start"):  # parallel planes never meet
        SurfacePath("z - 1", "z - 2", (0, 0, 1))
    with pytest.raises(ValueError, match=r"path\.s_range"):
        SurfacePath("x - z", "y", (0, 0, 0), s_range=(1.0, 2.0))
    with pytest.raises(ValueError, match=r"path\.surface1"):  # an open curve, no s_range
        SurfacePath("x - z", "y", (0, 0, 0), max_length=20.0)


def test_vertical_tangent_refused_unless_yaw_reference() -> None:
    vertical = Circle(1.0, center=(0, 0, 2), normal=(0, 1, 0))
    with pytest.raises(ValueError, match="vertical"):
        check_vertical_tangent(vertical)
    check_vertical_tangent(with_yaw_reference(vertical, ExpressionYaw("0")))
    up = Line((0, 0, 0), (0.01, 0, 5))
    with pytest.raises(ValueError, match="yaw reference"):
        check_vertical_tangent(up, 1.0)
    check_vertical_tangent(up, 0.05)  # 0.11 deg from vertical: allowed with a tiny limit
    steep = Helix(0.2, 10.0)
    elev, _ = max_tangent_elevation(steep)
    assert elev == pytest.approx(math.atan(10.0 / (2 * math.pi * 0.2)), abs=1e-12)
    with pytest.raises(ValueError, match="vertical"):
        check_vertical_tangent(steep, 10.0)
    check_vertical_tangent(steep, 5.0)
    elev, _s_at = max_tangent_elevation(PATHS["viviani"])
    assert elev == pytest.approx(math.pi / 4, abs=1e-9)
    assert min_angle_from_vertical(PATHS["viviani"]) == pytest.approx(45.0, abs=1e-7)
    assert min_angle_from_vertical(vertical) == pytest.approx(0.0, abs=1e-6)
    for name in ("circle", "figure-eight", "spline-closed", "surface"):
        check_vertical_tangent(PATHS[name])
    with pytest.raises(ValueError, match="min_angle_from_vertical_deg"):
        check_vertical_tangent(PATHS["circle"], 95.0)


def test_yaw_reference_wrapper_delegates() -> None:
    base = PATHS["circle"]
    p = with_yaw_reference(base, ExpressionYaw("s + pi/2"))
    assert p.has_yaw_reference and not base.has_yaw_reference
    assert np.array_equal(p.jet(0.4), base.jet(0.4)) and p.radius == base.radius
    assert p.yaw_jet(0.4).shape == (5,)
    with pytest.raises(ValueError, match="yaw"):
        with_yaw_reference(base, lambda s: [0.0, 1.0])


def test_constructor_validation_names_arguments() -> None:
    cases = [
        (lambda: Circle(-1.0), "radius"),
        (lambda: Circle(1.0, center=(0, 0)), "center"),
        (lambda: Circle(1.0, normal=(0, 0, 0)), "normal"),
        (lambda: Line((0, 0, 0), (0, 0, 0)), "end"),
        (lambda: Line((0, 0, float("inf")), (0, 0, 1)), "start"),
        (lambda: Helix(1.0, float("nan")), "pitch"),
        (lambda: Helix(1.0, 1.0, turns=0), "turns"),
        (lambda: FigureEight(height=0.0), "height"),
        (lambda: FigureEight(a="wide"), "a"),
        (lambda: Viviani(a=0), "a"),
    ]
    for make, name in cases:
        with pytest.raises(ValueError, match=rf"^{name}:"):
            make()


@pytest.mark.parametrize("name", ["circle", "spline-open", "expression"])
def test_jet_rejects_non_finite_parameter(name: str) -> None:
    with pytest.raises(ValueError, match="^s:"):
        PATHS[name].jet(float("nan"))
    with pytest.raises(ValueError, match="^s:"):
        PATHS[name].arc_length(np.array([0.0, np.inf]))


@pytest.mark.parametrize("name", sorted(PATHS))
def test_paths_pickle(name: str) -> None:
    import pickle

    path = PATHS[name]
    copy = pickle.loads(pickle.dumps(path))
    assert np.allclose(copy.jet(0.7), path.jet(0.7), rtol=0, atol=1e-13)
    yawed = ExpressionPath("cos(s)", "sin(s)", "0", [0, 2 * math.pi], closed=True, yaw="s")
    assert np.array_equal(pickle.loads(pickle.dumps(yawed)).yaw_jet(0.3), yawed.yaw_jet(0.3))
