/* quadpath_controller.c - the observer-based controller step of docs/architecture.md,
 * "Observer-based controller step" (the robust law: feasible reference, hover-thrust estimate, b0 at
 * the reference flight state, governor, path feed-forward, gate, re-acquisition, hold, timestamp and
 * state checks; optional: the attitude input-gain estimate of step 9b), numbered 1..10 as there. Python's quadpath.control.observer_law.ObserverController does the
 * same arithmetic in the same order; the double build reproduces its forces bit for bit.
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
static int qp_call_normal_form_b(const casadi_real **arg, casadi_real **res)
{
    casadi_int iw[QP_MAX1(QP_MODEL_NORMAL_FORM_B_SZ_IW)];
    casadi_real w[QP_MAX1(QP_MODEL_NORMAL_FORM_B_SZ_W)];
    return QP_MODEL_NORMAL_FORM_B(arg, res, iw, w, 0);
}

static int qp_call_normal_form_q(const casadi_real **arg, casadi_real **res)
{
    casadi_int iw[QP_MAX1(QP_MODEL_NORMAL_FORM_Q_SZ_IW)];
    casadi_real w[QP_MAX1(QP_MODEL_NORMAL_FORM_Q_SZ_W)];
    return QP_MODEL_NORMAL_FORM_Q(arg, res, iw, w, 0);
}
#if QP_MODEL_YAW_REFERENCE

static int qp_call_normal_form_b_yawref(const casadi_real **arg, casadi_real **res)
{
    casadi_int iw[QP_MAX1(QP_MODEL_NORMAL_FORM_B_YAWREF_SZ_IW)];
    casadi_real w[QP_MAX1(QP_MODEL_NORMAL_FORM_B_YAWREF_SZ_W)];
    return QP_MODEL_NORMAL_FORM_B_YAWREF(arg, res, iw, w, 0);
}

static int qp_call_normal_form_q_yawref(const casadi_real **arg, casadi_real **res)
{
    casadi_int iw[QP_MAX1(QP_MODEL_NORMAL_FORM_Q_YAWREF_SZ_IW)];
    casadi_real w[QP_MAX1(QP_MODEL_NORMAL_FORM_Q_YAWREF_SZ_W)];
    return QP_MODEL_NORMAL_FORM_Q_YAWREF(arg, res, iw, w, 0);
}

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

/* The generated normal_form's b (want_b != 0: normal_form_b, step 7d) or q (normal_form_q, step 7e)
   at x16, sigma = 0. */
