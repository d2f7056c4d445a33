"""The quadcopter model of the paper in SymPy: state, inputs, vector field and mixing.

Conventions are fixed in docs/architecture.md. The plant is eq. 8 (the correct form of eq. 3) and
eq. 4 (second-order attitude, docs/paper-notes.md: eq. 9 as printed is a typo), extended by the two double
integrators of Statement 1 (eq. 10) so that every regulated output has relative degree 4.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

STATE_NAMES = (
    "x", "y", "z", "vx", "vy", "vz",
    "phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot",
    "ubar1", "rho1", "u2", "rho2",
)
INPUT_NAMES = ("v1", "v2", "v3", "v4")
JET_ORDER = 5  # jet[k] = d^k eta / ds^k for k = 0..JET_ORDER
YAW_JET_ORDER = 4  # yaw_jet[k] = d^k phi_ref / ds^k for k = 0..YAW_JET_ORDER


def sat_lg(ubar1: sp.Expr, g: sp.Expr, l: sp.Expr) -> sp.Expr:
    """Smooth saturation of Statement 1, u1 = l g tanh(ubar1 / (l g)), slope 1 at 0 (eq. 11)."""
    return l * g * sp.tanh(ubar1 / (l * g))


def thrust_direction(phi: sp.Expr, theta: sp.Expr, psi: sp.Expr) -> sp.Matrix:
    """Third column of Rz(phi) Ry(theta) Rx(psi): the thrust direction of eq. 8."""
    return sp.Matrix([
        sp.cos(phi) * sp.sin(theta) * sp.cos(psi) + sp.sin(phi) * sp.sin(psi),
        sp.sin(phi) * sp.sin(theta) * sp.cos(psi) - sp.cos(phi) * sp.sin(psi),
        sp.cos(theta) * sp.cos(psi),
    ])


MIXING = sp.Matrix([[1, 1, 1, 1], [1, -1, 1, -1], [-1, -1, 1, 1], [-1, 1, 1, -1]])
"""The matrix A of eq. 4: (u1, u2, u3, u4) = M A F - (g, 0, 0, 0)."""


@dataclass(frozen=True)
class Model:
    """Symbols and the input-affine vector field f0(x) + G v of the extended plant (eqs. 4, 8, 10)."""

    x: sp.Matrix  # (16, 1) extended state
    v: sp.Matrix  # (4, 1) inputs (rho1', rho2', theta'', psi'')
    g: sp.Symbol
    l: sp.Symbol
    drift: sp.Matrix  # f0(x), (16, 1)
    input_columns: tuple[sp.Matrix, ...]  # the four columns of G

    @property
    def position(self) -> sp.Matrix:
        return self.x[0:3, 0]

    @property
    def velocity(self) -> sp.Matrix:
        return self.x[3:6, 0]


def build_model() -> Model:
    """Return the extended plant: x' = f0(x) + G v with u1 = sat_lg(ubar1) (Statement 1)."""
    x = sp.Matrix(sp.symbols(STATE_NAMES, real=True))
    v = sp.Matrix(sp.symbols(INPUT_NAMES, real=True))
    g, l = sp.symbols("g l", positive=True)
    (_px, _py, _pz, vx, vy, vz, phi, theta, psi, phid, thetad, psid, ubar1, rho1, u2, rho2) = x
    d = sat_lg(ubar1, g, l) + g
    acc = thrust_direction(phi, theta, psi) * d - sp.Matrix([0, 0, g])
    drift = sp.Matrix([vx, vy, vz, *acc, phid, thetad, psid, u2, 0, 0, rho1, 0, rho2, 0])
    columns = []
    for index in (STATE_NAMES.index("rho1"), STATE_NAMES.index("rho2"),
                  STATE_NAMES.index("theta_dot"), STATE_NAMES.index("psi_dot")):
        column = sp.zeros(16, 1)
        column[index] = 1
        columns.append(column)
    return Model(x=x, v=v, g=g, l=l, drift=drift, input_columns=tuple(columns))


def jet_symbols() -> sp.Matrix:
    """Symbols of the path jet, (JET_ORDER + 1) x 3, entry [k, i] = d^k eta_i / ds^k."""
    return sp.Matrix(JET_ORDER + 1, 3, lambda k, i: sp.Symbol(f"eta{k}_{'xyz'[i]}", real=True))


def yaw_jet_symbols() -> sp.Matrix:
    """Symbols of the designer yaw reference jet (Remark 2), entry k = d^k phi_ref / ds^k."""
    return sp.Matrix([sp.Symbol(f"phiref{k}", real=True) for k in range(YAW_JET_ORDER + 1)])
