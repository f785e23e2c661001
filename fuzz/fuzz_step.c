/*
 * libFuzzer harness: feasctrl_init / feasctrl_step (and the query functions)
 * on arbitrary bytes, with the library's contract checked after every call.
 *
 *   clang -fsanitize=fuzzer,address,undefined fuzz/fuzz_step.c libfeasctrl.a -lm
 *   FEASCTRL_FUZZ_DATA=build/r-tests/driver_data.txt ./fuzz_step CORPUS...
 *
 * FEASCTRL_FUZZ_DATA names the C driver's data file (tests/c/driver_data.py):
 * the harness takes the nominal initial state x0 and the state limits from it
 * (inputs encode states mostly as perturbations of x0, so that they reach the
 * QP, not only the input checks).
 *
 * The input bytes (a reader that yields zeros once they run out):
 *   a configuration: alpha0 (NULL, nominal, perturbed, raw doubles, scaled
 *   entries), omega* (NaN, raw bits, scaled, special values), enable_reset
 *   (0, 1, raw int, special values), u_max (NULL, or the robot's scaled, with
 *   one entry raw or special);
 *   then up to MAX_OPS operations: a tick (t, x) in one of several encodings,
 *   a tick with NULL arguments, a repeated tick, a re-initialisation with a new
 *   configuration, feasctrl_width on arbitrary rows, the query functions.
 *
 * Invariants, checked after every call; a violation prints what failed and aborts:
 *   - the status is a known code, info.status == the return value;
 *   - u is finite and |u_i| <= u_max_i; on an error u is the safe torque: the
 *     last torque this context returned since its last successful init, or zero;
 *   - the status class is the documented one: ERR_NULL iff a required pointer
 *     is NULL, ERR_NOT_INITIALISED iff the last init failed, never
 *     ERR_CORRUPTED (nothing here corrupts the context), ERR_BAD_TIME /
 *     ERR_BAD_STATE iff t / x is out of its documented range;
 *   - feasctrl_init returns ERR_BAD_CONFIG iff the configuration breaks the
 *     documented rule (alpha0 not finite or some |alpha0_i| > 1e6, omega*
 *     negative or infinite after NaN means default, enable_reset not 0/1, u_max
 *     not finite and > 0), FEASCTRL_OK otherwise;
 *   - every torque within the configured u_max (the robot's when NULL);
 *   - a twin context receives the same inits and only the ticks that succeeded:
 *     it must give the same bits (u and every info field), so an error tick or a
 *     feasctrl_width call that changed the context shows up. After
 *     ERR_QP_FAILED (documented: OSQP is cold-started) the twin is not compared
 *     until the next init;
 *   - feasctrl_last_qp: ERR_NOT_INITIALISED iff no tick succeeded since init.
 *
 *   - on a success, info.width is not NaN, info.V, info.mu and info.vdot_model are finite and info.vdot_gap
 *     is finite or NaN; on an error, info.width, info.vdot_model and info.vdot_gap are NaN.
 *
 *   - feasctrl_width: ERR_BAD_CONFIG for a bad row count or a NaN/Inf in the
 *     rows or scales (B5, fixed), else OK or WARN_WIDTH_INACCURATE, never a NaN
 *     width with OK; feasctrl_last_qp unchanged by error ticks (B2, fixed).
 *
 *   - feasctrl_begin_step (after feasctrl_relabel_state): OK with a finite
 *     alpha, or ERR_BAD_STATE / ERR_BAD_CONFIG with alpha unchanged.
 *
 *   - never ERR_CORRUPTED on a context nothing damaged (B6, fixed), and
 *     feasctrl_last_qp still OK after an ERR_QP_FAILED tick if a tick
 *     succeeded since init (B7, fixed).
 *
 * Known library bugs, when there are any, are tolerated by default and checked
 * with -DFUZZ_CHECK_KNOWN_BUGS (fuzz/regressions/known-bugs/ holds an input for
 * each); there are none at present.
 *
 * -DFUZZ_SELFTEST_FORBID_STATUS=k adds a false invariant, "no tick returns k",
 * as a negative control: the fuzzer must find an input that breaks it
 * (mk/fuzz.mk uses k = 5, FEASCTRL_WARN_TORQUE_CLAMPED, which no seed reaches).
 *
 * FEASCTRL_FUZZ_TRACE=1 in the environment prints every call and its result
 * to stderr (to turn a crash input into a readable reproducer).
 */
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "feasctrl.h"

