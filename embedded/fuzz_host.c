/* fuzz_host.c - robustness fuzz of qp_step under AddressSanitizer and UndefinedBehaviorSanitizer.
 *
 *   fuzz_host N SEED     N >= 1 random inputs (measurements, re-initialisations, jet queries)
 *
 * The controller flies the helix of flight_helix.toml (generated curve) and a cubic spline path
 * (qp_spline provider) in alternation. Blocks of random length:
 *   - good: measurements near the path (within the innovation gate), moving along it, time
 *     advancing by dt; every one must be accepted (status 0, 5 re-acquired or 7 timestamp fault)
 *     once the controller is initialised, also right after a junk block (recovery);
 *   - junk: NaN, +-Inf, huge or random-bit fields, positions beyond pos_limit; an invalid position
 *     or yaw must give status 1 (3 before the first valid sample; the observer runs on with zero
 *     innovation and the frame dead-reckons along the path, docs/architecture.md step 6); a junk
 *     timestamp is not part of validity (the law runs on the sample clock);
 *   - far: finite positions anywhere within pos_limit (projection may fail: status 0 or 2);
 *     followed by a re-initialisation;
 *   - reinit: qp_init with random, partly invalid parameters: invalid ones must be rejected
 *     without touching the controller; qp_step with NULL arguments (status 8) and on a zeroed,
 *     never-initialised struct (status 9) must give zero forces;
 *   - flaky: good and junk measurements while the jet provider fails at random (returns non-zero,
 *     or writes NaN, +-Inf or huge values), then a new flight;
 *   - huge: measurements on the path with huge, non-monotonic or frozen timestamps (1e38 makes the
 *     reference term overflow in float), then a new flight.
 * After every step each force must lie in [0, F_max], every status in {0, ..., 9}, and the
 * controller's state (observer, extension, y_prev, bu_prev, b0, s_prev, sigma) must be finite: a
 * step that leaves it non-finite is a poisoned-state event (target 0: the controller must detect
 * it, reset and report status 6).
 * Exit code 0 when all checks pass; the sanitizers abort on any memory or UB error. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <stdint.h>
#include "quadpath_controller.h"
#include "qp_spline.h"
#include "qp_observer_expm.h"
#include "qp_curve.h"
#include "flight_gains.h"

static uint64_t rng_state = 88172645463325252ull;

static uint64_t rng_next(void)
{
    uint64_t x = rng_state;
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    rng_state = x;
    return x;
}

static double rng_uniform(void) { return (double)(rng_next() >> 11) * (1.0 / 9007199254740992.0); }
static double rng_range(double a, double b) { return a + (b - a) * rng_uniform(); }

static qp_real rng_invalid(void)
{
    switch (rng_next() % 3u) {
    case 0: return (qp_real)NAN;
    case 1: return (qp_real)INFINITY;
    default: return -(qp_real)INFINITY;
    }
}

static qp_real rng_junk(void)
{
    uint64_t bits;
    double d;
    switch (rng_next() % 8u) {
    case 0: return (qp_real)NAN;
    case 1: return (qp_real)INFINITY;
    case 2: return -(qp_real)INFINITY;
    case 3: return (qp_real)rng_range(-3.0e38, 3.0e38);
    case 4: return (qp_real)rng_range(-1.0e6, 1.0e6);
    case 5: return (qp_real)rng_range(-1.0e-30, 1.0e-30); /* tiny, denormal in float */
    case 6:
        bits = rng_next();
        memcpy(&d, &bits, sizeof d);
        return (qp_real)d;
    default: return (qp_real)-0.0;
    }
}

/* An open spline path: the cubic eta(u) = (2 u, u^2 / 2 - u, 1 + u^3 / 10) on [0, 4] as 4 pieces,
   each the exact Taylor shift of the cubic to its breakpoint (so the pieces join exactly). */
#define SPLINE_DEGREE 3
static const qp_real spline_breaks[5] = {QP_R(0.0), QP_R(1.0), QP_R(2.0), QP_R(3.0), QP_R(4.0)};
static qp_real spline_coef[4 * (SPLINE_DEGREE + 1) * 3];
static qp_spline spline = {4, SPLINE_DEGREE, 0, spline_breaks, spline_coef};

