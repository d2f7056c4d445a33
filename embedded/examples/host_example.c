/* host_example.c - the smallest use of the C controller: init, step, read the status.
 *
 * The path is the circle of scenarios/circle.toml as C (`quadpath codegen-curve`, qp_curve.h),
 * the params, gains and observer tables are those of its controller (`quadpath codegen-gains`,
 * qp_config.h). `make -C embedded/examples run` writes both and builds this file with the host
 * list of generated/sources.mk. A real loop would feed measurements of the vehicle every
 * qp_config_params.dt seconds and send F to the rotors. */
#include <stdio.h>
#include "quadpath_controller.h"
#include "qp_config.h"
#include "qp_curve.h"

int main(void)
{
    static qp_controller c; /* fixed size, no allocation anywhere */
    qp_path path = {qp_curve_jet, 0, 0, QP_CURVE_S_MIN, QP_CURVE_S_MAX, QP_CURVE_CLOSED, 0};
    qp_measurement m;
    qp_real F[QP_ROTORS];
    int rc, k, status = QP_NOT_INITIALISED;

    rc = qp_init(&c, &qp_config_params, &qp_config_gains, &qp_config_observer, &path);
    if (rc != 0) {
        printf("qp_init rejected its arguments (code %d)\n", rc);
        return 1;
    }
    for (k = 0; k < 5; ++k) {
        qp_real t = qp_config_params.dt * (qp_real)k;
        m.t = t;
        m.x = QP_R(1.6); /* hovering 0.1 m outside the circle's start point */
        m.y = QP_R(0.0);
        m.z = QP_R(1.0);
        m.yaw = QP_R(1.5707963267948966);
        status = qp_step(&c, &m, F);
        printf("t %.3f status %d s %.4f F %.5f %.5f %.5f %.5f N\n", (double)t, status, (double)c.s,
               (double)F[0], (double)F[1], (double)F[2], (double)F[3]);
        if (status != QP_OK) return 1;
    }
    return 0;
}
