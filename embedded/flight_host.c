/* flight_host.c - the closed-loop test of flight.c on the host (double, or float with
 * -DQP_SINGLE): `flight_host [reference.h]` flies it, prints the objective (5) figures and, with an
 * argument, writes the recorded trajectory as a C header, the reference the Cortex-M4F image
 * (m4_main.c) checks itself against. Exit code 0 when objective (5) is met. */
#include <stdio.h>
#include "flight.h"

static qp_flight_log qp_log;

static int qp_objective_met(const qp_flight_log *log)
{
    return log->init_rc == 0 && log->max_dist_after <= QP_OBJ_DIST
           && log->max_speed_err_after <= QP_OBJ_SPEED_REL * log->V_star
           && log->max_yaw_err_deg_after <= QP_OBJ_YAW_DEG;
}

static void qp_print_summary(const char *label, const qp_flight_log *log)
{
    printf("%s: init %d, status ok %d bad %d projfail %d uninit %d\n", label, log->init_rc,
           log->status_count[0], log->status_count[1], log->status_count[2], log->status_count[3]);
    printf("%s: after transient max dist %.3e m, max speed error %.3e m/s, max yaw error %.3e deg; sigma %.6f m\n",
           label, (double)log->max_dist_after, (double)log->max_speed_err_after,
           (double)log->max_yaw_err_deg_after, (double)log->final_sigma);
    printf("%s: objective (5) %s\n", label, qp_objective_met(log) ? "met" : "NOT met");
}


int main(int argc, char **argv)
{
    int i;
    qp_flight_run(&qp_log, 0);
    qp_print_summary(sizeof(qp_real) == 4 ? "host float" : "host double", &qp_log);
    if (argc > 1) {
        FILE *f = fopen(argv[1], "w");
        if (f == 0) {
            perror(argv[1]);
            return 2;
        }
        fprintf(f, "/* Written by flight_host (embedded/flight_host.c), %s build: do not edit. */\n",
                sizeof(qp_real) == 4 ? "float" : "double");
        fprintf(f, "#define QP_REF_STATUS_OK %d\n#define QP_REF_STATUS_BAD %d\n", qp_log.status_count[0],
                qp_log.status_count[1]);
        fprintf(f, "#define QP_REF_STATUS_PROJ %d\n#define QP_REF_STATUS_UNINIT %d\n",
                qp_log.status_count[2], qp_log.status_count[3]);
        fprintf(f, "#define QP_REF_SIGMA QP_R(%.9e)\n", (double)qp_log.final_sigma);
        fprintf(f, "static const qp_real qp_ref_pos[%d][3] = {\n", QP_FLIGHT_RECORDS);
        for (i = 0; i < QP_FLIGHT_RECORDS; ++i)
            fprintf(f, "    {QP_R(%.9e), QP_R(%.9e), QP_R(%.9e)},\n", (double)qp_log.pos[i][0], (double)qp_log.pos[i][1],
                    (double)qp_log.pos[i][2]);
        fprintf(f, "};\nstatic const qp_real qp_ref_dist[%d] = {\n", QP_FLIGHT_RECORDS);
        for (i = 0; i < QP_FLIGHT_RECORDS; ++i) fprintf(f, "    QP_R(%.9e),\n", (double)qp_log.dist[i]);
        fprintf(f, "};\n");
        fclose(f);
    }
    return qp_objective_met(&qp_log) ? 0 : 1;
}