static void spline_build(void)
{
    int i;
    for (i = 0; i < 4; ++i) {
        double b = (double)i;
        qp_real *p = spline_coef + i * (SPLINE_DEGREE + 1) * 3;
        /* x = 2 u */
        p[0] = (qp_real)(2.0 * b);
        p[3] = QP_R(2.0);
        p[6] = QP_R(0.0);
        p[9] = QP_R(0.0);
        /* y = u^2 / 2 - u */
        p[1] = (qp_real)(0.5 * b * b - b);
        p[4] = (qp_real)(b - 1.0);
        p[7] = QP_R(0.5);
        p[10] = QP_R(0.0);
        /* z = 1 + u^3 / 10 */
        p[2] = (qp_real)(1.0 + 0.1 * b * b * b);
        p[5] = (qp_real)(0.3 * b * b);
        p[8] = (qp_real)(0.3 * b);
        p[11] = QP_R(0.1);
    }
}

static void defaults(qp_params *p, qp_gains *g)
{
    /* the flight's (build/flight_gains.h, flight_gains.py) */
    *p = qp_flight_params;
    *g = qp_flight_gains;
    p->inertia_estimate = (int)(rng_next() % 2u); /* the step-9b estimate on after about half the re-inits */
}

/* qp_init with observer tables computed on the device (the optional qp_observer_expm.c), for
   parameters drawn at random; the defaults use Python's tables (qp_flight_observer). */
static int init_on_device(qp_controller *c, const qp_params *p, const qp_gains *g, const qp_path *path)
{
    qp_observer obs;
    int rc = qp_observer_tables(g->k, g->a, p->dt, &obs);
    return rc != 0 ? rc : qp_init(c, p, g, &obs, path);
}

static void set_path(qp_path *path, int which)
{
    memset(path, 0, sizeof *path);
    if (which == 0) {
        path->jet = qp_curve_jet;
        path->yaw_jet = qp_curve_yaw_jet;
        path->s_min = QP_CURVE_S_MIN;
        path->s_max = QP_CURVE_S_MAX;
        path->closed = QP_CURVE_CLOSED;
    } else {
        path->jet = qp_spline_jet;
        path->ctx = &spline;
        path->s_min = spline_breaks[0];
        path->s_max = spline_breaks[4];
        path->closed = 0;
    }
}

static long failures = 0, poison_events = 0;

static void fail(const char *what, long i, int status)
{
    if (failures < 20) fprintf(stderr, "FAIL at input %ld: %s (status %d)\n", i, what, status);
    ++failures;
}

/* Flaky jet provider: the path's own provider behind a wrapper that, while flaky_rate > 0, fails
   at random: returns 1, or writes NaN / +-Inf / huge / random-bit values and returns 0. */
static qp_path flaky_inner;
static double flaky_rate = 0.0;
static long flaky_faults = 0;

static int flaky_fault(qp_real *out, int n)
{
    int i, mode;
    if (!(flaky_rate > 0.0) || rng_uniform() >= flaky_rate) return -1;
    ++flaky_faults;
    mode = (int)(rng_next() % 4u);
    if (mode == 0) return 1;
    for (i = 0; i < n; ++i)
        out[i] = mode == 1 ? rng_invalid() : mode == 2 ? (qp_real)rng_range(-3.0e38, 3.0e38) : rng_junk();
    return 0;
}

static int flaky_jet(const void *ctx, qp_real s, int order, qp_real jet[18])
{
    int rc = flaky_inner.jet(flaky_inner.ctx, s, order, jet), f;
    (void)ctx;
    f = flaky_fault(jet, 3 * (order + 1));
    return f < 0 ? rc : f;
}

static int flaky_yaw_jet(const void *ctx, qp_real s, qp_real yaw_jet[5])
{
    int rc = flaky_inner.yaw_jet(flaky_inner.ctx, s, yaw_jet), f;
    (void)ctx;
    f = flaky_fault(yaw_jet, 5);
    return f < 0 ? rc : f;
}