typedef feasctrl_real real;

#define NX FEASCTRL_NX
#define NQ FEASCTRL_NQ
#define NU FEASCTRL_NU
#define NY FEASCTRL_NY
#define NA FEASCTRL_NALPHA
#define NR FEASCTRL_NROWS
#define MAX_OPS 8

/* ---- the data file ---------------------------------------------------------- */

static real x0[NX], x_lim[NX], u_max[NU], t_max;
static int trace; /* FEASCTRL_FUZZ_TRACE set */

static void load_data(void) {
    const char *path = getenv("FEASCTRL_FUZZ_DATA");
    FILE *f;
    char key[64];
    int have = 0, i;
    if (!path) {
        fprintf(stderr, "fuzz_step: set FEASCTRL_FUZZ_DATA to the driver data file (make driver-data)\n");
        exit(1);
    }
    f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "fuzz_step: cannot open %s\n", path);
        exit(1);
    }
    while (fscanf(f, "%63s", key) == 1) {
        real *dst = strcmp(key, "x0") == 0 ? x0 : strcmp(key, "x_abs_max") == 0 ? x_lim : NULL;
        if (dst) {
            for (i = 0; i < NX; ++i) {
                double d;
                if (fscanf(f, "%lf", &d) != 1) { fprintf(stderr, "fuzz_step: bad %s in %s\n", key, path); exit(1); }
                dst[i] = (real)d;
            }
            have |= dst == x0 ? 1 : 2;
        } else {
            int c;
            while ((c = fgetc(f)) != EOF && c != '\n') {}
        }
    }
    fclose(f);
    if (have != 3) {
        fprintf(stderr, "fuzz_step: %s lacks x0 or x_abs_max\n", path);
        exit(1);
    }
    feasctrl_u_max(u_max);
    t_max = feasctrl_t_max();
    trace = getenv("FEASCTRL_FUZZ_TRACE") != NULL;
}

static void trace_reals(const char *name, const real *v, int n) {
    int i;
    fprintf(stderr, " %s=[", name);
    for (i = 0; i < n; ++i) fprintf(stderr, "%s%.17g", i ? ", " : "", (double)v[i]);
    fprintf(stderr, "]");
}

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerInitialize(int *argc, char ***argv) {
    (void)argc;
    (void)argv;
    load_data();
    return 0;
}

/* ---- the byte reader ---------------------------------------------------------- */

typedef struct {
    const uint8_t *p;
    size_t n, at;
} reader_t;

static unsigned u8(reader_t *r) { return r->at < r->n ? r->p[r->at++] : 0; }

static unsigned u16(reader_t *r) {
    unsigned a = u8(r);
    return a | (u8(r) << 8);
}

static int s8(reader_t *r) { return (int)u8(r) - 128; }

static int s16(reader_t *r) { return (int)u16(r) - 32768; }

static real raw_real(reader_t *r) {
    unsigned char b[sizeof(real)];
    real v;
    size_t i;
    for (i = 0; i < sizeof b; ++i) b[i] = (unsigned char)u8(r);
    memcpy(&v, b, sizeof v);
    return v;
}

static int raw_int(reader_t *r) {
    uint32_t v = 0;
    int32_t out;
    int k;
    for (k = 0; k < 4; ++k) v |= (uint32_t)u8(r) << (8 * k);
    memcpy(&out, &v, sizeof out);
    return (int)out;
}

