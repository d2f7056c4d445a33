/* quadpath_controller.c - the observer-based controller step of docs/architecture.md,
 * "Observer-based controller step", numbered 1..9 as there. Python's
 * quadpath.control.observer_law.ObserverController does the same arithmetic; the double build
 * reproduces it to rounding.
 * The generated model functions it calls are named in qp_model.h (rendered from
 * generated/manifest.json). Plain C: `make derive` copies it into generated/ unchanged.
 */
#include "quadpath_controller.h"
#include "qp_model.h"

#define QP_MAX1(n) ((n) > 0 ? (n) : 1)

/* Step 6 in innovation form (default in float, QP_SINGLE): Ad e0 = e0 - By0 - By1 exactly (a
   constant measurement matched by z = y e0 is a fixed point of the observer), so
       Ad z + By0 y_prev + By1 y + Bu bu
     = e0 z0 + sum_{m>=1} Ad[:,m] z_m + By0 (y_prev - z0) + By1 (y - z0) + Bu bu,
   algebraically the same update. The entries of Ad[:,0], By0 and By1 reach k^4 a5 dt-sized
   values (4e4 at k = 30) that cancel in the direct form; in float that cancellation costs
   about 0.5 mm of path error in the transient, against a few micrometres in innovation form.
   The double build keeps the direct form, the arithmetic of quadpath.control.observer.ObserverBank,
   so that it reproduces the Python controller to rounding. */
#ifndef QP_INNOVATION_FORM
#ifdef QP_SINGLE
#define QP_INNOVATION_FORM 1
#else
#define QP_INNOVATION_FORM 0
#endif
#endif

/* 4-point Gauss-Legendre nodes and weights on [-1, 1] (step 4). */
static const qp_real qp_gl_x[QP_GL4] = QP_GL4_NODES;
static const qp_real qp_gl_w[QP_GL4] = QP_GL4_WEIGHTS;

static int qp_finite(qp_real v) { return isfinite(v) ? 1 : 0; }

/* Wrap to (-pi, pi]. */
static qp_real qp_wrap(qp_real a)
{
    const qp_real two_pi = QP_R(2.0) * QP_PI;
    return a - two_pi * QP_CEIL((a - QP_PI) / two_pi);
}

/* ---------------------------------------------------------------- generated functions */

static int qp_call_deviations(const casadi_real **arg, casadi_real **res)
{
    casadi_int iw[QP_MAX1(QP_MODEL_DEVIATIONS_SZ_IW)];
    casadi_real w[QP_MAX1(QP_MODEL_DEVIATIONS_SZ_W)];
    return QP_MODEL_DEVIATIONS(arg, res, iw, w, 0);
}

static int qp_call_nominal_b(const casadi_real **arg, casadi_real **res)
{
    casadi_int iw[QP_MAX1(QP_MODEL_NOMINAL_B_SZ_IW)];
    casadi_real w[QP_MAX1(QP_MODEL_NOMINAL_B_SZ_W)];
    return QP_MODEL_NOMINAL_B(arg, res, iw, w, 0);
}
#if QP_MODEL_YAW_REFERENCE

static int qp_call_deviations_yawref(const casadi_real **arg, casadi_real **res)
{
    casadi_int iw[QP_MAX1(QP_MODEL_DEVIATIONS_YAWREF_SZ_IW)];
    casadi_real w[QP_MAX1(QP_MODEL_DEVIATIONS_YAWREF_SZ_W)];
    return QP_MODEL_DEVIATIONS_YAWREF(arg, res, iw, w, 0);
}

static int qp_call_nominal_b_yawref(const casadi_real **arg, casadi_real **res)
{
    casadi_int iw[QP_MAX1(QP_MODEL_NOMINAL_B_YAWREF_SZ_IW)];
    casadi_real w[QP_MAX1(QP_MODEL_NOMINAL_B_YAWREF_SZ_W)];
    return QP_MODEL_NOMINAL_B_YAWREF(arg, res, iw, w, 0);
}
#endif

