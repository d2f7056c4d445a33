
"""Curves (and yaw references) from expression strings, parsed safely into SymPy.

``parse_expression(text, field, variables)`` turns a user string such as ``"1.5*cos(s)"`` into a
SymPy expression by walking Python's ``ast`` with a whitelist; it never calls eval, exec,
sympify or parse_expr on the user string. Allowed:

- numbers (int, float), the variables given (``s`` for curves, ``x, y, z`` for surfaces), the
  constants ``pi`` and ``E``, and named ``parameters`` (name -> finite number) if given;
- ``+ - * / **`` and unary ``+ -`` (``^`` is refused with a hint to use ``**``);
- calls of the functions in ``FUNCTIONS`` by plain name, positional arguments only.

Anything else (attribute access, subscripts, lambdas, comprehensions, keywords, strings, other
names such as ``__import__``) raises ValueError naming the field. Size limits guard against
expressions that are slow to build: text length, node count, nesting depth, and |exponent|.

``ExpressionPath(x, y, z, s_range, closed=False, yaw=None)`` differentiates the three
expressions five times in SymPy and compiles them (lambdify with ``math``, cse) to scalar code:
``jet(s)`` is one generated function call plus an array construction. The SymPy expressions
stay available for the C code generator: ``expressions`` (eta as three SymPy expressions in
``S``), ``jet_expressions`` (6 x 3 nested list), ``yaw_expression``/``yaw_jet_expressions``.

``ExpressionYaw(text)`` is a designer yaw reference phi_ref(s) (Remark 2) on its own, a callable
``s -> (5,)`` for ``quadpath.paths.base.with_yaw_reference``. The yaw reference is evaluated at the
unwrapped s; on a closed ``ExpressionPath`` it must repeat (mod 2 pi) after one period.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import sympy as sp
from quadpath.paths.base import JET_ORDER, Path, as_s_range, stack_rows

__all__ = [
    "FUNCTIONS",
    "ExpressionPath",
    "ExpressionYaw",
    "S",
    "parse_expression",
]

S = sp.Symbol("s", real=True)

FUNCTIONS: dict[str, tuple[Any, int]] = {
    "sin": (sp.sin, 1),
    "cos": (sp.cos, 1),
    "tan": (sp.tan, 1),
    "asin": (sp.asin, 1),
    "acos": (sp.acos, 1),
    "atan": (sp.atan, 1),
    "atan2": (sp.atan2, 2),
    "sinh": (sp.sinh, 1),
    "cosh": (sp.cosh, 1),
    "tanh": (sp.tanh, 1),
    "asinh": (sp.asinh, 1),
    "exp": (sp.exp, 1),
    "log": (sp.log, 1),
    "sqrt": (sp.sqrt, 1),
}
CONSTANTS: dict[str, Any] = {"pi": sp.pi, "E": sp.E}

MAX_TEXT = 2000
MAX_NODES = 500
MAX_DEPTH = 40
MAX_EXPONENT = 64

_BINOPS = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
    ast.Pow: None,  # checked separately
}


def _symbol(name: str) -> sp.Symbol:
    return S if name == "s" else sp.Symbol(name, real=True)


def parse_expression(
    text: str,
    field: str,
    variables: Sequence[str] = ("s",),
    parameters: Mapping[str, float] | None = None,
) -> sp.Expr:
    """Safely parse ``text`` into a SymPy expression in ``variables`` (real symbols; ``s`` is
    ``quadpath.paths.expression.S``). Errors are ValueError starting with ``field``."""
    if not isinstance(text, str):
        raise ValueError(f"{field}: expected an expression string, got {type(text).__name__}")
    if not text.strip():
        raise ValueError(f"{field}: empty expression")
    if len(text) > MAX_TEXT:
        raise ValueError(f"{field}: expression longer than {MAX_TEXT} characters")
    names: dict[str, Any] = dict(CONSTANTS)
    for v in variables:
        names[v] = _symbol(v)
    for key, value in (parameters or {}).items():
        if not key.isidentifier() or key in names or key in FUNCTIONS:
            raise ValueError(f"{field}: parameter name {key!r} is not allowed")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value
        ):
            raise ValueError(f"{field}: parameter {key!r} must be a finite number")
        names[key] = sp.Float(value) if isinstance(value, float) else sp.Integer(value)
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"{field}: syntax error in {text!r}: {exc.msg}") from None
    except (RecursionError, MemoryError):
        raise ValueError(f"{field}: expression nested too deeply") from None
    count = sum(1 for _ in ast.walk(tree))
    if count > MAX_NODES:
        raise ValueError(f"{field}: expression too large ({count} nodes, at most {MAX_NODES})")
    allowed = ", ".join(sorted(set(names) - set(CONSTANTS)))

    def build(node: ast.AST, depth: int) -> Any:
        if depth > MAX_DEPTH:
            raise ValueError(f"{field}: expression nested too deeply")
        if isinstance(node, ast.Expression):
            return build(node.body, depth + 1)
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"{field}: only numbers are allowed as constants, got {v!r}")
            if isinstance(v, float):
                if not math.isfinite(v):
                    raise ValueError(f"{field}: number {v!r} is not finite")
                return sp.Float(v)
            return sp.Integer(v)
        if isinstance(node, ast.Name):
            if node.id in names:
                return names[node.id]
            if node.id in FUNCTIONS:
                raise ValueError(f"{field}: function {node.id!r} must be called, e.g. {node.id}(s)")
            raise ValueError(
                f"{field}: unknown name {node.id!r} (allowed: {allowed}, pi, E and the functions "
                f"{', '.join(sorted(FUNCTIONS))})"
            )
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -build(node.operand, depth + 1)
            if isinstance(node.op, ast.UAdd):
                return build(node.operand, depth + 1)
            raise ValueError(f"{field}: operator {type(node.op).__name__} is not allowed")
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, ast.BitXor):
                raise ValueError(f"{field}: '^' is not a power here, write '**'")
            if type(node.op) not in _BINOPS:
                raise ValueError(f"{field}: operator {type(node.op).__name__} is not allowed")
            left = build(node.left, depth + 1)
            right = build(node.right, depth + 1)
            if isinstance(node.op, ast.Pow):
                if right.is_number and not (abs(complex(right)) <= MAX_EXPONENT):
                    raise ValueError(f"{field}: exponent {right} too large (|p| <= {MAX_EXPONENT})")
                return left**right
            if isinstance(node.op, ast.Div) and right.is_number and right == 0:
                raise ValueError(f"{field}: division by zero")
            return _BINOPS[type(node.op)](left, right)
        if isinstance(node, ast.Call):
            if isinstance(node.func, ast.Lambda):
                raise ValueError(f"{field}: lambda is not allowed")
            if not isinstance(node.func, ast.Name):
                raise ValueError(
                    f"{field}: only plain function calls are allowed (no attribute access or "
                    "calls of expressions)"
                )
            name = node.func.id
            if name not in FUNCTIONS:
                raise ValueError(
                    f"{field}: unknown function {name!r} (allowed: {', '.join(sorted(FUNCTIONS))})"
                )
            if node.keywords:
                raise ValueError(f"{field}: keyword arguments are not allowed in {name}()")
            func, arity = FUNCTIONS[name]
            if len(node.args) != arity or any(isinstance(a, ast.Starred) for a in node.args):
                raise ValueError(f"{field}: {name}() takes {arity} argument(s)")
            return func(*(build(a, depth + 1) for a in node.args))
        if isinstance(node, ast.Attribute):
            raise ValueError(f"{field}: attribute access ('.{node.attr}') is not allowed")
        if isinstance(node, ast.Lambda):
            raise ValueError(f"{field}: lambda is not allowed")
        raise ValueError(f"{field}: {type(node).__name__} is not allowed in an expression")

    expr = build(tree, 0)
    if expr.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise ValueError(f"{field}: expression is not finite ({expr})")
    return expr


def _compile_scalar(exprs: list[sp.Expr], symbol: sp.Symbol) -> Any:
    """Scalar math-module function of one float returning a tuple of floats (cse)."""
    return sp.lambdify([symbol], tuple(exprs), modules="math", cse=True)


def _compile_array(exprs: list[sp.Expr], symbol: sp.Symbol) -> Any:
    return sp.lambdify([symbol], list(exprs), modules="numpy", cse=True)


class ExpressionYaw:
    """Designer yaw reference phi_ref(s) from an expression in ``s`` (Remark 2): a callable
    ``s -> (5,)`` with ``d^k phi_ref/ds^k``, k = 0..4. ``expression`` and ``jet_expressions``
    hold the SymPy forms."""

    def __init__(
        self, text: str, field: str = "path.yaw", parameters: Mapping[str, float] | None = None
    ) -> None:
        self._init_args = (text, field, dict(parameters) if parameters else None)
        self.expression = parse_expression(text, field, ("s",), parameters)
        if self.expression.free_symbols - {S}:
            raise ValueError(f"{field}: the expression may depend on s only")
        self.jet_expressions = [sp.diff(self.expression, S, k) for k in range(5)]
        self._f = _compile_scalar(self.jet_expressions, S)
        self.field = field

    def __call__(self, s: float) -> np.ndarray:
        return np.array(self._f(float(s)), dtype=float)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:  # rebuilt from the text (pickle)
        return (ExpressionYaw, self._init_args)


class ExpressionPath(Path):
    """eta(s) = (x(s), y(s), z(s)) from three expression strings in ``s``, on ``s_range``.

    ``closed=True`` declares the curve periodic with period b - a; it is checked that the jet
    (orders 0..5) matches at both ends. ``yaw`` optionally gives a designer yaw reference
    phi_ref(s) (Remark 2). ``field_prefix`` names the fields in error messages (``path.x`` ...).
    ``parameters`` maps extra names to numbers usable in the expressions.
    """

    def __init__(
        self,
        x: str,
        y: str,
        z: str,
        s_range: Sequence[float],
        closed: bool = False,
        yaw: str | None = None,
        parameters: Mapping[str, float] | None = None,
        field_prefix: str = "path",
    ) -> None:
        rng = as_s_range(s_range, f"{field_prefix}.s_range")
        self._init_args = (x, y, z, rng, bool(closed), yaw,
                           dict(parameters) if parameters else None, field_prefix)
        super().__init__(rng, closed=bool(closed))
        exprs = []
        for name, text in (("x", x), ("y", y), ("z", z)):
            field = f"{field_prefix}.{name}"
            e = parse_expression(text, field, ("s",), parameters)
            if e.free_symbols - {S}:
                raise ValueError(f"{field}: the expression may depend on s only")
            exprs.append(e)
        self.expressions: list[sp.Expr] = exprs
        self.jet_expressions: list[list[sp.Expr]] = [
            [sp.diff(e, S, k) for e in exprs] for k in range(JET_ORDER + 1)
        ]
        flat = [e for row in self.jet_expressions for e in row]
        self._scalar = _compile_scalar(flat, S)
        self._array = _compile_array(flat, S)
        self._scalar2 = _compile_scalar(flat[:9], S)
        self.yaw = ExpressionYaw(yaw, f"{field_prefix}.yaw", parameters) if yaw is not None else None
        self.yaw_expression = self.yaw.expression if self.yaw is not None else None
        self.yaw_jet_expressions = self.yaw.jet_expressions if self.yaw is not None else None
        self._check_finite(field_prefix)
        self._check_regular(name=field_prefix)
        if self.closed and self.yaw is not None:
            self._check_periodic_yaw(field_prefix)
        if self.closed:
            a, b = self.s_range
            ja = np.array(self._scalar(a), dtype=float).reshape(JET_ORDER + 1, 3)
            jb = np.array(self._scalar(b), dtype=float).reshape(JET_ORDER + 1, 3)
            scale = 1.0 + float(np.max(np.abs(ja)))
            gap = np.max(np.abs(ja - jb), axis=1)
            if np.any(gap > 1e-9 * scale):
                k = int(np.argmax(gap > 1e-9 * scale))
                raise ValueError(
                    f"{field_prefix}.closed: the curve does not close smoothly: derivative {k} "
                    f"differs by {gap[k]:.3g} between s = {a:g} and s = {b:g}"
                )

    def _check_periodic_yaw(self, prefix: str) -> None:
        """A closed path's yaw reference must repeat (mod 2 pi) after one period, with matching
        derivatives: it is evaluated at the unwrapped s."""
        a, b = self.s_range
        ya, yb = self.yaw(a), self.yaw(b)
        turns = (yb[0] - ya[0]) / (2.0 * math.pi)
        gaps = np.abs(yb[1:] - ya[1:])
        if abs(turns - round(turns)) > 1e-9 or np.any(gaps > 1e-9 * (1.0 + np.abs(ya[1:]))):
            raise ValueError(
                f"{prefix}.yaw: on a closed path the yaw reference must repeat after one period "
                f"(phi_ref(b) - phi_ref(a) a multiple of 2 pi, equal derivatives)"
            )

    def _check_finite(self, prefix: str) -> None:
        a, b = self.s_range
        grid = np.linspace(a, b, 401)
        for si in grid.tolist():
            try:
                values = self._scalar(si)
            except (ValueError, ZeroDivisionError, OverflowError) as exc:
                raise ValueError(f"{prefix}: cannot evaluate the curve at s = {si:.6g}: {exc}") from None
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"{prefix}: the curve is not finite at s = {si:.6g}")
            if self.yaw is not None:
                try:
                    yv = self.yaw(si)
                except (ValueError, ZeroDivisionError, OverflowError) as exc:
                    raise ValueError(f"{prefix}.yaw: cannot evaluate at s = {si:.6g}: {exc}") from None
                if not np.all(np.isfinite(yv)):
                    raise ValueError(f"{prefix}.yaw: not finite at s = {si:.6g}")

    def _jet_scalar(self, s: float) -> np.ndarray:
        if self.closed:
            a = self.s_range[0]
            s = a + (s - a) % self.period
        try:
            values = self._scalar(s)
        except (ValueError, ZeroDivisionError, OverflowError) as exc:
            raise ValueError(f"s: the curve cannot be evaluated at s = {s!r}: {exc}") from None
        return np.array(values, dtype=float).reshape(JET_ORDER + 1, 3)

    def jet2(self, s: float) -> list[list[float]]:
        if self.closed:
            a = self.s_range[0]
            s = a + (s - a) % self.period
        try:
            v = self._scalar2(s)
        except (ValueError, ZeroDivisionError, OverflowError) as exc:
            raise ValueError(f"s: the curve cannot be evaluated at s = {s!r}: {exc}") from None
        return [[float(v[0]), float(v[1]), float(v[2])], [float(v[3]), float(v[4]), float(v[5])],
                [float(v[6]), float(v[7]), float(v[8])]]

    def _jet_array(self, s: np.ndarray) -> np.ndarray:
        if self.closed:
            a = self.s_range[0]
            s = a + np.mod(s - a, self.period)
        with np.errstate(all="ignore"):
            values = self._array(s)
        flat = [values[i : i + 3] for i in range(0, len(values), 3)]
        out = stack_rows(flat, s)
        if not np.all(np.isfinite(out)):
            raise ValueError("s: the curve is not finite at some of the given parameters")
        return out

    def yaw_jet(self, s: float) -> np.ndarray | None:
        return None if self.yaw is None else self.yaw(s)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:  # rebuilt from the strings (pickle)
        return (ExpressionPath, self._init_args)

    @property
    def has_yaw_reference(self) -> bool:
        return self.yaw is not None