static const real specials[] = {0, -0.0, 1, -1, 1e-300, -1e-300, 4.9406564584124654e-324, DBL_MAX, -DBL_MAX,
                                1e300, -1e300, 1e15, -1e15};

static real special(reader_t *r) {
    unsigned k = u8(r) % 16;
    if (k < sizeof specials / sizeof specials[0]) return specials[k];
    return k == 13 ? (real)NAN : k == 14 ? (real)INFINITY : (real)-INFINITY;
}

static int finite_real(real v) { return v - v == 0; }

/* ---- the model of the contract --------------------------------------------------- */

static feasctrl_t S, T;
static int inited;      /* the last feasctrl_init on S succeeded */
static int have_u;      /* a tick succeeded since */
static real last_u[NU]; /* the torque it returned */
static int twin_ok;     /* T is in step with S */
static int qp_seen;     /* a tick succeeded since init: feasctrl_last_qp answers */
static real alpha_buf[NA];
static real umax_buf[NU];
static real cur_umax[NU]; /* the bounds of the last successful init */

#define FAIL(...)                                        \
    do {                                                 \
        fprintf(stderr, "fuzz_step: invariant violated: "); \
        fprintf(stderr, __VA_ARGS__);                    \
        fprintf(stderr, "\n");                           \
        abort();                                         \
    } while (0)

static int known_status(int st) {
    return (st >= FEASCTRL_OK && st < FEASCTRL_WARN_LAST) || (st < 0 && st > FEASCTRL_ERR_LAST);
}

static void read_config(reader_t *r, feasctrl_config_t *cfg) {
    unsigned mode = u8(r), i, k;
    feasctrl_default_config(cfg);
    switch (mode % 5) {
    case 0: break;
    case 1: /* nominal, every entry nudged */
        feasctrl_nominal_alpha(alpha_buf);
        for (i = 0; i < NA; ++i) alpha_buf[i] += (real)s8(r) * (real)0.002;
        cfg->alpha0 = alpha_buf;
        break;
    case 2: /* nominal, a few entries raw */
        feasctrl_nominal_alpha(alpha_buf);
        for (k = u8(r) % 4; k > 0; --k) {
            i = u8(r) % NA;
            alpha_buf[i] = raw_real(r);
        }
        cfg->alpha0 = alpha_buf;
        break;
    case 3: /* nominal, one entry scaled by 10^e */
        feasctrl_nominal_alpha(alpha_buf);
        i = u8(r) % NA;
        alpha_buf[i] = (real)s8(r) * (real)pow(10.0, (double)(s8(r) % 40));
        cfg->alpha0 = alpha_buf;
        break;
    default: /* nominal, one entry special */
        feasctrl_nominal_alpha(alpha_buf);
        i = u8(r) % NA;
        alpha_buf[i] = special(r);
        cfg->alpha0 = alpha_buf;
        break;
    }
    switch ((mode >> 3) % 4) {
    case 0: break; /* NaN: the default */
    case 1: cfg->omega_star = raw_real(r); break;
    case 2: cfg->omega_star = (real)s16(r) * (real)0.01; break;
    default: cfg->omega_star = special(r); break;
    }
    if (mode & 0x80) { /* u_max of the caller's */
        unsigned m2 = u8(r);
        static const real fac[4] = {1, 0.5, 1e-3, 4};
        feasctrl_u_max(umax_buf);
        for (i = 0; i < NU; ++i) umax_buf[i] *= fac[m2 % 4];
        if (m2 & 4) umax_buf[u8(r) % NU] = (m2 & 8) ? raw_real(r) : special(r);
        cfg->u_max = umax_buf;
    }
    switch ((mode >> 5) % 4) {
    case 0: cfg->enable_reset = 0; break;
    case 1: cfg->enable_reset = 1; break;
    case 2: cfg->enable_reset = raw_int(r); break;
    default: {
        static const int odd[4] = {2, -1, INT_MIN, INT_MAX};
        cfg->enable_reset = odd[u8(r) % 4];
    } break;
    }
}