static int qp_eval_deviations(const qp_controller *c, const qp_real P[QP_SPACE], qp_real yaw, qp_real sigma,
                         const qp_real jet[QP_JET], const qp_real yaw_jet[QP_YAW_JET], qp_real xi1[QP_CHANNELS])
{
    const casadi_real *arg[5];
    casadi_real *res[1];
    arg[0] = P;
    arg[1] = &yaw;
    arg[2] = &sigma;
    arg[3] = jet;
    arg[4] = yaw_jet;
    res[0] = xi1;
#if QP_MODEL_YAW_REFERENCE
    if (c->path.yaw_jet != 0) return qp_call_deviations_yawref(arg, res);
#else
    if (c->path.yaw_jet != 0) return 1;
#endif
    return qp_call_deviations(arg, res);
}

static int qp_eval_nominal_b(const qp_controller *c, qp_real yaw, const qp_real jet[QP_JET],
                        const qp_real yaw_jet[QP_YAW_JET], qp_real b0[QP_B0])
{
    const casadi_real *arg[4];
    casadi_real *res[1];
    qp_real model[QP_MODEL_PARAMS];
    model[0] = c->params.g;
    model[1] = c->params.l;
    arg[0] = &yaw;
    arg[1] = jet;
    arg[2] = model;
    arg[3] = yaw_jet;
    res[0] = b0;
#if QP_MODEL_YAW_REFERENCE
    if (c->path.yaw_jet != 0) return qp_call_nominal_b_yawref(arg, res);
#else
    if (c->path.yaw_jet != 0) return 1;
#endif
    return qp_call_nominal_b(arg, res);
}

/* ---------------------------------------------------------------- linear algebra */

int qp_lu_solve(int n, qp_real A[QP_AUGMENTED][QP_AUGMENTED], int nrhs, qp_real B[QP_AUGMENTED][QP_AUGMENTED])
{
    int i, j, k, p;
    for (k = 0; k < n; ++k) {
        qp_real best = QP_FABS(A[k][k]);
        p = k;
        for (i = k + 1; i < n; ++i) {
            if (QP_FABS(A[i][k]) > best) {
                best = QP_FABS(A[i][k]);
                p = i;
            }
        }
        if (!(best > QP_R(0.0)) || !qp_finite(best)) return 1;
        if (p != k) {
            for (j = 0; j < n; ++j) {
                qp_real tmp = A[k][j];
                A[k][j] = A[p][j];
                A[p][j] = tmp;
            }
            for (j = 0; j < nrhs; ++j) {
                qp_real tmp = B[k][j];
                B[k][j] = B[p][j];
                B[p][j] = tmp;
            }
        }
        for (i = k + 1; i < n; ++i) {
            qp_real f = A[i][k] / A[k][k];
            A[i][k] = f;
            for (j = k + 1; j < n; ++j) A[i][j] -= f * A[k][j];
            for (j = 0; j < nrhs; ++j) B[i][j] -= f * B[k][j];
        }
    }
    for (j = 0; j < nrhs; ++j) {
        for (i = n - 1; i >= 0; --i) {
            qp_real acc = B[i][j];
            for (k = i + 1; k < n; ++k) acc -= A[i][k] * B[k][j];
            B[i][j] = acc / A[i][i];
        }
    }
    return 0;
}

/* ---------------------------------------------------------------- path */

static int qp_jet(const qp_controller *c, qp_real s, int order, qp_real jet[QP_JET])
{
    int i;
    if (c->path.jet(c->path.ctx, s, order, jet) != 0) return 1;
    for (i = 0; i < 3 * (order + 1); ++i)
        if (!qp_finite(jet[i])) return 1;
    return 0;
}

