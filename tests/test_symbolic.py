"""Symbolic checks of the derivation (SymPy, exact).

Identities are checked either by exact simplification or, for expressions too large to simplify, in
exact rational arithmetic at random rational points (angles chosen with rational sine and cosine):
two rational functions that agree at random points agree identically with probability one.
"""

import random

import pytest
import sympy as sp
from quadpath.derive.model import MIXING
from quadpath.derive.normal_form import derive


@pytest.fixture(scope="module", params=[False, True], ids=["tangent", "yawref"])
def nf(request):
    return derive(yaw_reference=request.param)


@pytest.fixture(scope="module")
def tangent_nf():
    return derive(yaw_reference=False)


def test_W_has_unit_determinant_and_the_printed_inverse():
    """eqs. 13 and 14."""
    a, b, eps = sp.symbols("alpha beta epsilon", real=True)
    ca, sa, cb, sb = sp.cos(a), sp.sin(a), sp.cos(b), sp.sin(b)
    W = sp.Matrix([[ca * cb, sa * cb, sb, 0], [-sa, ca, 0, 0], [-ca * sb, -sa * sb, cb, 0],
                   [-eps * ca * cb, -eps * sa * cb, -eps * sb, 1]])
    W_inv = sp.Matrix([[ca * cb, -sa, -ca * sb, 0], [sa * cb, ca, -sa * sb, 0], [sb, 0, cb, 0], [eps, 0, 0, 1]])
    assert sp.simplify(W.det()) == 1
    assert sp.simplify(W * W_inv - sp.eye(4)) == sp.zeros(4)
    assert sp.simplify(W_inv * W - sp.eye(4)) == sp.zeros(4)


def test_tangent_frame_is_eq7(tangent_nf):
    """n1, n2 of the derivation are rows 2 and 3 of eq. 7 for eta' = k (c_a c_b, s_a c_b, s_b), |beta| < pi/2.

    Exact at angles with rational sine and cosine in all four quadrants of alpha and both signs of beta.
    """
    nf = tangent_nf
    rel = sp.Matrix(sp.symbols("r0:3", real=True))
    position = {nf.model.x[i]: nf.jet[0, i] + rel[i] for i in range(3)}
    e1 = nf.chain.expand(nf.xi[0][1]).xreplace(position)
    e2 = nf.chain.expand(nf.xi[0][2]).xreplace(position)
    for (ca, sa), (cb, sb), k in [((sp.Rational(3, 5), sp.Rational(4, 5)), (sp.Rational(12, 13), sp.Rational(5, 13)), 2),
                                  ((-sp.Rational(8, 17), sp.Rational(15, 17)), (sp.Rational(4, 5), -sp.Rational(3, 5)), 3),
                                  ((-sp.Rational(7, 25), -sp.Rational(24, 25)), (1, 0), sp.Rational(1, 2)),
                                  ((sp.Rational(20, 29), -sp.Rational(21, 29)), (sp.Rational(3, 5), sp.Rational(4, 5)), 7)]:
        eta1 = {nf.jet[1, 0]: k * ca * cb, nf.jet[1, 1]: k * sa * cb, nf.jet[1, 2]: k * sb}
        n1 = sp.Matrix([-sa, ca, 0])
        n2 = sp.Matrix([-ca * sb, -sa * sb, cb])
        assert sp.expand(e1.xreplace(eta1) - n1.dot(rel)) == 0
        assert sp.expand(e2.xreplace(eta1) - n2.dot(rel)) == 0


def test_mixing_inverse_of_statement_2():
    m, c_rho, l_arm, j0, jpsi = sp.symbols("m c_rho l J0 Jpsi", positive=True)
    M = sp.diag(1 / m, c_rho, l_arm / j0, l_arm / jpsi)
    inverse = MIXING.T * M.inv() / 4
    assert sp.simplify(inverse * M * MIXING) == sp.eye(4)
    assert MIXING * MIXING.T == 4 * sp.eye(4)


