"""Checks on the expression fields of a scenario before a curve is built from them.

A curve (or yaw reference) must be smooth over its parameter range: the controller needs its
derivatives up to the fifth. :func:`check_expression` parses the text with
:func:`quadpath.paths.expression.parse_expression` and refuses, naming the field and where:

- kinks: ``|u|`` (what ``sqrt(s**2)`` becomes), sign, min/max ..., with where the argument
  vanishes in the range (their derivatives are not smooth functions, so refused anywhere);
- poles: a negative power whose base vanishes in the range, ``tan`` where the cosine of its
  argument vanishes, e.g. ``1/(s - 1)`` or ``tan(s)`` over [0, 3];
- domain errors: ``log`` or a fractional power of a base that is <= 0 somewhere, ``asin`` or
  ``acos`` of an argument reaching +-1;
- expressions nested too deeply to differentiate five times in reasonable time.

Sign changes are found on a dense grid (``GRID`` points), so a pole between two grid points of
a coarser check is still found.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

__all__ = ["GRID", "MAX_FUNCTION_NESTING", "check_expression"]

GRID = 20001
"""Points of the grid the sign conditions are checked on."""
MAX_FUNCTION_NESTING = 4
"""Deepest nesting of function calls accepted (``sin(cos(exp(s)))`` is 3): deeper expressions
grow too fast under five differentiations."""

_KINKS = (sp.Abs, sp.sign, sp.Heaviside, sp.DiracDelta, sp.Min, sp.Max, sp.floor, sp.ceiling)


def _nesting(expr: sp.Expr) -> int:
    """Deepest nesting of function applications in ``expr`` (iterative)."""
    deepest, stack = 0, [(expr, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, sp.Function):
            depth += 1
            deepest = max(deepest, depth)
        stack.extend((a, depth) for a in node.args)
    return deepest


def _values(expr: sp.Expr, symbol: sp.Symbol, grid: np.ndarray) -> np.ndarray:
    with np.errstate(all="ignore"):
        values = sp.lambdify(symbol, expr, modules="numpy")(grid)
    return np.broadcast_to(np.asarray(values, dtype=complex), grid.shape)


def _first(grid: np.ndarray, mask: np.ndarray) -> float | None:
    i = np.flatnonzero(mask)
    return float(grid[i[0]]) if i.size else None


def _where_zero(values: np.ndarray, grid: np.ndarray) -> float | None:
    """First s where real ``values`` vanish or change sign (or stop being finite)."""
    v = values.real
    bad = ~np.isfinite(values) | (v == 0.0)
    bad[1:] |= np.sign(v[1:]) * np.sign(v[:-1]) < 0
    return _first(grid, bad)


def _where_not_positive(values: np.ndarray, grid: np.ndarray) -> float | None:
    return _first(grid, ~np.isfinite(values) | (values.real <= 0.0) | (np.abs(values.imag) > 0))


def check_expression(text: str, field: str, s_range: tuple[float, float],
                     variable: str = "s") -> sp.Expr:
    """Parse ``text`` (an expression in ``variable``) and check it is smooth on ``s_range``;
    ValueError ``"field: ..."`` naming the defect and where. Returns the SymPy expression."""
    from quadpath.paths.expression import parse_expression

    expr = parse_expression(text, field, (variable,))
    symbol = next((x for x in expr.free_symbols if x.name == variable), sp.Symbol(variable))
    depth = _nesting(expr)
    if depth > MAX_FUNCTION_NESTING:
        raise ValueError(f"{field}: function calls nested {depth} deep, at most "
                         f"{MAX_FUNCTION_NESTING} (five derivatives of it would be too large)")
    a, b = s_range
    grid = np.linspace(a, b, GRID)
    for kink in sorted(expr.atoms(*_KINKS), key=str):
        at = None
        if len(kink.args) == 1 and kink.args[0].free_symbols:
            at = _where_zero(_values(kink.args[0], symbol, grid), grid)
        where = (f" where {kink.args[0]} = 0, at {variable} = {at:.6g}" if at is not None
                 else " (a kink or jump; none inside the range, but its derivatives are not "
                 "defined everywhere)")
        raise ValueError(f"{field}: not smooth: {kink}{where}; write a smooth expression "
                         "(|u| becomes u or -u on a range where u keeps its sign)")
    checks: list[tuple[sp.Expr, str, str]] = []
    for power in expr.atoms(sp.Pow):
        base, exponent = power.as_base_exp()
        if not (exponent.is_number and base.free_symbols):
            continue
        if exponent.is_negative:
            checks.append((base, "zero", f"pole of {power}: {base} = 0"))
        if not exponent.is_integer:
            checks.append((base, "positive", f"{power} needs {base} > 0"))
    for fn in expr.atoms(sp.log):
        checks.append((fn.args[0], "positive", f"{fn} needs {fn.args[0]} > 0"))
    for fn in expr.atoms(sp.tan):
        checks.append((sp.cos(fn.args[0]), "zero", f"pole of {fn}: cos({fn.args[0]}) = 0"))
    for fn in expr.atoms(sp.asin, sp.acos):
        checks.append((1 - fn.args[0] ** 2, "positive", f"{fn} needs |{fn.args[0]}| < 1"))
    for sub, kind, reason in checks:
        values = _values(sub, symbol, grid)
        at = _where_zero(values, grid) if kind == "zero" else _where_not_positive(values, grid)
        if at is not None:
            raise ValueError(f"{field}: {reason} near {variable} = {at:.6g}, inside the range "
                             f"[{a:g}, {b:g}]")
    values = _values(expr, symbol, grid)
    at = _first(grid, ~np.isfinite(values) | (np.abs(values.imag) > 1e-12 * (1 + np.abs(values))))
    if at is not None:
        raise ValueError(f"{field}: not a finite real number at {variable} = {at:.6g}")
    return expr