/* Step 3: Newton on g(s) = (P - eta(s)).eta'(s), g' = (P - eta).eta'' - |eta'|^2. */
static int qp_project(const qp_controller *c, const qp_real P[QP_SPACE], qp_real s_start, qp_real *s_out)
{
    qp_real s = s_start, jet[QP_JET];
    int it;
    for (it = 0; it < QP_NEWTON_MAX_ITER; ++it) {
        qp_real d0, d1, d2, g, gp, ds;
        if (qp_jet(c, s, 2, jet) != 0) return 1;
        d0 = P[0] - jet[0];
        d1 = P[1] - jet[1];
        d2 = P[2] - jet[2];
        g = d0 * jet[3] + d1 * jet[4] + d2 * jet[5];
        gp = d0 * jet[6] + d1 * jet[7] + d2 * jet[8]
             - (jet[3] * jet[3] + jet[4] * jet[4] + jet[5] * jet[5]);
        if (!(gp < QP_R(0.0))) return 1; /* outside the tube (or not finite) */
        ds = -g / gp;
        s += ds;
        if (QP_FABS(ds) < QP_NEWTON_TOL * (QP_R(1.0) + QP_FABS(s))) {
            *s_out = s;
            return qp_finite(s) ? 0 : 1;
        }
    }
    return 1;
}

/* Step 2: dense sampling of the parameter range, then Newton from the nearest sample. */
static int qp_global_search(const qp_controller *c, const qp_real P[QP_SPACE], qp_real *s_out)
{
    int n = c->path.n_search > 1 ? c->path.n_search : QP_DEFAULT_SEARCH;
    int i, found = 0;
    qp_real best = QP_R(0.0), s_best = c->path.s_min, jet[QP_JET];
    qp_real span = c->path.s_max - c->path.s_min;
    qp_real step = c->path.closed ? span / (qp_real)n : span / (qp_real)(n - 1);
    for (i = 0; i < n; ++i) {
        qp_real s = c->path.s_min + step * (qp_real)i, d0, d1, d2, dist2;
        if (qp_jet(c, s, 0, jet) != 0) continue;
        d0 = P[0] - jet[0];
        d1 = P[1] - jet[1];
        d2 = P[2] - jet[2];
        dist2 = d0 * d0 + d1 * d1 + d2 * d2;
        if (!found || dist2 < best) {
            best = dist2;
            s_best = s;
            found = 1;
        }
    }
    if (!found) return 1;
    return qp_project(c, P, s_best, s_out);
}

/* Step 4: integral of |eta'(u)| du over [a, b], 4-point Gauss-Legendre. */
static int qp_arc_increment(const qp_controller *c, qp_real a, qp_real b, qp_real *out)
{
    qp_real half = QP_R(0.5) * (b - a), mid = QP_R(0.5) * (a + b), acc = QP_R(0.0), jet[QP_JET];
    int i;
    for (i = 0; i < QP_GL4; ++i) {
        if (qp_jet(c, mid + half * qp_gl_x[i], 1, jet) != 0) return 1;
        acc += qp_gl_w[i] * QP_SQRT(jet[3] * jet[3] + jet[4] * jet[4] + jet[5] * jet[5]);
    }
    *out = acc * half;
    return 0;
}

/* Heading of the frame at s_prev: alpha = atan2(eta'_y, eta'_x), or phi_ref (Remark 2). */
static qp_real qp_frame_yaw(const qp_controller *c, const qp_real jet[QP_JET], const qp_real yaw_jet[QP_YAW_JET])
{
    if (c->path.yaw_jet != 0) return yaw_jet[0];
    return QP_ATAN2(jet[4], jet[3]);
}

/* ---------------------------------------------------------------- forces */

