"""Exact normal form of the deviation model (Statement 1, eqs. 12-18) derived in SymPy.

Outputs xi1 = (sigma, e1, e2, dphi) (eq. 6, with the frame of eq. 7 and docs/paper-notes.md), differentiated
four times along the extended vector field through named intermediates (derive/chain.py):

    xi_{k+1} = L_f0 xi_k  (k = 1, 2, 3),      xi4' = q(x) + b(x) v,   q = L_f0 xi4,  b[:, j] = L_gj xi4.

Nothing is neglected (Delta = 0 in eq. 20): s is the exact closest-point parameter, whose rate
s' = (eta'.V) / (|eta'|^2 - (P - eta).eta'') follows from (P - eta(s)).eta'(s) = 0, and the rotation of
the path frame is kept. The path enters through its jet, so the result is curve-agnostic:
d/dt eta^(k)(s) = eta^(k+1)(s) s'.
Deviation from the paper: eq. 13 multiplies col(vx, vy, vz, phi); the correct last entry is phi'.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .chain import Chain, Derivation
from .model import (
    JET_ORDER,
    STATE_NAMES,
    YAW_JET_ORDER,
    Model,
    build_model,
    jet_symbols,
    sat_lg,
    thrust_direction,
    yaw_jet_symbols,
)

NOMINAL_STATE = "on the path (P = eta(s)), level (theta = psi = 0), hover thrust (ubar1 = 0, d = g); yaw phi free"


@dataclass
class NormalForm:
    """The derived normal form, as expressions over the intermediates of ``chain``."""

    chain: Chain
    model: Model
    jet: sp.Matrix  # (6, 3)
    yaw_jet: sp.Matrix | None  # (5, 1) or None for the tangent-heading yaw reference
    sigma: sp.Symbol
    s_dot: sp.Expr
    xi: list[sp.Matrix]  # xi[k] = xi_{k+1}, each (4, 1)
    q: sp.Matrix  # (4, 1)
    b: sp.Matrix  # (4, 4)
    b0: sp.Matrix  # (4, 4), b at the nominal state (NOMINAL_STATE)
    btilde: sp.Matrix  # b - b0

    @property
    def frame(self) -> str:
        return "tangent" if self.yaw_jet is None else "yaw_reference"


def _cross(a: sp.Matrix, b: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def derive(yaw_reference: bool = False) -> NormalForm:
    """Derive xi1..xi4, q, b, b0 and btilde exactly (Statement 1; b0 = b(0, phi) of the observer law).

    ``yaw_reference=False``: yaw reference = tangent heading alpha = atan2(eta'_y, eta'_x), frame rows 2 and 3
    of eq. 7. ``True``: designer yaw reference phi_ref(s) given by its own jet (Remark 2); the normal n1 is the
    horizontal direction h = (-sin phi_ref, cos phi_ref, 0) made orthogonal to the tangent, n2 = t x n1
    (equal to eq. 7 when phi_ref = alpha, and defined at vertical tangents).
    """
    model = build_model()
    chain = Chain()
    x = model.x
    jet = jet_symbols()
    overflow = sp.Matrix(1, 3, lambda _, i: sp.Symbol(f"eta{JET_ORDER + 1}_{'xyz'[i]}", real=True))
    sigma = sp.Symbol("sigma", real=True)
    yaw_jet = yaw_jet_symbols() if yaw_reference else None

    position, velocity = x[0:3, 0], x[3:6, 0]
    eta0, eta1, eta2 = (jet[k, :].T for k in range(3))

    # Path geometry at the closest point (docs/paper-notes.md: exact s').
    rel = chain.define_matrix("rel", position - eta0)
    speed_sq = chain.define("speed_sq", eta1.dot(eta1))
    speed = chain.define_sqrt("speed", speed_sq)
    denominator = chain.define("s_den", speed_sq - rel.dot(eta2))
    numerator = chain.define("s_num", eta1.dot(velocity))
    s_dot = chain.define_quotient("s_dot", numerator, denominator)

    # Vector field through named quantities (eq. 8, eq. 4, eq. 10).
    d = chain.define("d", sat_lg(x[12], model.g, model.l) + model.g)
    r_dir = chain.define_matrix("r", thrust_direction(x[6], x[7], x[8]))
    acc = chain.define_matrix("acc", r_dir * d - sp.Matrix([0, 0, model.g]))
    base: dict[sp.Symbol, sp.Expr] = {x[i]: model.drift[i] for i in range(16)}
    for i in range(3):
        base[x[3 + i]] = acc[i]
    for k in range(JET_ORDER + 1):
        nxt = jet[k + 1, :] if k < JET_ORDER else overflow
        for i in range(3):
            base[jet[k, i]] = nxt[i] * s_dot
    base[sigma] = speed * s_dot
    if yaw_jet is not None:
        for k in range(YAW_JET_ORDER + 1):
            nxt = yaw_jet[k + 1] if k < YAW_JET_ORDER else sp.Symbol(f"phiref{YAW_JET_ORDER + 1}", real=True)
            base[yaw_jet[k]] = nxt * s_dot
    drift = Derivation("D", base)

    # Regulated outputs xi1 (eq. 6, eq. 7).
    tangent = sp.Matrix([chain.define_quotient(f"t_{i}", eta1[i], speed) for i in range(3)])
    if yaw_jet is None:
        horizontal_sq = chain.define("t_xy_sq", eta1[0] ** 2 + eta1[1] ** 2)
        horizontal = chain.define_sqrt("t_xy", horizontal_sq)
        n1 = sp.Matrix([chain.define_quotient("n1_0", -eta1[1], horizontal),
                        chain.define_quotient("n1_1", eta1[0], horizontal), 0])
        yaw_ref = chain.define_atan2("alpha", eta1[1], eta1[0], horizontal_sq)
    else:
        h = sp.Matrix([-sp.sin(yaw_jet[0]), sp.cos(yaw_jet[0]), 0])
        h_dot_t = chain.define("h_dot_t", h.dot(tangent))
        raw = chain.define_matrix("n1_raw", h - h_dot_t * tangent)
        raw_norm = chain.define_sqrt("n1_norm", raw.dot(raw))
        n1 = sp.Matrix([chain.define_quotient(f"n1_{i}", raw[i], raw_norm) for i in range(3)])
        yaw_ref = yaw_jet[0]
    n2 = chain.define_matrix("n2", _cross(tangent, n1))
    e1 = chain.define("e1", n1.dot(rel))
    e2 = chain.define("e2", n2.dot(rel))
    dphi = chain.define("dphi", x[6] - yaw_ref)
    xi = [sp.Matrix([sigma, e1, e2, dphi])]
    for k in range(3):
        xi.append(sp.Matrix([chain.derivative(drift, e) for e in xi[-1]]))

    q = sp.Matrix([chain.derivative(drift, e) for e in xi[3]])
    columns = []
    for j, column in enumerate(model.input_columns):
        field = Derivation(f"G{j + 1}", {x[i]: column[i] for i in range(16)})
        for k in range(3):  # relative degree 4 in every channel: no input before xi4'
            if any(chain.derivative(field, e) != 0 for e in xi[k]):
                raise AssertionError(f"input v{j + 1} enters xi{k + 2}: relative degree below 4")
        columns.append(sp.Matrix([chain.derivative(field, e) for e in xi[3]]))
    b = sp.Matrix.hstack(*columns)

    nominal = {x[0]: jet[0, 0], x[1]: jet[0, 1], x[2]: jet[0, 2],
               x[STATE_NAMES.index("theta")]: 0, x[STATE_NAMES.index("psi")]: 0,
               x[STATE_NAMES.index("ubar1")]: 0}
    b0 = chain.substitute("nom", b, nominal)
    btilde = b - b0
    return NormalForm(chain=chain, model=model, jet=jet, yaw_jet=yaw_jet, sigma=sigma, s_dot=s_dot,
                      xi=xi, q=q, b=b, b0=b0, btilde=btilde)
