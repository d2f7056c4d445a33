/* flight.h - the closed-loop test flown by the host and the Cortex-M4F images: the C
 * controller (quadpath_controller.h) on the analytic curve emitted from flight_helix.toml
 * (build/curve/qp_curve.c: a helix with a designer yaw reference), the flight engine's plant (qp_plant.h), a
 * Crazyflie-class vehicle, quadpath.control.tuning's default gains (flight_gains.h), 500 Hz, 20 s, a 0.4 m initial offset and a 40 ms
 * measurement dropout (NaN yaw) at t = 12 s. */
#ifndef QP_FLIGHT_H
#define QP_FLIGHT_H

#include "quadpath_controller.h"

#define QP_FLIGHT_STEPS 10000
#define QP_FLIGHT_RECORD_EVERY 50
#define QP_FLIGHT_RECORDS (QP_FLIGHT_STEPS / QP_FLIGHT_RECORD_EVERY)
#define QP_FLIGHT_TRANSIENT_STEPS 5000 /* objective (5) is checked over t in [10 s, 20 s] */
#define QP_FLIGHT_DROPOUT_FIRST 6000
#define QP_FLIGHT_DROPOUT_LAST 6019

/* objective (5) thresholds */
#define QP_OBJ_DIST QP_R(0.02)
#define QP_OBJ_SPEED_REL QP_R(0.02)
#define QP_OBJ_YAW_DEG QP_R(1.0)

typedef struct {
    unsigned long (*start)(void);                  /* returns a token */
    unsigned long (*stop)(unsigned long token);    /* returns ticks since start */
} qp_flight_timer;

typedef struct {
    qp_real pos[QP_FLIGHT_RECORDS][3];
    qp_real dist[QP_FLIGHT_RECORDS];
    qp_real max_dist_after, max_speed_err_after, max_yaw_err_deg_after, final_sigma;
    int status_count[4];
    int init_rc;
    unsigned long ticks_total, ticks_max, ticks_first; /* of qp_step with a timer; max over the
                                                         steps after the first (global search) */
    unsigned long ticks_search_max; /* max over the re-acquisitions (status 5: global search), not in ticks_max */
    long timed_steps;
    qp_real V_star;
} qp_flight_log;

/* Fill params, gains and path of the flight; returns qp_init's code. */
int qp_flight_init(qp_controller *c);

/* Fly the whole test; returns 0 when it ran (the objective is judged by the caller). */
int qp_flight_run(qp_flight_log *log, const qp_flight_timer *timer);

#endif /* QP_FLIGHT_H */