/* Step 8: F = A^T M^-1 (u1 + g, u2, u3, u4) / 4 (Statement 2), clipped to [0, F_max]. */
static void qp_forces(const qp_controller *c, qp_real u1, qp_real u2, qp_real u3, qp_real u4,
                      qp_real F[QP_ROTORS])
{
    const qp_params *p = &c->params;
    qp_real w0 = (u1 + p->g) * p->m;
    qp_real w1 = u2 / p->C_rho;
    qp_real w2 = u3 / (p->l_arm / p->J0);
    qp_real w3 = u4 / (p->l_arm / p->Jpsi);
    int i;
    F[0] = (w0 + w1 - w2 - w3) / QP_R(4.0);
    F[1] = (w0 - w1 - w2 + w3) / QP_R(4.0);
    F[2] = (w0 + w1 + w2 + w3) / QP_R(4.0);
    F[3] = (w0 - w1 + w2 - w3) / QP_R(4.0);
    if (p->F_max > QP_R(0.0)) {
        for (i = 0; i < QP_ROTORS; ++i) {
            if (!(F[i] >= QP_R(0.0))) F[i] = QP_R(0.0); /* also maps NaN to 0 */
            if (F[i] > p->F_max) F[i] = p->F_max;
        }
    }
}

static int qp_hover(qp_controller *c, qp_real F_out[QP_ROTORS], int status)
{
    int i;
    qp_forces(c, QP_R(0.0), QP_R(0.0), QP_R(0.0), QP_R(0.0), c->F);
    for (i = 0; i < QP_ROTORS; ++i) F_out[i] = c->F[i];
    c->status = status;
    return status;
}

/* ---------------------------------------------------------------- init */

/* The state after qp_init: not initialised, everything zero (the configuration is kept). */
static void qp_reset_state(qp_controller *c)
{
    int i, j;
    c->initialised = 0;
    c->s_prev = c->sigma_acc = c->t0 = c->s = QP_R(0.0);
    for (i = 0; i < QP_CHANNELS; ++i) {
        for (j = 0; j < QP_OBSERVER_ORDER; ++j) c->z[i][j] = QP_R(0.0);
        c->ext[i] = c->F[i] = c->xi1[i] = c->U[i] = c->y_prev[i] = c->bu_prev[i] = QP_R(0.0);
    }
    for (i = 0; i < QP_B0; ++i) c->b0[i] = QP_R(0.0);
    c->status = QP_NOT_INITIALISED;
}

/* 1 when every state the next step reads is finite (observer, extension, step-6 inputs, b0,
   the projection and arc-length state, the forces). */
static int qp_state_finite(const qp_controller *c)
{
    qp_real acc = c->s_prev * QP_R(0.0) + c->sigma_acc * QP_R(0.0) + c->t0 * QP_R(0.0);
    int i, j;
    for (i = 0; i < QP_CHANNELS; ++i) {
        for (j = 0; j < QP_OBSERVER_ORDER; ++j) acc += c->z[i][j] * QP_R(0.0);
        acc += c->ext[i] * QP_R(0.0) + c->y_prev[i] * QP_R(0.0) + c->bu_prev[i] * QP_R(0.0)
               + c->F[i] * QP_R(0.0);
    }
    for (i = 0; i < QP_B0; ++i) acc += c->b0[i] * QP_R(0.0);
    return acc == QP_R(0.0); /* x * 0 is NaN for x = +-Inf or NaN, and NaN propagates */
}

unsigned long qp_controller_size(void) { return (unsigned long)sizeof(qp_controller); }
int qp_real_size(void) { return (int)sizeof(qp_real); }

static int qp_positive(qp_real v) { return (v > QP_R(0.0) && qp_finite(v)) ? 1 : 0; }

