"""C jets for every path kind: what :class:`quadpath.control.c_controller.CController` is given.

- built-in curves (line, circle, helix, figure-eight, Viviani), with or without a designer yaw
  reference: :class:`SymbolicCurve`, the same curve with the SymPy form of its jet
  (``jet_expressions``), which ``quadpath.derive.curve_printer.emit_curve`` prints to C (the
  controller's ``"curve"`` provider; ``quadpath codegen-curve`` writes the same files). The C
  evaluates the same formulas as the Python jets, in SymPy's operation order (equal to rounding);
- expression curves (``path.type = "parametric"``): their own ``jet_expressions``;
- splines and surface paths: their piecewise-polynomial table (``breakpoints``, ``coefficients``)
  through the ``qp_spline`` provider. A surface path's Python jet corrects the table's point onto
  both surfaces and evaluates the tangent field there; the table alone agrees with it to its
  tracing accuracy (quadpath.paths.surface);
- anything else: the Python jet through a ctypes callback (correct, slower).
"""

from __future__ import annotations

import weakref
from typing import Any

import sympy as sp
from quadpath import paths
from quadpath.paths.expression import S

__all__ = ["SymbolicCurve", "c_jet_path", "curve_expressions"]


def _f(v: float) -> sp.Float:
    return sp.Float(float(v))


def curve_expressions(path: Any) -> list[sp.Expr] | None:
    """eta(s) of a built-in curve as three SymPy expressions in ``quadpath.paths.expression.S``
    (the formulas of quadpath.paths.builtin), or None for other paths."""
    s = S
    if isinstance(path, paths.Line):
        return [_f(p) + s * _f(d) for p, d in zip(path._p, path._d)]
    if isinstance(path, paths.Circle):
        return [_f(c) + sp.cos(s) * _f(u) + sp.sin(s) * _f(v)
                for c, u, v in zip(path._c, path._ru, path._rv)]
    if isinstance(path, paths.Helix):
        c, r = path._c, _f(path.radius)
        return [_f(c[0]) + r * sp.cos(s), _f(c[1]) + r * sp.sin(s), _f(c[2]) + _f(path._rate) * s]
    if isinstance(path, paths.FigureEight):
        c = path._c
        return [_f(c[0]) + _f(path.a) * sp.sin(s), _f(c[1]) + _f(0.5 * path.b) * sp.sin(2 * s),
                _f(c[2]) + _f(path.height) * sp.cos(s)]
    if isinstance(path, paths.Viviani):
        c, a = path._c, _f(path.a)
        return [_f(c[0]) + a * (1 + sp.cos(s)), _f(c[1]) + a * sp.sin(s),
                _f(c[2]) + 2 * a * sp.sin(s / 2)]
    return None


class SymbolicCurve:
    """A built-in path plus the SymPy form of its jet (and of its yaw reference), for the C curve
    printer; everything else is the wrapped path's (``jet``, ``s_range``, ``closed``, ...)."""

    def __init__(self, path: Any, expressions: list[sp.Expr], yaw: Any = None) -> None:
        self.path = path
        self.expressions = expressions
        self.jet_expressions = [[sp.diff(e, S, k) for e in expressions] for k in range(paths.JET_ORDER + 1)]
        self.yaw_expression = None if yaw is None else yaw.expression
        self.yaw_jet_expressions = None if yaw is None else list(yaw.jet_expressions)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.path, name)


_SYMBOLIC: weakref.WeakKeyDictionary[Any, Any] = weakref.WeakKeyDictionary()


def c_jet_path(path: Any) -> Any:
    """The object whose C jet the C controller and engine use for ``path`` (module docstring):
    a :class:`SymbolicCurve` for a built-in curve, else ``path`` itself. The same path object
    gives the same SymbolicCurve (so the C controller emits and compiles its curve once per path,
    e.g. once per base scenario in a campaign). The SymbolicCurve refers to its path, so an entry
    of this cache lives as long as the process: one small entry per built-in path object flown."""
    try:
        return _SYMBOLIC[path]
    except (KeyError, TypeError):
        pass
    result = _c_jet_path(path)
    try:
        _SYMBOLIC[path] = result
    except TypeError:  # not weak-referenceable: no cache
        pass
    return result


def _c_jet_path(path: Any) -> Any:
    base, yaw = path, None
    if isinstance(path, paths.YawReferencedPath):
        base, yaw = path.base, path._yaw
        if not hasattr(yaw, "jet_expressions"):  # a yaw reference without SymPy form
            return path
    expressions = curve_expressions(base)
    if expressions is None:
        return path
    return SymbolicCurve(path, expressions, yaw)
