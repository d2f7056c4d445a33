/* plant.c - see plant.h. */
#include "plant.h"

static void qp_plant_derivative(const qp_plant *p, const qp_real s[12], const qp_real acc[4],
                                qp_real out[12])
{
    qp_real d = acc[0];
    qp_real cph = QP_COS(s[6]), sph = QP_SIN(s[6]);
    qp_real cth = QP_COS(s[7]), sth = QP_SIN(s[7]);
    qp_real cps = QP_COS(s[8]), sps = QP_SIN(s[8]);
    out[0] = s[3];
    out[1] = s[4];
    out[2] = s[5];
    out[3] = (cph * sth * cps + sph * sps) * d;
    out[4] = (sph * sth * cps - cph * sps) * d;
    out[5] = cth * cps * d - p->g;
    out[6] = s[9];
    out[7] = s[10];
    out[8] = s[11];
    out[9] = acc[1];
    out[10] = acc[2];
    out[11] = acc[3];
}

void qp_plant_step(const qp_plant *p, qp_real state[12], const qp_real F_in[4], qp_real h)
{
    qp_real F[4], acc[4], k1[12], k2[12], k3[12], k4[12], x[12];
    qp_real h2 = QP_R(0.5) * h, h6 = h / QP_R(6.0);
    int i;
    for (i = 0; i < 4; ++i) {
        F[i] = F_in[i];
        if (p->F_max > QP_R(0.0)) {
            if (F[i] < QP_R(0.0)) F[i] = QP_R(0.0);
            if (F[i] > p->F_max) F[i] = p->F_max;
        }
    }
    acc[0] = (F[0] + F[1] + F[2] + F[3]) * (QP_R(1.0) / p->m);
    acc[1] = p->C_rho * (F[0] - F[1] + F[2] - F[3]);
    acc[2] = (p->l_arm / p->J0) * (-F[0] - F[1] + F[2] + F[3]);
    acc[3] = (p->l_arm / p->Jpsi) * (-F[0] + F[1] + F[2] - F[3]);
    qp_plant_derivative(p, state, acc, k1);
    for (i = 0; i < 12; ++i) x[i] = state[i] + h2 * k1[i];
    qp_plant_derivative(p, x, acc, k2);
    for (i = 0; i < 12; ++i) x[i] = state[i] + h2 * k2[i];
    qp_plant_derivative(p, x, acc, k3);
    for (i = 0; i < 12; ++i) x[i] = state[i] + h * k3[i];
    qp_plant_derivative(p, x, acc, k4);
    for (i = 0; i < 12; ++i)
        state[i] = state[i] + h6 * (k1[i] + QP_R(2.0) * (k2[i] + k3[i]) + k4[i]);
}