int qp_init(qp_controller *c, const qp_params *params, const qp_gains *gains, const qp_observer *observer,
            const qp_path *path)
{
    int i, j;
    if (c == 0 || params == 0 || gains == 0 || path == 0) return QP_EINVAL_PARAMS;
    if (!qp_positive(params->g) || !(params->l > QP_R(0.0) && params->l < QP_R(1.0))
        || !qp_positive(params->m) || !qp_positive(params->l_arm) || !qp_positive(params->J0)
        || !qp_positive(params->Jpsi) || !qp_positive(params->C_rho) || !qp_positive(params->dt)
        || !(params->F_max >= QP_R(0.0)) || !qp_finite(params->F_max)
        || !(params->pos_limit > QP_R(0.0)))
        return QP_EINVAL_PARAMS;
    for (i = 0; i < QP_CHANNELS; ++i)
        if (!qp_positive(gains->gamma[i]) || !qp_positive(gains->N[i])) return QP_EINVAL_GAINS;
    for (i = 0; i < QP_OBSERVER_ORDER; ++i)
        if (!qp_positive(gains->a[i])) return QP_EINVAL_GAINS;
    if (!qp_positive(gains->k) || !qp_finite(gains->V_star)) return QP_EINVAL_GAINS;
    if (path->jet == 0 || !qp_finite(path->s_min) || !qp_finite(path->s_max)
        || !(path->s_max > path->s_min) || path->n_search < 0)
        return QP_EINVAL_PATH;
#if !QP_MODEL_YAW_REFERENCE
    if (path->yaw_jet != 0) return QP_EINVAL_PATH; /* built without the yaw-reference functions */
#endif
    if (observer == 0 || !(observer->tz[0] == QP_R(1.0)) || !(observer->tz[1] == params->dt))
        return QP_EINVAL_OBSERVER; /* missing, or the tables of another sample time */
    for (i = 0; i < QP_OBSERVER_ORDER; ++i) {
        if (!qp_finite(observer->By0[i]) || !qp_finite(observer->By1[i]) || !qp_finite(observer->Bu[i])
            || !qp_finite(observer->tz[i]))
            return QP_EINVAL_OBSERVER;
        for (j = 0; j < QP_OBSERVER_ORDER; ++j)
            if (!qp_finite(observer->Ad[i][j])) return QP_EINVAL_OBSERVER;
    }
    c->observer = *observer;
    c->params = *params;
    c->gains = *gains;
    c->path = *path;
    qp_reset_state(c);
    c->magic = QP_MAGIC;
    return 0;
}

/* ---------------------------------------------------------------- step */