static int qp_eval_normal_form(const qp_controller *c, const qp_real x16[QP_STATE], const qp_real jet[QP_JET],
                               const qp_real yaw_jet[QP_YAW_JET], int want_b, qp_real *out)
{
    const casadi_real *arg[5];
    casadi_real *res[1];
    qp_real model[QP_MODEL_PARAMS], sigma = QP_R(0.0);
    model[0] = c->params.g;
    model[1] = c->params.l;
    arg[0] = x16;
    arg[1] = &sigma;
    arg[2] = jet;
    arg[3] = model;
    arg[4] = yaw_jet;
    res[0] = out;
#if QP_MODEL_YAW_REFERENCE
    if (c->path.yaw_jet != 0)
        return want_b ? qp_call_normal_form_b_yawref(arg, res) : qp_call_normal_form_q_yawref(arg, res);
#else
    if (c->path.yaw_jet != 0) return 1;
#endif
    return want_b ? qp_call_normal_form_b(arg, res) : qp_call_normal_form_q(arg, res);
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

/* The state after qp_init (docs/architecture.md, "Initialisation"): not initialised, every state 0
   except d_f = g, v_t = V*, t_prev = NaN; the configuration is kept. */
static void qp_reset_state(qp_controller *c)
{
    int i, j;
    c->initialised = 0;
    c->s_prev = c->sigma_acc = c->s = QP_R(0.0);
    for (i = 0; i < QP_CHANNELS; ++i) {
        for (j = 0; j < QP_OBSERVER_ORDER; ++j) c->z[i][j] = QP_R(0.0);
        for (j = 0; j < QP_BLIND; ++j) c->zb[i][j] = QP_R(0.0);
        c->ext[i] = c->F[i] = c->xi1[i] = c->U[i] = c->y_prev[i] = c->bu_prev[i] = QP_R(0.0);
    }
    for (i = 0; i < QP_B0; ++i) c->b0[i] = QP_R(0.0);
    for (i = 0; i < QP_REFERENCE; ++i) c->ref[i] = c->rc[0][i] = c->rc[1][i] = QP_R(0.0);
    for (i = 0; i < QP_SPACE; ++i) c->P_last[i] = c->P_cand[i] = QP_R(0.0);
    c->d_f = c->params.g;
    c->v_t = c->v_ref = c->gains.V_star;
    c->yaw_last = c->y_start = QP_R(0.0);
    c->t_prev = (qp_real)NAN;
    c->gov_left = c->gov_hold = c->n_since = c->n_rej = c->has_cand = c->n_fail = c->hold_left = c->sync_left = 0;
    c->beta = QP_R(1.0);
    for (i = 0; i < QP_OBSERVER_ORDER; ++i)
        for (j = 0; j < QP_ATTITUDE; ++j) c->ie_phi[i][j] = c->ie_chi[i][j] = QP_R(0.0);
    for (i = 0; i < QP_REGRESSION; ++i) c->ie_hp0[i] = c->ie_hp1[i] = QP_R(0.0);
    for (i = 0; i < QP_LOWPASS; ++i)
        for (j = 0; j < QP_REGRESSION; ++j) c->ie_lp[i][j] = QP_R(0.0);
    c->ie_sxy = c->ie_sxx = c->ie_syy = QP_R(0.0);
    c->ie_started = 0;
    for (i = 0; i < QP_LQG; ++i) c->ap_e[i] = QP_R(0.0);
    c->ap_nu = c->gains.lqg ? c->gains.nu_s : QP_R(0.0);
    c->ap_mix = QP_R(0.0);
    c->ap_age = 0;
    c->status = QP_NOT_INITIALISED;
}

/* 1 when every state the next step reads is finite (step 10: observer, extension, reference,
   hover estimate, target speed, arc length, s_prev, step-6 inputs, the step-9b estimate; here also b0
   and the forces). */
static int qp_state_finite(const qp_controller *c)
{
    qp_real acc = c->s_prev * QP_R(0.0) + c->sigma_acc * QP_R(0.0) + c->d_f * QP_R(0.0) + c->v_t * QP_R(0.0) + c->v_ref * QP_R(0.0)
                  + c->beta * QP_R(0.0) + c->ie_sxy * QP_R(0.0) + c->ie_sxx * QP_R(0.0) + c->ie_syy * QP_R(0.0);
    int i, j;
    for (i = 0; i < QP_OBSERVER_ORDER; ++i)
        for (j = 0; j < QP_ATTITUDE; ++j) acc += c->ie_phi[i][j] * QP_R(0.0) + c->ie_chi[i][j] * QP_R(0.0);
    for (i = 0; i < QP_REGRESSION; ++i) acc += c->ie_hp0[i] * QP_R(0.0) + c->ie_hp1[i] * QP_R(0.0);
    for (i = 0; i < QP_LOWPASS; ++i)
        for (j = 0; j < QP_REGRESSION; ++j) acc += c->ie_lp[i][j] * QP_R(0.0);
    for (i = 0; i < QP_CHANNELS; ++i) {
        for (j = 0; j < QP_OBSERVER_ORDER; ++j) acc += c->z[i][j] * QP_R(0.0);
        for (j = 0; j < QP_BLIND; ++j) acc += c->zb[i][j] * QP_R(0.0);
        acc += c->ext[i] * QP_R(0.0) + c->y_prev[i] * QP_R(0.0) + c->bu_prev[i] * QP_R(0.0)
               + c->F[i] * QP_R(0.0) + c->ref[i] * QP_R(0.0) + c->rc[0][i] * QP_R(0.0) + c->rc[1][i] * QP_R(0.0);
    }
    for (i = 0; i < QP_B0; ++i) acc += c->b0[i] * QP_R(0.0);
    for (i = 0; i < QP_LQG; ++i) acc += c->ap_e[i] * QP_R(0.0);
    acc += c->ap_mix * QP_R(0.0) + c->ap_nu * QP_R(0.0);
    return acc == QP_R(0.0); /* x * 0 is NaN for x = +-Inf or NaN, and NaN propagates */
}

/* R16: the along-path LQG's one sample (quadpath.control.along_path.AlongPathLQG, same summation order):
   zeta <- Phi_s zeta + Gam_s u (Phi_s upper triangular: the model's A is), then with a measurement y
   (good) the correction kf_s (y - zeta[0]); returns the innovation y - zeta[0] of the prediction. */
static qp_real qp_lqg_step(const qp_observer *ob, const qp_gains *gn, qp_real zeta[QP_LQG], qp_real u,
                           int measured, qp_real y)
{
    qp_real r = QP_R(0.0);
    int i, m;
    for (i = 0; i < QP_LQG; ++i) {
        qp_real acc = ob->Phi_s[i][i] * zeta[i];
        for (m = i + 1; m < QP_LQG; ++m) acc += ob->Phi_s[i][m] * zeta[m];
        zeta[i] = acc + ob->Gam_s[i] * u;
    }
    if (measured) {
        r = y - zeta[0];
        for (i = 0; i < QP_LQG; ++i) zeta[i] = zeta[i] + gn->kf_s[i] * r;
    }
    return r;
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
        || !(params->pos_limit > QP_R(0.0))
        || !(params->max_heading_rate >= QP_R(0.0)) || !qp_finite(params->max_heading_rate)
        || (params->inertia_estimate != 0 && params->inertia_estimate != 1))
        return QP_EINVAL_PARAMS;
    for (i = 0; i < QP_CHANNELS; ++i)
        if (!qp_positive(gains->gamma[i]) || !qp_positive(gains->N[i])) return QP_EINVAL_GAINS;
    for (i = 0; i < QP_OBSERVER_ORDER; ++i)
        if (!qp_positive(gains->a[i])) return QP_EINVAL_GAINS;
    if (!qp_positive(gains->k) || !qp_finite(gains->V_star) || (gains->lqg != 0 && gains->lqg != 1))
        return QP_EINVAL_GAINS;
    for (i = 0; i < QP_LQG; ++i)
        if (gains->lqg && (!qp_finite(gains->kf_s[i]) || !qp_finite(gains->kc_s[i]))) return QP_EINVAL_GAINS;
    if (gains->lqg && !qp_positive(gains->nu_s)) return QP_EINVAL_GAINS;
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
    for (i = 0; i < QP_LQG; ++i) {
        if (gains->lqg && !qp_finite(observer->Gam_s[i])) return QP_EINVAL_OBSERVER;
        for (j = 0; j < QP_LQG; ++j) /* finite, upper triangular (the step sums each row from the diagonal) */
            if (gains->lqg && (!qp_finite(observer->Phi_s[i][j]) || (j < i && observer->Phi_s[i][j] != QP_R(0.0))))
                return QP_EINVAL_OBSERVER;
    }
    c->observer = *observer;
    c->params = *params;
    c->gains = *gains;
    c->path = *path;
    qp_reset_state(c);
    c->magic = QP_MAGIC;
    return 0;
}

/* ---------------------------------------------------------------- robust law helpers */

static qp_real qp_clamp(qp_real x, qp_real lo, qp_real hi) { return x < lo ? lo : (x > hi ? hi : x); }

