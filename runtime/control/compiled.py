"""SX -> straight-line Python: the generated CasADi functions (generated/functions/*.casadi) as
plain Python with the same operations in the same order as the generated C, at a few
microseconds per call instead of tens through CasADi's Python call layer. The controllers
evaluate ``deviations``, ``nominal_b`` and ``normal_form`` through :func:`fast_function`."""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache

import casadi as ca
from quadpath.normal_form import generated_function

_UNARY = {
    ca.OP_NEG: "-{0}", ca.OP_SQ: "{0} * {0}", ca.OP_TWICE: "2.0 * {0}", ca.OP_SQRT: "sqrt({0})",
    ca.OP_SIN: "sin({0})", ca.OP_COS: "cos({0})", ca.OP_TAN: "tan({0})", ca.OP_TANH: "tanh({0})",
    ca.OP_EXP: "exp({0})", ca.OP_LOG: "log({0})", ca.OP_FABS: "fabs({0})",
    ca.OP_INV: "1.0 / {0}", ca.OP_ASSIGN: "{0}", ca.OP_ATAN: "atan({0})",
    ca.OP_ASIN: "asin({0})", ca.OP_ACOS: "acos({0})",
}
_BINARY = {
    ca.OP_ADD: "{0} + {1}", ca.OP_SUB: "{0} - {1}", ca.OP_MUL: "{0} * {1}", ca.OP_DIV: "{0} / {1}",
    ca.OP_ATAN2: "atan2({0}, {1})", ca.OP_POW: "pow({0}, {1})", ca.OP_CONSTPOW: "pow({0}, {1})",
}


def python_from_sx(f: ca.Function) -> Callable:
    """Straight-line Python for a CasADi SX Function (its instruction list, in order).

    Inputs with one entry are passed as floats, the others as flat sequences (CasADi's
    column-major order); every output is returned as a dense flat list in column-major order.
    Math errors (sqrt of a negative, division by zero) raise ArithmeticError/ValueError where C
    would produce NaN or Inf.
    """
    if not f.is_a("SXFunction"):
        raise ValueError(f"f: expected an SXFunction, got {f.class_name()}")
    for i in range(f.n_in()):
        if f.nnz_in(i) != f.numel_in(i):
            raise ValueError(f"f: input {f.name_in(i)} is sparse; only dense inputs are supported")
    out_index = []
    for i in range(f.n_out()):
        sp = f.sparsity_out(i)
        rows, cols = sp.get_triplet()
        out_index.append([r + sp.size1() * c for r, c in zip(rows, cols)])
    scalar = [f.nnz_in(i) == 1 for i in range(f.n_in())]
    lines = [f"def {f.name()}({', '.join(f'a{i}' for i in range(f.n_in()))}):"]
    for i in range(f.n_out()):
        lines.append(f"    r{i} = [0.0] * {f.numel_out(i)}")
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        ins = f.instruction_input(k)
        outs = f.instruction_output(k)
        if op == ca.OP_INPUT:
            src = f"a{ins[0]}" if scalar[ins[0]] else f"a{ins[0]}[{ins[1]}]"
            lines.append(f"    w{outs[0]} = {src}")
        elif op == ca.OP_OUTPUT:
            lines.append(f"    r{outs[0]}[{out_index[outs[0]][outs[1]]}] = w{ins[0]}")
        elif op == ca.OP_CONST:
            lines.append(f"    w{outs[0]} = {float(f.instruction_constant(k))!r}")
        elif op in _UNARY:
            lines.append(f"    w{outs[0]} = " + _UNARY[op].format(f"w{ins[0]}"))
        elif op in _BINARY:
            lines.append(f"    w{outs[0]} = " + _BINARY[op].format(f"w{ins[0]}", f"w{ins[1]}"))
        else:
            raise ValueError(f"f: operation {op} at instruction {k} is not supported")
    lines.append(f"    return {', '.join(f'r{i}' for i in range(f.n_out()))}"
                 + ("," if f.n_out() == 1 else ""))
    namespace = {name: getattr(math, name) for name in
                 ("sqrt", "sin", "cos", "tan", "tanh", "exp", "log", "fabs", "atan", "asin",
                  "acos", "atan2", "pow")}
    code = compile("\n".join(lines), f"<generated {f.name()}>", "exec")
    exec(code, namespace)  # noqa: S102 - our own code, built from the serialized graph above
    return namespace[f.name()]


@cache
def fast_function(name: str) -> Callable:
    """The generated function ``name`` (manifest name, e.g. "deviations", "nominal_b_yawref")
    as straight-line Python (:func:`python_from_sx`)."""
    return python_from_sx(generated_function(name))
