"""The scalar arithmetic the control step shares: the 4x4 solve (b0 U = w, eq. 21 and the
output-feedback law) and the clamp, each the twin of its C helper, and the finiteness check of
a list of numbers."""

from __future__ import annotations

import math
from collections.abc import Sequence


def _pivot(A: list[list[float]], k: int) -> bool:
    """Partial pivoting of column k: swap the row with the first largest ``|A[i][k]|``, i >= k,
    into row k; False if that pivot is 0 or not finite (singular)."""
    p, best = k, abs(A[k][k])
    for i in range(k + 1, 4):
        v = abs(A[i][k])
        if v > best:
            best, p = v, i
    if not (best > 0.0 and best != math.inf):
        return False
    if p != k:
        A[k], A[p] = A[p], A[k]
    return True


def lu_solve4(b_colmajor: Sequence[float], w: Sequence[float]) -> list[float] | None:
    """Solve ``b x = w`` for a 4x4 ``b`` given column-major (CasADi layout) by LU with partial
    pivoting (first largest pivot), the C controller's ``qp_lu_solve``; None if singular.

    The elimination is written out for k = 0..3 on the rows ``[b_k0, b_k1, b_k2, b_k3, w_k]``
    (``w`` as a fifth column, eliminated with the row), the same operations in the same order as
    the C loops."""
    b = b_colmajor
    A = [[b[0], b[4], b[8], b[12], w[0]], [b[1], b[5], b[9], b[13], w[1]],
         [b[2], b[6], b[10], b[14], w[2]], [b[3], b[7], b[11], b[15], w[3]]]
    if not _pivot(A, 0):
        return None
    r0 = A[0]
    for ri in A[1:]:
        f = ri[0] / r0[0]
        ri[1] -= f * r0[1]
        ri[2] -= f * r0[2]
        ri[3] -= f * r0[3]
        ri[4] -= f * r0[4]
    if not _pivot(A, 1):
        return None
    r1 = A[1]
    for ri in A[2:]:
        f = ri[1] / r1[1]
        ri[2] -= f * r1[2]
        ri[3] -= f * r1[3]
        ri[4] -= f * r1[4]
    if not _pivot(A, 2):
        return None
    r2, r3 = A[2], A[3]
    f = r3[2] / r2[2]
    r3[3] -= f * r2[3]
    r3[4] -= f * r2[4]
    if not _pivot(A, 3):
        return None
    x3 = r3[4] / r3[3]
    x2 = (r2[4] - r2[3] * x3) / r2[2]
    x1 = (r1[4] - r1[2] * x2 - r1[3] * x3) / r1[1]
    x0 = (r0[4] - r0[1] * x1 - r0[2] * x2 - r0[3] * x3) / r0[0]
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
