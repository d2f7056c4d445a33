"""Translate SymPy expressions into CasADi SX by walking the expression tree (no string eval)."""

from __future__ import annotations

import math
from collections.abc import Mapping

import casadi as ca
import sympy as sp

from .chain import Chain

_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.exp: ca.exp, sp.log: ca.log,
    sp.tanh: ca.tanh, sp.sinh: ca.sinh, sp.cosh: ca.cosh, sp.atan: ca.atan,
    sp.asin: ca.asin, sp.acos: ca.acos, sp.Abs: ca.fabs, sp.asinh: ca.asinh,
}


class Translator:
    """SymPy -> CasADi SX with a symbol table; intermediates are translated once and shared."""

    def __init__(self, symbols: Mapping[sp.Symbol, ca.SX], chain: Chain | None = None) -> None:
        self.table: dict[sp.Basic, ca.SX] = dict(symbols)
        self.chain = chain

    def __call__(self, expr: sp.Basic) -> ca.SX:
        expr = sp.sympify(expr)
        if self.chain is not None:
            self._translate_intermediates(expr)
        return self._walk(expr)

    def matrix(self, matrix: sp.Matrix) -> ca.SX:
        """Translate a SymPy matrix entry by entry into a dense SX matrix of the same shape."""
        out = ca.SX(matrix.rows, matrix.cols)
        for i in range(matrix.rows):
            for j in range(matrix.cols):
                out[i, j] = self(matrix[i, j])
        return out

    def _translate_intermediates(self, expr: sp.Basic) -> None:
        needed = self.chain.dependencies(sp.Matrix([expr]))
        for symbol, definition in self.chain.definitions.items():
            if symbol in needed and symbol not in self.table:
                self.table[symbol] = self._walk(definition)

    def _walk(self, expr: sp.Basic) -> ca.SX:
        cached = self.table.get(expr)
        if cached is not None:
            return cached
        if expr.is_Symbol:
            raise ValueError(f"symbol {expr} has no CasADi counterpart (not an input of the function)")
        if expr.is_Integer or expr.is_Rational or expr.is_Float:
            return ca.SX(float(expr))
        if expr is sp.pi:
            return ca.SX(float(sp.pi))
        if expr.is_Add:
            terms = [self._walk(a) for a in expr.args]
            total = terms[0]
            for term in terms[1:]:
                total = total + term
            return total
        if expr.is_Mul:
            factors = [self._walk(a) for a in expr.args]
            product = factors[0]
            for factor in factors[1:]:
                product = product * factor
            return product
        if expr.is_Pow:
            base, exponent = expr.args
            return self._power(self._walk(base), exponent)
        if isinstance(expr, sp.atan2):
            return ca.atan2(self._walk(expr.args[0]), self._walk(expr.args[1]))
        for function, casadi_function in _UNARY.items():
            if isinstance(expr, function):
                return casadi_function(self._walk(expr.args[0]))
        if expr.is_number:  # any other constant (E, EulerGamma, ...): its real value
            value = complex(expr)
            if value.imag != 0.0 or not math.isfinite(value.real):
                raise ValueError(f"cannot translate the non-real constant {expr}")
            return ca.SX(value.real)
        raise ValueError(f"cannot translate {type(expr).__name__}: {expr}")

    @staticmethod
    def _power(base: ca.SX, exponent: sp.Expr) -> ca.SX:
        if exponent == sp.Rational(1, 2):
            return ca.sqrt(base)
        if exponent == sp.Rational(-1, 2):
            return 1 / ca.sqrt(base)
        if exponent.is_Integer:
            n = int(exponent)
            if n == -1:
                return 1 / base
            if 0 < abs(n) <= 4:  # short products: cheaper than pow and exact in float
                result = base
                for _ in range(abs(n) - 1):
                    result = result * base
                return result if n > 0 else 1 / result
            return ca.power(base, n)
        if exponent.is_Rational and exponent.q == 2:
            root = ca.sqrt(base)
            return Translator._power(root, sp.Integer(exponent.p))
        return ca.power(base, float(exponent))
