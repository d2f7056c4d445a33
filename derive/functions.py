"""CasADi Functions from the SymPy normal form: the functions that generated/ holds."""

from __future__ import annotations

import casadi as ca
import sympy as sp

from .contract import FUNCTION_INPUTS, YAW_REFERENCE_INPUT
from .normal_form import NormalForm, derive
from .to_casadi import Translator

FUNCTION_OPTIONS = {"cse": True}
# normal_form's outputs that also get a function of their own (normal_form_b, normal_form_q): the
# controller's steps 7d and 7e need only b, resp. only q.
SUBSET_OUTPUTS = ("b", "q")


def _inputs(nf: NormalForm, names: tuple[str, ...]) -> tuple[list[ca.SX], dict[sp.Symbol, ca.SX]]:
    """CasADi input symbols named as in the manifest, and the SymPy -> SX symbol table."""
    table: dict[sp.Symbol, ca.SX] = {}
    inputs = []
    for name in names:
        if name == "x":
            sx = ca.SX.sym("x", 16)
            table.update({s: sx[i] for i, s in enumerate(nf.model.x)})
        elif name == "P":
            sx = ca.SX.sym("P", 3)
            table.update({s: sx[i] for i, s in enumerate(nf.model.x[0:3])})
        elif name == "yaw":
            sx = ca.SX.sym("yaw")
            table[nf.model.x[6]] = sx
        elif name == "sigma":
            sx = ca.SX.sym("sigma")
            table[nf.sigma] = sx
        elif name == "jet":
            sx = ca.SX.sym("jet", 18)  # row-major 6 x 3: jet[3 k + i] = d^k eta_i / ds^k
            table.update({nf.jet[k, i]: sx[3 * k + i] for k in range(6) for i in range(3)})
        elif name == "params":
            sx = ca.SX.sym("params", 2)  # (g, l)
            table.update({nf.model.g: sx[0], nf.model.l: sx[1]})
        elif name == "yaw_jet":
            sx = ca.SX.sym("yaw_jet", 5)
            table.update({s: sx[k] for k, s in enumerate(nf.yaw_jet)})
        else:
            raise ValueError(f"unknown input {name!r}")
        inputs.append(sx)
    return inputs, table


def build_functions(nf: NormalForm) -> dict[str, ca.Function]:
    """normal_form (xi, q, b), its b and q alone (normal_form_b, normal_form_q), nominal_b (b0) and
    deviations (xi1) for one frame variant.

    Layouts: xi is 16 entries, xi[4 k + j] = xi_{k+1}[j] with j over (sigma, e1, e2, dphi); b and b0 are
    4 x 4 (CasADi column-major storage in C).
    """
    suffix = "" if nf.yaw_jet is None else "_yawref"
    extra = () if nf.yaw_jet is None else (YAW_REFERENCE_INPUT,)
    outputs_of = {
        "normal_form": {"xi": sp.Matrix.vstack(*nf.xi), "q": nf.q, "b": nf.b},
        "nominal_b": {"b0": nf.b0},
        "deviations": {"xi1": nf.xi[0]},
    }
    functions = {}
    for base_name, outputs in outputs_of.items():
        input_names = FUNCTION_INPUTS[base_name] + extra
        inputs, table = _inputs(nf, input_names)
        translate = Translator(table, nf.chain)
        out = [translate.matrix(m) for m in outputs.values()]
        name = base_name + suffix
        functions[name] = ca.Function(name, inputs, out, list(input_names), list(outputs), FUNCTION_OPTIONS)
    full = functions["normal_form" + suffix]
    for output in SUBSET_OUTPUTS:
        name = f"normal_form_{output}{suffix}"
        functions[name] = subset_function(full, output, name)
    return functions


def subset_function(full: ca.Function, output: str, name: str) -> ca.Function:
    """``full`` with its one output ``output``: the same graph (the same operations on the same
    operands, so bit-identical results), without the instructions that output does not need."""
    inputs = full.sx_in()
    return ca.Function(name, inputs, [full.call(inputs)[full.index_out(output)]], full.name_in(), [output],
                       FUNCTION_OPTIONS)


def all_functions() -> dict[str, ca.Function]:
    """Every generated function: tangent-heading frame and yaw-reference frame (Remark 2)."""
    functions = build_functions(derive(yaw_reference=False))
    functions.update(build_functions(derive(yaw_reference=True)))
    return functions