static int config_valid(const feasctrl_config_t *cfg) {
    real om = cfg->omega_star;
    int i;
    if (cfg->alpha0)
        for (i = 0; i < NA; ++i)
            if (!finite_real(cfg->alpha0[i]) || cfg->alpha0[i] > 1e6 || cfg->alpha0[i] < -1e6) return 0;
    if (cfg->u_max)
        for (i = 0; i < NU; ++i)
            if (!finite_real(cfg->u_max[i]) || !(cfg->u_max[i] > 0)) return 0;
    if (om != om) return 1 && (cfg->enable_reset == 0 || cfg->enable_reset == 1); /* NaN: default */
    if (!finite_real(om) || om < 0) return 0;
    return cfg->enable_reset == 0 || cfg->enable_reset == 1;
}

static void do_init(reader_t *r) {
    feasctrl_config_t cfg;
    int st, st2, valid;
    read_config(r, &cfg);
    valid = config_valid(&cfg);
    if (trace) {
        fprintf(stderr, "init: omega_star=%.17g enable_reset=%d", (double)cfg.omega_star, cfg.enable_reset);
        if (cfg.alpha0) trace_reals("alpha0", cfg.alpha0, NA);
        else fprintf(stderr, " alpha0=NULL");
    }
    st = feasctrl_init(&S, &cfg);
    if (trace) fprintf(stderr, " -> %d\n", st);
    st2 = feasctrl_init(&T, &cfg);
    if (st != st2) FAIL("feasctrl_init gave %d then %d for the same config", st, st2);
    if (valid && st != FEASCTRL_OK) FAIL("feasctrl_init refused a valid config: %d", st);
    if (!valid && st != FEASCTRL_ERR_BAD_CONFIG) FAIL("feasctrl_init returned %d for an invalid config (want -4)", st);
    inited = st == FEASCTRL_OK;
    have_u = 0;
    qp_seen = 0;
    twin_ok = inited;
    if (inited) {
        if (cfg.u_max) memcpy(cur_umax, cfg.u_max, sizeof cur_umax);
        else feasctrl_u_max(cur_umax);
    }
}

static real read_t(reader_t *r) {
    switch (u8(r) % 5) {
    case 0:
    case 1: return (real)u16(r) / (real)65535 * t_max;
    case 2: return raw_real(r);
    case 3: return special(r);
    default: return ((real)u16(r) / (real)65535 * 2 - (real)0.5) * t_max;
    }
}

static void read_x(reader_t *r, real *x) {
    unsigned mode = u8(r) % 6;
    int i;
    for (i = 0; i < NX; ++i) {
        if (mode == 1) x[i] = x0[i] + (real)s16(r) * (i < NQ ? (real)1e-4 : (real)4e-3);
        else if (mode == 5) x[i] = raw_real(r);
        else x[i] = x0[i] + (real)s8(r) * (i < NQ ? (real)0.005 : (real)0.05);
    }
    if (mode == 2) x[u8(r) % NX] = raw_real(r);
    if (mode == 3) x[u8(r) % NX] = special(r);
    if (mode == 4) { /* one entry at, or just beyond, its limit */
        i = (int)(u8(r) % NX);
        x[i] = (u8(r) & 1) ? x_lim[i] : (real)nextafter((double)x_lim[i], INFINITY);
        if (u8(r) & 1) x[i] = -x[i];
    }
}

static int time_ok(real t) { return finite_real(t) && t >= 0 && t <= t_max; }

static int state_ok(const real *x) {
    int i;
    for (i = 0; i < NX; ++i)
        if (!finite_real(x[i]) || x[i] > x_lim[i] || x[i] < -x_lim[i]) return 0;
    return 1;
}

