/* m4_main.c - the Cortex-M4F image (float build, qemu-system-arm -M mps2-an386 -icount shift=0).
 *
 * Flies the closed-loop test of flight.c and checks it against the host reference
 * (QP_FLIGHT_REFERENCE, written by flight_host from the double build): at every record the
 * path error (distance to the path) is within QP_MATCH_TOL_M (1 mm) of the host run and the
 * position within QP_POSITION_TOL_M (5 mm; float rounding shifts the along-path timing more than
 * the path error), objective (5) is met and the status counts equal the host's. Prints the instructions per qp_step (SysTick
 * under -icount, calibrated with a loop of known length) and the stack one qp_step uses (painted
 * stack). Returns 0 on success, 1 on any mismatch (QEMU's exit code). */
#include <stdint.h>
#include "flight.h"
#include "semihost.h"
#include QP_FLIGHT_REFERENCE

#define QP_MATCH_TOL_M 1.0e-3f
#define QP_POSITION_TOL_M 5.0e-3f

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

static qp_flight_log qp_log;
static qp_controller qp_probe;

static unsigned long qp_tick_start(void) { return (unsigned long)SYST_CVR; }

static unsigned long qp_tick_stop(unsigned long token)
{
    return (unsigned long)((token - (unsigned long)SYST_CVR) & 0xFFFFFFu); /* 24-bit down-counter */
}

