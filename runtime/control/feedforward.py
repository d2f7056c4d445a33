"""Yaw feed-forward (beyond the paper): the known part ``d^4 alpha / dt^4`` of the dphi
channel's lumped term along the reference motion, in closed form from the path jet.

The dphi channel regulates ``phi - alpha(s(t))``; its ``xi4'`` contains ``-d^4 alpha/dt^4``,
which grows like ``V^4`` and is what the k = 30 observer cannot track on tight turns. With the
reference's arc-length derivatives ``(sigma', .., sigma'''')`` the parameter rates ``s', .., s''''``
follow from ``sigma = Sigma(s)`` (``Sigma' = |eta'|``) and the heading's s-derivatives from
``alpha = Im log(eta'_x + i eta'_y)`` (or the yaw reference jet); Faa di Bruno composes them
(docs/architecture.md "Observer-based controller step", step 7e, every operation in order).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from quadpath.derive.contract import ROBUST

FF_MIN_HORIZONTAL = ROBUST["FF_MIN_HORIZONTAL"][0]


def _dot(j: Sequence[float], a: int, b: int) -> float:
    return j[3 * a] * j[3 * b] + j[3 * a + 1] * j[3 * b + 1] + j[3 * a + 2] * j[3 * b + 2]


def _mul(ar: float, ai: float, br: float, bi: float) -> tuple[float, float]:
    return ar * br - ai * bi, ar * bi + ai * br


def heading_derivatives(jet: Sequence[float]) -> tuple[float, float, float, float] | None:
    """``d^k alpha / ds^k``, k = 1..4, of the tangent heading ``atan2(eta'_y, eta'_x)``; None near
    a vertical tangent (``|t_xy|^2 < FF_MIN_HORIZONTAL``)."""
    X0, Y0 = jet[3], jet[4]
    r2 = X0 * X0 + Y0 * Y0
    if not r2 >= FF_MIN_HORIZONTAL * _dot(jet, 1, 1):
        return None
    w = []
    for k in (2, 3, 4, 5):
        Xk, Yk = jet[3 * k], jet[3 * k + 1]
        w.append(((Xk * X0 + Yk * Y0) / r2, (Yk * X0 - Xk * Y0) / r2))
    (w1r, w1i), (w2r, w2i), (w3r, w3i), (_, w4i) = w
    qr, qi = _mul(w1r, w1i, w1r, w1i)
    al1 = w1i
    al2 = w2i - qi
    al3 = (w3i - 3 * _mul(w1r, w1i, w2r, w2i)[1]) + 2 * _mul(qr, qi, w1r, w1i)[1]
    al4 = (((w4i - 4 * _mul(w1r, w1i, w3r, w3i)[1]) - 3 * _mul(w2r, w2i, w2r, w2i)[1])
           + 12 * _mul(qr, qi, w2r, w2i)[1]) - 6 * _mul(qr, qi, qr, qi)[1]
    return al1, al2, al3, al4


def yaw_feedforward(jet: Sequence[float], yaw_jet: Sequence[float] | None,
                    ref: Sequence[float], snap: float) -> float:
    """``a4 = d^4 alpha(s(t)) / dt^4`` along the reference ``(ref[1], ref[2], ref[3], snap)`` =
    ``(sigma', sigma'', sigma''', sigma'''')`` (the yaw reference phi_ref instead of alpha when
    ``yaw_jet`` is given); 0 where undefined or not finite (step 7e)."""
    sp = math.sqrt(_dot(jet, 1, 1))
    S1 = _dot(jet, 1, 2)
    S2 = _dot(jet, 2, 2) + _dot(jet, 1, 3)
    S3 = 3 * _dot(jet, 2, 3) + _dot(jet, 1, 4)
    p1 = S1 / sp
    p2 = (S2 - p1 * p1) / sp
    p3 = (S3 - 3 * (p1 * p2)) / sp
    sig1, sig2, sig3, sig4 = ref[1], ref[2], ref[3], snap
    s1 = sig1 / sp
    s11 = s1 * s1
    s2 = (sig2 - p1 * s11) / sp
    s3 = ((sig3 - p2 * (s11 * s1)) - 3 * (p1 * (s1 * s2))) / sp
    s4 = (((sig4 - p3 * (s11 * s11)) - 6 * (p2 * (s11 * s2))) - p1 * (3 * (s2 * s2) + 4 * (s1 * s3))) / sp
    if yaw_jet is not None:
        al1, al2, al3, al4 = yaw_jet[1], yaw_jet[2], yaw_jet[3], yaw_jet[4]
    else:
        al = heading_derivatives(jet)
        if al is None:
            return 0.0
        al1, al2, al3, al4 = al
    a4 = ((al4 * (s11 * s11) + 6 * (al3 * (s11 * s2))) + al2 * (3 * (s2 * s2) + 4 * (s1 * s3))) + al1 * s4
    return a4 if math.isfinite(a4) else 0.0
