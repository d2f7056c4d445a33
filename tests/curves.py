"""Test curves with exact jets from SymPy, independent of quadpath.paths.builtin."""

from __future__ import annotations

import numpy as np
import sympy as sp

S = sp.Symbol("s", real=True)

CURVES = {
    # helix, parameter is not arc length (|eta'| = sqrt(R^2 + c^2))
    "helix": (2 * sp.cos(S), 2 * sp.sin(S), sp.Rational(7, 10) * S),
    # closed 3D curve of varying curvature and climb, not arc-length parameterized
    "wavy_ellipse": (3 * sp.cos(S), sp.Rational(3, 2) * sp.sin(S), sp.Rational(1, 2) * sp.sin(2 * S)),
    # straight line with a non-unit, non-constant-speed parameterization
    "line_cubic_speed": (S + S**3 / 10, 2 * S + S**3 / 5, sp.Rational(1, 2) * S + S**3 / 20),
    # polynomial space curve
    "twisted_cubic": (S, S**2 / 2, S**3 / 6),
}


def jet_function(name: str):
    """s -> (6, 3) jet of the named curve."""
    expressions = CURVES[name]
    table = [[sp.diff(e, S, k) for e in expressions] for k in range(6)]
    function = sp.lambdify(S, table, "numpy")
    return lambda s: np.array(function(s), dtype=float)


def random_states(name: str, count: int, rng: np.random.Generator, offset: float = 0.3):
    """States near the curve (offset in the normal plane), their s and jets."""
    jet_of = jet_function(name)
    states, params, jets = [], [], []
    while len(states) < count:
        s = rng.uniform(-1.5, 1.5)
        jet = jet_of(s)
        t = jet[1] / np.linalg.norm(jet[1])
        a = np.cross(t, rng.normal(size=3))
        a /= np.linalg.norm(a)
        position = jet[0] + rng.uniform(0, offset) * a
        if jet[1] @ jet[1] - (position - jet[0]) @ jet[2] <= 0.2 * (jet[1] @ jet[1]):
            continue  # keep away from the tube limit
        x = np.empty(16)
        x[0:3] = position
        x[3:6] = rng.normal(scale=1.5, size=3)
        x[6] = rng.uniform(-np.pi, np.pi)
        x[7:9] = rng.uniform(-0.6, 0.6, size=2)
        x[9:12] = rng.normal(scale=1.0, size=3)
        x[12] = rng.uniform(-3, 3)
        x[13:16] = rng.normal(scale=1.0, size=3)
        states.append(x)
        params.append(s)
        jets.append(jet)
    return np.array(states), np.array(params), np.array(jets)