static int same_info(const feasctrl_info_t *a, const feasctrl_info_t *b) {
#define SAME(f) (memcmp(&a->f, &b->f, sizeof a->f) == 0)
    return SAME(status) && SAME(width) && SAME(reset) && SAME(V) && SAME(qp_iter) && SAME(qp_relaxed) &&
           SAME(qp_refined) && SAME(refine_iter) && SAME(delta) && SAME(zeta) && SAME(lp_iter) && SAME(pivot_ratio) &&
           SAME(guard) && SAME(sqp_status) && SAME(sqp_iter) && SAME(qcqp_w) && SAME(width_before) && SAME(mu);
#undef SAME
}

/* One tick on S (pointers possibly NULL), every invariant checked. */
static void do_step(real t, const real *x, int null_c, int null_x, int null_u, int null_info) {
    real u[NU], safe[NU];
    feasctrl_info_t info;
    int st, i, expect_null = null_c || null_x || null_u;
    for (i = 0; i < NU; ++i) {
        u[i] = (real)NAN;
        safe[i] = (!null_c && inited && have_u) ? last_u[i] : 0;
    }
    memset(&info, 0xa5, sizeof info);
    st = feasctrl_step(null_c ? NULL : &S, t, null_x ? NULL : x, null_u ? NULL : u, null_info ? NULL : &info);
    if (trace) {
        fprintf(stderr, "step: t=%.17g%s%s%s%s", (double)t, null_c ? " c=NULL" : "", null_u ? " u=NULL" : "",
                null_info ? " info=NULL" : "", null_x ? " x=NULL" : "");
        if (!null_x) trace_reals("x", x, NX);
        fprintf(stderr, " -> %d", st);
        if (!null_u) trace_reals("u", u, NU);
        fprintf(stderr, "\n");
    }

    if (!known_status(st)) FAIL("unknown status %d", st);
    if (!null_info && info.status != st) FAIL("info.status %d != return value %d", info.status, st);
    /* an error tick computed no width: NaN, never a number that reads as a real width */
    if (!null_info && st < 0 && (info.width == info.width || info.width_before == info.width_before))
        FAIL("status %d with info.width %g (want NaN)", st, (double)info.width);
    if (!null_info && st < 0 && (info.vdot_model == info.vdot_model || info.vdot_gap == info.vdot_gap))
        FAIL("status %d with info.vdot_model %g, vdot_gap %g (want NaN)", st, (double)info.vdot_model,
             (double)info.vdot_gap);
    if (!null_u) {
        const real *um = (!null_c && inited) ? cur_umax : u_max;
        for (i = 0; i < NU; ++i)
            if (!finite_real(u[i]) || u[i] > um[i] || u[i] < -um[i])
                FAIL("status %d: u[%d] = %.17g not finite or beyond u_max %.17g", st, i, (double)u[i], (double)um[i]);
        if (st == FEASCTRL_ERR_CORRUPTED) memset(safe, 0, sizeof safe); /* README: torque zero */
        if (st < 0 && memcmp(u, safe, sizeof u) != 0)
            FAIL("status %d: u is not the safe torque (u[0] %.17g, want %.17g)", st, (double)u[0], (double)safe[0]);
    }
    /* B6 (fixed): the digest check once misfired when OSQP ran a second time. */
    if (st == FEASCTRL_ERR_CORRUPTED) FAIL("ERR_CORRUPTED on a context nothing corrupted");
#ifdef FUZZ_SELFTEST_FORBID_STATUS
    if (st == FUZZ_SELFTEST_FORBID_STATUS) FAIL("selftest: status %d (%s)", st, feasctrl_status_message(st));
#endif
    if (null_c) {
        if (st != FEASCTRL_ERR_NULL) FAIL("c = NULL gave %d", st);
        return;
    }
    if (!inited) {
        if (st != FEASCTRL_ERR_NOT_INITIALISED) FAIL("a context whose init failed gave %d, want -2", st);
        return;
    }
    if (st == FEASCTRL_ERR_NOT_INITIALISED) FAIL("ERR_NOT_INITIALISED on an initialised context");
    if (expect_null != (st == FEASCTRL_ERR_NULL)) FAIL("NULL x/u: %d, status %d", expect_null, st);
    if (expect_null) return;
    if (!time_ok(t) && st != FEASCTRL_ERR_BAD_TIME && !(st == FEASCTRL_ERR_BAD_STATE && !state_ok(x)))
        FAIL("t = %.17g outside [0, t_max] gave %d", (double)t, st);
    if (time_ok(t) && st == FEASCTRL_ERR_BAD_TIME) FAIL("valid t = %.17g gave ERR_BAD_TIME", (double)t);
    if (!state_ok(x) && st != FEASCTRL_ERR_BAD_STATE && !(st == FEASCTRL_ERR_BAD_TIME && !time_ok(t)))
        FAIL("x outside its limits gave %d", st);
    if (state_ok(x) && st == FEASCTRL_ERR_BAD_STATE) FAIL("valid x gave ERR_BAD_STATE");
    if (st == FEASCTRL_ERR_BAD_CONFIG) FAIL("feasctrl_step returned ERR_BAD_CONFIG");

    if (st >= 0 && !null_info) {
        /* a successful tick's diagnostics are numbers: measured clean over 2e5 runs from a 1282-input corpus */
        if (info.width != info.width) FAIL("status %d with info.width NaN", st);
        if (!finite_real(info.V)) FAIL("status %d with info.V = %g", st, (double)info.V);
        for (i = 0; i < NY; ++i)
            if (!finite_real(info.mu[i])) FAIL("status %d with info.mu[%d] = %g", st, i, (double)info.mu[i]);
        if (!finite_real(info.vdot_model)) FAIL("status %d with info.vdot_model = %g", st, (double)info.vdot_model);
        if (info.vdot_gap == info.vdot_gap && !finite_real(info.vdot_gap))
            FAIL("status %d with info.vdot_gap = %g", st, (double)info.vdot_gap);
    }
    if (st >= 0) {
        memcpy(last_u, u, sizeof u);
        have_u = 1;
        qp_seen = 1;
        if (twin_ok) {
            real uT[NU];
            feasctrl_info_t iT;
            int sT;
            memset(&iT, 0x5a, sizeof iT);
            sT = feasctrl_step(&T, t, x, uT, &iT);
            if (sT != st || memcmp(uT, u, sizeof u) != 0 || (!null_info && !same_info(&iT, &info)))
                FAIL("the context differs from its twin (which never saw the error ticks or width calls): "
                     "status %d/%d, u[0] %.17g/%.17g", st, sT, (double)u[0], (double)uT[0]);
        }
        } else if (st == FEASCTRL_ERR_QP_FAILED) {
        twin_ok = 0; /* README: OSQP is cold-started next tick */
        /* B7 (fixed): the last good QP survives a failed one */
        if (qp_seen && feasctrl_last_qp(&S, NULL, NULL, NULL) != FEASCTRL_OK)
            FAIL("feasctrl_last_qp returns %d after ERR_QP_FAILED", feasctrl_last_qp(&S, NULL, NULL, NULL));
    }
    if (twin_ok) { /* B2 (fixed): error ticks leave feasctrl_last_qp as the twin's */
        real A1[NR * NY], b1[NR], A2[NR * NY], b2[NR];
        int q1 = feasctrl_last_qp(&S, A1, b1, NULL), q2 = feasctrl_last_qp(&T, A2, b2, NULL);
        if (q1 != q2 || (q1 == 0 && (memcmp(A1, A2, sizeof A1) || memcmp(b1, b2, sizeof b1))))
            FAIL("feasctrl_last_qp differs from the twin's after status %d", st);
    }
}

