/* qp_spline.h - jet provider for a piecewise-polynomial path (the table of
 * quadpath.paths.spline.SplinePath): breakpoints[n_pieces + 1] increasing, and
 * coefficients[(i * (degree + 1) + j) * 3 + d] = coefficient of w^j of eta_d on piece i,
 * w = s - breakpoints[i] (power basis, ascending). An open path uses piece 0 below the range and
 * the last piece above it (polynomial continuation); a closed path wraps s into
 * [breakpoints[0], breakpoints[n_pieces]) first, exactly as Python's % does.
 */
#ifndef QP_SPLINE_H
#define QP_SPLINE_H

#include "quadpath_controller.h" /* qp_real, QP_JET, QP_SPACE */

#ifdef __cplusplus
extern "C" {
#endif

#define QP_SPLINE_MAX_DEGREE 15

/* qp_spline (the table) is declared in quadpath_controller.h, from the controller contract. */

/* Returns 0 when the table is usable (sizes, finite increasing breakpoints). */
int qp_spline_check(const qp_spline *spline);

/* qp_jet_fn for a qp_spline passed as ctx. */
int qp_spline_jet(const void *ctx, qp_real s, int order, qp_real jet[QP_JET]);

#ifdef __cplusplus
}
#endif

#endif /* QP_SPLINE_H */