static qp_real qp_dot(const qp_real *a, const qp_real *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* R13: share of the governed target the reference is driven to at the cross-track deviations (e1, e2):
   1 within REJOIN_D0 of the path, 0 beyond REJOIN_D1, 1 - smoothstep between (reference.rejoin_factor) */
static qp_real qp_rejoin(qp_real e1, qp_real e2)
{
    qp_real d = QP_SQRT(e1 * e1 + e2 * e2), x;
    if (d <= QP_REJOIN_D0) return QP_R(1.0);
    if (d >= QP_REJOIN_D1) return QP_R(0.0);
    x = (d - QP_REJOIN_D0) / (QP_REJOIN_D1 - QP_REJOIN_D0);
    return QP_R(1.0) - x * x * (QP_R(3.0) - QP_R(2.0) * x);
}

/* R14: the snap of a cross-track reference r (r, r', r'', r'''), the chain (p + QP_REJOIN_POLE)^4 */
static qp_real qp_cross_snap(const qp_real *r)
{
    const qp_real L = QP_REJOIN_POLE;
    const qp_real c1 = ((L * L) * L) * L, c2 = QP_R(4.0) * ((L * L) * L), c3 = QP_R(6.0) * (L * L),
                  c4 = QP_R(4.0) * L;
    return -(((c1 * r[0] + c2 * r[1]) + c3 * r[2]) + c4 * r[3]);
}

/* samples of the control hold (HOLD_K) or the reference re-sync (SYNC_K): floor(K / (k dt) + 0.5) */
static int qp_samples(qp_real K, const qp_controller *c)
{
    return (int)QP_FLOOR(K / (c->gains.k * c->params.dt) + QP_R(0.5));
}

/* closed path: the representative of s0 nearest s_prev (identity on open paths) */
static qp_real qp_unwrap(const qp_controller *c, qp_real s0)
{
    qp_real period = c->path.s_max - c->path.s_min;
    if (!c->path.closed) return s0;
    return s0 + period * QP_FLOOR((c->s_prev - s0) / period + QP_R(0.5));
}

/* |eta' x eta''| / |eta'|^3 of a flat jet (reference.curvature) */
static qp_real qp_curvature(const qp_real J[QP_JET])
{
    qp_real cr[3], p;
    cr[0] = J[4] * J[8] - J[5] * J[7];
    cr[1] = J[5] * J[6] - J[3] * J[8];
    cr[2] = J[3] * J[7] - J[4] * J[6];
    p = QP_SQRT(qp_dot(J + 3, J + 3));
    return QP_SQRT(qp_dot(cr, cr)) / ((p * p) * p);
}

/* the fastest speed the curvature K allows: min(sqrt(a_lat / K), r_max / K), infinite unless K > 0
   (lateral acceleration within a_lat, heading rate within params.max_heading_rate; reference.speed_limit) */
static qp_real qp_speed_cap(const qp_controller *c, qp_real K)
{
    const qp_real g = c->params.g, l = c->params.l;
    const qp_real r_max = c->params.max_heading_rate > QP_R(0.0) ? c->params.max_heading_rate : QP_R_MAX;
    qp_real a_lat = (QP_A_LAT_MARGIN * g) * QP_SQRT((QP_R(1.0) + l) * (QP_R(1.0) + l) - QP_R(1.0)), r;
    if (!(K > QP_R(0.0))) return (qp_real)INFINITY;
    r = QP_SQRT(a_lat / K);
    return r_max / K < r ? r_max / K : r;
}

/* R6: target speed from the largest curvature over the next LOOK seconds of path at V*
   (qp_speed_cap, at most V*). */
static qp_real qp_governor(const qp_controller *c, qp_real s, const qp_real jet[QP_JET])
{
    const qp_real V = c->gains.V_star;
    qp_real sp = QP_SQRT(qp_dot(jet + 3, jet + 3)), ds = ((V * QP_LOOK) / sp) / (qp_real)QP_GOV_SAMPLES;
    qp_real K = QP_R(0.0), jt[QP_JET], r;
    int i;
    for (i = 0; i <= QP_GOV_SAMPLES; ++i) {
        const qp_real *J = jet;
        qp_real kap;
        if (i > 0) {
            qp_real si = s + (qp_real)i * ds;
            if (!c->path.closed) si = qp_clamp(si, c->path.s_min, c->path.s_max);
            if (qp_jet(c, si, 2, jt) != 0) continue;
            J = jt;
        }
        kap = qp_curvature(J);
        if (kap > K) K = kap;
    }
    if (!(K > QP_R(0.0))) return V;
    r = qp_speed_cap(c, K);
    return r < V ? r : V;
}

/* R7: the extended state of the reference flight at the jet's point by differential flatness
   (the vehicle on the path with the reference's sigma', sigma'', sigma''' = ref[1..3], yaw on its
   reference; step 7e). 0 on success; 1 where the heading is undefined or a value is not finite. */
static int qp_flat_state(const qp_controller *c, const qp_real jet[QP_JET], const qp_real yaw_jet[QP_YAW_JET],
                         qp_real x16[QP_STATE])
{
    const qp_real *J1 = jet + 3, *J2 = jet + 6, *J3 = jet + 9;
    const qp_real g = c->params.g, lg = c->params.l * c->params.g, tmax = QP_SQRT(QP_R(1.0) - QP_SECH2_MIN);
    qp_real sp2 = qp_dot(J1, J1), sp = QP_SQRT(sp2);
    qp_real phi, al1, al2, al3, p1, p2, s1, s11, s2, s3, s12, s111, phi1;
    qp_real f[3], jk[3], d, r[3], dd, rp[3], cy, sy, bx, by, bpx, bpy, c2, th;
    int i;
    if (c->path.yaw_jet != 0) {
        phi = yaw_jet[0];
        al1 = yaw_jet[1];
        al2 = yaw_jet[2];
        al3 = yaw_jet[3];
    } else {
        qp_real X0 = jet[3], Y0 = jet[4], r2 = X0 * X0 + Y0 * Y0, wr[4], wi[4], qr, qi;
        int k;
        if (!(r2 >= QP_FF_MIN_HORIZONTAL * sp2)) return 1;
        for (k = 1; k <= 3; ++k) {
            qp_real Xk = jet[3 * (k + 1)], Yk = jet[3 * (k + 1) + 1];
            wr[k] = (Xk * X0 + Yk * Y0) / r2;
            wi[k] = (Yk * X0 - Xk * Y0) / r2;
        }
        /* the imaginary parts of the derivatives of log z, z = eta'_x + i eta'_y; q = w1 w1 */
        qr = wr[1] * wr[1] - wi[1] * wi[1];
        qi = wr[1] * wi[1] + wi[1] * wr[1];
        phi = QP_ATAN2(jet[4], jet[3]);
        al1 = wi[1];
        al2 = wi[2] - qi;
        al3 = (wi[3] - QP_R(3.0) * (wr[1] * wi[2] + wi[1] * wr[2])) + QP_R(2.0) * (qr * wi[1] + qi * wr[1]);
    }
    /* parameter rates s', s'', s''' from sigma = Sigma(s), Sigma' = |eta'| */
    p1 = qp_dot(J1, J2) / sp;
    p2 = ((qp_dot(J2, J2) + qp_dot(J1, J3)) - p1 * p1) / sp;
    s1 = c->ref[1] / sp;
    s11 = s1 * s1;
    s2 = (c->ref[2] - p1 * s11) / sp;
    s3 = ((c->ref[3] - p2 * (s11 * s1)) - QP_R(3.0) * (p1 * (s1 * s2))) / sp;
    s12 = s1 * s2;
    s111 = s11 * s1;
    phi1 = al1 * s1;
    /* specific thrust f = P'' + g e3 = d r (eq. 8) and its rate f' = P''' */
    for (i = 0; i < 3; ++i) {
        f[i] = jet[6 + i] * s11 + jet[3 + i] * s2;
        jk[i] = (jet[9 + i] * s111 + QP_R(3.0) * (jet[6 + i] * s12)) + jet[3 + i] * s3;
    }
    f[2] = f[2] + g;
    d = QP_SQRT(qp_dot(f, f));
    for (i = 0; i < 3; ++i) r[i] = f[i] / d;
    dd = qp_dot(r, jk);
    for (i = 0; i < 3; ++i) rp[i] = (jk[i] - dd * r[i]) / d;
    /* Rz(-phi) r = (s_theta c_psi, -s_psi, c_theta c_psi) and its rate */
    cy = QP_COS(phi);
    sy = QP_SIN(phi);
    bx = cy * r[0] + sy * r[1];
    by = cy * r[1] - sy * r[0];
    bpx = phi1 * by + (cy * rp[0] + sy * rp[1]);
    bpy = (cy * rp[1] - sy * rp[0]) - phi1 * bx;
    c2 = bx * bx + r[2] * r[2]; /* cos(psi)^2 */
    th = qp_clamp((d - g) / lg, -tmax, tmax);
    for (i = 0; i < 3; ++i) {
        x16[i] = jet[i];
        x16[3 + i] = jet[3 + i] * s1;
    }
    x16[6] = phi;
    x16[7] = QP_ATAN2(bx, r[2]);
    x16[8] = -QP_ASIN(qp_clamp(by, QP_R(-1.0), QP_R(1.0)));
    x16[9] = phi1;
    x16[10] = (r[2] * bpx - bx * rp[2]) / c2;
    x16[11] = -bpy / QP_SQRT(c2);
    x16[12] = lg * QP_ATANH(th);
    x16[13] = dd / (QP_R(1.0) - th * th);
    x16[14] = al2 * s11 + al1 * s2;
    x16[15] = (al3 * s111 + QP_R(3.0) * (al2 * s12)) + al1 * s3;
    for (i = 0; i < QP_STATE; ++i)
        if (!qp_finite(x16[i])) return 1;
    return 0;
}

/* R7: the path feed-forward ff = (snap, 0, 0, 0) - q(x_ref) (step 7e); (snap, 0, 0, 0) where x_ref
   or q is undefined. */
static void qp_path_feed_forward(const qp_controller *c, const qp_real jet[QP_JET], const qp_real yaw_jet[QP_YAW_JET],
                                 qp_real snap, qp_real ff[QP_CHANNELS])
{
    qp_real x16[QP_STATE], q[QP_CHANNELS];
    int i;
    ff[0] = snap;
    ff[1] = ff[2] = ff[3] = QP_R(0.0);
    if (qp_flat_state(c, jet, yaw_jet, x16) != 0 || qp_eval_normal_form(c, x16, jet, yaw_jet, 0, q) != 0) return;
    for (i = 0; i < QP_CHANNELS; ++i)
        if (!qp_finite(q[i])) return;
    ff[0] = snap - q[0];
    ff[1] = -q[1];
    ff[2] = -q[2];
    ff[3] = -q[3];
}

/* R4a: the specific force the reference flight needs at the jet's point,
   f = ar T + vr^2 d^2 eta/d sigma^2 + (0, 0, g) (step 7a); returns dn = |f|. */
static qp_real qp_reference_thrust(const qp_controller *c, const qp_real jet[QP_JET], qp_real f[QP_SPACE])
{
    const qp_real *J1 = jet + 3, *J2 = jet + 6;
    qp_real sp2 = qp_dot(J1, J1), sp = QP_SQRT(sp2), cd = qp_dot(J1, J2) / sp2, vr = c->ref[1], ar = c->ref[2];
    int i;
    for (i = 0; i < 3; ++i) {
        qp_real T = J1[i] / sp, ess = (J2[i] - cd * J1[i]) / sp2;
        f[i] = ar * T + (vr * vr) * ess;
    }
    f[2] = f[2] + c->params.g;
    return QP_SQRT(qp_dot(f, f));
}

/* R4: b0 at the reference flight state (normal_form's b at P, along the reference's specific
   force f, dn = |f|, with the estimated hover thrust mu dn); nominal_b where that is not finite.
   0 on success. */
static int qp_reference_b0(const qp_controller *c, const qp_real P[QP_SPACE], qp_real yaw_b0, qp_real mu,
                           const qp_real f[QP_SPACE], qp_real dn, const qp_real jet[QP_JET],
                           const qp_real yaw_jet[QP_YAW_JET], qp_real b0[QP_B0])
{
    const qp_real g = c->params.g, lg = c->params.l * c->params.g;
    const qp_real tmax = QP_SQRT(QP_R(1.0) - QP_SECH2_MIN);
    qp_real x16[QP_STATE], b_ref[QP_B0], cy, sy, bx, by, bz, th, im, acc = QP_R(0.0);
    int i, j;
    cy = QP_COS(yaw_b0);
    sy = QP_SIN(yaw_b0);
    bx = (cy * f[0] + sy * f[1]) / dn;
    by = ((-sy) * f[0] + cy * f[1]) / dn;
    bz = f[2] / dn;
    th = qp_clamp((mu * dn - g) / lg, -tmax, tmax);
    for (i = 0; i < QP_STATE; ++i) x16[i] = QP_R(0.0);
    x16[0] = P[0];
    x16[1] = P[1];
    x16[2] = P[2];
    x16[6] = yaw_b0;
    x16[7] = QP_ATAN2(bx, bz);                          /* theta */
    x16[8] = -QP_ASIN(qp_clamp(by, QP_R(-1.0), QP_R(1.0))); /* psi */
    x16[12] = lg * QP_ATANH(th);                        /* ubar1 */
    if (qp_eval_normal_form(c, x16, jet, yaw_jet, 1, b_ref) == 0) {
        im = QP_R(1.0) / mu;
        for (j = 0; j < QP_CHANNELS; ++j)
            for (i = 0; i < QP_CHANNELS; ++i)
                b0[4 * j + i] = j == 1 ? b_ref[4 * j + i] : b_ref[4 * j + i] * im;
        if (c->beta != QP_R(1.0)) /* step 9b: the attitude columns times the estimated input gain */
            for (i = QP_CHANNELS; i < QP_B0; ++i) b0[i] = b0[i] * c->beta;
        for (i = 0; i < QP_B0; ++i) acc += b0[i] * QP_R(0.0);
        if (acc == QP_R(0.0)) return 0;
    }
    return qp_eval_nominal_b(c, yaw_b0, jet, yaw_jet, b0);
}

/* Step 9b (R11, optional): the attitude input gain beta from r = b0^-1 z[:,4] regressed on U1..U3
   through the observer's lag; afterwards beta is the next step's. */
static void qp_inertia_estimate(qp_controller *c, const qp_real U[QP_CHANNELS])
{
    const qp_real dt = c->params.dt, beta = c->beta;
    const qp_real ag = QP_EXP(-c->gains.k * dt), bg = QP_R(1.0) - ag, ah = dt / QP_TAU_HP, al = dt / QP_TAU_LP;
    qp_real LU[QP_AUGMENTED][QP_AUGMENTED], r[QP_AUGMENTED][QP_AUGMENTED], x[QP_REGRESSION];
    int i, j, solved;
    for (i = 0; i < QP_CHANNELS; ++i) {
        for (j = 0; j < QP_CHANNELS; ++j) LU[i][j] = c->b0[i + QP_CHANNELS * j];
        r[i][0] = c->z[i][4];
    }
    solved = qp_lu_solve(QP_CHANNELS, LU, 1, r) == 0;
    if (solved) {
        qp_real xy, xx, yy;
        for (j = 0; j < QP_ATTITUDE; ++j) {
            x[j] = beta * r[j + 1][0] + c->ie_chi[4][j];
            x[QP_ATTITUDE + j] = c->ie_phi[4][j];
        }
        if (!c->ie_started) {
            for (i = 0; i < QP_REGRESSION; ++i) c->ie_hp0[i] = x[i];
            c->ie_started = 1;
        }
        for (i = 0; i < QP_REGRESSION; ++i) { /* second-order washout, then the low-pass (a band-pass) */
            qp_real u;
            c->ie_hp0[i] = c->ie_hp0[i] + ah * (x[i] - c->ie_hp0[i]);
            u = x[i] - c->ie_hp0[i];
            c->ie_hp1[i] = c->ie_hp1[i] + ah * (u - c->ie_hp1[i]);
            x[i] = u - c->ie_hp1[i];
            for (j = 0; j < QP_LOWPASS; ++j) {
                c->ie_lp[j][i] = c->ie_lp[j][i] + al * (x[i] - c->ie_lp[j][i]);
                x[i] = c->ie_lp[j][i];
            }
        }
        xy = (x[0] * x[3] + x[1] * x[4]) + x[2] * x[5];
        xx = (x[3] * x[3] + x[4] * x[4]) + x[5] * x[5];
        yy = (x[0] * x[0] + x[1] * x[1]) + x[2] * x[2];
        c->ie_sxy = c->ie_sxy + (dt / QP_TAU_W) * (xy - c->ie_sxy);
        c->ie_sxx = c->ie_sxx + (dt / QP_TAU_W) * (xx - c->ie_sxx);
        c->ie_syy = c->ie_syy + (dt / QP_TAU_W) * (yy - c->ie_syy);
    }
    for (i = QP_OBSERVER_ORDER - 1; i > 0; --i) /* the lag filters G = (1 + s/k)^-5 of U and beta U */
        for (j = 0; j < QP_ATTITUDE; ++j) {
            c->ie_phi[i][j] = ag * c->ie_phi[i][j] + bg * c->ie_phi[i - 1][j];
            c->ie_chi[i][j] = ag * c->ie_chi[i][j] + bg * c->ie_chi[i - 1][j];
        }
    for (j = 0; j < QP_ATTITUDE; ++j) {
        c->ie_phi[0][j] = ag * c->ie_phi[0][j] + bg * U[j + 1];
        c->ie_chi[0][j] = ag * c->ie_chi[0][j] + bg * (beta * U[j + 1]);
    }
    /* excited, and Y explained by the input gain (not by what the inputs cancel: gusts, noise) */
    if (solved && c->ie_sxx > QP_X_MIN) {
        const qp_real target = qp_clamp(c->ie_sxy / c->ie_sxx, QP_BETA_MIN, QP_BETA_MAX);
        if (c->ie_sxy * c->ie_sxy > (target < beta ? QP_RHO2_DOWN : QP_RHO2_MIN) * (c->ie_sxx * c->ie_syy))
            c->beta = beta + (dt / QP_TAU_B) * (target - beta);
    }
}

/* ---------------------------------------------------------------- step */

static int qp_law_step(qp_controller *c, const qp_measurement *meas, qp_real F_out[QP_ROTORS])
{
    const qp_params *p = &c->params;
    const qp_gains *gn = &c->gains;
    const qp_observer *ob = &c->observer;
    qp_real P[QP_SPACE], jet[QP_JET], yaw_jet[QP_YAW_JET], xi1[QP_CHANNELS], w[QP_CHANNELS], U[QP_CHANNELS];
    qp_real z_new[QP_OBSERVER_ORDER], b0[QP_B0], ff[QP_CHANNELS];
    qp_real LU[QP_AUGMENTED][QP_AUGMENTED], rhs[QP_AUGMENTED][QP_AUGMENTED];
    qp_real s = c->s_prev, warm = c->s_prev, s0, yaw_b0, dt = p->dt, lg = p->l * p->g, snap, mu, d, dn, f_ref[QP_SPACE];
    qp_real v_bound = QP_V_BOUND_FACTOR * gn->V_star > QP_V_BOUND_MIN ? QP_V_BOUND_FACTOR * gn->V_star : QP_V_BOUND_MIN;
    int status = QP_OK, first = 0, jet_ok = 1, reacq = 0, reinit = 0, hold = 0, tfault = 0, sep, i, j;

    for (i = 0; i < QP_YAW_JET; ++i) yaw_jet[i] = QP_R(0.0);
    P[0] = meas->x;
    P[1] = meas->y;
    P[2] = meas->z;

    /* 1. validate the measurement (t is not part of it: the law runs on the sample clock) */
    if (!qp_finite(meas->x) || !qp_finite(meas->y) || !qp_finite(meas->z) || !qp_finite(meas->yaw)
        || !(QP_SQRT(P[0] * P[0] + P[1] * P[1] + P[2] * P[2]) <= p->pos_limit))
        status = QP_BAD_MEASUREMENT;
    /* 1a. timestamp check, diagnostic only */
    if (c->initialised)
        tfault = !qp_finite(meas->t)
                 || (qp_finite(c->t_prev) && !(QP_FABS((meas->t - c->t_prev) - dt) <= QP_CLOCK_TOL * dt));
    if (qp_finite(meas->t)) c->t_prev = meas->t;
    /* 1b. innovation gate */
    if (c->initialised && status == QP_OK) {
        qp_real m = (qp_real)(c->n_since + 1), dd[3], dP, dyaw;
        for (i = 0; i < 3; ++i) dd[i] = P[i] - c->P_last[i];
        dP = QP_SQRT(dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2]);
        dyaw = QP_FABS(qp_wrap(meas->yaw - c->yaw_last));
        if (dP <= QP_GATE_POS + (v_bound * m) * dt && dyaw <= QP_GATE_YAW + (QP_YAW_RATE_BOUND * m) * dt) {
            /* accepted after rejections only because the bound grew with them: a jump */
            if (c->n_rej > 0 && dP > QP_GATE_POS + v_bound * dt) reacq = reinit = hold = 1;
            c->n_rej = 0;
            c->has_cand = 0;
        } else {
            qp_real dc;
            for (i = 0; i < 3; ++i) dd[i] = P[i] - c->P_cand[i];
            dc = QP_SQRT(dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2]);
            c->n_rej = (c->has_cand && dc <= QP_GATE_POS + v_bound * dt) ? c->n_rej + 1 : 1;
            for (i = 0; i < 3; ++i) c->P_cand[i] = P[i];
            c->has_cand = 1;
            if (c->n_rej >= QP_N_JUMP) {
                c->n_rej = 0;
                c->has_cand = 0;
                reacq = reinit = hold = 1; /* a persistent jump: re-initialise, hold while it settles */
            } else {
                status = QP_REJECTED;
            }
        }
        if (status == QP_OK && c->n_since >= QP_N_GAP) {
            /* a gap ended: warm start from a search, re-initialise; hold after a gap as long as the hold */
            reacq = reinit = 1;
            if (c->n_since >= qp_samples(QP_HOLD_K, c)) hold = 1; /* R12: blind as long as the hold */
        }
    }

    if (!c->initialised) {
        /* 2. first valid sample: global search */
        if (status != QP_OK) return qp_hover(c, F_out, QP_NOT_INITIALISED);
        if (qp_global_search(c, P, &s) != 0) return qp_hover(c, F_out, QP_PROJECTION_FAILED);
        c->s_prev = warm = s;
        first = 1;
    }
    /* 2b. re-acquisition: warm start from a global search */
    if (reacq && qp_global_search(c, P, &s0) == 0) warm = qp_unwrap(c, s0);

    if (status == QP_OK) {
        qp_real dsigma = QP_R(0.0);
        /* 3. projection from the warm start; repeated failures: global re-search */
        if (qp_project(c, P, warm, &s) != 0) {
            status = QP_PROJECTION_FAILED;
            if (!first && ++c->n_fail >= QP_N_RESEARCH) {
                c->n_fail = 0;
                if (qp_global_search(c, P, &s0) == 0 && qp_project(c, P, qp_unwrap(c, s0), &s) == 0) {
                    status = QP_OK;
                    reacq = reinit = hold = 1;
                }
            }
        }
        /* 4. arc length increment */
        if (status == QP_OK && qp_arc_increment(c, c->s_prev, s, &dsigma) != 0) status = QP_PROJECTION_FAILED;
        else if (status == QP_OK && qp_jet(c, s, 5, jet) != 0) status = QP_PROJECTION_FAILED;
        else if (status == QP_OK && c->path.yaw_jet != 0 && c->path.yaw_jet(c->path.ctx, s, yaw_jet) != 0)
            status = QP_PROJECTION_FAILED;
        if (status == QP_OK) {
            /* 5. regulated outputs xi~1, sigma against the reference */
            qp_real sigma = c->sigma_acc + dsigma;
            if (first) sigma = QP_R(0.0);
            if (qp_eval_deviations(c, P, meas->yaw, sigma, jet, yaw_jet, xi1) != 0)
                status = QP_PROJECTION_FAILED;
            else {
                xi1[0] = xi1[0] - (first ? QP_R(0.0) : c->ref[0]);
                xi1[3] = qp_wrap(xi1[3]);
                for (i = 0; i < QP_CHANNELS; ++i)
                    if (!qp_finite(xi1[i])) status = QP_PROJECTION_FAILED;
            }
            if (status == QP_OK) {
                c->sigma_acc = sigma;
                c->n_fail = 0;
                for (i = 0; i < 3; ++i) c->P_last[i] = P[i];
                c->yaw_last = meas->yaw;
                c->n_since = 0;
            }
        }
        if (first && status != QP_OK) return qp_hover(c, F_out, status);
    }
    if (status != QP_OK) c->n_since += 1; /* initialised here: a first sample never gets this far */

    /* 6. observer over [t_{k-1}, t_k]; R16: the along-path LQG beside z[0], its state kept as ap_e against z[0] */
    sep = gn->lqg;
    if (first) {
        for (i = 0; i < QP_CHANNELS; ++i) {
            c->z[i][0] = xi1[i];
            for (j = 1; j < QP_OBSERVER_ORDER; ++j) c->z[i][j] = QP_R(0.0);
            c->ext[i] = QP_R(0.0);
            c->ref[i] = QP_R(0.0);
        }
        for (j = 0; j < QP_CROSS; ++j) { /* R14: the cross-track references start at the offset */
            c->rc[j][0] = xi1[j + 1];
            for (i = 1; i < QP_REFERENCE; ++i) c->rc[j][i] = QP_R(0.0);
        }
        c->d_f = p->g;
        c->v_t = c->v_ref = gn->V_star;
        c->gov_left = c->gov_hold = c->hold_left = c->n_since = c->n_rej = c->n_fail = c->has_cand = 0;
        /* R1b: no along-path feedback until the observer has the vehicle's along-path motion and the
           reference takes it over */
        c->sync_left = qp_samples(QP_VEL_K, c) + qp_samples(QP_SYNC_K, c);
        c->y_start = xi1[0];
        for (i = 0; i < QP_LQG; ++i) c->ap_e[i] = QP_R(0.0);
        c->ap_nu = gn->lqg ? gn->nu_s : QP_R(0.0);
        c->initialised = 1;
    } else {
        qp_real zg[QP_LQG];
        if (sep) { /* zeta = (z[0][0..3] + e[0..3], e[4]), before the update */
            for (i = 0; i < 4; ++i) zg[i] = c->z[0][i] + c->ap_e[i];
            zg[4] = c->ap_e[4];
        }
        for (j = 0; j < QP_CHANNELS; ++j) {
            if (status == QP_OK && !reinit) {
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
                if (status == QP_OK && j == 0) {
                    /* re-acquisition: the reference takes the along-path jump */
                    qp_real d = xi1[0] - z_new[0];
                    c->ref[0] = c->ref[0] + d;
                    xi1[0] = xi1[0] - d;
                }
                if (status == QP_OK) z_new[0] = xi1[j]; /* re-acquisition: bumpless, at the measurement */
                if (status != QP_OK) {
                    /* R12: the averaged estimates follow the known input; once blind longer than a
                       persistent jump takes (a dropout), dead reckoning goes on from them */
                    qp_real c2 = c->zb[j][0], c3 = c->zb[j][1], c4 = c->zb[j][2];
                    c->zb[j][0] = c2 + dt * c3;
                    c->zb[j][1] = c3 + dt * (c4 + c->bu_prev[j]);
                    if (c->n_since == QP_N_JUMP + 1) {
                        /* dead reckoning from the averaged acceleration and jerk, the lumped term at 0 */
                        z_new[2] = c->zb[j][0];
                        z_new[3] = c->zb[j][1];
                        z_new[4] = QP_R(0.0);
                    }
                }
            }
            for (i = 0; i < QP_OBSERVER_ORDER; ++i) c->z[j][i] = z_new[i];
            if (status == QP_OK && !reinit) {
                /* R12: complementary filter of the acceleration, jerk and lumped estimates: their average
                   over BLIND_K / k plus the known input's integral (the blind mode's start) */
                qp_real a = dt / (QP_BLIND_K / gn->k), c2 = c->zb[j][0], c3 = c->zb[j][1], c4 = c->zb[j][2];
                c->zb[j][2] = c4 + a * (c->z[j][4] - c4);
                c->zb[j][1] = c3 + dt * (c4 + c->bu_prev[j]) + a * (c->z[j][3] - c3);
                c->zb[j][0] = c2 + dt * c3 + a * (c->z[j][2] - c2);
            }
        }
        if (sep) {
            /* R16: the LQG over the sample (measured on a good sample, blind otherwise), kept as its difference
               from z[0]; where z[0] was set (re-acquired position, dead reckoning's start) the difference is 0 */
            int measured = status == QP_OK && !reinit;
            qp_real r = qp_lqg_step(ob, gn, zg, c->bu_prev[0], measured, measured ? xi1[0] : QP_R(0.0));
            for (i = 0; i < 4; ++i) c->ap_e[i] = zg[i] - c->z[0][i];
            c->ap_e[4] = zg[4];
            if (measured) c->ap_nu = c->ap_nu + (dt / QP_AP_NU_TAU) * (r * r - c->ap_nu);
            if (status == QP_OK && reinit) c->ap_e[0] = QP_R(0.0);
            else if (status != QP_OK && c->n_since == QP_N_JUMP + 1) c->ap_e[2] = c->ap_e[3] = c->ap_e[4] = QP_R(0.0);
        }
        if (status == QP_OK && hold) {
            c->hold_left = qp_samples(QP_HOLD_K, c);
            /* R16: the law's along-path control through the rejoin (held control, then the re-sync), the LQG
               again AP_START later */
            c->ap_mix = QP_R(0.0);
            c->ap_age = 0;
            if (c->sync_left == 0) {
                /* R12, R13: after a jump or a gap the along-path channel restarts as at a start in motion
                   (R1b): its rate from the mean rate of the first samples, then the reference takes it */
                c->sync_left = qp_samples(QP_VEL_K, c) + qp_samples(QP_SYNC_K, c) + 1;
                c->y_start = xi1[0];
            }
        }
        /* R1b: a start in motion (a restart in flight) */
        if (c->sync_left > 0) {
            c->sync_left -= 1;
            if (c->sync_left == qp_samples(QP_SYNC_K, c) && status == QP_OK) {
                /* the along-path rate from xi~1's mean rate since the first sample, higher estimates 0 */
                c->z[0][0] = xi1[0];
                c->z[0][1] = (xi1[0] - c->y_start) / ((qp_real)qp_samples(QP_VEL_K, c) * dt);
                for (i = 2; i < QP_OBSERVER_ORDER; ++i) c->z[0][i] = QP_R(0.0);
                for (i = 0; i < QP_LQG; ++i) c->ap_e[i] = QP_R(0.0);
            }
            if (c->sync_left == 0) {
                /* the reference restarts at the estimated along-path position and speed with no
                   acceleration or jerk, the observer keeps the rest (ref + z unchanged: bumpless; the
                   noisy acceleration and jerk estimates stay out of the reference) */
                if (status == QP_OK) xi1[0] = xi1[0] - c->z[0][0];
                for (i = 0; i < QP_REFERENCE; ++i) {
                    if (i < 2) {
                        c->ref[i] = c->ref[i] + c->z[0][i];
                        c->z[0][i] = QP_R(0.0);
                    } else {
                        c->z[0][i] = c->z[0][i] + c->ref[i];
                        c->ref[i] = QP_R(0.0);
                    }
                }
                if (status == QP_OK) {
                    /* R13: no faster than the path's curvature allows here (off the path the projection's
                       rate is 1 / (1 - kappa e) times the vehicle's); the excess stays a speed error */
                    qp_real cap = qp_speed_cap(c, qp_curvature(jet));
                    if (c->ref[1] > cap) {
                        c->z[0][1] = c->ref[1] - cap;
                        c->ref[1] = cap;
                    }
                }
            }
        }
    }

    if (status == QP_OK) {
        yaw_b0 = meas->yaw;
    } else {
        /* bad sample: the propagated estimate stands in for xi~1; dead reckoning along the path (the
           frame follows the estimated progress), else the frame at s_prev and P_last */
        qp_real dsig = (c->ref[0] + c->z[0][0]) - c->sigma_acc, s_dr = (qp_real)NAN;
        for (i = 0; i < QP_CHANNELS; ++i) xi1[i] = c->z[i][0];
        s = c->s_prev;
        if (qp_jet(c, s, 1, jet) == 0) s_dr = c->s_prev + dsig / QP_SQRT(qp_dot(jet + 3, jet + 3));
        if (qp_finite(s_dr) && qp_jet(c, s_dr, 5, jet) == 0
            && (c->path.yaw_jet == 0 || c->path.yaw_jet(c->path.ctx, s_dr, yaw_jet) == 0)) {
            s = c->s_prev = s_dr;
            c->sigma_acc = c->sigma_acc + dsig;
            for (i = 0; i < 3; ++i) P[i] = jet[i];
        } else {
            for (i = 0; i < 3; ++i) P[i] = c->P_last[i];
            if (qp_jet(c, s, 5, jet) != 0
                || (c->path.yaw_jet != 0 && c->path.yaw_jet(c->path.ctx, s, yaw_jet) != 0))
                jet_ok = 0; /* no frame at s_prev: b0 of the previous step stands, no feed-forward */
        }
        yaw_b0 = jet_ok ? qp_frame_yaw(c, jet, yaw_jet) + c->z[3][0] : QP_R(0.0);
    }

    /* 7a. the reference flight's specific force; hover-thrust estimate against it (extension
       before its update): d_f += (dt / TAU_H) (g d / dn - d_f) */
    dn = jet_ok ? qp_reference_thrust(c, jet, f_ref) : QP_R(0.0);
    d = lg * QP_TANH(c->ext[0] / lg) + p->g;
    if (jet_ok) c->d_f = c->d_f + (dt / QP_TAU_H) * (p->g * (d / dn) - c->d_f);
    mu = qp_clamp(c->d_f / p->g, QP_MU_MIN, QP_MU_MAX);
    /* 7b. speed governor */
    if (c->gov_left == 0) {
        if (jet_ok) {
            qp_real v = qp_governor(c, s, jet);
            if (v <= c->v_t) { /* a lower (or the same) target: taken, and held GOV_HOLD from now */
                c->v_t = v;
                c->gov_hold = (int)QP_FLOOR(QP_GOV_HOLD / ((qp_real)QP_GOV_EVERY * dt) + QP_R(0.5));
            } else if (c->gov_hold > 0) {
                c->gov_hold -= 1;
            } else {
                c->v_t = v;
            }
        }
        c->gov_left = QP_GOV_EVERY;
    }
    c->gov_left -= 1;
    /* 7c. reference snap towards v_t times the rejoin factor (R13) */
    c->v_ref = c->v_t * qp_rejoin(xi1[1], xi1[2]);
    snap = ((QP_OMEGA_R * QP_OMEGA_R * QP_OMEGA_R) * (c->v_ref - c->ref[1]) - (QP_R(3.0) * QP_OMEGA_R * QP_OMEGA_R) * c->ref[2])
           - (QP_R(3.0) * QP_OMEGA_R) * c->ref[3];
    /* 7d. b0 at the reference flight state (a failed evaluation keeps the previous b0) */
    if (jet_ok && qp_reference_b0(c, P, yaw_b0, mu, f_ref, dn, jet, yaw_jet, b0) == 0) {
        qp_real acc = QP_R(0.0);
        for (i = 0; i < QP_B0; ++i) acc += b0[i] * QP_R(0.0);
        if (acc == QP_R(0.0))
            for (i = 0; i < QP_B0; ++i) c->b0[i] = b0[i];
    }
    /* 7e. path feed-forward (none without a frame) */
    if (jet_ok) {
        qp_path_feed_forward(c, jet, yaw_jet, snap, ff);
    } else {
        ff[0] = snap;
        ff[1] = ff[2] = ff[3] = QP_R(0.0);
    }
    /* 7f. U = sat_N(b0^-1 (w + ff)), z after step 6; held at 0 after a re-acquisition; R14: e1, e2
       against their references */
    for (i = 0; i < QP_CHANNELS; ++i) {
        if (i == 1 || i == 2) {
            const qp_real *r = c->rc[i - 1];
            w[i] = ((((-c->z[i][4] + qp_cross_snap(r)) - gn->gamma[0] * (xi1[i] - r[0]))
                     - gn->gamma[1] * (c->z[i][1] - r[1])) - gn->gamma[2] * (c->z[i][2] - r[2]))
                   - gn->gamma[3] * (c->z[i][3] - r[3]);
        } else {
            w[i] = -c->z[i][4] - gn->gamma[0] * xi1[i] - gn->gamma[1] * c->z[i][1]
                   - gn->gamma[2] * c->z[i][2] - gn->gamma[3] * c->z[i][3];
        }
    }
    if (sep) {
        /* R16: in nominal flight the along-path control moves from the law's to the LQG's: AP_START after the
           first sample or a rejoin, while beta says the model's inertia holds and the innovation the sensor's
           design noise; any degraded sample, hold or re-sync is flown with the law's alone */
        const qp_real *e = c->ap_e, *h = gn->kc_s;
        qp_real wg = -((((h[0] * (c->z[0][0] + e[0]) + h[1] * (c->z[0][1] + e[1])) + h[2] * (c->z[0][2] + e[2]))
                        + h[3] * (c->z[0][3] + e[3])) + h[4] * e[4]);
        int n_start = (int)QP_FLOOR(QP_AP_START / dt + QP_R(0.5));
        if (c->ap_age < n_start) c->ap_age += 1;
        if (status == QP_OK && !reinit && c->hold_left == 0 && c->sync_left == 0 && c->ap_age >= n_start
            && QP_FABS(c->beta - QP_R(1.0)) <= QP_AP_BAND && c->ap_nu <= QP_AP_NU * gn->nu_s) {
            if (c->ap_nu <= QP_AP_NU_ON * gn->nu_s) { /* rising only while the LQG's model fits */
                qp_real m = c->ap_mix + dt / QP_AP_RAMP;
                c->ap_mix = m > QP_R(1.0) ? QP_R(1.0) : m;
            }
        } else {
            c->ap_mix = QP_R(0.0);
        }
        w[0] = w[0] + c->ap_mix * (wg - w[0]);
    }
    if (c->sync_left > 0) w[0] = QP_R(0.0); /* R1b: the start, along-path feedback off */
    for (i = 0; i < QP_CHANNELS; ++i) w[i] = w[i] + ff[i];
    if (c->hold_left > 0) {
        c->hold_left -= 1;
        for (i = 0; i < QP_CHANNELS; ++i) rhs[i][0] = QP_R(0.0);
    } else {
        for (i = 0; i < QP_CHANNELS; ++i) {
            for (j = 0; j < QP_CHANNELS; ++j) LU[i][j] = c->b0[i + QP_CHANNELS * j]; /* column-major b0 */
            rhs[i][0] = w[i];
        }
        if (qp_lu_solve(QP_CHANNELS, LU, 1, rhs) != 0) {
            for (i = 0; i < QP_CHANNELS; ++i) rhs[i][0] = QP_R(0.0); /* singular b0: no input */
        }
    }
    for (i = 0; i < QP_CHANNELS; ++i) {
        U[i] = gn->N[i] * QP_TANH(rhs[i][0] / gn->N[i]);
        if (!qp_finite(U[i])) U[i] = QP_R(0.0);
    }

    /* 8. forces from the extension state before its update */
    {
        qp_real u1 = lg * QP_TANH(c->ext[0] / lg);
        qp_forces(c, u1, c->ext[2], U[2], U[3], c->F);
    }

    /* 9. the observer's known input, y_prev; extension and reference over [t_k, t_{k+1}] (exact ZOH) */
    for (i = 0; i < QP_CHANNELS; ++i) {
        qp_real acc = QP_R(0.0);
        for (j = 0; j < QP_CHANNELS; ++j) acc += c->b0[i + QP_CHANNELS * j] * U[j];
        c->bu_prev[i] = acc;
        c->y_prev[i] = xi1[i];
    }
    for (i = 0; i < QP_CHANNELS; ++i) c->bu_prev[i] -= ff[i];
    if (p->inertia_estimate && status == QP_OK && !reinit && !first) qp_inertia_estimate(c, U);
    c->ext[0] += c->ext[1] * dt + U[0] * dt * dt / QP_R(2.0);
    c->ext[1] += U[0] * dt;
    c->ext[2] += c->ext[3] * dt + U[1] * dt * dt / QP_R(2.0);
    c->ext[3] += U[1] * dt;
    {
        qp_real dt2 = dt * dt, dt3 = dt2 * dt, dt4 = dt3 * dt;
        qp_real h2 = dt2 / QP_R(2.0), h3 = dt3 / QP_R(6.0), h4 = dt4 / QP_R(24.0);
        c->ref[0] += ((c->ref[1] * dt + c->ref[2] * h2) + c->ref[3] * h3) + snap * h4;
        c->ref[1] += (c->ref[2] * dt + c->ref[3] * h2) + snap * h3;
        c->ref[2] += c->ref[3] * dt + snap * h2;
        c->ref[3] += snap * dt;
        for (j = 0; j < QP_CROSS; ++j) { /* R14 */
            qp_real *r = c->rc[j];
            qp_real sn = qp_cross_snap(r); /* the snap of 7f again: r has not moved since (cheaper on the M4 than keeping it) */
            r[0] += ((r[1] * dt + r[2] * h2) + r[3] * h3) + sn * h4;
            r[1] += (r[2] * dt + r[3] * h2) + sn * h3;
            r[2] += r[3] * dt + sn * h2;
            r[3] += sn * dt;
        }
    }
    if (status == QP_OK) c->s_prev = s;

    c->s = s;
    for (i = 0; i < QP_CHANNELS; ++i) {
        c->xi1[i] = xi1[i];
        c->U[i] = U[i];
    }
    for (i = 0; i < QP_ROTORS; ++i) F_out[i] = c->F[i];
    if (status == QP_OK && reacq) status = QP_REACQUIRED;
    else if (status == QP_OK && tfault) status = QP_TIMESTAMP_FAULT;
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
    if (!qp_state_finite(c)) { /* step 10: never report a step on poisoned state as valid */
        qp_reset_state(c);
        return qp_hover(c, F_out, QP_STATE_RESET);
    }
    return status;
}
