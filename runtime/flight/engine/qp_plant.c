/* qp_plant.c - see qp_plant.h. Each expression mirrors quadpath.flight.plant.Plant.steps. */
#include "qp_plant.h"

void qp_plant_clip(const qp_plant *p, const qp_real F_in[4], qp_real F[4])
{
    int i;
    for (i = 0; i < 4; ++i) {
        qp_real f = F_in[i];
        if (p->F_max > QP_R(0.0)) {
            if (QP_R(0.0) > f) f = QP_R(0.0);
            if (p->F_max < f) f = p->F_max;
        }
        F[i] = f;
    }
}

static void qp_thrust(qp_real d, qp_real g, qp_real ph, qp_real th, qp_real ps, qp_real a[3])
{
    qp_real cph = QP_COS(ph), sph = QP_SIN(ph), cth = QP_COS(th), sth = QP_SIN(th);
    qp_real cps = QP_COS(ps), sps = QP_SIN(ps);
    a[0] = (cph * sth * cps + sph * sps) * d;
    a[1] = (sph * sth * cps - cph * sps) * d;
    a[2] = cth * cps * d - g;
}

/* a += f_ext(stage, V) / m (the sum over the entries in order, as quadpath's combine) */
static void qp_external(const qp_plant *p, long step, int stage, const qp_real V[3], qp_real a[3])
{
    qp_real f[3];
    int e, j;
    for (e = 0; e < p->n_forces; ++e) {
        const qp_real *w = p->profile + ((e * p->n_steps + step) * 3 + stage) * 3;
        for (j = 0; j < 3; ++j) {
            qp_real fe = p->drag[e] < QP_R(0.0) ? w[j] : p->drag[e] * (w[j] - V[j]);
            f[j] = e == 0 ? fe : f[j] + fe;
        }
    }
    for (j = 0; j < 3; ++j) a[j] = a[j] + f[j] * p->inv_m;
}

void qp_plant_steps(const qp_plant *p, qp_real state[12], const qp_real F_in[4], qp_real h, int n, long step0)
{
    qp_real F[4], d, u2, u3, u4, h2 = QP_R(0.5) * h, h6 = h / QP_R(6.0);
    qp_real x = state[0], y = state[1], z = state[2], vx = state[3], vy = state[4], vz = state[5];
    qp_real ph = state[6], th = state[7], ps = state[8], wph = state[9], wth = state[10], wps = state[11];
    int i;
    qp_plant_clip(p, F_in, F);
    d = (F[0] + F[1] + F[2] + F[3]) * p->inv_m;
    u2 = p->c_rho * (F[0] - F[1] + F[2] - F[3]);
    u3 = p->a_pitch * (-F[0] - F[1] + F[2] + F[3]);
    u4 = p->a_roll * (-F[0] + F[1] + F[2] - F[3]);
    for (i = 0; i < n; ++i) {
        qp_real a1[3], a2[3], a3[3], a4[3], v2[3], v3[3], v4[3], v1[3];
        /* stage rates (constant angular accelerations): w2 = w3 = w + h/2 u, w4 = w + h u */
        qp_real wph2 = wph + h2 * u2, wth2 = wth + h2 * u3, wps2 = wps + h2 * u4;
        int j;
        qp_thrust(d, p->g, ph, th, ps, a1);
        qp_thrust(d, p->g, ph + h2 * wph, th + h2 * wth, ps + h2 * wps, a2);
        qp_thrust(d, p->g, ph + h2 * wph2, th + h2 * wth2, ps + h2 * wps2, a3);
        qp_thrust(d, p->g, ph + h * wph2, th + h * wth2, ps + h * wps2, a4);
        v1[0] = vx;
        v1[1] = vy;
        v1[2] = vz;
        if (p->n_forces > 0) qp_external(p, step0 + i, 0, v1, a1);
        for (j = 0; j < 3; ++j) v2[j] = v1[j] + h2 * a1[j];
        if (p->n_forces > 0) qp_external(p, step0 + i, 1, v2, a2);
        for (j = 0; j < 3; ++j) v3[j] = v1[j] + h2 * a2[j];
        if (p->n_forces > 0) qp_external(p, step0 + i, 1, v3, a3);
        for (j = 0; j < 3; ++j) v4[j] = v1[j] + h * a3[j];
        if (p->n_forces > 0) qp_external(p, step0 + i, 2, v4, a4);
        x += h6 * (vx + QP_R(2.0) * (v2[0] + v3[0]) + v4[0]);
        y += h6 * (vy + QP_R(2.0) * (v2[1] + v3[1]) + v4[1]);
        z += h6 * (vz + QP_R(2.0) * (v2[2] + v3[2]) + v4[2]);
        vx += h6 * (a1[0] + QP_R(2.0) * (a2[0] + a3[0]) + a4[0]);
        vy += h6 * (a1[1] + QP_R(2.0) * (a2[1] + a3[1]) + a4[1]);
        vz += h6 * (a1[2] + QP_R(2.0) * (a2[2] + a3[2]) + a4[2]);
        ph += h6 * (wph + QP_R(2.0) * (wph2 + wph2) + (wph + h * u2));
        th += h6 * (wth + QP_R(2.0) * (wth2 + wth2) + (wth + h * u3));
        ps += h6 * (wps + QP_R(2.0) * (wps2 + wps2) + (wps + h * u4));
        wph += h6 * (u2 + QP_R(2.0) * (u2 + u2) + u2);
        wth += h6 * (u3 + QP_R(2.0) * (u3 + u3) + u3);
        wps += h6 * (u4 + QP_R(2.0) * (u4 + u4) + u4);
    }
    state[0] = x;
    state[1] = y;
    state[2] = z;
    state[3] = vx;
    state[4] = vy;
    state[5] = vz;
    state[6] = ph;
    state[7] = th;
    state[8] = ps;
    state[9] = wph;
    state[10] = wth;
    state[11] = wps;
}