static int rows_finite(const real *A, const real *b, int nrows) {
    int i;
    for (i = 0; i < nrows * NY; ++i)
        if (!finite_real(A[i])) return 0;
    for (i = 0; i < nrows; ++i)
        if (!finite_real(b[i])) return 0;
    return 1;
}

static int all_finite(const real *v, int n) {
    int i;
    for (i = 0; i < n; ++i)
        if (!finite_real(v[i])) return 0;
    return 1;
}

static void do_width(reader_t *r) {
    real A[NR * NY], b[NR], w, mu[NY], sc[NR];
    int nrows, it, st, i, mode = (int)u8(r), smode = (int)u8(r);
    if (feasctrl_last_qp(&T, A, b, NULL) != FEASCTRL_OK) {
        for (i = 0; i < NR * NY; ++i) A[i] = (real)s8(r);
        for (i = 0; i < NR; ++i) b[i] = (real)s8(r);
    }
    if (mode & 1) A[u8(r) % (NR * NY)] = (mode & 2) ? raw_real(r) : special(r);
    if (mode & 4) b[u8(r) % NR] = (mode & 8) ? raw_real(r) : special(r);
    nrows = (mode & 16) ? raw_int(r) : 1 + (int)(u8(r) % NR);
    /* scales: NULL (the paper's width), the row norms, or ones with one entry raw/special */
    for (i = 0; i < NR; ++i) {
        int j;
        real n2 = 0;
        for (j = 0; j < NY; ++j) n2 += A[i * NY + j] * A[i * NY + j];
        sc[i] = (smode & 1) ? (real)sqrt((double)n2) : 1;
    }
    if (smode & 2) sc[u8(r) % NR] = (smode & 4) ? raw_real(r) : special(r);
    st = feasctrl_width(&S, A, b, nrows, (mode >> 5) & 1 ? sc : NULL, &w, (mode & 64) ? NULL : mu, (mode & 128) ? NULL : &it);
    if (nrows < 1 || nrows > NR) {
        if (st != FEASCTRL_ERR_BAD_CONFIG) FAIL("feasctrl_width(nrows = %d) returned %d", nrows, st);
    } else if (!rows_finite(A, b, nrows) || (((mode >> 5) & 1) && !all_finite(sc, nrows))) {
        if (st != FEASCTRL_ERR_BAD_CONFIG) FAIL("feasctrl_width on NaN/Inf rows or scales returned %d (B5)", st);
    } else if (st != FEASCTRL_OK && st != FEASCTRL_WARN_WIDTH_INACCURATE &&
               !(st == FEASCTRL_ERR_BAD_CONFIG && ((mode >> 5) & 1))) {
        /* zero/negative scales are not documented: refusing them is a fair answer */
        FAIL("feasctrl_width returned %d", st);
    }
    if (st == FEASCTRL_OK && w != w) FAIL("feasctrl_width returned FEASCTRL_OK with a NaN width");
}

