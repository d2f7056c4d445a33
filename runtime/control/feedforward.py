"""Path feed-forward (beyond the paper): the lumped term the exact reference flight needs, fed
forward so that the extended observer estimates only the residual.

On the reference flight (the vehicle on the path, moving with the reference's ``sigma'``,
``sigma''``, ``sigma'''``, yaw on its reference) every deviation vanishes, so eq. 12 (``xi4' =
q + b U``) reads ``(sigma'''', 0, 0, 0) = q(x_ref) + b(x_ref) u_ref``. The quadrotor is
differentially flat in (position, yaw): :func:`flat_state` builds ``x_ref`` (16) in closed form
from the path jet and the reference (eqs. 4, 8, 10), the generated normal form gives
``q(x_ref)``, and the law adds ``ff = (sigma'''', 0, 0, 0) - q(x_ref)`` to ``w`` before
``b0^-1`` and removes it from the observer's known input (docs/architecture.md
"Observer-based controller step", step 7e, every operation in order). Its dphi part contains
``d^4 alpha/dt^4`` (the heading's, growing like ``V^4`` on tight turns), its e1/e2/sigma parts
the path's curvature terms, which the k = 30 observer alone tracks with a lag.

The parameter rates ``s', s'', s'''`` follow from ``sigma = Sigma(s)`` (``Sigma' = |eta'|``),
the heading's s-derivatives from ``alpha = Im log(eta'_x + i eta'_y)`` (or the yaw reference
jet), and Faa di Bruno composes them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from quadpath.control.linalg import clamp, finite
from quadpath.derive.contract import ROBUST

FF_MIN_HORIZONTAL = ROBUST["FF_MIN_HORIZONTAL"][0]
SECH2_MIN = ROBUST["SECH2_MIN"][0]
_TMAX = math.sqrt(1 - SECH2_MIN)


def _mul(ar: float, ai: float, br: float, bi: float) -> tuple[float, float]:
    return ar * br - ai * bi, ar * bi + ai * br


def heading_derivatives(jet: Sequence[float]) -> tuple[float, float, float] | None:
    """``d^k alpha / ds^k``, k = 1..3, of the tangent heading ``atan2(eta'_y, eta'_x)``; None near
    a vertical tangent (``|t_xy|^2 < FF_MIN_HORIZONTAL``)."""
    X0, Y0, Z0 = jet[3], jet[4], jet[5]
    r2 = X0 * X0 + Y0 * Y0
    if not r2 >= FF_MIN_HORIZONTAL * (r2 + Z0 * Z0):
        return None
    # w_k = (X_k + i Y_k) / (X_0 + i Y_0), the horizontal parts of eta^(k+1) over that of eta'
    X1, Y1, X2, Y2, X3, Y3 = jet[6], jet[7], jet[9], jet[10], jet[12], jet[13]
    w1r, w1i = (X1 * X0 + Y1 * Y0) / r2, (Y1 * X0 - X1 * Y0) / r2
    w2r, w2i = (X2 * X0 + Y2 * Y0) / r2, (Y2 * X0 - X2 * Y0) / r2
    w3i = (Y3 * X0 - X3 * Y0) / r2
    qr, qi = _mul(w1r, w1i, w1r, w1i)
    al1 = w1i
    al2 = w2i - qi
    al3 = (w3i - 3 * _mul(w1r, w1i, w2r, w2i)[1]) + 2 * _mul(qr, qi, w1r, w1i)[1]
    return al1, al2, al3


def parameter_rates(jet: Sequence[float], ref: Sequence[float]) -> tuple[float, float, float]:
    """``(s', s'', s''')`` of the path parameter along the reference's arc-length motion
    ``(sigma', sigma'', sigma''') = (ref[1], ref[2], ref[3])``."""
    t0, t1, t2, k0, k1, k2, j0, j1, j2 = jet[3:12]  # the jet rows eta', eta'', eta'''
    sp = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    p1 = (t0 * k0 + t1 * k1 + t2 * k2) / sp
    p2 = (((k0 * k0 + k1 * k1 + k2 * k2) + (t0 * j0 + t1 * j1 + t2 * j2)) - p1 * p1) / sp
    s1 = ref[1] / sp
    s11 = s1 * s1
    s2 = (ref[2] - p1 * s11) / sp
    s3 = ((ref[3] - p2 * (s11 * s1)) - 3 * (p1 * (s1 * s2))) / sp
    return s1, s2, s3


def flat_state(jet: Sequence[float], yaw_jet: Sequence[float] | None, ref: Sequence[float], g: float,
               lg: float) -> list[float] | None:
    """The extended state x (16) of the reference flight at the jet's point, by differential
    flatness of eqs. 4, 8 and 10: on the path (``P = eta(s)``), velocity ``eta' s'``, attitude along
    the specific thrust ``f = P'' + g e3`` (eq. 8) with yaw ``phi*`` (the tangent heading, or the yaw
    reference), body rates from ``f' = P'''``, ``ubar1`` from ``|f| = l g tanh(ubar1 / (l g)) + g``
    (its tanh clamped to ``sqrt(1 - SECH2_MIN)`` where the reference asks for more than the cap) and
    its rate ``rho1``, ``u2 = phi*''``, ``rho2 = phi*'''``; ``ref = (., sigma', sigma'', sigma''')``.
    None where the heading is undefined (near-vertical tangent without a yaw reference) or a value
    is not finite."""
    try:
        if yaw_jet is not None:
            phi, al1, al2, al3 = yaw_jet[0], yaw_jet[1], yaw_jet[2], yaw_jet[3]
        else:
            al = heading_derivatives(jet)
            if al is None:
                return None
            phi = math.atan2(jet[4], jet[3])
            al1, al2, al3 = al
        s1, s2, s3 = parameter_rates(jet, ref)
        s11 = s1 * s1
        s12 = s1 * s2
        s111 = s11 * s1
        phi1 = al1 * s1
        phi2 = al2 * s11 + al1 * s2
        phi3 = (al3 * s111 + 3 * (al2 * s12)) + al1 * s3
        # the specific thrust f = P'' + g e3 and its rate jk = P''' from the jet rows 1..3 (t, k, j)
        t0, t1, t2, k0, k1, k2, j0, j1, j2 = jet[3:12]
        f0, f1, f2 = k0 * s11 + t0 * s2, k1 * s11 + t1 * s2, (k2 * s11 + t2 * s2) + g
        jk0 = (j0 * s111 + 3 * (k0 * s12)) + t0 * s3
        jk1 = (j1 * s111 + 3 * (k1 * s12)) + t1 * s3
        jk2 = (j2 * s111 + 3 * (k2 * s12)) + t2 * s3
        d = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        r0, r1, r2 = f0 / d, f1 / d, f2 / d
        dd = r0 * jk0 + r1 * jk1 + r2 * jk2
        rp0, rp1, rp2 = (jk0 - dd * r0) / d, (jk1 - dd * r1) / d, (jk2 - dd * r2) / d
        # Rz(-phi) r = (s_theta c_psi, -s_psi, c_theta c_psi) and its rate
        cy, sy = math.cos(phi), math.sin(phi)
        bx = cy * r0 + sy * r1
        by = cy * r1 - sy * r0
        bpx = phi1 * by + (cy * rp0 + sy * rp1)
        bpy = (cy * rp1 - sy * rp0) - phi1 * bx
        c2 = bx * bx + r2 * r2  # cos(psi)^2
        th = clamp((d - g) / lg, -_TMAX, _TMAX)
        x16 = [jet[0], jet[1], jet[2], t0 * s1, t1 * s1, t2 * s1, phi, math.atan2(bx, r2), -math.asin(clamp(by, -1.0, 1.0)),
               phi1, (r2 * bpx - bx * rp2) / c2, -bpy / math.sqrt(c2), lg * math.atanh(th), dd / (1.0 - th * th),
               phi2, phi3]
    except ArithmeticError:  # a zero tangent, thrust or cos(psi)
        return None
    return x16 if finite(x16) else None


def path_feedforward(normal_form_q: Callable, jet: Sequence[float], yaw_jet: Sequence[float] | None,
                     ref: Sequence[float], snap: float, params: tuple[float, float]) -> list[float]:
    """``ff = (snap, 0, 0, 0) - q(x_ref)`` (step 7e) with ``x_ref`` = :func:`flat_state` and ``q`` of
    the generated ``normal_form_q`` (``normal_form``'s q alone; ``params = (g, l)``); ``(snap, 0, 0, 0)``
    where ``x_ref`` or ``q`` is undefined."""
    g, l = params
    x16 = flat_state(jet, yaw_jet, ref, g, l * g)
    if x16 is not None:
        tail = () if yaw_jet is None else (yaw_jet,)
        (q,) = normal_form_q(x16, 0.0, jet, params, *tail)
        if finite(q):
            return [snap - q[0], -q[1], -q[2], -q[3]]
    return [snap, 0.0, 0.0, 0.0]
