
"""A curve given as the intersection of two surfaces f1(P) = f2(P) = 0 (Remark 1).

``SurfacePath(surface1, surface2, start, s_range=None, direction=1)``: the surfaces are
expression strings in ``x, y, z`` (parsed safely by ``quadpath.paths.expression.parse_expression``)
or SymPy expressions in the symbols ``X, Y, Z`` of this module.

Construction (all parameterized by arc length, so |eta'| = 1 and sigma(s) = s - s_range[0]):

1. Tangent field T(P) = n/|n|, n = grad f1 x grad f2 (times ``direction`` = +-1). Its derivatives
   along itself give the jet on the curve: eta' = T(eta), eta^(k+1) = (D T_k) T with T_1 = T
   ("repeated differentiation of the unit tangent field along itself"). They are built once as
   a CasADi SX graph (nested ``jtimes``) from the SymPy surfaces, k = 1..6.
2. ``start`` is moved onto both surfaces by Gauss-Newton (minimal-norm steps). From there the
   curve is traced with Taylor steps of order 6 in arc length, each followed by the same
   Newton correction onto both surfaces. Steps are 0.02 times a local length scale (from the
   jet) and at most ``max_step`` (0.05 m). Without ``s_range`` the trace must close (come back to the
   start within ``max_length``); the closing parameter is the period. With ``s_range = (a, b)``,
   a <= 0 <= b, the curve is traced from the start both ways (open path), plus a margin of
   min(0.2 (b - a), 2) beyond each end where it stays regular, so that the projection works
   near the ends.
   The surfaces must meet transversally along the curve (grad f1 x grad f2 != 0): Viviani's
   sphere and cylinder touch at its double point, so use ``quadpath.paths.builtin.Viviani`` for it.
3. Between the traced nodes the position comes from the two-point Hermite polynomial of
   degree 13 that matches eta and its derivatives 1..6 at both nodes (a piecewise-polynomial
   table ``breakpoints``, ``coefficients`` as in ``quadpath.paths.spline.PiecewisePolynomialPath``).
   ``jet(s)`` then applies one Gauss-Newton correction of that point onto both surfaces and
   evaluates T_1..T_5 there, so the derivative rows are the exact tangent-field jet at the point
   (consistent with finite differences of the traced positions to about 1e-10; the parameter
   follows arc length to about 1e-10 per lap with the default steps). The table alone is a
   C^6 approximation: its positions are good to ~1e-12, its high derivatives much less (the
   Hermite fit amplifies the tracing error by h^-k), so a C port should evaluate the tangent
   field like ``jet`` does, or use a finer table.
   Cost: one CasADi call, about 25-50 us per scalar ``jet`` (``jet2``, orders 0..2, for the
   projection's Newton is a smaller call).

SymPy forms kept for code generation: ``surface_expressions`` (f1, f2 in X, Y, Z) and
``tangent_expression`` (3 x 1 Matrix T(X, Y, Z), oriented by ``direction``).

Beyond the traced margin of an open path the end pieces extrapolate polynomially: the points
are still corrected onto the surfaces, but s soon stops being arc length.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from math import factorial
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp
from quadpath.derive.to_casadi import Translator
from quadpath.paths.base import JET_ORDER, as_number, as_point
from quadpath.paths.expression import parse_expression
from quadpath.paths.spline import PiecewisePolynomialPath

__all__ = ["X", "Y", "Z", "SurfacePath", "sympy_to_casadi"]  # noqa: RUF022

X, Y, Z = sp.symbols("x y z", real=True)
ORDER = 6  # derivatives carried at the nodes; Hermite degree 2 * ORDER + 1
_HERMITE_DEGREE = 2 * ORDER + 1

def sympy_to_casadi(expr: sp.Expr, env: dict[sp.Symbol, Any]) -> Any:
    """A SymPy expression in CasADi SX (:class:`quadpath.derive.to_casadi.Translator`, the
    project's one translator); ``env`` maps the symbols. ValueError names what cannot be
    translated."""
    try:
        return Translator(env)(expr)
    except ValueError as exc:
        raise ValueError(f"surface expression {expr}: {exc}") from None


def _hermite_matrix() -> np.ndarray:
    """Inverse of M[k, j] = j!/(j-k)! (k = 0..ORDER, j = ORDER+1..2 ORDER+1): unknown top
    coefficients of the scaled Hermite polynomial from the conditions at t = 1."""
    js = range(ORDER + 1, _HERMITE_DEGREE + 1)
    m = np.array([[factorial(j) / factorial(j - k) for j in js] for k in range(ORDER + 1)])
    return np.linalg.inv(m)


_HERMITE_INV = _hermite_matrix()


def _hermite_piece(d0: np.ndarray, d1: np.ndarray, h: float) -> np.ndarray:
    """Power coefficients (degree 13, shape (14, 3)) in w in [0, h] with p^(k)(0) = d0[k],
    p^(k)(h) = d1[k], k = 0..6 (d0, d1 of shape (7, 3))."""
    k = np.arange(ORDER + 1)
    hk = h ** k[:, None]
    fk = np.array([factorial(i) for i in k], dtype=float)[:, None]
    b_low = d0 * hk / fk  # scaled coefficients b_j = a_j h^j, j = 0..6
    # p^(k)(t=1) in scaled form: sum_j b_j j!/(j-k)! = d1[k] h^k
    rhs = d1 * hk
    for kk in range(ORDER + 1):
        for j in range(kk, ORDER + 1):
            rhs[kk] -= b_low[j] * (factorial(j) / factorial(j - kk))
    b_high = _HERMITE_INV @ rhs
    b = np.vstack([b_low, b_high])
    scale = h ** (-np.arange(_HERMITE_DEGREE + 1, dtype=float))
    return b * scale[:, None]


class SurfacePath(PiecewisePolynomialPath):
    """Intersection curve of ``surface1`` = 0 and ``surface2`` = 0 (Remark 1); see the module
    docstring. ``start``: a point on or near the curve (s = 0 there after projection)."""

    def __init__(
        self,
        surface1: str | sp.Expr,
        surface2: str | sp.Expr,
        start: Sequence[float],
        s_range: Sequence[float] | None = None,
        direction: int = 1,
        max_step: float = 0.05,
        max_length: float = 1000.0,
        field_prefix: str = "path",
    ) -> None:
        f1 = self._surface(surface1, f"{field_prefix}.surface1")
        f2 = self._surface(surface2, f"{field_prefix}.surface2")
        if direction not in (1, -1):
            raise ValueError(f"direction: expected +1 or -1, got {direction!r}")
        self._prefix = field_prefix
        self.max_step = as_number(max_step, "max_step", positive=True)
        self.max_length = as_number(max_length, "max_length", positive=True)
        self.surface_expressions = (f1, f2)
        grad1 = sp.Matrix([f1]).jacobian([X, Y, Z]).T
        grad2 = sp.Matrix([f2]).jacobian([X, Y, Z]).T
        n = grad1.cross(grad2) * direction
        self.tangent_expression = n / sp.sqrt(n.dot(n))
        self.direction = direction

        p = ca.SX.sym("P", 3)
        env = {X: p[0], Y: p[1], Z: p[2]}
        c1 = sympy_to_casadi(f1, env)
        c2 = sympy_to_casadi(f2, env)
        g1, g2 = ca.gradient(c1, p), ca.gradient(c2, p)
        tangent = direction * ca.cross(g1, g2)
        tangent = tangent / ca.norm_2(tangent)
        fields = [tangent]
        for _ in range(ORDER - 1):
            fields.append(ca.jtimes(fields[-1], p, tangent))
        self._fields = ca.Function("surface_jet", [p], [ca.horzcat(*fields)])
        self._constraints = ca.Function(
            "surface_constraints", [p], [ca.vertcat(c1, c2), ca.horzcat(g1, g2)]
        )
        # Query: one Gauss-Newton correction of p onto both surfaces, then the jet there.
        jac = ca.horzcat(g1, g2).T
        gram = jac @ jac.T
        det = gram[0, 0] * gram[1, 1] - gram[0, 1] * gram[1, 0]
        f = ca.vertcat(c1, c2)
        lam = ca.vertcat(gram[1, 1] * f[0] - gram[0, 1] * f[1],
                         gram[0, 0] * f[1] - gram[1, 0] * f[0]) / det
        corrected = p - jac.T @ lam
        jet_fn = ca.Function("jet5", [p], [ca.horzcat(p, *fields[: ORDER - 1])])
        self._query = ca.Function("surface_query", [p], [jet_fn(corrected)])
        jet2_fn = ca.Function("jet2", [p], [ca.horzcat(p, *fields[:2])])
        self._query2 = ca.Function("surface_query2", [p], [jet2_fn(corrected)])
        self._maps: dict[tuple[str, int], ca.Function] = {}

        p0 = self._project(as_point(start, f"{field_prefix}.start"), f"{field_prefix}.start")
        if s_range is None:
            s_nodes, nodes = self._trace_closed(p0)
            closed = True
        else:
            try:
                a, b = (float(v) for v in s_range)
            except (TypeError, ValueError) as exc:
                raise ValueError(
                    f"{field_prefix}.s_range: expected [a, b] with a <= 0 <= b, a < b"
                ) from exc
            if not (math.isfinite(a) and math.isfinite(b) and a <= 0.0 <= b and a < b):
                raise ValueError(f"{field_prefix}.s_range: expected [a, b] with a <= 0 <= b, a < b")
            margin = min(0.2 * (b - a), 2.0)  # traced beyond the ends for the projection
            fwd_s, fwd = self._trace_with_margin(p0, b, margin, +1.0)
            bwd_s, bwd = self._trace_with_margin(p0, a, margin, -1.0)
            s_nodes = bwd_s[::-1] + fwd_s[1:]
            nodes = bwd[::-1] + fwd[1:]
            closed = False
        s_arr = np.array(s_nodes)
        coeffs = np.array(
            [
                _hermite_piece(nodes[i], nodes[i + 1], s_arr[i + 1] - s_arr[i])
                for i in range(len(nodes) - 1)
            ]
        )
        super().__init__(s_arr, coeffs, closed=closed)
        if not closed:
            self.s_range = (a, b)  # the table may extend beyond: the traced margin
        self.start = p0
        self.node_jets = np.array(nodes)  # (n, 7, 3): eta and derivatives 1..6 at the nodes

    # ------------------------------------------------------------ setup helpers
    @staticmethod
    def _surface(value: str | sp.Expr, field: str) -> sp.Expr:
        if isinstance(value, str):
            expr = parse_expression(value, field, ("x", "y", "z"))
        elif isinstance(value, sp.Expr):
            expr = value
        else:
            raise ValueError(f"{field}: expected an expression string in x, y, z")
        extra = expr.free_symbols - {X, Y, Z}
        if extra:
            raise ValueError(f"{field}: unknown symbols {sorted(map(str, extra))} (use x, y, z)")
        if not expr.free_symbols:
            raise ValueError(f"{field}: the surface expression must depend on x, y or z")
        return expr

    def _jet_at(self, p: np.ndarray) -> np.ndarray:
        """(7, 3): p and T_1..T_6 at p."""
        fields = np.asarray(self._fields(p)).T
        return np.vstack([p[None, :], fields])

    def _project(self, p: np.ndarray, field: str) -> np.ndarray:
        """Gauss-Newton with minimal-norm steps onto f1 = f2 = 0."""
        p = np.array(p, dtype=float)
        for _ in range(60):
            f, g = self._constraints(p)
            f = np.asarray(f).reshape(2)
            jac = np.asarray(g).T  # (2, 3)
            gram = jac @ jac.T
            if not np.all(np.isfinite(gram)) or abs(np.linalg.det(gram)) <= 1e-14 * (
                1.0 + float(np.trace(gram)) ** 2
            ):
                raise ValueError(
                    f"{field}: the surfaces are tangent or singular near {p.tolist()} "
                    "(grad f1 x grad f2 = 0); no regular intersection curve there"
                )
            step = jac.T @ np.linalg.solve(gram, f)
            p = p - step
            if not np.all(np.isfinite(p)):
                break
            if np.linalg.norm(step) <= 1e-15 * (1.0 + np.linalg.norm(p)):
                return p
        f = np.asarray(self._constraints(p)[0]).reshape(2) if np.all(np.isfinite(p)) else [np.inf]
        if np.all(np.isfinite(f)) and float(np.max(np.abs(f))) <= 1e-12 * (1.0 + np.linalg.norm(p)):
            return p
        raise ValueError(f"{field}: cannot reach the intersection of the two surfaces from here")

    def _step_length(self, jet: np.ndarray) -> float:
        rate = max(
            (float(np.linalg.norm(jet[k])) / factorial(k)) ** (1.0 / (k - 1))
            for k in range(2, ORDER + 1)
        )
        return min(self.max_step, 0.02 / rate) if rate > 0.0 else self.max_step

    def _taylor(self, jet: np.ndarray, u: float) -> np.ndarray:
        return sum(jet[k] * (u**k / factorial(k)) for k in range(ORDER + 1))

    def _advance(self, jet: np.ndarray, u: float) -> np.ndarray:
        return self._jet_at(self._project(self._taylor(jet, u), f"{self._prefix}.surface1"))

    def _trace_with_margin(
        self, p0: np.ndarray, end: float, margin: float, sign: float
    ) -> tuple[list[float], list[Any]]:
        """Trace from s = 0 to ``end`` and, where the curve stays regular, ``margin`` beyond."""
        if end == 0.0:
            s_nodes, nodes = [0.0], [self._jet_at(p0)]
        else:
            s_nodes, nodes = self._trace(p0, end, sign)
        try:
            more_s, more = self._trace(nodes[-1][0], sign * margin, sign)
        except ValueError:  # singular or unreachable beyond the range: stop at the end
            return s_nodes, nodes
        return s_nodes + [end + u for u in more_s[1:]], nodes + more[1:]

    def _trace(self, p0: np.ndarray, end: float, sign: float) -> tuple[list[float], list[Any]]:
        s_nodes, nodes = [0.0], [self._jet_at(p0)]
        s = 0.0
        while abs(end - s) > 1e-14 * (1.0 + abs(end)):
            h = self._step_length(nodes[-1])
            remaining = abs(end - s)
            if remaining <= 1.5 * h:  # finish with one or two even steps
                h = remaining if remaining <= h else 0.5 * remaining
            s = end if abs(end - (s + sign * h)) <= 1e-14 * (1.0 + abs(end)) else s + sign * h
            nodes.append(self._advance(nodes[-1], sign * h))
            s_nodes.append(s)
        return s_nodes, nodes

    def _trace_closed(self, p0: np.ndarray) -> tuple[list[float], list[Any]]:
        jet0 = self._jet_at(p0)
        t0 = jet0[1]
        s_nodes, nodes = [0.0], [jet0]
        s = 0.0
        while s < self.max_length:
            h = self._step_length(nodes[-1])
            new = self._advance(nodes[-1], h)
            before = float((nodes[-1][0] - p0) @ t0)
            after = float((new[0] - p0) @ t0)
            near = np.linalg.norm(new[0] - p0) <= 2.0 * h
            if s > 2.0 * h and before < 0.0 <= after and near:
                # Closing: solve (taylor(u) - p0) . t0 = 0 for u in (0, h] from the last node.
                u = h * (-before) / (after - before)
                for _ in range(30):
                    q = self._taylor(nodes[-1], u)
                    dq = sum(nodes[-1][k + 1] * (u**k / factorial(k)) for k in range(ORDER))
                    du = -float((q - p0) @ t0) / float(dq @ t0)
                    u += du
                    if abs(du) <= 1e-15 * (1.0 + s):
                        break
                end = self._project(self._taylor(nodes[-1], u), f"{self._prefix}.surface1")
                gap = float(np.linalg.norm(end - p0))
                if gap > 1e-7 * (1.0 + float(np.linalg.norm(p0))):
                    raise ValueError(
                        f"{self._prefix}.surface1: the traced intersection curve returns near the "
                        f"start but misses it by {gap:.3g}; give path.s_range for an open curve"
                    )
                if u < 0.2 * h:  # drop the last node rather than add a tiny piece
                    s_nodes.pop()
                    nodes.pop()
                    return self._close_from(s_nodes, nodes, p0, t0, jet0)
                s_nodes.append(s + u)
                nodes.append(jet0.copy())
                return s_nodes, nodes
            s += h
            s_nodes.append(s)
            nodes.append(new)
        raise ValueError(
            f"{self._prefix}.surface1: the intersection curve does not close within "
            f"max_length = {self.max_length:g}; give path.s_range for an open curve"
        )

    def _close_from(
        self, s_nodes: list[float], nodes: list[Any], p0: np.ndarray, t0: np.ndarray,
        jet0: np.ndarray,
    ) -> tuple[list[float], list[Any]]:
        """Close the loop from the current last node: solve (taylor(u) - p0) . t0 = 0."""
        last = nodes[-1]
        u = float((p0 - last[0]) @ t0)
        for _ in range(30):
            q = self._taylor(last, u)
            dq = sum(last[k + 1] * (u**k / factorial(k)) for k in range(ORDER))
            du = -float((q - p0) @ t0) / float(dq @ t0)
            u += du
            if abs(du) <= 1e-15 * (1.0 + s_nodes[-1]):
                break
        s_nodes.append(s_nodes[-1] + u)
        nodes.append(jet0.copy())
        return s_nodes, nodes

    # ------------------------------------------------------------ path API
    def _jet_scalar(self, s: float) -> np.ndarray:
        """Point from the Hermite table, corrected onto both surfaces, then the exact jet of the
        tangent field there (T_1..T_5): consistent to rounding with the traced field."""
        i, w = self._piece(s)
        point = (w**self._exponents) @ self.coefficients[i]
        return np.array(self._query(point.tolist()).elements()).reshape(JET_ORDER + 1, 3)

    def jet2(self, s: float) -> list[list[float]]:
        i, w = self._piece(s)
        point = (w**self._exponents) @ self.coefficients[i]
        v = self._query2(point.tolist()).elements()
        return [v[0:3], v[3:6], v[6:9]]

    def _jet_array(self, s: np.ndarray) -> np.ndarray:
        return self._jet_rows(s, slice(None))

    def _jet_rows(self, s: np.ndarray, rows: slice) -> np.ndarray:
        # rows below 3 come from the eta, eta', eta'' query (half the work of the full jet)
        flat = s.reshape(-1)
        points = super()._jet_rows(flat, slice(0, 1))[:, 0, :]  # table position, corrected below
        _, stop, step = rows.indices(JET_ORDER + 1)
        query, n_rows = (self._query2, 3) if stop <= 3 and step == 1 else (self._query, JET_ORDER + 1)
        out = np.asarray(self._mapped(query, flat.size)(points.T))  # (3, n_rows N)
        jets = out.reshape(3, flat.size, n_rows).transpose(1, 2, 0)[:, rows]
        return jets.reshape(s.shape + jets.shape[1:])

    def _mapped(self, query, n: int):
        """``query.map(n)``, kept for the last few sizes (building a map costs ~20 ms)."""
        key = (query.name(), n)
        fn = self._maps.get(key)
        if fn is None:
            if len(self._maps) >= 8:
                self._maps.pop(next(iter(self._maps)))
            fn = self._maps[key] = query.map(n)
        return fn

    def arc_length(self, s: float | np.ndarray) -> float | np.ndarray:
        """sigma(s) = s - s_range[0]: the path is parameterized by arc length."""
        arr = np.asarray(s, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValueError("s: expected finite parameter values")
        out = arr - self.s_range[0]
        return float(out) if arr.ndim == 0 else out

    @property
    def length(self) -> float:
        return self.s_range[1] - self.s_range[0]

    def constraint_values(self, points: np.ndarray) -> np.ndarray:
        """(f1, f2) at points (..., 3): how far points are from the two surfaces."""
        pts = np.asarray(points, dtype=float)
        flat = pts.reshape(-1, 3)
        out = np.array([np.asarray(self._constraints(q)[0]).reshape(2) for q in flat])
        return out.reshape(pts.shape[:-1] + (2,))
