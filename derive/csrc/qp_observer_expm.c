/* qp_observer_expm.c - the observer tables of step 6 computed on the device, for firmware that
 * retunes k or dt there (optional: link it only then; the usual tables come from Python,
 * quadpath.control.observer, as a header of `quadpath codegen-gains`). See qp_observer_expm.h. */
#include "qp_observer_expm.h"

static void qp_matmul(int n, qp_real X[QP_AUGMENTED][QP_AUGMENTED], qp_real Y[QP_AUGMENTED][QP_AUGMENTED],
                      qp_real Z[QP_AUGMENTED][QP_AUGMENTED])
{
    int i, j, k;
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            qp_real acc = QP_R(0.0);
            for (k = 0; k < n; ++k) acc += X[i][k] * Y[k][j];
            Z[i][j] = acc;
        }
    }
}

/* Degree-13 Pade approximant with scaling and squaring (Higham 2005, theta_13 = 5.37). */
int qp_expm(int n, qp_real A[QP_AUGMENTED][QP_AUGMENTED], qp_real E[QP_AUGMENTED][QP_AUGMENTED])
{
    static const qp_real b[14] = {
        QP_R(64764752532480000.0), QP_R(32382376266240000.0), QP_R(7771770303897600.0),
        QP_R(1187353796428800.0), QP_R(129060195264000.0), QP_R(10559470521600.0),
        QP_R(670442572800.0), QP_R(33522128640.0), QP_R(1323241920.0), QP_R(40840800.0),
        QP_R(960960.0), QP_R(16380.0), QP_R(182.0), QP_R(1.0)};
    qp_real As[QP_AUGMENTED][QP_AUGMENTED], A2[QP_AUGMENTED][QP_AUGMENTED];
    qp_real A4[QP_AUGMENTED][QP_AUGMENTED], A6[QP_AUGMENTED][QP_AUGMENTED];
    qp_real T[QP_AUGMENTED][QP_AUGMENTED], Uo[QP_AUGMENTED][QP_AUGMENTED];
    qp_real P[QP_AUGMENTED][QP_AUGMENTED], Q[QP_AUGMENTED][QP_AUGMENTED];
    qp_real norm = QP_R(0.0), scale = QP_R(1.0);
    int i, j, squarings = 0;
    if (n < 1 || n > QP_AUGMENTED) return 1;
    for (j = 0; j < n; ++j) {
        qp_real col = QP_R(0.0);
        for (i = 0; i < n; ++i) col += QP_FABS(A[i][j]);
        if (!isfinite(col)) return 1;
        if (col > norm) norm = col;
    }
    while (norm > QP_R(5.371920351148152) && squarings < 64) {
        norm *= QP_R(0.5);
        scale *= QP_R(0.5);
        ++squarings;
    }
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) As[i][j] = A[i][j] * scale;
    qp_matmul(n, As, As, A2);
    qp_matmul(n, A2, A2, A4);
    qp_matmul(n, A4, A2, A6);
    /* U = As (A6 (b13 A6 + b11 A4 + b9 A2) + b7 A6 + b5 A4 + b3 A2 + b1 I)
       V = A6 (b12 A6 + b10 A4 + b8 A2) + b6 A6 + b4 A4 + b2 A2 + b0 I */
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) T[i][j] = b[13] * A6[i][j] + b[11] * A4[i][j] + b[9] * A2[i][j];
    qp_matmul(n, A6, T, Uo);
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            Uo[i][j] += b[7] * A6[i][j] + b[5] * A4[i][j] + b[3] * A2[i][j];
            if (i == j) Uo[i][j] += b[1];
        }
    }
    qp_matmul(n, As, Uo, P); /* P = U */
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j) T[i][j] = b[12] * A6[i][j] + b[10] * A4[i][j] + b[8] * A2[i][j];
    qp_matmul(n, A6, T, Q); /* Q = V */
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            Q[i][j] += b[6] * A6[i][j] + b[4] * A4[i][j] + b[2] * A2[i][j];
            if (i == j) Q[i][j] += b[0];
        }
    }
    /* (V - U) E = (V + U) */
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            qp_real u = P[i][j], v = Q[i][j];
            T[i][j] = v - u;
            E[i][j] = v + u;
        }
    }
    if (qp_lu_solve(n, T, n, E) != 0) return 1;
    for (; squarings > 0; --squarings) {
        qp_matmul(n, E, E, T);
        for (i = 0; i < n; ++i)
            for (j = 0; j < n; ++j) E[i][j] = T[i][j];
    }
    for (i = 0; i < n; ++i)
        for (j = 0; j < n; ++j)
            if (!isfinite(E[i][j])) return 1;
    return 0;
}

/* Step 6 matrices (docs/architecture.md "Constant matrices"), as quadpath.control.observer.discretize_foh
   (which gives the tables qp_init normally receives):
   the first 5 rows of expm of the 8x8 augmented system with states (z, y, delta, bu), y ramping
   from y_{k-1} to y_k = y_{k-1} + delta over the sample and bu held, evaluated in the scaled
   coordinates w_i = z_i / k^(i-1) and time k t, h = k dt, where the observer matrix
   Aa = [-a | shift] is k-free: E = expm([[Aa h, a h, 0, e4 h], [0, 0, 1, 0], 0, 0]), then
   Ad = D E_zz D^-1, By1 = D E_zd, By0 = D (E_zy - E_zd), Bu = D E_zu / k^4,
   D = diag(1, k, ..., k^4). Algebraically the raw expm(M dt); accurate for large k. */