static void set_flaky(qp_path *flaky, const qp_path *path)
{
    flaky_inner = *path;
    *flaky = *path;
    flaky->jet = flaky_jet;
    flaky->yaw_jet = path->yaw_jet != 0 ? flaky_yaw_jet : 0;
    flaky->ctx = 0;
}

/* 1 when any state the next step reads is not finite */
static int poisoned(const qp_controller *c)
{
    int i, j, bad = !isfinite(c->s_prev) || !isfinite(c->sigma_acc) || !isfinite(c->d_f) || !isfinite(c->v_t) || !isfinite(c->v_ref);
    for (i = 0; i < 4; ++i) {
        for (j = 0; j < 5; ++j) bad |= !isfinite(c->z[i][j]);
        bad |= !isfinite(c->ext[i]) || !isfinite(c->y_prev[i]) || !isfinite(c->bu_prev[i]) || !isfinite(c->ref[i]);
    }
    for (i = 0; i < 16; ++i) bad |= !isfinite(c->b0[i]);
    return bad;
}

/* checks after a step of the flaky and huge blocks: status range, forces, finite state */
static void check_step(const qp_controller *c, int status, const qp_real F[4], qp_real F_max, long i,
                       long counts[10])
{
    int r;
    if (status < 0 || status > 9) fail("status out of range", i, status);
    else ++counts[status];
    for (r = 0; r < 4; ++r)
        if (!(F[r] >= QP_R(0.0) && F[r] <= F_max)) fail("force outside [0, F_max]", i, status);
    if (poisoned(c)) {
        ++poison_events;
        fail(status == QP_OK ? "status 0 on poisoned state" : "poisoned state after the step", i, status);
    }
}

/* an accepted sample: ok, re-acquired, or ok with a timestamp fault */
static int accepted_status(int status)
{
    return status == QP_OK || status == QP_REACQUIRED || status == QP_TIMESTAMP_FAULT;
}

/* the measurement on the path at s (the path's yaw reference or tangent heading) */
static qp_measurement on_path(const qp_path *path, qp_real s, qp_real t)
{
    qp_measurement m;
    qp_real jet[18], yj[5];
    path->jet(path->ctx, s, 1, jet);
    m.t = t;
    m.x = jet[0];
    m.y = jet[1];
    m.z = jet[2];
    if (path->yaw_jet != 0) {
        path->yaw_jet(path->ctx, s, yj);
        m.yaw = yj[0];
    } else {
        m.yaw = QP_ATAN2(jet[4], jet[3]);
    }
    return m;
}