def test_closest_point_rate_keeps_the_closest_point_condition(tangent_nf):
    """s' = (eta'.V)/(|eta'|^2 - (P - eta).eta'') makes d/dt [(P - eta(s)).eta'(s)] = 0 (docs/paper-notes.md)."""
    nf = tangent_nf
    position, velocity = nf.model.x[0:3, 0], nf.model.x[3:6, 0]
    eta0, eta1, eta2 = (nf.jet[k, :].T for k in range(3))
    s_dot = nf.chain.expand(nf.s_dot)
    rate = (velocity - eta1 * s_dot).dot(eta1) + (position - eta0).dot(eta2 * s_dot)
    assert sp.simplify(rate) == 0


def _vector_field(nf):
    """The augmented vector field written directly (not through derive/chain.py)."""
    x, jet = nf.model.x, nf.jet
    rel = x[0:3, 0] - jet[0, :].T
    s_dot = jet[1, :].dot(x[3:6, 0].T) / (jet[1, :].dot(jet[1, :]) - rel.dot(jet[2, :].T))
    field = {x[i]: nf.model.drift[i] for i in range(16)}
    for k in range(5):
        for i in range(3):
            field[jet[k, i]] = jet[k + 1, i] * s_dot
    field[nf.sigma] = sp.sqrt(jet[1, :].dot(jet[1, :])) * s_dot
    if nf.yaw_jet is not None:
        for k in range(4):
            field[nf.yaw_jet[k]] = nf.yaw_jet[k + 1] * s_dot
    return field


def _evaluate(nf, matrix, point):
    """Exact value of ``matrix`` at ``point``, evaluating the intermediates layer by layer (small simplifications)."""
    chain = nf.chain
    needed = chain.dependencies(matrix)
    values = dict(point)
    for symbol, definition in chain.definitions.items():
        if symbol in needed:
            values[symbol] = sp.radsimp(sp.simplify(definition.xreplace(values)))
    return matrix.xreplace(values).applyfunc(lambda e: sp.simplify(e))


def _rational_point(nf, seed):
    rng = random.Random(seed)

    def rational():
        return sp.Rational(rng.randint(-9, 9), rng.randint(1, 5))

    symbols = list(nf.model.x) + list(nf.jet) + [nf.sigma] + (list(nf.yaw_jet) if nf.yaw_jet is not None else [])
    point = {s: rational() for s in symbols}
    g, l = sp.Rational(981, 100), sp.Rational(1, 2)
    point.update({nf.model.g: g, nf.model.l: l})
    scale = sp.Rational(rng.randint(1, 4), 3)
    point.update({nf.jet[1, 0]: 12 * scale, nf.jet[1, 1]: 16 * scale, nf.jet[1, 2]: 21 * scale})  # |eta'| = 29 scale
    x = nf.model.x
    triples = [(3, 4), (5, 12), (8, 15), (7, 24), (20, 21)]
    for index in (6, 7, 8):
        p, q = rng.choice(triples)
        point[x[index]] = sp.atan(sp.Rational(rng.choice([-1, 1]) * p, q))
    point[x[12]] = l * g * sp.atanh(sp.Rational(rng.randint(-4, 4), 5))
    if nf.yaw_jet is not None:
        point[nf.yaw_jet[0]] = sp.atan(sp.Rational(4, 3))  # h orthogonal to the tangent: |n1_raw| = 1, exact
    rel = [point[x[i]] - point[nf.jet[0, i]] for i in range(3)]
    tube = sum(point[nf.jet[1, i]] ** 2 for i in range(3)) - sum(rel[i] * point[nf.jet[2, i]] for i in range(3))
    if tube <= 0:
        for i in range(3):
            point[x[i]] = point[nf.jet[0, i]]
    return point