static int qp_foh_tables(qp_real k, const qp_real a[QP_OBSERVER_ORDER], qp_real dt,
                         qp_real Ad[QP_OBSERVER_ORDER][QP_OBSERVER_ORDER], qp_real By0[QP_OBSERVER_ORDER],
                         qp_real By1[QP_OBSERVER_ORDER], qp_real Bu[QP_OBSERVER_ORDER])
{
    qp_real M[QP_AUGMENTED][QP_AUGMENTED], E[QP_AUGMENTED][QP_AUGMENTED], D[QP_OBSERVER_ORDER];
    qp_real h = k * dt, k4;
    int i, j;
    for (i = 0; i < QP_AUGMENTED; ++i)
        for (j = 0; j < QP_AUGMENTED; ++j) M[i][j] = QP_R(0.0);
    for (i = 0; i < 5; ++i) {
        M[i][0] = -a[i] * h;
        if (i < 4) M[i][i + 1] = h;
        M[i][5] = a[i] * h; /* y */
    }
    M[3][7] = h;           /* bu / k^4 enters the xi^4 row */
    M[5][6] = QP_R(1.0);   /* d y / d(t / dt) = delta */
    if (qp_expm(8, M, E) != 0) return QP_EINVAL_OBSERVER;
    D[0] = QP_R(1.0);
    for (i = 1; i < 5; ++i) D[i] = D[i - 1] * k;
    k4 = D[4];
    for (i = 0; i < 5; ++i) {
        for (j = 0; j < 5; ++j) {
            Ad[i][j] = D[i] * E[i][j] / D[j];
            if (!isfinite(Ad[i][j])) return QP_EINVAL_OBSERVER;
        }
        By1[i] = D[i] * E[i][6];
        By0[i] = D[i] * (E[i][5] - E[i][6]);
        Bu[i] = D[i] * E[i][7] / k4;
        if (!isfinite(By0[i]) || !isfinite(By1[i]) || !isfinite(Bu[i])) return QP_EINVAL_OBSERVER;
    }
    return 0;
}

/* R16: the along-path LQG's model over a sample, as quadpath.control.along_path.model: expm of the 6x6
   augmented [[A dt, B dt], [0, 0]] of the chain y -> y' -> y'' -> y^(3), y^(4) = u + d / tau^2 - c y^(3),
   d' = -d / tau (tau = QP_AP_TAU, c = QP_AP_DRAG). */
static int qp_lqg_tables(qp_real dt, qp_real Phi[QP_LQG][QP_LQG], qp_real Gam[QP_LQG])
{
    qp_real M[QP_AUGMENTED][QP_AUGMENTED], E[QP_AUGMENTED][QP_AUGMENTED];
    int i, j;
    for (i = 0; i < QP_AUGMENTED; ++i)
        for (j = 0; j < QP_AUGMENTED; ++j) M[i][j] = QP_R(0.0);
    M[0][1] = M[1][2] = M[2][3] = dt;
    M[3][3] = -QP_AP_DRAG * dt;
    M[3][4] = dt / (QP_AP_TAU * QP_AP_TAU);
    M[4][4] = -dt / QP_AP_TAU;
    M[3][5] = dt; /* u */
    if (qp_expm(QP_LQG + 1, M, E) != 0) return QP_EINVAL_OBSERVER;
    for (i = 0; i < QP_LQG; ++i) {
        for (j = 0; j < QP_LQG; ++j) {
            Phi[i][j] = E[i][j];
            if (!isfinite(Phi[i][j])) return QP_EINVAL_OBSERVER;
        }
        Gam[i] = E[i][QP_LQG];
        if (!isfinite(Gam[i])) return QP_EINVAL_OBSERVER;
    }
    return 0;
}

int qp_observer_tables(qp_real k, const qp_real a[QP_OBSERVER_ORDER], qp_real dt, qp_observer *out)
{
    qp_observer t;
    if (!(k > QP_R(0.0)) || !isfinite(k) || !(dt > QP_R(0.0)) || !isfinite(dt)) return QP_EINVAL_OBSERVER;
    if (qp_foh_tables(k, a, dt, t.Ad, t.By0, t.By1, t.Bu) != 0 || qp_lqg_tables(dt, t.Phi_s, t.Gam_s) != 0)
        return QP_EINVAL_OBSERVER;
    /* zero-innovation chain of integrators: dt^n / n!, as quadpath.control.observer.open_loop_matrices */
    t.tz[0] = QP_R(1.0);
    t.tz[1] = dt;
    t.tz[2] = dt * dt / QP_R(2.0);
    t.tz[3] = dt * dt * dt / QP_R(6.0);
    t.tz[4] = dt * dt * dt * dt / QP_R(24.0);
    *out = t;
    return 0;
}
