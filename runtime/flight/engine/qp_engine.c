/* qp_engine.c - see qp_engine.h. The order of operations is quadpath.simulate's sampled loop. */
#include "qp_engine.h"

static qp_real qp_engine_wrap(qp_real a)
{
    const qp_real two_pi = QP_R(2.0) * QP_PI;
    return a - two_pi * QP_CEIL((a - QP_PI) / two_pi);
}

long qp_engine_fly(qp_controller *c, const qp_plant *p, const qp_engine_inputs *in, qp_real state[12],
                   qp_real *rec)
{
    qp_controller pristine;
    long k, n, n_rows, rows = 0;
    if (c == 0 || p == 0 || in == 0 || state == 0 || rec == 0 || in->n_samples < 1 || in->substeps < 1
        || in->record_every < 1 || (p->n_forces > 0 && (p->drag == 0 || p->profile == 0)))
        return -1;
    pristine = *c;
    n = in->n_samples - 1;
    n_rows = (in->n_samples + in->record_every - 1) / in->record_every;
    for (k = 0; k <= n; ++k) {
        qp_real t = (qp_real)k * in->dt, F[4], ext[4];
        qp_measurement m;
        int i, status;
        if (in->teleport != 0) {
            state[0] += in->teleport[3 * k];
            state[1] += in->teleport[3 * k + 1];
            state[2] += in->teleport[3 * k + 2];
        }
        if (in->restart != 0 && in->restart[k]) *c = pristine;
        m.t = in->clock != 0 ? in->clock[k] : t;
        m.x = state[0];
        m.y = state[1];
        m.z = state[2];
        m.yaw = qp_engine_wrap(state[6]);
        if (in->noise != 0) {
            m.x = m.x + in->noise[4 * k];
            m.y = m.y + in->noise[4 * k + 1];
            m.z = m.z + in->noise[4 * k + 2];
            m.yaw = m.yaw + in->noise[4 * k + 3];
        }
        if (in->offset != 0) {
            m.x = m.x + in->offset[3 * k];
            m.y = m.y + in->offset[3 * k + 1];
            m.z = m.z + in->offset[3 * k + 2];
        }
        if (in->dropout != 0 && in->dropout[k]) m.x = m.y = m.z = m.yaw = (qp_real)NAN;
        for (i = 0; i < 4; ++i) ext[i] = c->ext[i];
        status = qp_step(c, &m, F);
        if (k % in->record_every == 0) {
            qp_real *row = rec + rows; /* column j of this row at row[j * n_rows] */
            qp_real Fc[4];
            row[0] = t;
            for (i = 0; i < 12; ++i) row[(1 + i) * n_rows] = state[i];
            for (i = 0; i < 4; ++i) row[(13 + i) * n_rows] = ext[i];
            qp_plant_clip(p, F, Fc);
            for (i = 0; i < 4; ++i) row[(17 + i) * n_rows] = Fc[i];
            row[21 * n_rows] = (qp_real)status;
            row[22 * n_rows] = c->initialised ? c->s : (qp_real)NAN;
            row[23 * n_rows] = m.t;
            row[24 * n_rows] = m.x;
            row[25 * n_rows] = m.y;
            row[26 * n_rows] = m.z;
            row[27 * n_rows] = m.yaw;
            row[28 * n_rows] = c->v_ref;
            row[29 * n_rows] = c->v_t;
            ++rows;
        }
        if (k == n) break;
        qp_plant_steps(p, state, F, in->h, in->substeps, k * in->substeps);
    }
    return rows;
}
