/* plant.h - the quadcopter plant of eqs. 4 and 8 driven by rotor forces, fixed-step RK4, in
 * qp_real; the same arithmetic as quadpath.flight.plant.Plant (runtime/plant.py), without wind. */
#ifndef QP_PLANT_H
#define QP_PLANT_H

#include "qp_real.h"

typedef struct {
    qp_real m, l_arm, J0, Jpsi, C_rho;
    qp_real F_max; /* > 0: forces clipped to [0, F_max] before they act */
    qp_real g;
} qp_plant;

/* state: (x, y, z, vx, vy, vz, phi, theta, psi, phi', theta', psi') */
void qp_plant_step(const qp_plant *p, qp_real state[12], const qp_real F[4], qp_real h);

#endif /* QP_PLANT_H */
