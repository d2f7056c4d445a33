/* flight.c - see flight.h. */
#include "flight.h"
#include "qp_plant.h" /* the flight engine's plant (quadpath.flight.engine) */
#include "qp_curve.h"
#include "flight_gains.h" /* build/: written by flight_gains.py (quadpath.control.c_config) */

#define QP_DT (qp_flight_params.dt)
#define QP_V_STAR (qp_flight_gains.V_star)

/* Crazyflie-class vehicle: m = 0.030 kg, l_arm = 0.0304 m, J0 = Jpsi = 1.43e-5 kg m^2,
   C/rho = 1173.01 rad s^-2 N^-1, Fmax = 0.144 N; no external force */
static const qp_plant qp_vehicle = {
    QP_R(1.0) / QP_R(0.030), QP_R(1173.0103806228374), QP_R(0.0304) / QP_R(1.43e-5),
    QP_R(0.0304) / QP_R(1.43e-5), QP_R(9.81), QP_R(0.144), 0, 0, 0, 0};

int qp_flight_init(qp_controller *c)
{
    /* params, gains and observer tables from Python (flight_gains.h) */
    qp_path path;
    path.jet = qp_curve_jet;
    path.yaw_jet = qp_curve_yaw_jet;
    path.ctx = 0;
    path.s_min = QP_CURVE_S_MIN;
    path.s_max = QP_CURVE_S_MAX;
    path.closed = QP_CURVE_CLOSED;
    path.n_search = 0;
    return qp_init(c, &qp_flight_params, &qp_flight_gains, &qp_flight_observer, &path);
}

static qp_real qp_wrap_pi(qp_real a)
{
    const qp_real two_pi = QP_R(2.0) * QP_PI;
    return a - two_pi * QP_CEIL((a - QP_PI) / two_pi);
}

/* Closest point by Newton from s (the harness's own, independent of the controller). */
static qp_real qp_truth_s(const qp_real P[3], qp_real s)
{
    qp_real jet[18];
    int it;
    for (it = 0; it < 8; ++it) {
        qp_real d0, d1, d2, g, gp;
        qp_curve_jet(0, s, 2, jet);
        d0 = P[0] - jet[0];
        d1 = P[1] - jet[1];
        d2 = P[2] - jet[2];
        g = d0 * jet[3] + d1 * jet[4] + d2 * jet[5];
        gp = d0 * jet[6] + d1 * jet[7] + d2 * jet[8] - (jet[3] * jet[3] + jet[4] * jet[4] + jet[5] * jet[5]);
        if (!(gp < QP_R(0.0))) break;
        s -= g / gp;
    }
    return s;
}

int qp_flight_run(qp_flight_log *log, const qp_flight_timer *timer)
{
    static qp_controller c; /* static: keep the controller off the measured stack */
    qp_real state[12], F[4], s_truth = QP_R(0.0), t = QP_R(0.0);
    long k;
    int i, rec = 0;
    for (i = 0; i < 12; ++i) state[i] = QP_R(0.0);
    state[0] = QP_R(1.9); /* eta(0) = (1.5, 0, 1), tangent along (0, 1.5, 0.2): 0.4 m outward */
    state[2] = QP_R(1.0);
    state[6] = QP_R(0.5) * QP_PI; /* phi_ref(0) */
    log->init_rc = qp_flight_init(&c);
    log->max_dist_after = log->max_speed_err_after = log->max_yaw_err_deg_after = QP_R(0.0);
    log->ticks_total = log->ticks_max = log->ticks_first = log->ticks_search_max = 0;
    log->timed_steps = 0;
    log->V_star = QP_V_STAR;
    for (i = 0; i < 4; ++i) log->status_count[i] = 0;
    if (log->init_rc != 0) return 1;
    for (k = 0; k < QP_FLIGHT_STEPS; ++k) {
        qp_measurement m;
        int status;
        m.t = t;
        m.x = state[0];
        m.y = state[1];
        m.z = state[2];
        m.yaw = state[6];
        if (k >= QP_FLIGHT_DROPOUT_FIRST && k <= QP_FLIGHT_DROPOUT_LAST) m.yaw = (qp_real)NAN;
        if (timer != 0) {
            unsigned long token = timer->start(), ticks;
            status = qp_step(&c, &m, F);
            ticks = timer->stop(token);
            log->ticks_total += ticks;
            if (k == 0) log->ticks_first = ticks;
            else if (status == QP_REACQUIRED) { /* a global search, like the first sample */
                if (ticks > log->ticks_search_max) log->ticks_search_max = ticks;
            } else if (ticks > log->ticks_max) log->ticks_max = ticks;
            log->timed_steps += 1;
        } else {
            status = qp_step(&c, &m, F);
        }
        if (status >= 0 && status < 4) log->status_count[status] += 1;
        qp_plant_steps(&qp_vehicle, state, F, QP_DT, 1, 0);
        t = QP_DT * (qp_real)(k + 1);
        {
            qp_real P[3], jet[18], yj[5], d0, d1, d2, dist, num, den, sdot, speed_err, yaw_err;
            P[0] = state[0];
            P[1] = state[1];
            P[2] = state[2];
            s_truth = qp_truth_s(P, k == 0 ? c.s : s_truth);
            qp_curve_jet(0, s_truth, 2, jet);
            qp_curve_yaw_jet(0, s_truth, yj);
            d0 = P[0] - jet[0];
            d1 = P[1] - jet[1];
            d2 = P[2] - jet[2];
            dist = QP_SQRT(d0 * d0 + d1 * d1 + d2 * d2);
            num = jet[3] * state[3] + jet[4] * state[4] + jet[5] * state[5];
            den = jet[3] * jet[3] + jet[4] * jet[4] + jet[5] * jet[5] - (d0 * jet[6] + d1 * jet[7] + d2 * jet[8]);
            sdot = num / den;
            speed_err = QP_FABS(QP_SQRT(jet[3] * jet[3] + jet[4] * jet[4] + jet[5] * jet[5]) * sdot - QP_V_STAR);
            yaw_err = QP_FABS(qp_wrap_pi(state[6] - yj[0])) * (QP_R(180.0) / QP_PI);
            if (k + 1 >= QP_FLIGHT_TRANSIENT_STEPS) {
                if (dist > log->max_dist_after) log->max_dist_after = dist;
                if (speed_err > log->max_speed_err_after) log->max_speed_err_after = speed_err;
                if (yaw_err > log->max_yaw_err_deg_after) log->max_yaw_err_deg_after = yaw_err;
            }
            if ((k + 1) % QP_FLIGHT_RECORD_EVERY == 0 && rec < QP_FLIGHT_RECORDS) {
                log->pos[rec][0] = P[0];
                log->pos[rec][1] = P[1];
                log->pos[rec][2] = P[2];
                log->dist[rec] = dist;
                ++rec;
            }
        }
    }
    log->final_sigma = c.sigma_acc;
    return 0;
}
