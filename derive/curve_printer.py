"""C jet function of a scenario's curve: analytic from its expressions, or a spline table.

``emit_curve(path, out_dir)`` takes a :class:`quadpath.paths.expression.ExpressionPath` (the
``path.type = "parametric"`` scenario curve, ``x, y, z`` in ``s``) and writes ``<name>.h`` and
``<name>.c`` with

    int <name>_jet(const void *ctx, qp_real s, int order, qp_real jet[18]);
    int <name>_yaw_jet(const void *ctx, qp_real s, qp_real yaw_jet[5]);   (only with path.yaw)

the ``qp_jet_fn`` / ``qp_yaw_jet_fn`` callbacks of ``quadpath_controller.h``: ``jet[3 k + i] =
d^k eta_i / ds^k`` (docs/architecture.md "Path jet"). The derivatives are the SymPy ones of
``ExpressionPath.jet_expressions``; there is one code block per requested order (<= 1, <= 2,
<= 5), each with its own cse, so the projection's Newton and Gauss steps do not pay for the fifth
derivative. A closed curve wraps ``s`` as the Python path does (``a + (s - a) % period``); the
yaw reference is not wrapped (as in Python). Every literal is printed ``QP_R(...)`` and every
function as a ``QP_`` macro of ``qp_real.h``, so the same file builds in float and double.
A :class:`quadpath.paths.spline.SplinePath` (``path.type = "spline"``) gives the same two files with
its piecewise-polynomial table as constants and ``<name>_jet`` calling the ``qp_spline``
provider (link ``qp_spline.c``). The CLI is ``quadpath codegen-curve SCENARIO --out DIR``.
"""

from __future__ import annotations

import pathlib
import re
from typing import Any

import sympy as sp
from sympy.printing.c import C99CodePrinter

from .render_controller import banner, c_real, environment

__all__ = ["CurvePrinter", "emit_curve"]

ORDER_BLOCKS = (1, 2, 5)

_BANNER = banner("quadpath codegen-curve")

_FUNCTIONS = {
    "sin": "QP_SIN", "cos": "QP_COS", "tan": "QP_TAN", "asin": "QP_ASIN", "acos": "QP_ACOS",
    "atan": "QP_ATAN", "sinh": "QP_SINH", "cosh": "QP_COSH", "tanh": "QP_TANH",
    "asinh": "QP_ASINH", "exp": "QP_EXP", "log": "QP_LOG",
}


class CurvePrinter(C99CodePrinter):
    """SymPy -> C for qp_real: ``QP_`` math macros and ``QP_R`` literals, no double promotion."""

    def _print_Integer(self, expr: sp.Integer) -> str:
        return c_real(float(expr))

    def _print_Rational(self, expr: sp.Rational) -> str:
        return c_real(float(expr))

    def _print_Float(self, expr: sp.Float) -> str:
        return c_real(float(expr))

    def _print_NumberSymbol(self, expr: Any) -> str:
        return c_real(float(expr))

    def _print_Pi(self, expr: Any) -> str:
        return "QP_PI"

    def _print_Exp1(self, expr: Any) -> str:
        return c_real(float(sp.E))

    def _print_Function(self, expr: sp.Function) -> str:
        name = expr.func.__name__
        if name in _FUNCTIONS:
            return f"{_FUNCTIONS[name]}({', '.join(self._print(a) for a in expr.args)})"
        if name == "atan2":
            return f"QP_ATAN2({self._print(expr.args[0])}, {self._print(expr.args[1])})"
        raise ValueError(f"path: function {name!r} is not supported in the C curve")

    _print_sin = _print_cos = _print_tan = _print_asin = _print_acos = _print_atan = _print_Function
    _print_sinh = _print_cosh = _print_tanh = _print_asinh = _print_exp = _print_log = _print_Function
    _print_atan2 = _print_Function

    def _print_Pow(self, expr: sp.Pow) -> str:
        base, exp = expr.args
        b = self.parenthesize(base, 100)
        if exp.is_Integer:
            n = int(exp)
            if n == 0:
                return "QP_R(1.0)"
            if abs(n) <= 8:
                prod = " * ".join([b] * abs(n))
                return f"({prod})" if n > 0 else f"(QP_R(1.0) / ({prod}))"
            return f"QP_POW({self._print(base)}, {c_real(n)})"
        if exp.is_Rational and exp.q == 2 and abs(exp.p) <= 15:
            n = abs(int(exp.p))
            parts = [f"QP_SQRT({self._print(base)})"] + [b] * (n // 2)
            prod = " * ".join(parts)
            return f"({prod})" if exp.p > 0 else f"(QP_R(1.0) / ({prod}))"
        return f"QP_POW({self._print(base)}, {self._print(exp)})"


def _block(exprs: list[sp.Expr], symbol: sp.Symbol, printer: CurvePrinter, prefix: str) -> dict:
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols(prefix), optimizations="basic")
    rename = {symbol: sp.Symbol("s")}
    temps = [(str(lhs), printer.doprint(rhs.xreplace(rename))) for lhs, rhs in replacements]
    outputs = [(i, printer.doprint(e.xreplace(rename))) for i, e in enumerate(reduced)]
    ops = int(sum(sp.count_ops(rhs) for _, rhs in replacements) + sum(sp.count_ops(e) for e in reduced))
    return {"temps": temps, "outputs": outputs, "ops": ops}