static void do_queries(reader_t *r) {
    real A[NR * NY], b[NR], l[NR], a[NA], y[NY], yd[NY], ydd[NY];
    real t = read_t(r);
    int st = feasctrl_last_qp(&S, A, b, l), i;
    if (!inited) {
        if (st != FEASCTRL_ERR_NOT_INITIALISED) FAIL("last_qp on an uninitialised context: %d", st);
    } else if (st != (qp_seen ? FEASCTRL_OK : FEASCTRL_ERR_NOT_INITIALISED)) {
        FAIL("last_qp returned %d (a tick succeeded since init: %d)", st, qp_seen);
    }
    if (st == FEASCTRL_OK)
        for (i = 0; i < NR; ++i)
            if (!(l[i] >= 0)) FAIL("last_qp: lambda[%d] = %g is not >= 0", i, (double)l[i]);
    st = feasctrl_desired(&S, t, y, yd, ydd);
    if (!inited ? st != FEASCTRL_ERR_NOT_INITIALISED : st != (finite_real(t) ? FEASCTRL_OK : FEASCTRL_ERR_BAD_TIME))
        FAIL("feasctrl_desired(t = %g) returned %d", (double)t, st);
    feasctrl_get_alpha(&S, a);
    if (!feasctrl_status_message(st)) FAIL("NULL status message");
}