def _directional_derivative(expr, values, tangents):
    """d/d eps expr(z0 + eps f0) at eps = 0 by exact forward-mode evaluation of SymPy's expression tree."""
    memo = {}

    def walk(e):
        if e in memo:
            return memo[e]
        if e.is_Symbol:
            result = (values[e], tangents.get(e, sp.Integer(0)))
        elif e.is_Number or e is sp.pi:
            result = (e, sp.Integer(0))
        elif e.is_Add:
            parts = [walk(a) for a in e.args]
            result = (sp.Add(*[p[0] for p in parts]), sp.Add(*[p[1] for p in parts]))
        elif e.is_Mul:
            parts = [walk(a) for a in e.args]
            value = sp.Mul(*[p[0] for p in parts])
            slope = sp.Add(*[parts[i][1] * sp.Mul(*[p[0] for j, p in enumerate(parts) if j != i])
                             for i in range(len(parts))])
            result = (value, slope)
        elif e.is_Pow and e.args[1].is_Number:
            (b, db), n = walk(e.args[0]), e.args[1]
            result = (b**n, n * b ** (n - 1) * db)
        elif isinstance(e, sp.atan2):
            (y, dy), (x, dx) = walk(e.args[0]), walk(e.args[1])
            result = (sp.atan2(y, x), (x * dy - y * dx) / (x**2 + y**2))
        else:
            (a, da), = [walk(arg) for arg in e.args]
            rules = {sp.sin: lambda: (sp.sin(a), sp.cos(a) * da), sp.cos: lambda: (sp.cos(a), -sp.sin(a) * da),
                     sp.tanh: lambda: (sp.tanh(a), (1 - sp.tanh(a) ** 2) * da)}
            result = rules[type(e)]()
        memo[e] = result
        return result

    return walk(expr)[1]


def test_xi_chain_is_the_time_derivative_along_the_vector_field(nf):
    """xi_{k+1} = d xi_k / dt (Statement 1), k = 1, 2, 3, against a direct Lie derivative, exactly.

    Direct route: the fully expanded xi_k (no intermediates, SymPy's own tree) differentiated along the vector
    field written out in _vector_field, by exact forward-mode evaluation at a rational point.
    """
    field = _vector_field(nf)
    point = _rational_point(nf, seed=11)
    tangents = {z: sp.nsimplify(f.xreplace(point)) for z, f in field.items()}
    for k in range(3):
        for j in range(4):
            direct = _directional_derivative(nf.chain.expand(nf.xi[k][j]), point, tangents)
            layered = _evaluate(nf, sp.Matrix([nf.xi[k + 1][j]]), point)[0]
            assert sp.simplify(direct - layered) == 0, f"xi{k + 2}[{j}]"


def test_q_and_b_are_the_lie_derivatives_of_xi4(nf):
    """xi4' = q + b U (eq. 12): q = L_f0 xi4 and b[:, j] = L_gj xi4, exactly, against the expanded xi4."""
    field = _vector_field(nf)
    point = _rational_point(nf, seed=12)
    drift = {z: sp.nsimplify(f.xreplace(point)) for z, f in field.items()}
    q = _evaluate(nf, nf.q, point)
    b = _evaluate(nf, nf.b, point)
    x = nf.model.x
    for j in range(4):
        expanded = nf.chain.expand(nf.xi[3][j])
        assert sp.simplify(_directional_derivative(expanded, point, drift) - q[j]) == 0, f"q[{j}]"
        for column, index in enumerate((13, 15, 10, 11)):  # rho1' = v1, rho2' = v2, theta'' = v3, psi'' = v4
            slope = _directional_derivative(expanded, point, {x[index]: sp.Integer(1)})
            assert sp.simplify(slope - b[j, column]) == 0, f"b[{j}, {column}]"


def test_det_b_closed_form_exactly(nf):
    """det b = -sech^2(ubar1/(l g)) d^2 cos(psi) / (1 - (P - eta).eta''/|eta'|^2); det b0 = -g^2."""
    x, jet, g, l = nf.model.x, nf.jet, nf.model.g, nf.model.l
    d = l * g * sp.tanh(x[12] / (l * g)) + g
    rel = x[0:3, 0] - jet[0, :].T
    closed = -(1 - sp.tanh(x[12] / (l * g)) ** 2) * d**2 * sp.cos(x[8]) / (
        1 - rel.dot(jet[2, :].T) / jet[1, :].dot(jet[1, :]))
    for seed in (1, 2, 3):
        point = _rational_point(nf, seed)
        b = _evaluate(nf, nf.b, point)
        b0 = _evaluate(nf, nf.b0, point)
        assert sp.simplify(b.det() - closed.xreplace(point)) == 0
        assert sp.simplify(b0.det() + point[g] ** 2) == 0
        assert b != b0


