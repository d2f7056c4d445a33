/* qp_spline.c - see qp_spline.h. */
#include "qp_spline.h"

int qp_spline_check(const qp_spline *sp)
{
    int i, n;
    if (sp == 0 || sp->n_pieces < 1 || sp->degree < 0 || sp->degree > QP_SPLINE_MAX_DEGREE
        || sp->breakpoints == 0 || sp->coefficients == 0)
        return 1;
    for (i = 0; i <= sp->n_pieces; ++i)
        if (!isfinite(sp->breakpoints[i])) return 1;
    for (i = 0; i < sp->n_pieces; ++i)
        if (!(sp->breakpoints[i + 1] > sp->breakpoints[i])) return 1;
    n = sp->n_pieces * (sp->degree + 1) * QP_SPACE;
    for (i = 0; i < n; ++i)
        if (!isfinite(sp->coefficients[i])) return 1;
    return 0;
}

int qp_spline_jet(const void *ctx, qp_real s, int order, qp_real jet[QP_JET])
{
    const qp_spline *sp = (const qp_spline *)ctx;
    const qp_real *brk = sp->breakpoints;
    const qp_real *c;
    int lo = 0, hi = sp->n_pieces, deg = sp->degree, k, d, p;
    qp_real w;
    if (!isfinite(s) || order < 0 || order > 5) return 1;
    if (sp->closed) {
        qp_real period = brk[sp->n_pieces] - brk[0];
        qp_real r = QP_FMOD(s - brk[0], period);
        if (r != QP_R(0.0) && r < QP_R(0.0)) r += period;
        s = brk[0] + r;
    }
    /* piece i: the last breakpoint <= s (bisect_right - 1), clipped to [0, n_pieces - 1] */
    while (hi - lo > 1) {
        int mid = lo + (hi - lo) / 2;
        if (brk[mid] <= s) lo = mid;
        else hi = mid;
    }
    w = s - brk[lo];
    c = sp->coefficients + (long)lo * (deg + 1) * QP_SPACE;
    for (k = 0; k <= order; ++k) {
        for (d = 0; d < QP_SPACE; ++d) {
            qp_real acc = QP_R(0.0);
            /* Horner on d^k/dw^k sum_p c_p w^p = sum_{p>=k} c_p p!/(p-k)! w^(p-k) */
            for (p = deg; p >= k; --p) {
                qp_real fall = QP_R(1.0);
                int q;
                for (q = 0; q < k; ++q) fall *= (qp_real)(p - q);
                acc = acc * w + c[p * QP_SPACE + d] * fall;
            }
            jet[QP_SPACE * k + d] = acc;
        }
    }
    return 0;
}
