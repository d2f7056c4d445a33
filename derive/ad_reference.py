"""Independent route to the normal form: CasADi automatic differentiation (Lie derivatives by jtimes).

The same model as derive/normal_form.py, written directly in CasADi: the outputs xi1 are built once
and differentiated along the augmented vector field of (x, sigma, jet[, yaw_jet]) with jtimes, where
d/dt eta^(k)(s) = eta^(k+1)(s) s' (the top jet entry is never needed: xi4 depends on eta..eta'''' only).
Used by the tests as the cross-check of the SymPy derivation and as the instruction-count baseline.
"""

from __future__ import annotations

import casadi as ca


def _frame(jet: list[ca.SX], yaw_jet: ca.SX | None) -> tuple[ca.SX, ca.SX, ca.SX]:
    eta1 = jet[1]
    t = eta1 / ca.norm_2(eta1)
    if yaw_jet is None:
        n1 = ca.vertcat(-eta1[1], eta1[0], 0) / ca.sqrt(eta1[0] ** 2 + eta1[1] ** 2)
        yaw_ref = ca.atan2(eta1[1], eta1[0])
    else:
        h = ca.vertcat(-ca.sin(yaw_jet[0]), ca.cos(yaw_jet[0]), 0)
        raw = h - ca.dot(h, t) * t
        n1 = raw / ca.norm_2(raw)
        yaw_ref = yaw_jet[0]
    return n1, ca.cross(t, n1), yaw_ref


def build(yaw_reference: bool = False) -> dict[str, ca.Function]:
    """Functions ``normal_form_ad`` (x, sigma, jet, params[, yaw_jet]) -> (xi, q, b) and ``nominal_b_ad``."""
    x = ca.SX.sym("x", 16)
    sigma = ca.SX.sym("sigma")
    jet_flat = ca.SX.sym("jet", 18)
    params = ca.SX.sym("params", 2)
    yaw_jet = ca.SX.sym("yaw_jet", 5) if yaw_reference else None
    g, l = params[0], params[1]
    jet = [jet_flat[3 * k:3 * k + 3] for k in range(6)]
    position, velocity = x[0:3], x[3:6]
    phi, theta, psi = x[6], x[7], x[8]
    ubar1 = x[12]

    s_dot = ca.dot(jet[1], velocity) / (ca.dot(jet[1], jet[1]) - ca.dot(position - jet[0], jet[2]))
    d = l * g * ca.tanh(ubar1 / (l * g)) + g
    r = ca.vertcat(ca.cos(phi) * ca.sin(theta) * ca.cos(psi) + ca.sin(phi) * ca.sin(psi),
                   ca.sin(phi) * ca.sin(theta) * ca.cos(psi) - ca.cos(phi) * ca.sin(psi),
                   ca.cos(theta) * ca.cos(psi))
    plant = ca.vertcat(velocity, r * d - ca.vertcat(0, 0, g), x[9], x[10], x[11], x[14],
                       0, 0, x[13], 0, x[15], 0)
    jet_rate = ca.vertcat(*[jet[k + 1] * s_dot for k in range(5)], ca.SX.zeros(3))
    z = ca.vertcat(x, sigma, jet_flat)
    drift = ca.vertcat(plant, ca.norm_2(jet[1]) * s_dot, jet_rate)
    inputs = [x, sigma, jet_flat, params]
    if yaw_jet is not None:
        z = ca.vertcat(z, yaw_jet)
        drift = ca.vertcat(drift, yaw_jet[1:] * s_dot, 0)
        inputs.append(yaw_jet)

    n1, n2, yaw_ref = _frame(jet, yaw_jet)
    xi = [ca.vertcat(sigma, ca.dot(n1, position - jet[0]), ca.dot(n2, position - jet[0]), phi - yaw_ref)]
    for _ in range(3):
        xi.append(ca.jtimes(xi[-1], z, drift))
    q = ca.jtimes(xi[3], z, drift)
    columns = []
    for index in (13, 15, 10, 11):  # rho1' = v1, rho2' = v2, theta'' = v3, psi'' = v4
        direction = ca.DM.zeros(z.shape[0])
        direction[index] = 1
        columns.append(ca.jtimes(xi[3], z, direction))
    b = ca.horzcat(*columns)
    nominal_from = ca.vertcat(x[0], x[1], x[2], theta, psi, ubar1)
    nominal_to = ca.vertcat(jet[0], 0, 0, 0)
    b0 = ca.substitute(b, nominal_from, nominal_to)
    names = ["x", "sigma", "jet", "params"] + (["yaw_jet"] if yaw_jet is not None else [])
    xi_matrix = ca.horzcat(*xi).T  # row k = xi_{k+1}
    options = {"cse": True}
    return {
        "normal_form_ad": ca.Function("normal_form_ad", inputs, [ca.reshape(xi_matrix.T, 16, 1), q, b],
                                      names, ["xi", "q", "b"], options),
        "nominal_b_ad": ca.Function("nominal_b_ad", inputs, [b0], names, ["b0"], options),
    }
