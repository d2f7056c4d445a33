/* qp_engine.h - the whole sampled closed loop in C: the generated observer-based controller
 * (quadpath_controller.h, qp_step every dt), the plant of qp_plant.h integrated over the sample
 * with the rotor forces held (zero-order hold), measurement noise and the faults of the
 * [[faults]] schedule given as per-sample arrays (quadpath.flight.faults). One call flies a whole
 * flight and records the columns of quadpath.simulate's BASE_COLUMNS and v_target; it is
 * quadpath.simulate's sampled loop, step for step. */
#ifndef QP_ENGINE_H
#define QP_ENGINE_H

#include "qp_plant.h"
#include "quadpath_controller.h"

/* t, 12 states, ubar1, rho1, u2, rho2, F1..F4, status, s_controller, then the measurement given to
   the controller: t_meas, x_meas, y_meas, z_meas, yaw_meas, then v_target (the target speed v_ref
   the step drove the reference to: v_t times the rejoin factor) and v_governor (the governor's v_t) */
#define QP_ENGINE_COLUMNS 30

/* Per-sample inputs, k = 0..n_samples - 1 (sample k at t = k dt); a NULL array means "none". */
typedef struct {
    long n_samples;            /* n + 1: samples at 0, dt, ..., n dt */
    int substeps;              /* plant RK4 steps per sample */
    qp_real h;                 /* plant step (s): dt / substeps */
    qp_real dt;                /* controller sample time (s) */
    int record_every;          /* record sample k when k % record_every == 0 */
    const qp_real *noise;      /* [n][4] added to the measured (x, y, z, yaw) */
    const qp_real *offset;     /* [n][3] added to the measured position after the noise */
    const unsigned char *dropout; /* [n] 1: the measurement is NaN */
    const qp_real *clock;      /* [n] controller timestamps (NULL: k dt) */
    const unsigned char *restart; /* [n] 1: the controller is re-initialised before the step */
    const qp_real *teleport;   /* [n][3] true position jump at the start of sample k */
} qp_engine_inputs;

/* Fly from state (12, updated to the final state). c must be initialised (qp_init); a restart
 * copies it back to its state at entry. rec receives n_rows = ceil(n_samples / record_every) rows of
 * QP_ENGINE_COLUMNS, column by column: column j of row r at rec[j * n_rows + r]. Returns the number
 * of rows written, or -1 on bad arguments. */
long qp_engine_fly(qp_controller *c, const qp_plant *p, const qp_engine_inputs *in, qp_real state[12],
                   qp_real *rec);

#endif /* QP_ENGINE_H */