def test_btilde_vanishes_at_the_nominal_state(nf):
    x, jet = nf.model.x, nf.jet
    nominal = {x[0]: jet[0, 0], x[1]: jet[0, 1], x[2]: jet[0, 2], x[7]: 0, x[8]: 0, x[12]: 0}
    point = _rational_point(nf, seed=5)
    point.update({key: sp.sympify(value).xreplace(point) for key, value in nominal.items()})
    assert _evaluate(nf, nf.btilde, point) == sp.zeros(4)


def _zero_deviation_helix(nf, radius, climb, yaw_reference):
    """State flying the helix (R cos s, R sin s, c s) at s = 0 at constant speed with yaw along the tangent.

    |eta'| = 5 (R = 4, c = 3; R = 5, c = 0 for the circle); the speed is chosen so that the required thrust
    tilt is exactly asin(3/5): horizontal acceleration R s'^2 = 3 g / 4, thrust d = 5 g / 4.
    """
    x, jet, g, l = nf.model.x, nf.jet, nf.model.g, nf.model.l
    g_value, l_value = sp.Rational(981, 100), sp.Rational(1, 2)
    s_dot = sp.sqrt(sp.Rational(3, 4) * g_value / radius)
    jets = [(radius, 0, 0), (0, radius, climb), (-radius, 0, 0), (0, -radius, 0), (radius, 0, 0), (0, radius, 0)]
    point = {g: g_value, l: l_value, nf.sigma: 0}
    point.update({jet[k, i]: jets[k][i] for k in range(6) for i in range(3)})
    values = [radius, 0, 0, 0, radius * s_dot, climb * s_dot,
              sp.pi / 2, 0, -sp.asin(sp.Rational(3, 5)), s_dot, 0, 0,
              l_value * g_value * sp.atanh(g_value / 4 / (l_value * g_value)), 0, 0, 0]
    point.update({x[i]: values[i] for i in range(16)})
    if yaw_reference:
        point.update({nf.yaw_jet[0]: sp.pi / 2, nf.yaw_jet[1]: 1, nf.yaw_jet[2]: 0, nf.yaw_jet[3]: 0,
                      nf.yaw_jet[4]: 0})
    return point


def _zero_deviation_line(nf, yaw_reference):
    x, jet, g, l = nf.model.x, nf.jet, nf.model.g, nf.model.l
    direction = (1, 2, 2)  # |eta'| = 3, parameter s is not arc length
    speed = sp.Rational(3, 2)
    point = {g: sp.Rational(981, 100), l: sp.Rational(1, 2), nf.sigma: 0}
    point.update({jet[0, i]: 0 for i in range(3)})
    point.update({jet[1, i]: direction[i] for i in range(3)})
    point.update({jet[k, i]: 0 for k in range(2, 6) for i in range(3)})
    values = [0, 0, 0, *(speed * c / 3 for c in direction), sp.atan2(2, 1), 0, 0, 0, 0, 0, 0, 0, 0, 0]
    point.update({x[i]: values[i] for i in range(16)})
    if yaw_reference:
        point.update({nf.yaw_jet[0]: sp.atan2(2, 1), **{nf.yaw_jet[k]: 0 for k in range(1, 5)}})
    return point


@pytest.mark.parametrize("path", ["line", "circle", "helix"])
def test_q_vanishes_at_zero_deviation(nf, path):
    """q(0, phi) = 0 for lines, circles and helices at constant speed with yaw along the tangent (docs/paper-notes.md)."""
    yaw_reference = nf.yaw_jet is not None
    if path == "line":
        point = _zero_deviation_line(nf, yaw_reference)
    else:
        point = _zero_deviation_helix(nf, 5 if path == "circle" else 4, 0 if path == "circle" else 3, yaw_reference)
    assert _evaluate(nf, nf.q, point) == sp.zeros(4, 1)
    for k in (1, 2, 3):  # zero deviation: e, dphi and their derivatives vanish
        assert list(_evaluate(nf, nf.xi[k], point)[1:]) == [0, 0, 0]