static void qp_spin(uint32_t n) { __asm volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc"); }

#define QP_PAINT_WORDS 4096
#define QP_PAINT 0xA5C3A5C3u
#define QP_PAINT_GAP 32 /* words left untouched below the probe's own frame */

/* Stack used by one qp_step: paint below the current stack pointer, step, find the deepest
   overwritten word. __attribute__((noinline)) keeps the probe's frame above the painted area. */
static __attribute__((noinline)) unsigned long qp_stack_probe(qp_controller *c, const qp_measurement *m)
{
    volatile uint32_t marker = 0;
    volatile uint32_t *top = (volatile uint32_t *)((uintptr_t)&marker & ~(uintptr_t)3u) - QP_PAINT_GAP;
    qp_real F[4];
    int i;
    for (i = 0; i < QP_PAINT_WORDS; ++i) top[-i] = QP_PAINT;
    (void)qp_step(c, m, F);
    for (i = QP_PAINT_WORDS - 1; i >= 0; --i)
        if (top[-i] != QP_PAINT) return (unsigned long)(i + 1 + QP_PAINT_GAP) * 4ul;
    return 0ul;
}

static void qp_put_summary(void)
{
    qp_sh_puts("m4 float: status ok ");
    qp_sh_put_long(qp_log.status_count[0]);
    qp_sh_puts(" bad ");
    qp_sh_put_long(qp_log.status_count[1]);
    qp_sh_puts(" projfail ");
    qp_sh_put_long(qp_log.status_count[2]);
    qp_sh_puts(" uninit ");
    qp_sh_put_long(qp_log.status_count[3]);
    qp_sh_puts("\nm4 float: after transient max dist ");
    qp_sh_put_float(qp_log.max_dist_after);
    qp_sh_puts(" m, max speed error ");
    qp_sh_put_float(qp_log.max_speed_err_after);
    qp_sh_puts(" m/s, max yaw error ");
    qp_sh_put_float(qp_log.max_yaw_err_deg_after);
    qp_sh_puts(" deg; sigma ");
    qp_sh_put_float(qp_log.final_sigma);
    qp_sh_puts(" m\n");
}

int main(void)
{
    qp_flight_timer timer;
    qp_measurement m;
    unsigned long cal_ticks, stack_first, stack_next;
    float insn_per_tick, worst_pos = 0.0f, worst_dist = 0.0f;
    int i, fail = 0, objective;

    timer.start = qp_tick_start;
    timer.stop = qp_tick_stop;
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 5u; /* enable, processor clock, no interrupt */
    {
        unsigned long token = qp_tick_start();
        qp_spin(1000000u); /* 2 instructions per iteration */
        cal_ticks = qp_tick_stop(token);
    }
    insn_per_tick = cal_ticks > 0ul ? 2.0e6f / (float)cal_ticks : 0.0f;

    /* stack of the first sample (global search) and of a regular sample */
    if (qp_flight_init(&qp_probe) != 0) fail = 1;
    m.t = 0.0f;
    m.x = 1.9f;
    m.y = 0.0f;
    m.z = 1.0f;
    m.yaw = 1.5707964f;
    stack_first = qp_stack_probe(&qp_probe, &m);
    m.t = 0.002f;
    m.y = 0.001f;
    stack_next = qp_stack_probe(&qp_probe, &m);

    qp_flight_run(&qp_log, &timer);
    qp_put_summary();
    for (i = 0; i < QP_FLIGHT_RECORDS; ++i) {
        float dx = qp_log.pos[i][0] - qp_ref_pos[i][0];
        float dy = qp_log.pos[i][1] - qp_ref_pos[i][1];
        float dz = qp_log.pos[i][2] - qp_ref_pos[i][2];
        float dp = sqrtf(dx * dx + dy * dy + dz * dz);
        float dd = fabsf(qp_log.dist[i] - qp_ref_dist[i]);
        if (!(dp <= worst_pos)) worst_pos = dp; /* NaN propagates into the check */
        if (!(dd <= worst_dist)) worst_dist = dd;
    }
    qp_sh_puts("m4 float vs host double: max position difference ");
    qp_sh_put_float(worst_pos);
    qp_sh_puts(" m (tolerance 5.000e-03 m), max path-error difference ");
    qp_sh_put_float(worst_dist);
    qp_sh_puts(" m (tolerance 1.000e-03 m)\n");
    {
        long mean = (long)((float)qp_log.ticks_total / (float)qp_log.timed_steps * insn_per_tick + 0.5f);
        long max = (long)((float)qp_log.ticks_max * insn_per_tick + 0.5f);
        long first = (long)((float)qp_log.ticks_first * insn_per_tick + 0.5f);
        long search = (long)((float)qp_log.ticks_search_max * insn_per_tick + 0.5f);
        qp_sh_puts("m4 qp_step: instructions per step mean ");
        qp_sh_put_long(mean);
        qp_sh_puts(" max ");
        qp_sh_put_long(max);
        qp_sh_puts(" first sample (global search) ");
        qp_sh_put_long(first);
        qp_sh_puts(" re-acquisition (global search) ");
        qp_sh_put_long(search);
        qp_sh_puts(" over ");
        qp_sh_put_long(qp_log.timed_steps);
        qp_sh_puts(" steps (calibration: ");
        qp_sh_put_float(insn_per_tick);
        qp_sh_puts(" instructions per SysTick tick)\n");
        qp_sh_puts("m4 qp_step stack: first sample ");
        qp_sh_put_long((long)stack_first);
        qp_sh_puts(" bytes, regular sample ");
        qp_sh_put_long((long)stack_next);
        qp_sh_puts(" bytes\n");
        /* the same figures as one JSON line (the Makefile writes it to BUILD/m4_run.json) */
        qp_sh_puts("QP_FIGURES {\"instructions_per_step\": {\"mean\": ");
        qp_sh_put_long(mean);
        qp_sh_puts(", \"max\": ");
        qp_sh_put_long(max);
        qp_sh_puts(", \"first_sample\": ");
        qp_sh_put_long(first);
        qp_sh_puts(", \"reacquisition\": ");
        qp_sh_put_long(search);
        qp_sh_puts(", \"steps\": ");
        qp_sh_put_long(qp_log.timed_steps);
        qp_sh_puts("}, \"stack_bytes\": {\"first_sample\": ");
        qp_sh_put_long((long)stack_first);
        qp_sh_puts(", \"regular_sample\": ");
        qp_sh_put_long((long)stack_next);
        qp_sh_puts("}, \"max_position_difference_m\": ");
        qp_sh_put_float(worst_pos);
        qp_sh_puts(", \"max_path_error_difference_m\": ");
        qp_sh_put_float(worst_dist);
        qp_sh_puts("}\n");
    }

    objective = qp_log.init_rc == 0 && qp_log.max_dist_after <= QP_OBJ_DIST
                && qp_log.max_speed_err_after <= QP_OBJ_SPEED_REL * qp_log.V_star
                && qp_log.max_yaw_err_deg_after <= QP_OBJ_YAW_DEG;
    if (!(worst_pos <= QP_POSITION_TOL_M) || !(worst_dist <= QP_MATCH_TOL_M)) {
        qp_sh_puts("FAIL: the float flight differs from the host reference\n");
        fail = 1;
    }
    if (!objective) {
        qp_sh_puts("FAIL: objective (5) not met\n");
        fail = 1;
    }
    if (qp_log.status_count[0] != QP_REF_STATUS_OK || qp_log.status_count[1] != QP_REF_STATUS_BAD
        || qp_log.status_count[2] != QP_REF_STATUS_PROJ || qp_log.status_count[3] != QP_REF_STATUS_UNINIT) {
        qp_sh_puts("FAIL: status counts differ from the host reference\n");
        fail = 1;
    }
    if (!(insn_per_tick > 0.0f)) {
        qp_sh_puts("FAIL: SysTick did not count (run QEMU with -icount shift=0)\n");
        fail = 1;
    }
    qp_sh_puts(fail ? "EMBEDDED CHECK FAILED\n" : "EMBEDDED CHECK PASSED\n");
    return fail;
}