static int qp_law_step(qp_controller *c, const qp_measurement *meas, qp_real F_out[QP_ROTORS])
{
    const qp_params *p = &c->params;
    const qp_gains *gn = &c->gains;
    const qp_observer *ob = &c->observer;
    qp_real P[QP_SPACE], jet[QP_JET], yaw_jet[QP_YAW_JET], xi1[QP_CHANNELS], w[QP_CHANNELS], U[QP_CHANNELS], z_new[QP_OBSERVER_ORDER];
    qp_real LU[QP_AUGMENTED][QP_AUGMENTED], rhs[QP_AUGMENTED][QP_AUGMENTED];
    qp_real b0[QP_B0], s = c->s_prev, yaw_b0, dt = p->dt;
    int status = QP_OK, first = 0, jet_ok = 1, i, j;

    for (i = 0; i < QP_YAW_JET; ++i) yaw_jet[i] = QP_R(0.0);
    P[0] = meas->x;
    P[1] = meas->y;
    P[2] = meas->z;

    /* 1. validate the measurement */
    if (!qp_finite(meas->t) || !qp_finite(meas->x) || !qp_finite(meas->y) || !qp_finite(meas->z)
        || !qp_finite(meas->yaw)
        || !(QP_SQRT(P[0] * P[0] + P[1] * P[1] + P[2] * P[2]) <= p->pos_limit))
        status = QP_BAD_MEASUREMENT;

    if (!c->initialised) {
        /* 2. first valid sample: global search */
        if (status != QP_OK) return qp_hover(c, F_out, QP_NOT_INITIALISED);
        if (qp_global_search(c, P, &s) != 0) return qp_hover(c, F_out, QP_PROJECTION_FAILED);
        c->s_prev = s;
        first = 1;
    }

    if (status == QP_OK) {
        qp_real dsigma = QP_R(0.0);
        /* 3. projection, warm-started at s_prev */
        if (qp_project(c, P, c->s_prev, &s) != 0) status = QP_PROJECTION_FAILED;
        /* 4. arc length increment */
        else if (qp_arc_increment(c, c->s_prev, s, &dsigma) != 0) status = QP_PROJECTION_FAILED;
        else if (qp_jet(c, s, 5, jet) != 0) status = QP_PROJECTION_FAILED;
        else if (c->path.yaw_jet != 0 && c->path.yaw_jet(c->path.ctx, s, yaw_jet) != 0)
            status = QP_PROJECTION_FAILED;
        if (status == QP_OK) {
            /* 5. regulated outputs xi~1 */
            qp_real sigma = c->sigma_acc + dsigma;
            if (first) sigma = QP_R(0.0);
            if (qp_eval_deviations(c, P, meas->yaw, sigma, jet, yaw_jet, xi1) != 0)
                status = QP_PROJECTION_FAILED;
            else {
                if (first) c->t0 = meas->t;
                xi1[0] = xi1[0] - gn->V_star * (meas->t - c->t0);
                xi1[3] = qp_wrap(xi1[3]);
                for (i = 0; i < QP_CHANNELS; ++i)
                    if (!qp_finite(xi1[i])) status = QP_PROJECTION_FAILED;
            }
            if (status == QP_OK) {
                c->sigma_acc = sigma;
                if (first) {
                    c->initialised = 1;
                    for (i = 0; i < QP_CHANNELS; ++i) {
                        c->z[i][0] = xi1[i];
                        for (j = 1; j < QP_OBSERVER_ORDER; ++j) c->z[i][j] = QP_R(0.0);
                        c->ext[i] = QP_R(0.0);
                    }
                    c->z[0][1] = -gn->V_star; /* vehicle assumed at rest */
                }
            }
        }
        if (first && status != QP_OK) return qp_hover(c, F_out, status);
    }

    /* 6. observer over [t_{k-1}, t_k] (none at the first valid sample: z set above) */
    if (!first) {
        for (j = 0; j < QP_CHANNELS; ++j) {
            if (status == QP_OK) {
                /* measurement ramping from y_prev to xi~1 (first-order hold), b0 U held */
#if QP_INNOVATION_FORM
                qp_real z0 = c->z[j][0], iy0 = c->y_prev[j] - z0, iy1 = xi1[j] - z0;
                for (i = 0; i < QP_OBSERVER_ORDER; ++i) {
                    qp_real acc = i == 0 ? z0 : QP_R(0.0);
                    int m;
                    for (m = 1; m < QP_OBSERVER_ORDER; ++m) acc += ob->Ad[i][m] * c->z[j][m];
                    z_new[i] = acc + (ob->By0[i] * iy0 + ob->By1[i] * iy1 + ob->Bu[i] * c->bu_prev[j]);
                }
#else
                for (i = 0; i < QP_OBSERVER_ORDER; ++i) {
                    qp_real acc = QP_R(0.0);
                    int m;
                    for (m = 0; m < QP_OBSERVER_ORDER; ++m) acc += ob->Ad[i][m] * c->z[j][m];
                    z_new[i] = acc + (ob->By0[i] * c->y_prev[j] + ob->By1[i] * xi1[j]
                                      + ob->Bu[i] * c->bu_prev[j]);
                }
#endif
            } else {
                /* zero innovation: the chain of integrators z' = shift z + e4 bu */
                for (i = 0; i < QP_OBSERVER_ORDER; ++i) {
                    qp_real acc = QP_R(0.0);
                    int m;
                    for (m = i; m < QP_OBSERVER_ORDER; ++m) acc += ob->tz[m - i] * c->z[j][m];
                    z_new[i] = i < 4 ? acc + ob->tz[4 - i] * c->bu_prev[j] : acc;
                }
            }
            for (i = 0; i < QP_OBSERVER_ORDER; ++i) c->z[j][i] = z_new[i];
        }
    }

    if (status == QP_OK) {
        yaw_b0 = meas->yaw;
    } else {
        /* bad sample: the propagated estimate stands in for xi~1, frame at s_prev */
        s = c->s_prev;
        for (i = 0; i < QP_CHANNELS; ++i) xi1[i] = c->z[i][0];
        if (qp_jet(c, s, 5, jet) != 0
            || (c->path.yaw_jet != 0 && c->path.yaw_jet(c->path.ctx, s, yaw_jet) != 0)) {
            jet_ok = 0; /* no frame at s_prev: b0 of the previous step stands */
            yaw_b0 = QP_R(0.0);
        } else {
            yaw_b0 = qp_frame_yaw(c, jet, yaw_jet) + c->z[3][0];
        }
    }

    /* 7. control: U = sat_N(b0^-1 w), z after step 6 */
    for (i = 0; i < QP_CHANNELS; ++i)
        w[i] = -c->z[i][4] - gn->gamma[0] * xi1[i] - gn->gamma[1] * c->z[i][1]
               - gn->gamma[2] * c->z[i][2] - gn->gamma[3] * c->z[i][3];
    /* a failed evaluation keeps the previous b0 (zero before the first one: then U = 0) */
    if (jet_ok && qp_eval_nominal_b(c, yaw_b0, jet, yaw_jet, b0) == 0) {
        qp_real acc = QP_R(0.0);
        for (i = 0; i < QP_B0; ++i) acc += b0[i] * QP_R(0.0);
        if (acc == QP_R(0.0))
            for (i = 0; i < QP_B0; ++i) c->b0[i] = b0[i];
    }
    for (i = 0; i < QP_CHANNELS; ++i) {
        for (j = 0; j < QP_CHANNELS; ++j) LU[i][j] = c->b0[i + QP_CHANNELS * j]; /* column-major b0 */
        rhs[i][0] = w[i];
    }
    if (qp_lu_solve(QP_CHANNELS, LU, 1, rhs) != 0) {
        for (i = 0; i < QP_CHANNELS; ++i) rhs[i][0] = QP_R(0.0); /* singular b0: no input */
    }
    for (i = 0; i < QP_CHANNELS; ++i) {
        U[i] = gn->N[i] * QP_TANH(rhs[i][0] / gn->N[i]);
        if (!qp_finite(U[i])) U[i] = QP_R(0.0);
    }

    /* 8. forces from the extension state before its update */
    {
        qp_real lg = p->l * p->g;
        qp_real u1 = lg * QP_TANH(c->ext[0] / lg);
        qp_forces(c, u1, c->ext[2], U[2], U[3], c->F);
    }

    /* 9. extension over [t_k, t_{k+1}] (exact zero-order hold); y_prev and bu_prev for step 6 */
    for (i = 0; i < QP_CHANNELS; ++i) {
        qp_real acc = QP_R(0.0);
        for (j = 0; j < QP_CHANNELS; ++j) acc += c->b0[i + QP_CHANNELS * j] * U[j];
        c->bu_prev[i] = acc;
        c->y_prev[i] = xi1[i];
    }
    c->ext[0] += c->ext[1] * dt + U[0] * dt * dt / QP_R(2.0);
    c->ext[1] += U[0] * dt;
    c->ext[2] += c->ext[3] * dt + U[1] * dt * dt / QP_R(2.0);
    c->ext[3] += U[1] * dt;
    if (status == QP_OK) c->s_prev = s;

    c->s = s;
    for (i = 0; i < QP_CHANNELS; ++i) {
        c->xi1[i] = xi1[i];
        c->U[i] = U[i];
    }
    for (i = 0; i < QP_ROTORS; ++i) F_out[i] = c->F[i];
    c->status = status;
    return status;
}

int qp_step(qp_controller *c, const qp_measurement *meas, qp_real F_out[QP_ROTORS])
{
    int i, status;
    if (c == 0 || meas == 0 || F_out == 0 || c->magic != QP_MAGIC) {
        if (F_out != 0)
            for (i = 0; i < QP_ROTORS; ++i) F_out[i] = QP_R(0.0);
        return (c == 0 || meas == 0 || F_out == 0) ? QP_INVALID_ARGUMENT : QP_NOT_CONFIGURED;
    }
    status = qp_law_step(c, meas, F_out);
    if (!qp_state_finite(c)) { /* never report a step on poisoned state as valid */
        qp_reset_state(c);
        return qp_hover(c, F_out, QP_STATE_RESET);
    }
    return status;
}
