/* qp_observer_expm.h - optional: the observer tables (step 6) computed in C, for firmware
 * that retunes k or dt on the device. Link qp_observer_expm.c (listed on its own in sources.mk
 * and the CMake snippet); the usual tables come from Python as a header. */
#ifndef QP_OBSERVER_EXPM_H
#define QP_OBSERVER_EXPM_H

#include "quadpath_controller.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The qp_observer tables for gain scale k, observer coefficients a and sample time dt: the
   first-order-hold matrices from the expm of the 8x8 augmented system in scaled coordinates
   (docs/architecture.md "Constant matrices"), the zero-innovation row tz and the along-path LQG's
   model Phi_s, Gam_s (R16; its gains kf_s, kc_s come from Python: quadpath codegen-gains).
   Returns 0, or QP_EINVAL_OBSERVER when k or dt is not positive or a result is not finite
   (out is then untouched). */
int qp_observer_tables(qp_real k, const qp_real a[QP_OBSERVER_ORDER], qp_real dt, qp_observer *out);

/* Matrix exponential of an n x n matrix (n <= QP_AUGMENTED, row-major with leading dimension
   QP_AUGMENTED) by scaling and squaring with the degree-13 Pade approximant; no recursion.
   Returns 0, or 1 when A or the result is not finite. */
int qp_expm(int n, qp_real A[QP_AUGMENTED][QP_AUGMENTED], qp_real E[QP_AUGMENTED][QP_AUGMENTED]);

#ifdef __cplusplus
}
#endif

#endif /* QP_OBSERVER_EXPM_H */