/* A leg swap and a new step (feasctrl_relabel_state, feasctrl_begin_step) on S
 * and, in step with it, T: a documented status; on success alpha is finite and
 * the next tick starts from it, on an error alpha is as it was. */
static void do_begin_step(reader_t *r) {
    real x[NX], xr[NX], a0[NA], a1[NA], aT[NA];
    int st, stT, rs, i;
    read_x(r, x);
    rs = feasctrl_relabel_state(x, xr);
    if (rs != FEASCTRL_OK && rs != FEASCTRL_ERR_BAD_STATE && rs != FEASCTRL_ERR_BAD_CONFIG)
        FAIL("feasctrl_relabel_state returned %d", rs);
    if (rs != FEASCTRL_OK) memcpy(xr, x, sizeof x);
    feasctrl_get_alpha(&S, a0);
    st = feasctrl_begin_step(&S, xr);
    feasctrl_get_alpha(&S, a1);
    if (!inited) {
        if (st != FEASCTRL_ERR_NOT_INITIALISED) FAIL("begin_step on an uninitialised context: %d", st);
        return;
    }
    if (st != FEASCTRL_OK && st != FEASCTRL_ERR_BAD_STATE && st != FEASCTRL_ERR_BAD_CONFIG)
        FAIL("feasctrl_begin_step returned %d", st);
    if (st == FEASCTRL_OK) {
        for (i = 0; i < NA; ++i)
            if (!finite_real(a1[i])) FAIL("begin_step: alpha[%d] = %g", i, (double)a1[i]);
        /* begin_step keeps the last torque in the new labels, R u (the slew-rate rows across the leg
         * swap), so the safe torque is that: R u by relabel_state on (u, 0) (NU = NQ). */
        if (have_u && rs == FEASCTRL_OK) {
            real xu[NX], xo[NX];
            memset(xu, 0, sizeof xu);
            memcpy(xu, last_u, sizeof last_u);
            if (feasctrl_relabel_state(xu, xo) == FEASCTRL_OK)
                for (i = 0; i < NU; ++i) /* clamped to the new joint's bound, as begin_step does */
                    last_u[i] = xo[i] > cur_umax[i] ? cur_umax[i] : (xo[i] < -cur_umax[i] ? -cur_umax[i] : xo[i]);
        }
    } else if (memcmp(a0, a1, sizeof a0) != 0) {
        FAIL("begin_step returned %d but changed alpha", st);
    }
    if (twin_ok) {
        stT = feasctrl_begin_step(&T, xr);
        feasctrl_get_alpha(&T, aT);
        if (stT != st || memcmp(aT, a1, sizeof aT) != 0) FAIL("begin_step: the twin differs (%d/%d)", st, stT);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    reader_t r;
    int op;
    r.p = data;
    r.n = size;
    r.at = 0;
    do_init(&r);
    for (op = 0; op < MAX_OPS && r.at < r.n; ++op) {
        unsigned kind = u8(&r) % 16;
        real x[NX], t;
        if (kind < 10) {
            t = read_t(&r);
            read_x(&r, x);
            do_step(t, x, 0, 0, 0, 0);
        } else if (kind == 10) {
            unsigned m = u8(&r);
            t = read_t(&r);
            read_x(&r, x);
            do_step(t, x, m & 1, (m >> 1) & 1, (m >> 2) & 1, (m >> 3) & 1);
        } else if (kind == 11) {
            t = read_t(&r);
            read_x(&r, x);
            do_step(t, x, 0, 0, 0, 0);
            do_step(t, x, 0, 0, 0, 0);
        } else if (kind == 12) {
            do_init(&r);
        } else if (kind == 13) {
            do_width(&r);
        } else if (kind == 15) {
            do_begin_step(&r);
        } else {
            do_queries(&r);
        }
    }
    return 0;
}
