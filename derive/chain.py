"""Layered differentiation: named intermediate quantities and Lie derivatives through them.

Expanding the four Lie derivatives of the outputs directly blows up (minutes of SymPy time and tens
of thousands of operations). Instead every quantity is a named symbol with a small defining
expression, and a derivative operator D (a derivation: linear, Leibniz) is applied by the chain rule

    D(w) = sum_z  d expr_w / d z  *  D(z)

over the symbols z of w's definition, where D(z) of an intermediate is again a named intermediate
(memoised). The result is a DAG of small expressions: the structure a hand derivation would have.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import sympy as sp


def _sorted_symbols(expr: sp.Expr) -> list[sp.Symbol]:
    """Free symbols in a hash-seed independent order (deterministic generated code)."""
    return sorted(expr.free_symbols, key=lambda s: s.name)


class Chain:
    """An ordered set of intermediate definitions ``symbol := expression``."""

    def __init__(self) -> None:
        self.definitions: dict[sp.Symbol, sp.Expr] = {}
        self._rules: dict[sp.Symbol, Callable[[Derivation], sp.Expr]] = {}
        self._memo: dict[tuple[str, sp.Symbol], sp.Expr] = {}

    def define(self, name: str, expr: sp.Expr) -> sp.Expr:
        """Name ``expr``; atoms (symbols, numbers) are returned as they are."""
        expr = sp.sympify(expr)
        if expr.is_Atom:
            return expr
        if any(s.name == name for s in self.definitions):
            raise ValueError(f"intermediate {name!r} defined twice")
        symbol = sp.Symbol(name, real=True)
        self.definitions[symbol] = expr
        return symbol

    def define_quotient(self, name: str, numerator: sp.Expr, denominator: sp.Expr) -> sp.Expr:
        """w = numerator / denominator, differentiated as D(w) = (D(num) - w D(den)) / den.

        This keeps every derivative order one division deep instead of raising den to growing powers.
        """
        w = self.define(name, numerator / denominator)
        if w in self.definitions:
            self._rules[w] = lambda op: (self.derivative(op, numerator)
                                         - w * self.derivative(op, denominator)) / denominator
        return w

    def define_atan2(self, name: str, y: sp.Expr, x: sp.Expr, radius_sq: sp.Expr) -> sp.Expr:
        """w = atan2(y, x) with x^2 + y^2 = ``radius_sq`` (a named quantity), D(w) = (x Dy - y Dx) / radius_sq."""
        w = self.define(name, sp.atan2(y, x))
        self._rules[w] = lambda op: self.define_quotient(
            f"{op.name}_{name}", x * self.derivative(op, y) - y * self.derivative(op, x), radius_sq)
        return w

    def define_sqrt(self, name: str, radicand: sp.Expr) -> sp.Expr:
        """w = sqrt(radicand), differentiated as D(w) = D(radicand) / (2 w)."""
        w = self.define(name, sp.sqrt(radicand))
        if w in self.definitions:
            self._rules[w] = lambda op: self.derivative(op, radicand) / (2 * w)
        return w

    def define_matrix(self, name: str, matrix: sp.Matrix) -> sp.Matrix:
        """Name each entry of ``matrix`` as ``name_i`` (vectors) or ``name_i_j``."""
        if matrix.cols == 1:
            return sp.Matrix([self.define(f"{name}_{i}", e) for i, e in enumerate(matrix)])
        return sp.Matrix(matrix.rows, matrix.cols,
                         lambda i, j: self.define(f"{name}_{i}_{j}", matrix[i, j]))

    def derivative(self, op: Derivation, expr: sp.Expr) -> sp.Expr:
        """D(expr) by the chain rule through the named intermediates."""
        total = sp.Integer(0)
        for z in _sorted_symbols(sp.sympify(expr)):
            dz = self.symbol_derivative(op, z)
            if dz != 0:
                total += sp.diff(expr, z) * dz
        return total

    def symbol_derivative(self, op: Derivation, z: sp.Symbol) -> sp.Expr:
        """D(z): given for base symbols, a memoised named intermediate for intermediates."""
        if z in op.base:
            return op.base[z]
        if z not in self.definitions:
            return sp.Integer(0)
        key = (op.name, z)
        if key not in self._memo:
            rule = self._rules.get(z)
            value = rule(op) if rule is not None else self.derivative(op, self.definitions[z])
            self._memo[key] = self.define(f"{op.name}_{z.name}", value)
        return self._memo[key]

    def substitute(self, suffix: str, exprs: sp.Matrix, mapping: Mapping[sp.Symbol, sp.Expr]) -> sp.Matrix:
        """Evaluate ``exprs`` with base symbols replaced by ``mapping``, keeping the layered form.

        Every intermediate that depends on a replaced symbol gets a substituted copy ``name_suffix``;
        the others are shared.
        """
        replaced: dict[sp.Symbol, sp.Expr] = dict(mapping)
        needed = self.dependencies(exprs)
        for symbol in list(self.definitions):  # definition order is a topological order
            if symbol not in needed:
                continue
            expr = self.definitions[symbol]
            if any(z in replaced for z in expr.free_symbols):
                new = expr.xreplace(replaced)
                replaced[symbol] = self.define(f"{symbol.name}_{suffix}", new)
        return exprs.xreplace(replaced)

    def dependencies(self, exprs: sp.Matrix) -> set[sp.Symbol]:
        """Intermediates that ``exprs`` depend on, directly or through other intermediates."""
        seen: set[sp.Symbol] = set()
        stack = [s for e in exprs for s in e.free_symbols if s in self.definitions]
        while stack:
            s = stack.pop()
            if s in seen:
                continue
            seen.add(s)
            stack.extend(z for z in self.definitions[s].free_symbols if z in self.definitions)
        return seen

    def expand(self, expr: sp.Expr) -> sp.Expr:
        """Substitute all intermediates back (for symbolic checks on small expressions only)."""
        needed = self.dependencies(sp.Matrix([expr]))
        full: dict[sp.Symbol, sp.Expr] = {}
        for symbol, definition in self.definitions.items():
            if symbol in needed:
                full[symbol] = definition.xreplace(full)
        return sp.sympify(expr).xreplace(full)


class Derivation:
    """A derivative operator, given by its value on the base symbols (a vector field, for Lie derivatives)."""

    def __init__(self, name: str, base: Mapping[sp.Symbol, sp.Expr]) -> None:
        self.name = name
        self.base = {k: sp.sympify(v) for k, v in base.items() if sp.sympify(v) != 0}
