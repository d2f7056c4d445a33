"""The scalar arithmetic the control step shares: the 4x4 solve (b0 U = w, eq. 21 and the
output-feedback law) and the clamp, each the twin of its C helper, and the finiteness check of
a list of numbers."""

from __future__ import annotations

import math
from collections.abc import Sequence


def lu_solve4(b_colmajor: Sequence[float], w: Sequence[float]) -> list[float] | None:
    """Solve ``b x = w`` for a 4x4 ``b`` given column-major (CasADi layout) by LU with partial
    pivoting (first largest pivot), the C controller's ``qp_lu_solve``; None if singular."""
    b = b_colmajor
    A = [[b[0], b[4], b[8], b[12]], [b[1], b[5], b[9], b[13]],
         [b[2], b[6], b[10], b[14]], [b[3], b[7], b[11], b[15]]]
    x = [w[0], w[1], w[2], w[3]]
    for k in range(4):
        p = k
        best = abs(A[k][k])
        for i in range(k + 1, 4):
            v = abs(A[i][k])
            if v > best:
                best = v
                p = i
        if not (best > 0.0 and best != math.inf):
            return None
        if p != k:
            A[k], A[p] = A[p], A[k]
            x[k], x[p] = x[p], x[k]
        rk = A[k]
        pivot = rk[k]
        xk = x[k]
        for i in range(k + 1, 4):
            ri = A[i]
            f = ri[k] / pivot
            ri[k] = f
            for j in range(k + 1, 4):
                ri[j] -= f * rk[j]
            x[i] -= f * xk
    x3 = x[3] / A[3][3]
    r2 = A[2]
    x2 = (x[2] - r2[3] * x3) / r2[2]
    r1 = A[1]
    x1 = (x[1] - r1[2] * x2 - r1[3] * x3) / r1[1]
    r0 = A[0]
    x0 = (x[0] - r0[1] * x1 - r0[2] * x2 - r0[3] * x3) / r0[0]
    return [x0, x1, x2, x3]


def finite(values: Sequence[float]) -> bool:
    """True if every value is finite. One sum first: a NaN or Inf among the values makes it
    non-finite, so a finite sum settles it (the common case); an overflowing sum of finite values
    falls through to the check of each."""
    return math.isfinite(sum(values)) or all(map(math.isfinite, values))


def clamp(x: float, lo: float, hi: float) -> float:
    """lo if x < lo, hi if x > hi, else x (NaN passes through, as ``qp_clamp`` in the C twin)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x