int main(int argc, char **argv)
{
    static qp_controller c;
    qp_params params;
    qp_gains gains;
    qp_path path;
    long n = argc > 1 ? atol(argv[1]) : 100000, i = 0, counts[10] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0}, recovered = 0;
    long jet_queries = 0, rejected_inits = 0, blocks = 0, counts_null = 0;
    qp_real t = QP_R(0.0), s_track = QP_R(0.5), F[4];
    int which = 0, k, rc, after_junk = 0, accepted = 0;
    if (argc > 2) rng_state = (uint64_t)strtoull(argv[2], 0, 10) * 2654435761ull + 1ull;
    spline_build();
    if (qp_spline_check(&spline) != 0) {
        fprintf(stderr, "spline table rejected\n");
        return 1;
    }
    defaults(&params, &gains);
    set_path(&path, which);
    if (qp_init(&c, &params, &gains, &qp_flight_observer, &path) != 0) {
        fprintf(stderr, "qp_init failed on valid parameters\n");
        return 1;
    }
    while (i < n) {
        int kind = (int)(rng_next() % 12u), len = 1 + (int)(rng_next() % 120u);
        ++blocks;
        if (kind <= 4) { /* good block */
            for (k = 0; k < len && i < n; ++k, ++i) {
                qp_measurement m;
                qp_real jet[18], yj[5];
                int status, was_init = c.initialised;
                path.jet(path.ctx, s_track, 1, jet);
                m.t = t;
                m.x = jet[0] + (qp_real)rng_range(-0.03, 0.03);
                m.y = jet[1] + (qp_real)rng_range(-0.03, 0.03);
                m.z = jet[2] + (qp_real)rng_range(-0.03, 0.03);
                if (path.yaw_jet != 0) {
                    path.yaw_jet(path.ctx, s_track, yj);
                    m.yaw = yj[0] + (qp_real)rng_range(-0.1, 0.1);
                } else {
                    m.yaw = QP_ATAN2(jet[4], jet[3]) + (qp_real)rng_range(-0.1, 0.1);
                }
                status = qp_step(&c, &m, F);
                if (status < 0 || status > 9) fail("status out of range", i, status);
                else ++counts[status];
                if (was_init && !accepted_status(status)) {
                    fail("good measurement near the path not accepted", i, status);
                    if (failures < 4)
                        fprintf(stderr, "  path %d s_track %g s_prev %g P %g %g %g\n", which, (double)s_track,
                                (double)c.s_prev, (double)m.x, (double)m.y, (double)m.z);
                }
                if (was_init && after_junk == 1 && accepted_status(status)) ++recovered;
                after_junk = 0;
                for (rc = 0; rc < 4; ++rc)
                    if (!(F[rc] >= QP_R(0.0) && F[rc] <= params.F_max)) fail("force outside [0, F_max]", i, status);
                if (poisoned(&c)) {
                    ++poison_events;
                    fail("poisoned state after the step", i, status);
                }
                t += params.dt;
                s_track += QP_R(0.002) * (qp_real)rng_range(0.0, 1.0);
                if (!path.closed && s_track > path.s_max - QP_R(0.5)) { /* end of the open path: new flight */
                    s_track = path.s_min + QP_R(0.5);
                    if (qp_init(&c, &params, &gains, &qp_flight_observer, &path) != 0) fail("re-init failed", i, 0);
                }
            }
        } else if (kind <= 6) { /* junk block: rejected, state untouched */
            int pure = (int)(rng_next() % 2u); /* 1: only NaN/Inf/out of range, 0: any junk */
            for (k = 0; k < len && i < n; ++k, ++i) {
                qp_measurement m = on_path(&path, s_track, t); /* on the path, one field replaced by junk */
                int status, field = (int)(rng_next() % 6u), was_init = c.initialised;
                qp_real (*junk)(void) = pure ? rng_invalid : rng_junk;
                switch (field) {
                case 0: m.t = junk(); break;
                case 1: m.x = junk(); break;
                case 2: m.y = junk(); break;
                case 3: m.z = junk(); break;
                case 4: m.yaw = junk(); break;
                default: m.x = (qp_real)rng_range(1001.0, 1.0e6); break;
                }
                status = qp_step(&c, &m, F);
                if (status < 0 || status > 9) fail("status out of range", i, status);
                else ++counts[status];
                {
                    int finite = isfinite(m.x) && isfinite(m.y) && isfinite(m.z) && isfinite(m.yaw);
                    int inside = finite && QP_SQRT(m.x * m.x + m.y * m.y + m.z * m.z) <= params.pos_limit;
                    if (inside && field != 0) accepted = 1; /* a junk timestamp alone leaves a good sample */
                    if (!inside) {
                        int expect = was_init ? QP_BAD_MEASUREMENT : QP_NOT_INITIALISED;
                        if (status != expect) fail("invalid measurement not rejected", i, status);
                    }
                }
                for (rc = 0; rc < 4; ++rc)
                    if (!(F[rc] >= QP_R(0.0) && F[rc] <= params.F_max)) fail("force outside [0, F_max]", i, status);
                if (poisoned(&c)) {
                    ++poison_events;
                    fail("poisoned state after the step", i, status);
                }
                t += params.dt;
            }
            after_junk = 1;
            if (accepted) { /* a finite "junk" value was a valid measurement: start a new flight */
                if (qp_init(&c, &params, &gains, &qp_flight_observer, &path) != 0) fail("re-init failed", i, 0);
                after_junk = 0;
                accepted = 0;
            }
        } else if (kind <= 8) { /* far block, then re-initialise */
            for (k = 0; k < len && i < n; ++k, ++i) {
                qp_measurement m;
                int status;
                m.t = t;
                m.x = (qp_real)rng_range(-570.0, 570.0);
                m.y = (qp_real)rng_range(-570.0, 570.0);
                m.z = (qp_real)rng_range(-570.0, 570.0);
                m.yaw = (qp_real)rng_range(-100.0, 100.0);
                status = qp_step(&c, &m, F);
                if (status < 0 || status > 9) fail("status out of range", i, status);
                else ++counts[status];
                for (rc = 0; rc < 4; ++rc)
                    if (!(F[rc] >= QP_R(0.0) && F[rc] <= params.F_max)) fail("force outside [0, F_max]", i, status);
                if (poisoned(&c)) {
                    ++poison_events;
                    fail("poisoned state after the step", i, status);
                }
                t += params.dt * (qp_real)rng_range(-1.0, 50.0);
            }
            which = 1 - which;
            set_path(&path, which);
            s_track = path.s_min + QP_R(0.5);
            after_junk = 0;
            if (qp_init(&c, &params, &gains, &qp_flight_observer, &path) != 0) fail("qp_init failed on valid parameters", i, 0);
            ++i;
        } else if (kind == 10) { /* flaky jet provider under good and junk measurements, then a new flight */
            qp_path flaky;
            set_flaky(&flaky, &path);
            flaky_rate = rng_range(0.02, 0.6);
            if (qp_init(&c, &params, &gains, &qp_flight_observer, &flaky) != 0) fail("qp_init (flaky) failed", i, 0);
            for (k = 0; k < len && i < n; ++k, ++i) {
                qp_measurement m;
                int status;
                flaky_rate = 0.0;
                m = on_path(&path, s_track, t);
                flaky_rate = rng_range(0.02, 0.6);
                m.x += (qp_real)rng_range(-0.05, 0.05);
                if (rng_next() % 4u == 0u) m.y = rng_junk();
                status = qp_step(&c, &m, F);
                check_step(&c, status, F, params.F_max, i, counts);
                t += params.dt;
                s_track += QP_R(0.002) * (qp_real)rng_range(0.0, 1.0);
                if (!path.closed && s_track > path.s_max - QP_R(0.5)) s_track = path.s_min + QP_R(0.5);
            }
            flaky_rate = 0.0;
            after_junk = 0;
            if (qp_init(&c, &params, &gains, &qp_flight_observer, &path) != 0) fail("re-init failed", i, 0);
        } else if (kind == 11) { /* huge, non-monotonic or frozen timestamps, then a new flight */
            static const double huge_t[6] = {1.0e38, -1.0e38, 3.0e38, 1.0e20, -1.0e6, 1.0e9};
            qp_real t_huge = (qp_real)huge_t[rng_next() % 6u];
            for (k = 0; k < len && i < n; ++k, ++i) {
                qp_measurement m = on_path(&path, s_track, t);
                int status, which_t = (int)(rng_next() % 4u);
                if (which_t == 0) m.t = t_huge;                          /* one huge stamp */
                else if (which_t == 1) m.t = t - (qp_real)rng_range(0.0, 5.0); /* back in time */
                else if (which_t == 2) m.t = t_huge * (qp_real)rng_range(-1.0, 1.0);
                status = qp_step(&c, &m, F);
                check_step(&c, status, F, params.F_max, i, counts);
                if (which_t == 3) t += params.dt; /* otherwise frozen */
                s_track += QP_R(0.002) * (qp_real)rng_range(0.0, 1.0);
                if (!path.closed && s_track > path.s_max - QP_R(0.5)) s_track = path.s_min + QP_R(0.5);
            }
            after_junk = 0;
            if (qp_init(&c, &params, &gains, &qp_flight_observer, &path) != 0) fail("re-init failed", i, 0);
        } else { /* reinit with random, partly invalid parameters */
            qp_params p2 = params;
            qp_gains g2 = gains;
            qp_path path2 = path;
            qp_controller before = c;
            int field = (int)(rng_next() % 10u), invalid = 1;
            switch (field) {
            case 0: p2.l = (qp_real)rng_range(-1.0, 2.0); invalid = !(p2.l > 0 && p2.l < 1); break;
            case 1: p2.dt = rng_junk(); invalid = !(p2.dt > 0 && isfinite(p2.dt)) ? 1 : -1; break;
            case 2: g2.k = rng_junk(); invalid = !(g2.k > 0 && isfinite(g2.k)) ? 1 : -1; break;
            case 3: g2.N[rng_next() % 4u] = (qp_real)rng_range(-1.0, 1.0); invalid = -1; break;
            case 4: path2.s_max = path2.s_min - QP_R(1.0); break;
            case 5: path2.jet = 0; break;
            case 6: p2.m = rng_junk(); invalid = !(p2.m > 0 && isfinite(p2.m)) ? 1 : -1; break;
            case 7: p2.max_heading_rate = rng_junk(); /* 0: QP_R_MAX */
                invalid = !(p2.max_heading_rate >= 0 && isfinite(p2.max_heading_rate)) ? 1 : 0; break;
            case 8: p2.inertia_estimate = (int)(rng_next() % 3u); invalid = p2.inertia_estimate == 2; break;
            default: g2.a[rng_next() % 5u] = (qp_real)rng_range(-1.0, 20.0); invalid = -1; break;
            }
            { /* NULL arguments and a zeroed, never-initialised struct: a status and zero forces */
                static qp_controller zeroed;
                qp_measurement m = on_path(&path, s_track, t);
                int r, st;
                memset(&zeroed, 0, sizeof zeroed);
                for (r = 0; r < 4; ++r) F[r] = QP_R(1.0);
                st = qp_step(&zeroed, &m, F);
                if (st != QP_NOT_CONFIGURED || F[0] != 0 || F[1] != 0 || F[2] != 0 || F[3] != 0)
                    fail("zeroed struct not refused with zero forces", i, st);
                if (qp_step(0, &m, F) != QP_INVALID_ARGUMENT || qp_step(&c, 0, F) != QP_INVALID_ARGUMENT
                    || qp_step(&c, &m, 0) != QP_INVALID_ARGUMENT)
                    fail("NULL argument not refused", i, 0);
                if (memcmp(&before, &c, sizeof c) != 0) fail("refused qp_step modified the controller", i, 0);
                ++counts_null;
            }
            rc = init_on_device(&c, &p2, &g2, &path2);
            if (rc != 0) {
                ++rejected_inits;
                if (memcmp(&before, &c, sizeof c) != 0) fail("rejected qp_init modified the controller", i, rc);
                if (invalid == 0) fail("valid parameters rejected", i, rc);
            } else {
                if (invalid == 1) fail("invalid parameters accepted", i, rc);
                /* accepted: fly on with them only if they are the defaults' path (keep checks meaningful) */
                params = p2;
                gains = g2;
                if (init_on_device(&c, &params, &gains, &path) != 0) fail("re-init failed", i, 0);
                defaults(&params, &gains);
                if (qp_init(&c, &params, &gains, &qp_flight_observer, &path) != 0) fail("re-init with defaults failed", i, 0);
            }
            ++i;
            /* jet queries with random parameters */
            for (k = 0; k < 16; ++k) {
                qp_real jet[18], s = (k & 1) ? rng_junk() : (qp_real)rng_range(-1.0e4, 1.0e4);
                int order = (int)(rng_next() % 8u) - 1, r1, r2;
                r1 = qp_spline_jet(&spline, s, order, jet);
                r2 = qp_curve_jet(0, s, order, jet);
                if ((order < 0 || order > 5 || !isfinite(s)) && (r1 == 0 || r2 == 0))
                    fail("jet accepted an invalid query", i, 0);
                jet_queries += 2;
            }
        }
    }
    printf("fuzz (%s): %ld inputs in %ld blocks, status ok %ld bad %ld projfail %ld uninit %ld reset %ld, "
           "%ld recoveries after junk, %ld rejected inits, %ld NULL/zeroed checks, %ld jet faults, "
           "%ld jet queries, %ld poisoned-state events, %ld failures\n",
           sizeof(qp_real) == 4 ? "float" : "double", i, blocks, counts[0], counts[1], counts[2],
           counts[3], counts[6], recovered, rejected_inits, counts_null, flaky_faults, jet_queries,
           poison_events, failures);
    return failures == 0 ? 0 : 1;
}