def emit_curve(path: Any, out_dir: pathlib.Path | str, name: str = "qp_curve") -> list[pathlib.Path]:
    """Write ``<name>.h`` and ``<name>.c`` (the jet callbacks) for an expression curve.

    Args:
        path: an ``ExpressionPath`` (has ``jet_expressions``: 6 x 3 SymPy expressions in one
            symbol, ``s_range``, ``closed``; optional ``yaw_jet_expressions``).
        out_dir: destination folder (created if missing).
        name: C prefix of the functions and file names (a C identifier).

    Returns:
        The two paths written (header first).
    """
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise ValueError(f"name: expected a C identifier, got {name!r}")
    jet = getattr(path, "jet_expressions", None)
    if jet is None and hasattr(path, "breakpoints") and hasattr(path, "coefficients"):
        return _emit_spline(path, pathlib.Path(out_dir), name)
    if jet is None:
        raise ValueError(
            "path: expected an expression curve (path.type = 'parametric') or a spline, got "
            f"{type(path).__name__}; other curves reach C through a jet callback")
    if len(jet) != 6 or any(len(row) != 3 for row in jet):
        raise ValueError("path.jet_expressions: expected 6 x 3 expressions")
    symbols = set().union(*(sp.sympify(e).free_symbols for row in jet for e in row))
    yaw_jet = getattr(path, "yaw_jet_expressions", None)
    if yaw_jet is not None:
        symbols |= set().union(*(sp.sympify(e).free_symbols for e in yaw_jet))
    if len(symbols) > 1:
        raise ValueError(f"path: the curve must depend on one parameter, got {sorted(map(str, symbols))}")
    symbol = next(iter(symbols)) if symbols else sp.Symbol("s")
    printer = CurvePrinter({"math_macros": {}})
    blocks = []
    for order in ORDER_BLOCKS:
        flat = [sp.sympify(jet[k][i]) for k in range(order + 1) for i in range(3)]
        blocks.append({"order": order, **_block(flat, symbol, printer, f"t{order}_")})
    yaw_block = None
    if yaw_jet is not None:
        if len(yaw_jet) != 5:
            raise ValueError("path.yaw_jet_expressions: expected 5 expressions")
        yaw_block = _block([sp.sympify(e) for e in yaw_jet], symbol, printer, "y_")
    s_min, s_max = (float(v) for v in path.s_range)
    source = getattr(path, "expressions", None)
    expressions = [(axis, str(e)) for axis, e in zip("xyz", source)] if source is not None else []
    yaw_expr = getattr(path, "yaw_expression", None)
    context = {
        "banner": _BANNER,
        "name": name,
        "guard": name.upper() + "_H",
        "expressions": expressions,
        "yaw_text": None if yaw_block is None else str(yaw_expr),
        "s_min": c_real(s_min)[5:-1],
        "s_max": c_real(s_max)[5:-1],
        "closed": bool(getattr(path, "closed", False)),
        "blocks": blocks,
        "yaw_block": yaw_block,
    }
    env = environment()
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for template, suffix in (("curve.h.jinja", ".h"), ("curve.c.jinja", ".c")):
        target = out / f"{name}{suffix}"
        target.write_text(env.get_template(template).render(**context), encoding="utf-8")
        written.append(target)
    return written


def _emit_spline(path: Any, out: pathlib.Path, name: str) -> list[pathlib.Path]:
    """The spline's table as C constants and a qp_jet_fn over the qp_spline provider."""
    import numpy as np

    if getattr(path, "has_yaw_reference", False):
        raise ValueError("path.yaw: a yaw reference on a spline path is not emitted to C; "
                         "give it through a qp_yaw_jet_fn")
    brk = np.asarray(path.breakpoints, dtype=float)
    coef = np.asarray(path.coefficients, dtype=float)
    if coef.ndim != 3 or coef.shape[2] != 3 or brk.shape != (coef.shape[0] + 1,):
        raise ValueError(f"path.coefficients: expected (m, degree + 1, 3) with m + 1 breakpoints, "
                         f"got {coef.shape} and {brk.shape}")
    if not (np.all(np.isfinite(brk)) and np.all(np.isfinite(coef)) and np.all(np.diff(brk) > 0)):
        raise ValueError("path.breakpoints: expected finite, strictly increasing breakpoints")
    rows = [", ".join(c_real(v) for v in coef[i, j]) for i in range(coef.shape[0])
            for j in range(coef.shape[1])]
    context = {
        "banner": _BANNER,
        "name": name,
        "guard": name.upper() + "_H",
        "expressions": [],
        "yaw_text": None,
        "s_min": c_real(brk[0])[5:-1],
        "s_max": c_real(brk[-1])[5:-1],
        "closed": bool(path.closed),
        "n_pieces": coef.shape[0],
        "degree": coef.shape[1] - 1,
        "breakpoints": [c_real(v) for v in brk],
        "coefficients": [0] * coef.size,
        "coefficient_rows": rows,
    }
    env = environment()
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for template, suffix in (("curve.h.jinja", ".h"), ("spline_curve.c.jinja", ".c")):
        target = out / f"{name}{suffix}"
        target.write_text(env.get_template(template).render(**context), encoding="utf-8")
        written.append(target)
    return written
