/* qp_plant.h - the quadcopter plant of eqs. 4 and 8 driven by rotor forces, classical RK4 with the
 * forces held, in qp_real (qp_real.h: double, or float with QP_SINGLE). The arithmetic is that of
 * quadpath.flight.plant.Plant.steps, operation for operation, so a double build gives the same
 * bits as the Python plant.
 *
 * External force (eq. 8 gains f_ext / m): n_forces entries, each a tabulated world-frame profile
 * p at the three RK4 stage times (t_i, t_i + h/2, t_i + h) of every plant step. An entry with
 * drag[e] < 0 is a force in N (f = p); drag[e] >= 0 is wind of velocity p through linear drag,
 * f = drag[e] (p - V) (quadpath.flight.disturbances.ForceDisturbance and Wind). */
#ifndef QP_PLANT_H
#define QP_PLANT_H

#include "qp_real.h"

typedef struct {
    qp_real inv_m;     /* 1 / m (plant mass) */
    qp_real c_rho;     /* yaw mixing C / rho */
    qp_real a_pitch;   /* l_arm / J0 */
    qp_real a_roll;    /* l_arm / Jpsi */
    qp_real g;         /* gravity (m s^-2) */
    qp_real F_max;     /* > 0: each rotor force clipped to [0, F_max] before it acts */
    int n_forces;      /* external force entries (0: none) */
    long n_steps;      /* plant steps tabulated per entry */
    const qp_real *drag;     /* [n_forces] */
    const qp_real *profile;  /* [n_forces][n_steps][3 stage times][3] */
} qp_plant;

/* Per-rotor limits [0, F_max]; NaN passes through (as Python's min(max(f, 0), F_max)). */
void qp_plant_clip(const qp_plant *p, const qp_real F_in[4], qp_real F[4]);

/* n RK4 steps of length h from the global plant step index step0 (for the force table), rotor
 * forces F held (clipped first). state: (x, y, z, vx, vy, vz, phi, theta, psi, phi', theta', psi'). */
void qp_plant_steps(const qp_plant *p, qp_real state[12], const qp_real F[4], qp_real h, int n, long step0);

#endif /* QP_PLANT_H */
