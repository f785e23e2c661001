/*
 * feasctrl_driver: exercises libfeasctrl's C paths from C, for the
 * sanitizer (make sanitize) and valgrind (make memcheck) runs.
 *
 *   feasctrl_driver DATA [--random N] [--seed S] [--flip-stride K] [--verbose]
 *   feasctrl_driver DATA --workspace-sweep [K] [--sweep-sqp] [--sweep-list]
 *   feasctrl_driver DATA --selftest oob|misaligned|uninit
 *
 * DATA is written by tests/c/driver_data.py (closed-loop ticks, limits, x0,
 * singular states, a QP-failure case). The driver checks, and counts:
 *
 *   valid      the recorded closed-loop ticks in order on one context: status >= 0,
 *              the recorded status, u within 1e-9 u_max of the recorded torque;
 *   random     states near the gait (and wider ones): documented status,
 *              finite bounded torques, two fresh contexts agree bit for bit;
 *   bad input  NaN/Inf anywhere in x or t, absurd magnitudes, t < 0, t > t_max,
 *              NULL in every argument, uninitialised (random, zero) contexts,
 *              corrupted contexts (every byte of the guards, parameters, torque
 *              bounds, checksum and digests flipped, every K-th byte of the
 *              scratch; guard words overwritten), a copied context, nonsense
 *              configs (omega*, enable_reset, alpha0 NaN/Inf or beyond 1e6, u_max
 *              not finite or not > 0), feasctrl_width on bad rows and scales,
 *              singular states, extreme trajectories, the QP failure.
 *
 * For every bad input: the documented negative status, info->status equal to
 * the return value, u written, finite, within bounds and equal to the safe
 * torque (the last torque returned, or zero before the first one or for a
 * context that is not usable), the same answer when repeated, and the context
 * still usable: the next valid ticks give exactly (bit for bit: u, every info
 * field, feasctrl_last_qp, feasctrl_get_alpha) what a twin context that never
 * saw the bad input gives (to 1e-9 u_max only where the damage was to the warm
 * start of the exact QP solve, or after ERR_QP_FAILED, which resets it). A
 * destroyed context (uninitialised, corrupted, copied, a refused init) must keep
 * refusing until feasctrl_init, and then match a freshly initialised twin.
 *
 * Violations print "FAIL [tag] ..." and make the exit status 1. Violations of
 * the library bugs listed in known_bugs[] below print "KNOWN-BUG [tag] ..."
 * instead; the exit status is also 1 when a listed bug no longer shows up
 * (unless another listed bug masks it), so the list cannot go stale: remove
 * the entry once the library is fixed. (B1, B2, B3 and B5 of the first report
 * are fixed and checked as ordinary contract; B4 is the sweep below.)
 *
 * --workspace-sweep flips every K-th byte of one embedded OSQP workspace (the
 * tick's, or the reset's with --sweep-sqp), one byte per forked child, right
 * after feasctrl_init, then runs that solver (the first tick; feasctrl_reset_solve)
 * and classifies the outcome: detected (ERR_CORRUPTED, zero torque), unchanged,
 * changed but valid, invalid torque or status, crash, hang. --sweep-list prints
 * every byte's outcome, for tests/test_sanitizers.py to hold the bytes that the
 * library's digest claims to cover to "detected".
 *
 * --selftest oob|misaligned|uninit are negative controls: they hand the
 * library a state that is one element short (heap), misaligned, or never
 * written, so that the sanitizer or valgrind must report an error inside the
 * library; the tests check that it does (the tools are really watching).
 *
 * A test program, not library code: it uses stdio, exit and (for the sweep)
 * fork; the library itself is only called through feasctrl.h.
 */
#define _POSIX_C_SOURCE 200809L

#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include "feasctrl.h"

typedef feasctrl_real real;

#define NX FEASCTRL_NX
#define NQ FEASCTRL_NQ
#define NU FEASCTRL_NU
#define NY FEASCTRL_NY
#define NA FEASCTRL_NALPHA
#define NR FEASCTRL_NROWS
#define MAX_TICKS 20000
#define MAX_SING 64

/* ---- known library bugs (see the robustness report) ---------------------- */

typedef struct {
    const char *tag;
    const char *what;
    long seen;
    const char *masked_by; /* another known bug that keeps this one from being reached (or NULL) */
} known_bug_t;

/* Empty now (B1-B3, B5-B7 are fixed and checked as contract); the last entry
 * is a sentinel so the list may be empty in C99. */
static known_bug_t known_bugs[] = {
    {NULL, NULL, 0, NULL},
};
#define N_KNOWN ((int)(sizeof(known_bugs) / sizeof(known_bugs[0])) - 1)

/* ---- bookkeeping --------------------------------------------------------- */

static long n_fail = 0;
static int verbose = 0;

typedef struct {
    const char *name;
    long tried;
    long failed;
} category_t;

static category_t cats[64];
static int n_cats = 0;
static category_t *cur = NULL;

static void category(const char *name) {
    int i;
    for (i = 0; i < n_cats; ++i)
        if (strcmp(cats[i].name, name) == 0) { cur = &cats[i]; return; }
    if (n_cats == (int)(sizeof(cats) / sizeof(cats[0]))) { fprintf(stderr, "too many categories\n"); exit(2); }
    cats[n_cats].name = name;
    cats[n_cats].tried = 0;
    cats[n_cats].failed = 0;
    cur = &cats[n_cats++];
}

static char case_desc[256];

static void begin(const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(case_desc, sizeof case_desc, fmt, ap);
    va_end(ap);
    cur->tried++;
}

/* A violation. tag names a known bug or is NULL. */
static void violation(const char *tag, const char *fmt, ...) {
    va_list ap;
    int k;
    for (k = 0; tag && k < N_KNOWN; ++k)
        if (strcmp(known_bugs[k].tag, tag) == 0) break;
    if (tag && k < N_KNOWN) {
        if (known_bugs[k].seen++ < 3 || verbose) {
            printf("KNOWN-BUG [%s] %s: %s: ", tag, cur->name, case_desc);
            va_start(ap, fmt);
            vprintf(fmt, ap);
            va_end(ap);
            printf("\n");
        }
        return;
    }
    cur->failed++;
    if (n_fail++ < 60 || verbose) {
        printf("FAIL [%s] %s: %s: ", tag ? tag : "contract", cur->name, case_desc);
        va_start(ap, fmt);
        vprintf(fmt, ap);
        va_end(ap);
        printf("\n");
    }
}

/* ---- data ---------------------------------------------------------------- */

static int n_ticks = 0;
static real tick_t[MAX_TICKS], tick_x[MAX_TICKS][NX], tick_u[MAX_TICKS][NU];
static int tick_st[MAX_TICKS];
static real x_lim[NX], u_max[NU], x0[NX], T_step, t_max_file;
static int n_sing = 0;
static real sing_t[MAX_SING], sing_x[MAX_SING][NX];
static int have_qpf = 0, qpf_index;
static real qpf_value, qpf_t[4];

static void read_reals(FILE *f, real *v, int n, const char *what) {
    int i;
    for (i = 0; i < n; ++i) {
        double d;
        if (fscanf(f, "%lf", &d) != 1) { fprintf(stderr, "data: bad %s\n", what); exit(2); }
        v[i] = (real)d;
    }
}

static void read_data(const char *path) {
    FILE *f = fopen(path, "r");
    char key[64];
    if (!f) { fprintf(stderr, "cannot open %s\n", path); exit(2); }
    while (fscanf(f, "%63s", key) == 1) {
        if (strcmp(key, "robot") == 0) {
            char name[64];
            if (fscanf(f, "%63s", name) != 1 || strcmp(name, feasctrl_robot_name()) != 0) {
                fprintf(stderr, "data is for robot %s, the library for %s\n", name, feasctrl_robot_name());
                exit(2);
            }
        } else if (strcmp(key, "nx") == 0 || strcmp(key, "nu") == 0) {
            int n;
            if (fscanf(f, "%d", &n) != 1 || n != (key[1] == 'x' ? NX : NU)) {
                fprintf(stderr, "data: %s does not match the library\n", key);
                exit(2);
            }
        } else if (strcmp(key, "T") == 0) read_reals(f, &T_step, 1, "T");
        else if (strcmp(key, "t_max") == 0) read_reals(f, &t_max_file, 1, "t_max");
        else if (strcmp(key, "x_abs_max") == 0) read_reals(f, x_lim, NX, "x_abs_max");
        else if (strcmp(key, "u_max") == 0) read_reals(f, u_max, NU, "u_max");
        else if (strcmp(key, "x0") == 0) read_reals(f, x0, NX, "x0");
        else if (strcmp(key, "tick") == 0) {
            if (n_ticks == MAX_TICKS) { fprintf(stderr, "data: too many ticks\n"); exit(2); }
            read_reals(f, &tick_t[n_ticks], 1, "tick t");
            read_reals(f, tick_x[n_ticks], NX, "tick x");
            read_reals(f, tick_u[n_ticks], NU, "tick u");
            if (fscanf(f, "%d", &tick_st[n_ticks]) != 1) { fprintf(stderr, "data: bad tick status\n"); exit(2); }
            n_ticks++;
        } else if (strcmp(key, "singular") == 0) {
            if (n_sing == MAX_SING) { fprintf(stderr, "data: too many singular states\n"); exit(2); }
            read_reals(f, &sing_t[n_sing], 1, "singular t");
            read_reals(f, sing_x[n_sing], NX, "singular x");
            n_sing++;
        } else if (strcmp(key, "qp_failed") == 0) {
            if (fscanf(f, "%d", &qpf_index) != 1 || qpf_index < 0 || qpf_index >= NA) {
                fprintf(stderr, "data: bad qp_failed\n");
                exit(2);
            }
            read_reals(f, &qpf_value, 1, "qp_failed value");
            read_reals(f, qpf_t, 4, "qp_failed t");
            have_qpf = 1;
        } else {
            fprintf(stderr, "data: unknown record %s\n", key);
            exit(2);
        }
    }
    fclose(f);
    if (n_ticks < 20) { fprintf(stderr, "data: need at least 20 closed-loop ticks, got %d\n", n_ticks); exit(2); }
}

/* ---- small helpers --------------------------------------------------------- */

static unsigned long long rng_state = 0x9E3779B97F4A7C15ULL;

static unsigned long long rnd(void) { /* xorshift64* */
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ULL;
}

static double uniform(double lo, double hi) { return lo + (hi - lo) * ((double)(rnd() >> 11) / 9007199254740992.0); }

static int is_finite(real v) { return v - v == 0; }

static int same_bits(const void *a, const void *b, size_t n) { return memcmp(a, b, n) == 0; }

static int known_status(int st) {
    return (st >= FEASCTRL_OK && st < FEASCTRL_WARN_LAST) || (st < 0 && st > FEASCTRL_ERR_LAST);
}

static const char *status_name(int st) {
    static const char *const pos[] = {"OK", "WARN_QP_INFEASIBLE", "WARN_QP_INACCURATE", "WARN_ILL_CONDITIONED",
                                      "WARN_WIDTH_INACCURATE", "WARN_TORQUE_CLAMPED", "WARN_RESET_FAILED",
                                      "WARN_CONTACT_RELAXED", "WARN_CLF_SOFTENED"};
    static const char *const neg[] = {"ERR_NULL", "ERR_NOT_INITIALISED", "ERR_CORRUPTED", "ERR_BAD_CONFIG",
                                      "ERR_BAD_STATE", "ERR_BAD_TIME", "ERR_SINGULAR", "ERR_QP_FAILED"};
    if (st >= 0 && st < FEASCTRL_WARN_LAST) return pos[st];
    if (st < 0 && st > FEASCTRL_ERR_LAST) return neg[-st - 1];
    return "UNKNOWN";
}

/* Bit-level equality of every field of two infos (padding excluded). */
static int info_diff(const feasctrl_info_t *a, const feasctrl_info_t *b, char *what, size_t n) {
#define FIELD(f)                                                   \
    if (!same_bits(&a->f, &b->f, sizeof a->f)) {                   \
        snprintf(what, n, "info.%s differs", #f);                  \
        return 1;                                                  \
    }
    FIELD(status) FIELD(width) FIELD(reset) FIELD(V) FIELD(qp_iter) FIELD(qp_relaxed) FIELD(qp_refined)
    FIELD(refine_iter) FIELD(delta) FIELD(zeta) FIELD(lp_iter) FIELD(pivot_ratio) FIELD(guard) FIELD(sqp_status)
    FIELD(sqp_iter) FIELD(qcqp_w) FIELD(width_before) FIELD(mu)
#undef FIELD
    return 0;
}

/* u written (was NaN-poisoned), finite, within bounds. */
static int torque_ok(const real *u, char *what, size_t n) {
    int i;
    for (i = 0; i < NU; ++i) {
        if (!is_finite(u[i])) { snprintf(what, n, "u[%d] = %g is not finite (or not written)", i, (double)u[i]); return 0; }
        if (u[i] > u_max[i] || u[i] < -u_max[i]) {
            snprintf(what, n, "|u[%d]| = %.17g > u_max = %g", i, (double)u[i], (double)u_max[i]);
            return 0;
        }
    }
    return 1;
}

static void poison_u(real *u) {
    int i;
    for (i = 0; i < NU; ++i) u[i] = (real)NAN;
}

/* ---- the contexts ------------------------------------------------------------- */

/* S sees the bad inputs, T (its twin) only the valid ones; W is scratch. */
static feasctrl_t S, T, W;
static real S_last_u[NU];
static int S_has_u = 0;

/* Set when a case damaged S's solver digests (S may then refuse with ERR_CORRUPTED when
 * that solver next runs); set when B6 made S and T diverge (their comparison is off
 * until both are re-initialised). */
static int S_digest_flipped = 0, pair_diverged = 0;

static void remember(const real *u) {
    memcpy(S_last_u, u, sizeof S_last_u);
    S_has_u = 1;
}

static void safe_torque_of_S(real *u) {
    int i;
    for (i = 0; i < NU; ++i) u[i] = S_has_u ? S_last_u[i] : 0;
}

static const real zero_u[NU] = {0};

/* cfg NULL: the defaults with enable_reset = 0 (plain CLF-QP, as the recorded run). */
static void init_checked(feasctrl_t *c, const feasctrl_config_t *cfg, const char *who) {
    feasctrl_config_t def;
    int st;
    if (!cfg) {
        feasctrl_default_config(&def);
        def.enable_reset = 0;
        cfg = &def;
    }
    st = feasctrl_init(c, cfg);
    if (st != FEASCTRL_OK) violation(NULL, "feasctrl_init(%s) with a valid config returned %d", who, st);
    if (c == &S) S_digest_flipped = pair_diverged = 0;
}

/* One valid tick on S and T, compared bit for bit. The two infos are poisoned
 * differently first, so a field the library leaves unwritten shows up too. */
static int twin_tick(real t, const real *x, const char *when) {
    real uS[NU], uT[NU];
    feasctrl_info_t iS, iT;
    real aS[NA], aT[NA], AS[NR * NY], AT[NR * NY], bS[NR], bT[NR], lS[NR], lT[NR];
    char what[160];
    int sS, sT, qS, qT, ok = 1;
    memset(&iS, 0x00, sizeof iS);
    memset(&iT, 0xff, sizeof iT);
    poison_u(uS);
    poison_u(uT);
    sS = feasctrl_step(&S, t, x, uS, &iS);
    sT = feasctrl_step(&T, t, x, uT, &iT);
    if (sT == FEASCTRL_ERR_CORRUPTED || (sS == FEASCTRL_ERR_CORRUPTED && !S_digest_flipped)) {
        violation(NULL, "%s: ERR_CORRUPTED on an undamaged context (status %d, twin %d)", when, sS, sT);
        pair_diverged = 1;
    }
    if (pair_diverged || (sS == FEASCTRL_ERR_CORRUPTED && S_digest_flipped)) {
        /* no twin comparison: only the contract of each tick */
        if (!known_status(sS) || iS.status != sS || !torque_ok(uS, what, sizeof what)) {
            violation(NULL, "%s: status %d, info.status %d, or a bad torque", when, sS, iS.status);
            ok = 0;
        }
        if (sS == FEASCTRL_ERR_CORRUPTED && !same_bits(uS, zero_u, sizeof uS)) {
            violation(NULL, "%s: ERR_CORRUPTED with a torque other than zero", when);
            ok = 0;
        }
        if (sS >= 0) remember(uS);
        return ok;
    }
    if (sS != sT) { violation(NULL, "%s: status %d, twin %d", when, sS, sT); ok = 0; }
    if (!known_status(sS)) { violation(NULL, "%s: unknown status %d", when, sS); ok = 0; }
    if (iS.status != sS) { violation(NULL, "%s: info.status %d != return %d", when, iS.status, sS); ok = 0; }
    if (!torque_ok(uS, what, sizeof what)) { violation(NULL, "%s: %s", when, what); ok = 0; }
    if (!same_bits(uS, uT, sizeof uS)) { violation(NULL, "%s: u differs from the twin's", when); ok = 0; }
    if (info_diff(&iS, &iT, what, sizeof what)) { violation(NULL, "%s: %s from the twin's", when, what); ok = 0; }
    feasctrl_get_alpha(&S, aS);
    feasctrl_get_alpha(&T, aT);
    if (!same_bits(aS, aT, sizeof aS)) { violation(NULL, "%s: alpha differs from the twin's", when); ok = 0; }
    qS = feasctrl_last_qp(&S, AS, bS, lS);
    qT = feasctrl_last_qp(&T, AT, bT, lT);
    if (qS != qT) { violation(NULL, "%s: feasctrl_last_qp status %d, twin %d", when, qS, qT); ok = 0; }
    else if (qS == FEASCTRL_OK && (!same_bits(AS, AT, sizeof AS) || !same_bits(bS, bT, sizeof bS) ||
                                   !same_bits(lS, lT, sizeof lS))) {
        violation(NULL, "%s: feasctrl_last_qp differs from the twin's", when);
        ok = 0;
    }
    if (sS >= 0) remember(uS);
    return ok;
}

static int hist_next = 0;

/* Both contexts initialised with cfg (NULL: defaults with enable_reset 0) and
 * taken through a few closed-loop ticks; returns the index of the next tick. */
static int fresh_pair(const feasctrl_config_t *cfg, int history) {
    int k, start;
    init_checked(&S, cfg, "S");
    init_checked(&T, cfg, "T");
    S_has_u = 0;
    start = hist_next;
    hist_next = (hist_next + 7) % (n_ticks - history - 4);
    for (k = 0; k < history; ++k) twin_tick(tick_t[start + k], tick_x[start + k], "history tick");
    return start + history;
}

/* The two valid ticks after a bad input: S must give exactly what T gives. */
static void after(int next) {
    twin_tick(tick_t[next], tick_x[next], "next valid tick");
    twin_tick(tick_t[next + 1], tick_x[next + 1], "second valid tick");
}

/* A bad tick on c: the expected status (want2: an alternative, or 0), the
 * torque equal to expect_u, and the same answer when repeated. */
static int bad_tick(feasctrl_t *c, real t, const real *x, int give_u, int give_info, int want, int want2,
                    const real *expect_u) {
    real u1[NU], u2[NU];
    feasctrl_info_t i1, i2;
    char what[160];
    int s1, s2, ok = 1;
    memset(&i1, 0x00, sizeof i1);
    memset(&i2, 0xff, sizeof i2);
    poison_u(u1);
    poison_u(u2);
    s1 = feasctrl_step(c, t, x, give_u ? u1 : NULL, give_info ? &i1 : NULL);
    s2 = feasctrl_step(c, t, x, give_u ? u2 : NULL, give_info ? &i2 : NULL);
    if (s1 != want && !(want2 && s1 == want2)) {
        violation(NULL, "status %d (%s), want %d (%s)", s1, status_name(s1), want, status_name(want));
        ok = 0;
    }
    if (s2 != s1) { violation(NULL, "repeated: status %d then %d", s1, s2); ok = 0; }
    if (give_info) {
        if (i1.status != s1) { violation(NULL, "info.status %d != return %d", i1.status, s1); ok = 0; }
        if (info_diff(&i1, &i2, what, sizeof what)) { violation(NULL, "repeated: %s (or not written)", what); ok = 0; }
    }
    if (give_u) {
        if (!torque_ok(u1, what, sizeof what)) { violation(NULL, "%s", what); ok = 0; }
        else if (expect_u && !same_bits(u1, expect_u, sizeof u1)) {
            violation(NULL, "u is not the safe torque (u[0] = %.17g, want %.17g)", (double)u1[0], (double)expect_u[0]);
            ok = 0;
        }
        if (!same_bits(u1, u2, sizeof u1)) { violation(NULL, "repeated: u differs"); ok = 0; }
    }
    return ok;
}

/* A context that must refuse everything until feasctrl_init (want: -2 or -3). */
static void check_refusing(feasctrl_t *c, int want, int want2) {
    real a[NA], A[NR * NY], y[NY];
    int i, st;
    bad_tick(c, tick_t[0], tick_x[0], 1, 1, want, want2, zero_u);
    st = feasctrl_last_qp(c, A, NULL, NULL);
    if (st != want && !(want2 && st == want2)) violation(NULL, "feasctrl_last_qp returned %d, want %d", st, want);
    st = feasctrl_desired(c, 0, y, NULL, NULL);
    if (st != want && !(want2 && st == want2)) violation(NULL, "feasctrl_desired returned %d, want %d", st, want);
    for (i = 0; i < NA; ++i) a[i] = (real)NAN;
    feasctrl_get_alpha(c, a);
    for (i = 0; i < NA; ++i)
        if (a[i] != 0) { violation(NULL, "feasctrl_get_alpha gave alpha[%d] = %g, want 0", i, (double)a[i]); break; }
}

/* ---- valid and random ticks ------------------------------------------------ */

static void run_valid(void) {
    feasctrl_config_t cfg;
    real u[NU], du = 0;
    feasctrl_info_t info;
    char what[160];
    int k, i, st;
    category("valid: closed-loop ticks");
    feasctrl_default_config(&cfg);
    cfg.enable_reset = 0;
    init_checked(&S, &cfg, "S");
    for (k = 0; k < n_ticks; ++k) {
        begin("tick %d (t = %g)", k, (double)tick_t[k]);
        poison_u(u);
        st = feasctrl_step(&S, tick_t[k], tick_x[k], u, &info);
        if (st < 0 || st != tick_st[k]) violation(NULL, "status %d, recorded %d", st, tick_st[k]);
        if (info.status != st) violation(NULL, "info.status %d != %d", info.status, st);
        if (!torque_ok(u, what, sizeof what)) violation(NULL, "%s", what);
        for (i = 0; i < NU; ++i) {
            real d = fabs(u[i] - tick_u[k][i]);
            if (!(d <= 1e-9 * u_max[i])) violation(NULL, "u[%d] = %.17g, recorded %.17g", i, (double)u[i], (double)tick_u[k][i]);
            if (d > du) du = d;
        }
    }
    printf("valid: %d closed-loop ticks, max |u - u_recorded| = %.3g N m\n", n_ticks, (double)du);
}

static void run_random(int count) {
    int k, i, st, counts[FEASCTRL_WARN_LAST - FEASCTRL_ERR_LAST] = {0};
    static const double scales[2][2] = {{0.25, 1.5}, {1.0, 8.0}};
    int wide;
    for (wide = 0; wide < 2; ++wide) {
        category(wide ? "random: wide states" : "random: states near the gait");
        memset(counts, 0, sizeof counts);
        for (k = 0; k < count; ++k) {
            real x[NX], t;
            int base = (int)(rnd() % (unsigned long long)n_ticks);
            t = (real)uniform(0, T_step);
            for (i = 0; i < NX; ++i) {
                double s = i < NQ ? scales[wide][0] : scales[wide][1];
                x[i] = tick_x[base][i] + (real)uniform(-s, s);
            }
            begin("random state %d (t = %g)", k, (double)t);
            /* two fresh contexts: the same bits, and the documented status */
            init_checked(&S, NULL, "S");
            init_checked(&T, NULL, "T");
            S_has_u = 0;
            twin_tick(t, x, "fresh tick");
            {
                real u[NU];
                feasctrl_info_t info;
                poison_u(u);
                st = feasctrl_step(&S, t, x, u, &info);  /* the warm-started second tick, same state */
                if (!known_status(st)) violation(NULL, "unknown status %d", st);
                if (!wide && st < 0) violation(NULL, "status %d (%s) near the gait", st, status_name(st));
                if (wide && st == FEASCTRL_ERR_CORRUPTED) violation(NULL, "ERR_CORRUPTED on an undamaged context");
                counts[st - FEASCTRL_ERR_LAST]++;
            }
        }
        printf("%s: %d states, statuses:", cur->name, count);
        for (i = 0; i < (int)(sizeof counts / sizeof counts[0]); ++i)
            if (counts[i]) printf(" %d x%d", i + FEASCTRL_ERR_LAST, counts[i]);
        printf("\n");
    }
}

/* ---- bad x and t ----------------------------------------------------------- */

static real bits_to_real(unsigned long long bits) {
    double d;
    memcpy(&d, &bits, sizeof d);
    return (real)d;
}

static void run_bad_state(void) {
    const real nonfinite[4] = {(real)NAN, (real)INFINITY, (real)-INFINITY, bits_to_real(0x7ff0000000000001ULL)};
    const char *nf_name[4] = {"NaN", "+Inf", "-Inf", "signalling NaN"};
    int i, v, next;
    real x[NX], safe[NU];

    category("bad x: NaN/Inf");
    for (i = 0; i < NX; ++i)
        for (v = 0; v < 4; ++v) {
            next = fresh_pair(NULL, 3);
            memcpy(x, tick_x[next], sizeof x);
            x[i] = nonfinite[v];
            begin("x[%d] = %s", i, nf_name[v]);
            safe_torque_of_S(safe);
            bad_tick(&S, tick_t[next], x, 1, 1, FEASCTRL_ERR_BAD_STATE, 0, safe);
            after(next);
        }
    for (v = 0; v < 4; ++v) {
        next = fresh_pair(NULL, 3);
        for (i = 0; i < NX; ++i) x[i] = nonfinite[v];
        begin("every x[i] = %s", nf_name[v]);
        safe_torque_of_S(safe);
        bad_tick(&S, tick_t[next], x, 1, 1, FEASCTRL_ERR_BAD_STATE, 0, safe);
        after(next);
    }
    /* before any successful tick: the safe torque is zero */
    next = fresh_pair(NULL, 0);
    memcpy(x, tick_x[next], sizeof x);
    x[0] = (real)NAN;
    begin("x[0] = NaN as the first tick");
    bad_tick(&S, tick_t[next], x, 1, 1, FEASCTRL_ERR_BAD_STATE, 0, zero_u);
    after(next);

    category("bad x: absurd magnitudes");
    for (i = 0; i < NX; ++i) {
        const real mags[7] = {(real)nextafter((double)x_lim[i], INFINITY), -(real)nextafter((double)x_lim[i], INFINITY),
                              x_lim[i] * 1e6f, (real)1e300, (real)-1e300, (real)DBL_MAX, (real)-DBL_MAX};
        for (v = 0; v < 7; ++v) {
            next = fresh_pair(NULL, 3);
            memcpy(x, tick_x[next], sizeof x);
            x[i] = mags[v];
            begin("x[%d] = %.17g (limit %.17g)", i, (double)mags[v], (double)x_lim[i]);
            safe_torque_of_S(safe);
            bad_tick(&S, tick_t[next], x, 1, 1, FEASCTRL_ERR_BAD_STATE, 0, safe);
            after(next);
        }
    }

    /* At the limit exactly the state is valid (whatever the tick makes of it). */
    category("edge x: at the limit (valid)");
    for (i = 0; i < NX; ++i)
        for (v = 0; v < 2; ++v) {
            next = fresh_pair(NULL, 3);
            memcpy(x, tick_x[next], sizeof x);
            x[i] = v ? -x_lim[i] : x_lim[i];
            begin("x[%d] = %.17g", i, (double)x[i]);
            {
                real u[NU];
                feasctrl_info_t info;
                char what[160];
                int st;
                init_checked(&W, NULL, "W");
                poison_u(u);
                st = feasctrl_step(&W, tick_t[next], x, u, &info);
                if (st == FEASCTRL_ERR_BAD_STATE || !known_status(st)) violation(NULL, "status %d", st);
                if (info.status != st) violation(NULL, "info.status %d != %d", info.status, st);
                if (!torque_ok(u, what, sizeof what)) violation(NULL, "%s", what);
            }
            after(next);
        }
    /* subnormals and -0 are valid numbers */
    category("edge x: -0 and subnormals (valid)");
    for (i = 0; i < NX; ++i) {
        real u[NU];
        feasctrl_info_t info;
        char what[160];
        int st;
        memcpy(x, tick_x[10], sizeof x);
        x[i] = (i & 1) ? (real)-0.0 : (real)4.9406564584124654e-324;
        begin("x[%d] = %g", i, (double)x[i]);
        init_checked(&W, NULL, "W");
        poison_u(u);
        st = feasctrl_step(&W, tick_t[10], x, u, &info);
        if (st < 0 || !known_status(st)) violation(NULL, "status %d", st);
        if (!torque_ok(u, what, sizeof what)) violation(NULL, "%s", what);
    }
}

static void run_bad_time(void) {
    const real tmax = feasctrl_t_max();
    const real bad[] = {(real)NAN,
                        (real)INFINITY,
                        (real)-INFINITY,
                        (real)-4.9406564584124654e-324,
                        (real)-1e-300,
                        (real)-1e-9,
                        (real)-1,
                        (real)nextafter((double)tmax, INFINITY),
                        tmax * 2,
                        (real)1e300,
                        (real)DBL_MAX,
                        (real)-DBL_MAX,
                        bits_to_real(0xfff8000000000000ULL)};
    const real good[] = {0, (real)-0.0, (real)4.9406564584124654e-324, tmax, (real)nextafter((double)tmax, 0)};
    int k, next;
    real safe[NU];
    category("bad t");
    if (tmax != t_max_file) {
        begin("t_max");
        violation(NULL, "feasctrl_t_max() = %.17g, the spec's %.17g", (double)tmax, (double)t_max_file);
    }
    for (k = 0; k < (int)(sizeof bad / sizeof bad[0]); ++k) {
        next = fresh_pair(NULL, 3);
        begin("t = %.17g", (double)bad[k]);
        safe_torque_of_S(safe);
        bad_tick(&S, bad[k], tick_x[next], 1, 1, FEASCTRL_ERR_BAD_TIME, 0, safe);
        after(next);
    }
    /* NaN in both: either error is a fair answer */
    next = fresh_pair(NULL, 3);
    {
        real x[NX];
        memcpy(x, tick_x[next], sizeof x);
        x[3] = (real)NAN;
        begin("t = NaN and x[3] = NaN");
        safe_torque_of_S(safe);
        bad_tick(&S, (real)NAN, x, 1, 1, FEASCTRL_ERR_BAD_TIME, FEASCTRL_ERR_BAD_STATE, safe);
        after(next);
    }
    category("edge t: 0, -0, subnormal, t_max (valid)");
    for (k = 0; k < (int)(sizeof good / sizeof good[0]); ++k) {
        next = fresh_pair(NULL, 3);
        begin("t = %.17g", (double)good[k]);
        twin_tick(good[k], tick_x[next], "edge tick");
        after(next);
    }
}

/* ---- NULL pointers --------------------------------------------------------- */

static void run_null(void) {
    int mask, next, st;
    real safe[NU], a[NA], A[NR * NY], b[NR], y[NY], w, mu[NY];
    feasctrl_config_t cfg;
    category("NULL: feasctrl_step arguments");
    /* bit 0: c, 1: x, 2: u, 3: info is NULL */
    for (mask = 1; mask < 16; ++mask) {
        int null_c = mask & 1, null_x = mask & 2, null_u = mask & 4, null_i = mask & 8;
        next = fresh_pair(NULL, 3);
        begin("NULL:%s%s%s%s", null_c ? " c" : "", null_x ? " x" : "", null_u ? " u" : "", null_i ? " info" : "");
        if (!null_c && !null_x && !null_u) {
            /* only info NULL: a valid tick, S and T step together */
            real uS[NU], uT[NU];
            feasctrl_info_t iT;
            int sS, sT;
            poison_u(uS);
            sS = feasctrl_step(&S, tick_t[next], tick_x[next], uS, NULL);
            sT = feasctrl_step(&T, tick_t[next], tick_x[next], uT, &iT);
            if (sS != sT || !same_bits(uS, uT, sizeof uS)) violation(NULL, "info = NULL changes the tick (%d vs %d)", sS, sT);
            if (sS >= 0) remember(uS);
            after(next + 1);
            continue;
        }
        safe_torque_of_S(safe);
        if (null_c) {
            real u[NU];
            feasctrl_info_t info;
            memset(&info, 0xff, sizeof info);
            poison_u(u);
            st = feasctrl_step(NULL, tick_t[next], null_x ? NULL : tick_x[next], null_u ? NULL : u, null_i ? NULL : &info);
            if (st != FEASCTRL_ERR_NULL) violation(NULL, "status %d, want -1", st);
            if (!null_i && info.status != st) violation(NULL, "info.status %d != %d", info.status, st);
            if (!null_u && !same_bits(u, zero_u, sizeof u)) violation(NULL, "u is not zero with c = NULL");
        } else {
            bad_tick(&S, tick_t[next], null_x ? NULL : tick_x[next], !null_u, !null_i, FEASCTRL_ERR_NULL, 0, safe);
        }
        after(next);
    }
    /* NULL and a bad t/x at once: the pointer is what is wrong first */
    next = fresh_pair(NULL, 3);
    begin("x = NULL and t = NaN");
    safe_torque_of_S(safe);
    bad_tick(&S, (real)NAN, NULL, 1, 1, FEASCTRL_ERR_NULL, FEASCTRL_ERR_BAD_TIME, safe);
    after(next);

    category("NULL: the other functions");
    feasctrl_default_config(&cfg);
    cfg.enable_reset = 0;
    begin("feasctrl_init(NULL, cfg)");
    if ((st = feasctrl_init(NULL, &cfg)) != FEASCTRL_ERR_NULL) violation(NULL, "returned %d", st);
    begin("feasctrl_init(c, NULL) on a used context");
    next = fresh_pair(NULL, 3);
    if ((st = feasctrl_init(&S, NULL)) != FEASCTRL_ERR_NULL) violation(NULL, "returned %d", st);
    check_refusing(&S, FEASCTRL_ERR_NOT_INITIALISED, 0); /* documented: *c is left uninitialised */
    init_checked(&S, &cfg, "S");
    init_checked(&T, &cfg, "T");
    S_has_u = 0;
    after(next);
    begin("feasctrl_default_config(NULL), feasctrl_u_max(NULL), feasctrl_nominal_alpha(NULL), feasctrl_get_alpha(c, NULL)");
    feasctrl_default_config(NULL);
    feasctrl_u_max(NULL);
    feasctrl_nominal_alpha(NULL);
    feasctrl_get_alpha(&S, NULL);
    feasctrl_get_alpha(NULL, a);
    for (st = 0; st < NA; ++st)
        if (a[st] != 0) { violation(NULL, "feasctrl_get_alpha(NULL, a) left alpha[%d] = %g", st, (double)a[st]); break; }
    begin("feasctrl_last_qp with NULLs");
    next = fresh_pair(NULL, 3);
    if ((st = feasctrl_last_qp(NULL, A, b, a)) != FEASCTRL_ERR_NULL) violation(NULL, "last_qp(NULL) returned %d", st);
    if ((st = feasctrl_last_qp(&S, NULL, NULL, NULL)) != FEASCTRL_OK) violation(NULL, "last_qp(c, NULL, NULL, NULL) returned %d", st);
    after(next);
    begin("feasctrl_desired with NULLs");
    if ((st = feasctrl_desired(NULL, 0, y, y, y)) != FEASCTRL_ERR_NULL) violation(NULL, "desired(NULL) returned %d", st);
    if ((st = feasctrl_desired(&S, 0, NULL, NULL, NULL)) != FEASCTRL_OK) violation(NULL, "desired(c, NULLs) returned %d", st);
    if ((st = feasctrl_desired(&S, (real)NAN, y, y, y)) != FEASCTRL_ERR_BAD_TIME) violation(NULL, "desired(t = NaN) returned %d", st);
    begin("feasctrl_width with NULLs");
    feasctrl_last_qp(&S, A, b, NULL);
    if ((st = feasctrl_width(NULL, A, b, NR, NULL, &w, mu, NULL)) != FEASCTRL_ERR_NULL) violation(NULL, "width(c = NULL) returned %d", st);
    if ((st = feasctrl_width(&S, NULL, b, NR, NULL, &w, mu, NULL)) != FEASCTRL_ERR_NULL) violation(NULL, "width(A = NULL) returned %d", st);
    if ((st = feasctrl_width(&S, A, NULL, NR, NULL, &w, mu, NULL)) != FEASCTRL_ERR_NULL) violation(NULL, "width(b = NULL) returned %d", st);
    if ((st = feasctrl_width(&S, A, b, NR, NULL, NULL, mu, NULL)) != FEASCTRL_ERR_NULL) violation(NULL, "width(width = NULL) returned %d", st);
    if ((st = feasctrl_width(&S, A, b, NR, NULL, &w, NULL, NULL)) < 0) violation(NULL, "width(mu, iters NULL) returned %d", st);
    next = fresh_pair(NULL, 3);
    after(next);
}

/* ---- feasctrl_width and the status messages ------------------------------------ */

static void run_width_and_messages(void) {
    real A[NR * NY], b[NR], w = 0, w2 = 0, mu[NY], sc[NR];
    int bad_n[5] = {0, -1, NR + 1, INT_MIN, INT_MAX};
    const real nonfinite[3] = {(real)NAN, (real)INFINITY, (real)-INFINITY};
    int k, i, j, st, it, next;
    category("feasctrl_width: bad rows");
    for (k = 0; k < 5; ++k) {
        next = fresh_pair(NULL, 3);
        feasctrl_last_qp(&S, A, b, NULL);
        begin("nrows = %d", bad_n[k]);
        st = feasctrl_width(&S, A, b, bad_n[k], NULL, &w, mu, &it);
        if (st != FEASCTRL_ERR_BAD_CONFIG) violation(NULL, "returned %d, want -4", st);
        after(next); /* the utility leaves the controller state alone */
    }
    /* NaN/Inf in A, b or the scales: refused (FEASCTRL_ERR_BAD_CONFIG), the controller untouched */
    for (k = 0; k < 9; ++k)
        for (i = 0; i < NR; i += 3) {
            const char *where = k < 3 ? "A" : k < 6 ? "b" : "scales";
            next = fresh_pair(NULL, 3);
            feasctrl_last_qp(&S, A, b, NULL);
            for (j = 0; j < NR; ++j) sc[j] = 1;
            if (k < 3) A[i * NY + (i % NY)] = nonfinite[k];
            else if (k < 6) b[i] = nonfinite[k - 3];
            else sc[i] = nonfinite[k - 6];
            begin("%s[%d] = %g (scales %s)", where, i, (double)nonfinite[k % 3], (k < 6 && (i & 1)) ? "NULL" : "1");
            it = -1;
            st = feasctrl_width(&S, A, b, NR, (k < 6 && (i & 1)) ? NULL : sc, &w, mu, &it);
            if (st != FEASCTRL_ERR_BAD_CONFIG) violation(NULL, "returned %d (width %g), want -4", st, (double)w);
            after(next);
        }
    category("feasctrl_width: scales");
    next = fresh_pair(NULL, 3);
    feasctrl_last_qp(&S, A, b, NULL);
    for (j = 0; j < NR; ++j) sc[j] = 1;
    begin("scales all 1 = NULL");
    st = feasctrl_width(&S, A, b, NR, NULL, &w, mu, &it);
    if (st < 0 || feasctrl_width(&S, A, b, NR, sc, &w2, mu, &it) < 0 || !same_bits(&w, &w2, sizeof w))
        violation(NULL, "scales of 1 give %.17g, NULL %.17g", (double)w2, (double)w);
    begin("scales = row norms: the Chebyshev radius");
    for (j = 0; j < NR; ++j) {
        double n2 = 0;
        for (i = 0; i < NY; ++i) n2 += (double)A[j * NY + i] * (double)A[j * NY + i];
        sc[j] = (real)sqrt(n2);
    }
    st = feasctrl_width(&S, A, b, NR, sc, &w2, mu, &it);
    if (st < 0 || w2 != w2) violation(NULL, "returned %d, width %g", st, (double)w2);
    else {
        /* the centre mu is inside every row by the radius: (b_j - A_j mu) / |A_j| >= w (to rounding) */
        for (j = 0; j < NR; ++j) {
            double r = b[j];
            for (i = 0; i < NY; ++i) r -= (double)A[j * NY + i] * (double)mu[i];
            if (sc[j] > 0 && r / sc[j] < (double)w2 - 1e-7 * (1 + fabs((double)w2)))
                violation(NULL, "row %d: slack/norm %.17g < radius %.17g", j, r / sc[j], (double)w2);
        }
    }
    /* zero, negative or subnormal scales are not documented: a refusal or a number, never NaN with OK */
    {
        const real odd[4] = {0, (real)-0.0, -1, (real)4.9406564584124654e-324};
        for (k = 0; k < 4; ++k) {
            for (j = 0; j < NR; ++j) sc[j] = 1;
            sc[1] = odd[k];
            begin("scales[1] = %g", (double)odd[k]);
            w = 0;
            st = feasctrl_width(&S, A, b, NR, sc, &w, mu, &it);
            if (st != FEASCTRL_OK && st != FEASCTRL_WARN_WIDTH_INACCURATE && st != FEASCTRL_ERR_BAD_CONFIG)
                violation(NULL, "returned %d", st);
            else if (st >= 0 && w != w) violation(NULL, "status %d with a NaN width", st);
            if (verbose) printf("scales[1] = %g: status %d, width %g\n", (double)odd[k], st, (double)w);
        }
    }
    after(next);
    /* the utility needs no initialisation: an uninitialised context works */
    begin("feasctrl_width on an uninitialised context");
    memset(&W, 0xa5, sizeof W);
    feasctrl_last_qp(&T, A, b, NULL);
    st = feasctrl_width(&W, A, b, NR, NULL, &w, mu, &it);
    if (st < 0) violation(NULL, "returned %d", st);

    category("feasctrl_status_message");
    for (k = -70; k <= 70; ++k) {
        const char *m = feasctrl_status_message(k);
        begin("status %d", k);
        if (!m || !*m) { violation(NULL, "NULL or empty message"); continue; }
        if (known_status(k) == (strcmp(m, "unknown status code") == 0)) violation(NULL, "message '%s'", m);
    }
    begin("status INT_MIN, INT_MAX");
    if (strcmp(feasctrl_status_message(INT_MIN), "unknown status code") != 0 ||
        strcmp(feasctrl_status_message(INT_MAX), "unknown status code") != 0)
        violation(NULL, "INT_MIN/INT_MAX not unknown");
}

/* ---- uninitialised and corrupted contexts -------------------------------------- */

static void run_uninitialised(void) {
    int k, next;
    category("uninitialised context");
    for (k = 0; k < 12; ++k) {
        size_t i;
        next = fresh_pair(NULL, 0);
        if (k == 0) { memset(&S, 0, sizeof S); begin("all zero bytes"); }
        else if (k == 1) { memset(&S, 0xff, sizeof S); begin("all 0xff bytes"); }
        else {
            for (i = 0; i < sizeof S; ++i) ((unsigned char *)&S)[i] = (unsigned char)(rnd() >> 56);
            begin("random bytes (%d)", k - 1);
        }
        check_refusing(&S, FEASCTRL_ERR_NOT_INITIALISED, 0);
        init_checked(&S, NULL, "S");
        init_checked(&T, NULL, "T");
        S_has_u = 0;
        after(next);
    }
    /* random bytes that happen to carry the head guard (a half-written context) */
    for (k = 0; k < 4; ++k) {
        size_t i;
        unsigned long head;
        next = fresh_pair(NULL, 1);
        memcpy(&head, (unsigned char *)&T + offsetof(feasctrl_t, guard_head), sizeof head);
        for (i = 0; i < sizeof S; ++i) ((unsigned char *)&S)[i] = (unsigned char)(rnd() >> 56);
        memcpy((unsigned char *)&S + offsetof(feasctrl_t, guard_head), &head, sizeof head);
        if (k >= 2) /* and the tail guard too */
            memcpy((unsigned char *)&S + offsetof(feasctrl_t, guard_tail), (unsigned char *)&T + offsetof(feasctrl_t, guard_tail),
                   sizeof head);
        begin("random bytes with the head guard%s (%d)", k >= 2 ? " and the tail guard" : "", k);
        check_refusing(&S, FEASCTRL_ERR_CORRUPTED, 0);
        init_checked(&S, NULL, "S");
        init_checked(&T, NULL, "T");
        S_has_u = 0;
        after(next);
    }
}

typedef enum { R_HEAD, R_PARAM, R_DIGEST, R_SCRATCH } region_t;

static const char *field_of(size_t off) {
#define F(f) if (off - offsetof(feasctrl_t, f) < sizeof(((feasctrl_t *)0)->f) && off + 1 > offsetof(feasctrl_t, f)) return #f;
    F(guard_head) F(alpha) F(alpha_gait) F(omega_star) F(enable_reset) F(infeasible_policy) F(reset_budget) F(stance)
    F(u_max) F(param_check)
    F(qp_digest) F(sqp_digest)
    F(have_u_last) F(u_last) F(u_last_check) F(qp) F(qp_sqp) F(work) F(guard_tail)
#undef F
    return "padding";
}

static region_t region_of(size_t off) {
    const char *f = field_of(off);
    if (strcmp(f, "guard_head") == 0) return R_HEAD;
    if (strcmp(f, "alpha") == 0 || strcmp(f, "alpha_gait") == 0 || strcmp(f, "omega_star") == 0 || strcmp(f, "enable_reset") == 0 ||
        strcmp(f, "infeasible_policy") == 0 || strcmp(f, "reset_budget") == 0 || strcmp(f, "stance") == 0 ||
        strcmp(f, "u_max") == 0 ||
        strcmp(f, "param_check") == 0 || strcmp(f, "guard_tail") == 0)
        return R_PARAM;
    /* the last torque: an input of the next tick's torque-rate term, checked like the parameters */
    if (strcmp(f, "have_u_last") == 0 || strcmp(f, "u_last") == 0 || strcmp(f, "u_last_check") == 0) return R_PARAM;
    if (strcmp(f, "qp_digest") == 0 || strcmp(f, "sqp_digest") == 0) return R_DIGEST;
    return R_SCRATCH; /* work, padding */
}

/* The warm start the next tick's exact active-set solve begins from (work.qp_z,
 * qp_y, have_qp, qp_relaxed_last): damage there may change the path to the QP's
 * solution, not the solution itself. */
static int in_warm_start(size_t off) {
#define W_(f) (off >= offsetof(feasctrl_t, work.f) && off < offsetof(feasctrl_t, work.f) + sizeof(((feasctrl_t *)0)->work.f))
    /* the QP's warm start, and the width LP's (its last optimal basis, validated before use) */
    return W_(qp_z) || W_(qp_y) || W_(have_qp) || W_(qp_relaxed_last) || W_(lp.warm_basis) || W_(lp.warm_n) ||
           W_(lp.warm_m);
#undef W_
}

/* A valid tick on S and T after S's warm start was damaged: the same status and
 * the same torque to 1e-9 u_max (the QP is solved exactly), not the same bits. */
static void warm_tick(real t, const real *x, const char *when) {
    real uS[NU], uT[NU];
    feasctrl_info_t iS, iT;
    char what[160];
    int sS, sT, i;
    poison_u(uS);
    sS = feasctrl_step(&S, t, x, uS, &iS);
    sT = feasctrl_step(&T, t, x, uT, &iT);
    if (sS == FEASCTRL_ERR_CORRUPTED || sT == FEASCTRL_ERR_CORRUPTED) {
        violation(NULL, "%s: ERR_CORRUPTED on an undamaged context (status %d, twin %d)", when, sS, sT);
        return;
    }
    if (sS != sT || iS.status != sS) violation(NULL, "%s: status %d, twin %d", when, sS, sT);
    if (!torque_ok(uS, what, sizeof what)) violation(NULL, "%s: %s", when, what);
    for (i = 0; i < NU; ++i)
        if (!(fabs(uS[i] - uT[i]) <= 1e-9 * u_max[i]))
            violation(NULL, "%s: u[%d] = %.17g, twin %.17g", when, i, (double)uS[i], (double)uT[i]);
    if (sS >= 0) remember(uS);
}

/* Flip one byte of S (xor mask) after a history, then check the next tick. */
static void flip_case(size_t off, unsigned char mask) {
    int next = fresh_pair(NULL, 2);
    region_t r = region_of(off);
    ((unsigned char *)&S)[off] ^= mask;
    begin("byte %lu (%s) ^= 0x%02x", (unsigned long)off, field_of(off), mask);
    if (r == R_HEAD || r == R_PARAM) {
        /* detected, refused until re-initialised */
        int want = r == R_HEAD ? FEASCTRL_ERR_NOT_INITIALISED : FEASCTRL_ERR_CORRUPTED;
        int want2 = r == R_HEAD ? FEASCTRL_ERR_CORRUPTED : 0;
        int st;
        real u[NU];
        feasctrl_info_t info;
        poison_u(u);
        st = feasctrl_step(&S, tick_t[next], tick_x[next], u, &info);
        /* B1 (fixed): every byte of omega*, and of u_max, is in the checksum now */
        if (st != want && !(want2 && st == want2)) violation(NULL, "status %d (%s), want %d", st, status_name(st), want);
        else {
            check_refusing(&S, st, 0);
            if (!same_bits(u, zero_u, sizeof u)) violation(NULL, "torque not zero");
        }
        init_checked(&S, NULL, "S");
        init_checked(&T, NULL, "T");
        S_has_u = 0;
        after(next);
    } else if (r == R_DIGEST) {
        /* A digest is compared only when its solver runs (the tick's OSQP runs on the
         * first tick and when the warm active set fails; the SQP's only in a reset):
         * each next tick is the twin's, or ERR_CORRUPTED with a zero torque. */
        S_digest_flipped = 1;
        after(next);
        if (strcmp(field_of(off), "sqp_digest") == 0) {
            /* the reset's solver runs in feasctrl_reset_solve: there it must be caught */
            real a[NA];
            feasctrl_reset_info_t ri;
            int st = feasctrl_reset_solve(&S, tick_t[next + 2], tick_x[next + 2], a, &ri);
            if (st != FEASCTRL_ERR_CORRUPTED) violation(NULL, "feasctrl_reset_solve returned %d, want -3", st);
        }
    } else if (in_warm_start(off)) {
        warm_tick(tick_t[next], tick_x[next], "next valid tick");
        warm_tick(tick_t[next + 1], tick_x[next + 1], "second valid tick");
    } else {
        /* scratch: not the parameters; the next ticks are unchanged */
        after(next);
    }
}

static void run_corrupted(int stride) {
    size_t off, n = sizeof(feasctrl_t);
    size_t qp0 = offsetof(feasctrl_t, qp), qp1 = offsetof(feasctrl_t, qp_sqp) + sizeof(((feasctrl_t *)0)->qp_sqp);
    const unsigned char masks[3] = {0x01, 0x80, 0xff};
    int m, next;
    long flips = 0;
    category("corrupted context: byte flips outside the OSQP workspace");
    for (off = 0; off < n; ++off) {
        region_t r;
        if (off >= qp0 && off < qp1) continue; /* the two OSQP workspaces: --workspace-sweep */
        r = region_of(off);
        if (r == R_SCRATCH && (off % (size_t)stride) != 0) continue;
        for (m = 0; m < 3; ++m) {
            if (r == R_SCRATCH && m != 2) continue;
            flip_case(off, masks[m]);
            flips++;
        }
    }
    printf("corrupted: %ld byte flips (guards, parameters, checksum, digests, u_last: every byte, masks 0x01 0x80 0xff; "
           "scratch: every %d-th byte, mask 0xff)\n",
           flips, stride);

    category("corrupted context: guard words overwritten");
    {
        const size_t where[3] = {offsetof(feasctrl_t, guard_head), offsetof(feasctrl_t, guard_tail),
                                 offsetof(feasctrl_t, param_check)};
        const char *name[3] = {"guard_head", "guard_tail", "param_check"};
        const unsigned long vals[4] = {0UL, ~0UL, 0x46454153UL ^ 1UL, 0x4354524cUL};
        int w, v;
        for (w = 0; w < 3; ++w)
            for (v = 0; v < 4; ++v) {
                unsigned long old;
                next = fresh_pair(NULL, 2);
                memcpy(&old, (unsigned char *)&S + where[w], sizeof old);
                if (old == vals[v]) continue;
                memcpy((unsigned char *)&S + where[w], &vals[v], sizeof old);
                begin("%s = 0x%lx", name[w], vals[v]);
                check_refusing(&S, w == 0 ? FEASCTRL_ERR_NOT_INITIALISED : FEASCTRL_ERR_CORRUPTED,
                               w == 0 ? FEASCTRL_ERR_CORRUPTED : 0);
                init_checked(&S, NULL, "S");
                init_checked(&T, NULL, "T");
                S_has_u = 0;
                after(next);
            }
    }

    category("copied context (memcpy of a used feasctrl_t)");
    {
        /* feasctrl.h: "never copy or move an initialised context ... a copy is refused
         * with FEASCTRL_ERR_CORRUPTED" (B3, fixed). The copy must refuse every call, with a
         * zero torque, and stepping it must leave the original exactly as its twin. */
        real u[NU], A[NR * NY], y[NY], a[NA];
        feasctrl_info_t info;
        int st, far, rep;
        for (rep = 0; rep < 2; ++rep) {
            next = fresh_pair(NULL, 3);
            far = (next + n_ticks / 2) % n_ticks;
            memcpy(&W, &S, sizeof W);
            begin(rep ? "copy of a context, stepped twice; then the original" : "copy stepped at another state, then the original");
            poison_u(u);
            st = feasctrl_step(&W, tick_t[far], tick_x[far], u, &info);
            if (st != FEASCTRL_ERR_CORRUPTED) violation(NULL, "the copy's tick returned %d, want -3", st);
            else if (!same_bits(u, zero_u, sizeof u) || info.status != st) violation(NULL, "the copy's torque is not zero");
            if (rep) {
                st = feasctrl_step(&W, tick_t[far], tick_x[far], u, &info);
                if (st != FEASCTRL_ERR_CORRUPTED) violation(NULL, "the copy's second tick returned %d", st);
            }
            if ((st = feasctrl_last_qp(&W, A, NULL, NULL)) != FEASCTRL_ERR_CORRUPTED) violation(NULL, "copy: last_qp %d", st);
            if ((st = feasctrl_desired(&W, 0, y, NULL, NULL)) != FEASCTRL_ERR_CORRUPTED) violation(NULL, "copy: desired %d", st);
            feasctrl_get_alpha(&W, a);
            for (st = 0; st < NA; ++st)
                if (a[st] != 0) { violation(NULL, "copy: get_alpha gave alpha[%d] = %g", st, (double)a[st]); break; }
            after(next);
        }
        /* the copy is usable again once initialised where it lives */
        begin("the copy re-initialised");
        init_checked(&W, NULL, "W");
        poison_u(u);
        st = feasctrl_step(&W, tick_t[10], tick_x[10], u, &info);
        if (st < 0) violation(NULL, "re-initialised copy: status %d", st);
    }
}

/* ---- configurations -------------------------------------------------------------- */

static void bad_config_case(const feasctrl_config_t *bad) {
    int st, next = fresh_pair(NULL, 3);
    /* on a used context: refused, and the context is left uninitialised */
    st = feasctrl_init(&S, bad);
    if (st != FEASCTRL_ERR_BAD_CONFIG) {
        violation(NULL, "feasctrl_init returned %d, want -4", st);
    } else {
        check_refusing(&S, FEASCTRL_ERR_NOT_INITIALISED, 0);
    }
    /* on a fresh scratch context */
    memset(&W, 0x5a, sizeof W);
    st = feasctrl_init(&W, bad);
    if (st != FEASCTRL_ERR_BAD_CONFIG) violation(NULL, "feasctrl_init(fresh) returned %d, want -4", st);
    else check_refusing(&W, FEASCTRL_ERR_NOT_INITIALISED, 0);
    init_checked(&S, NULL, "S");
    init_checked(&T, NULL, "T");
    S_has_u = 0;
    after(next);
}

static void run_config(void) {
    feasctrl_config_t cfg;
    real alpha[NA], nominal[NA];
    const real bad_omega[] = {(real)-1,
                              (real)-1e-300,
                              (real)-4.9406564584124654e-324,
                              (real)-INFINITY,
                              (real)INFINITY,
                              (real)-DBL_MAX,
                              (real)-70};
    const real ok_omega[] = {(real)NAN, bits_to_real(0xfff8000000000000ULL), 0, (real)-0.0, (real)DBL_MAX,
                             (real)4.9406564584124654e-324, 1e-300, 70, 1e6};
    const int bad_reset[] = {2, -1, 3, 0x100, INT_MAX, INT_MIN};
    const int bad_policy[] = {2, -1, INT_MAX, INT_MIN};
    const real bad_alpha[3] = {(real)NAN, (real)INFINITY, (real)-INFINITY};
    int i, k, st;

    feasctrl_nominal_alpha(nominal);
    category("bad config: omega*");
    for (k = 0; k < (int)(sizeof bad_omega / sizeof bad_omega[0]); ++k) {
        feasctrl_default_config(&cfg);
        cfg.omega_star = bad_omega[k];
        begin("omega* = %.17g", (double)bad_omega[k]);
        bad_config_case(&cfg);
    }
    category("bad config: enable_reset");
    for (k = 0; k < (int)(sizeof bad_reset / sizeof bad_reset[0]); ++k) {
        feasctrl_default_config(&cfg);
        cfg.enable_reset = bad_reset[k];
        begin("enable_reset = %d", bad_reset[k]);
        bad_config_case(&cfg);
    }
    category("bad config: infeasible_policy");
    for (k = 0; k < (int)(sizeof bad_policy / sizeof bad_policy[0]); ++k) {
        feasctrl_default_config(&cfg);
        cfg.infeasible_policy = bad_policy[k];
        begin("infeasible_policy = %d", bad_policy[k]);
        bad_config_case(&cfg);
    }
    category("bad config: alpha0 NaN/Inf");
    for (i = 0; i < NA; ++i)
        for (k = 0; k < 3; ++k) {
            feasctrl_default_config(&cfg);
            memcpy(alpha, nominal, sizeof alpha);
            alpha[i] = bad_alpha[k];
            cfg.alpha0 = alpha;
            begin("alpha0[%d] = %g", i, (double)bad_alpha[k]);
            bad_config_case(&cfg);
        }
    category("bad config: alpha0 beyond 1e6");
    {
        const real big[5] = {(real)nextafter(1e6, INFINITY), (real)-nextafter(1e6, INFINITY), (real)1e300, (real)-DBL_MAX,
                             (real)DBL_MAX};
        for (k = 0; k < 5; ++k)
            for (i = 0; i < NA; i += (k == 0 ? 1 : NA)) {
                feasctrl_default_config(&cfg);
                memcpy(alpha, nominal, sizeof alpha);
                alpha[i] = big[k];
                cfg.alpha0 = alpha;
                begin("alpha0[%d] = %.17g", i, (double)big[k]);
                bad_config_case(&cfg);
            }
    }
    category("bad config: u_max");
    {
        const real bad_um[7] = {(real)NAN, (real)INFINITY, (real)-INFINITY, 0, (real)-0.0, -1,
                                (real)-4.9406564584124654e-324};
        real um[NU];
        for (i = 0; i < NU; ++i)
            for (k = 0; k < 7; ++k) {
                feasctrl_default_config(&cfg);
                memcpy(um, u_max, sizeof um);
                um[i] = bad_um[k];
                cfg.u_max = um;
                begin("u_max[%d] = %g", i, (double)bad_um[k]);
                bad_config_case(&cfg);
            }
    }
    category("bad config: several fields");
    feasctrl_default_config(&cfg);
    memcpy(alpha, nominal, sizeof alpha);
    alpha[0] = (real)NAN;
    cfg.alpha0 = alpha;
    cfg.omega_star = (real)-INFINITY;
    cfg.enable_reset = 7;
    begin("alpha0 NaN, omega* -Inf, enable_reset 7");
    bad_config_case(&cfg);

    category("edge config (valid)");
    for (k = 0; k < (int)(sizeof ok_omega / sizeof ok_omega[0]); ++k)
        for (i = 0; i < 2; ++i) {
            int next;
            feasctrl_default_config(&cfg);
            cfg.omega_star = ok_omega[k];
            cfg.enable_reset = i;
            begin("omega* = %.17g, enable_reset = %d", (double)ok_omega[k], i);
            st = feasctrl_init(&S, &cfg);
            if (st != FEASCTRL_OK) { violation(NULL, "feasctrl_init returned %d", st); continue; }
            st = feasctrl_init(&T, &cfg);
            S_has_u = 0;
            next = hist_next;
            hist_next = (hist_next + 7) % (n_ticks - 8);
            twin_tick(tick_t[next], tick_x[next], "first tick");
            after(next + 1);
            {
                real u[NU];
                feasctrl_info_t info;
                poison_u(u);
                st = feasctrl_step(&S, tick_t[next + 3], tick_x[next + 3], u, &info);
                if (st < 0) violation(NULL, "tick status %d", st);
            }
        }
    /* alpha0 at the limit (|alpha0_i| <= 1e6 is accepted) or tiny: accepted, documented statuses */
    for (k = 0; k < 4; ++k) {
        const real mag[4] = {(real)1e6, (real)-1e6, (real)4.9406564584124654e-324, 0};
        real u[NU];
        feasctrl_info_t info;
        char what[160];
        int t;
        feasctrl_default_config(&cfg);
        for (i = 0; i < NA; ++i) alpha[i] = mag[k];
        cfg.alpha0 = alpha;
        cfg.enable_reset = k & 1;
        begin("every alpha0[i] = %g, enable_reset %d", (double)mag[k], k & 1);
        st = feasctrl_init(&W, &cfg);
        if (st != FEASCTRL_OK) { violation(NULL, "feasctrl_init returned %d", st); continue; }
        for (t = 0; t < 5; ++t) {
            poison_u(u);
            st = feasctrl_step(&W, tick_t[40 * t], tick_x[40 * t], u, &info);
            if (!known_status(st) || info.status != st) violation(NULL, "status %d, info.status %d", st, info.status);
            if (!torque_ok(u, what, sizeof what)) violation(NULL, "%s", what);
        }
    }

    /* u_max of the caller's (valid: finite and > 0): every torque within it, the safe torque too */
    category("edge config: u_max (valid)");
    {
        const real scale[5] = {(real)0.5, (real)1e-3, (real)4.9406564584124654e-324, (real)2, (real)1e300};
        real um[NU], u[NU], x[NX], robot_um[NU];
        feasctrl_info_t info;
        int t;
        for (k = 0; k < 5; ++k) {
            feasctrl_default_config(&cfg);
            cfg.enable_reset = k & 1;
            for (i = 0; i < NU; ++i) um[i] = k == 2 ? scale[k] : u_max[i] * scale[k];
            cfg.u_max = um;
            begin("u_max = %g x the robot's, enable_reset %d", (double)scale[k], k & 1);
            st = feasctrl_init(&W, &cfg);
            if (st != FEASCTRL_OK) { violation(NULL, "feasctrl_init returned %d", st); continue; }
            for (i = 0; i < NU; ++i) um[i] = (real)NAN;  /* the library keeps its own copy */
            for (i = 0; i < NU; ++i) um[i] = k == 2 ? scale[k] : u_max[i] * scale[k];
            for (t = 0; t < 6; ++t) {
                int j = (37 * t + 5 * k) % n_ticks;
                poison_u(u);
                memcpy(x, tick_x[j], sizeof x);
                if (t == 4) x[1] = (real)NAN; /* an error tick: the safe torque, within this u_max */
                st = feasctrl_step(&W, tick_t[j], x, u, &info);
                if (!known_status(st) || info.status != st) violation(NULL, "status %d, info.status %d", st, info.status);
                if (t == 4 && st != FEASCTRL_ERR_BAD_STATE) violation(NULL, "NaN state gave %d", st);
                if (t != 4 && st == FEASCTRL_ERR_CORRUPTED) violation(NULL, "ERR_CORRUPTED on an undamaged context");
                for (i = 0; i < NU; ++i)
                    if (!is_finite(u[i]) || u[i] > um[i] || u[i] < -um[i])
                        violation(NULL, "tick %d, status %d: u[%d] = %g beyond the configured %g", t, st, i, (double)u[i],
                                  (double)um[i]);
            }
            feasctrl_u_max(robot_um);
            if (!same_bits(robot_um, u_max, sizeof robot_um)) violation(NULL, "feasctrl_u_max() changed");
        }
    }
}

/* ---- errors after the model was evaluated ----------------------------------------- */

static void run_late_errors(void) {
    int k, next;
    real safe[NU];
    feasctrl_config_t cfg;
    real alpha[NA];

    category("singular J_y");
    for (k = 0; k < n_sing; ++k) {
        next = fresh_pair(NULL, 3);
        begin("singular state %d (t = %g)", k, (double)sing_t[k]);
        safe_torque_of_S(safe);
        bad_tick(&S, sing_t[k], sing_x[k], 1, 1, FEASCTRL_ERR_SINGULAR, 0, safe);
        after(next);
    }
    if (n_sing == 0) printf("note: the data has no singular states\n");

    /* Extreme but accepted trajectories: one output's top coefficient at +-1e6 (the
     * largest |alpha0_i| init accepts) puts y^d far away after t = 0; the QP may fail
     * there (ERR_QP_FAILED) after the rows were built. Every tick: a documented status,
     * a bounded torque; an error tick: the safe torque and feasctrl_last_qp still the
     * last successful tick's rows (B2, fixed). */
    category("extreme trajectories (a top coefficient at +-1e6)");
    {
        const int deg = NA / NY - 1;
        int o, sg, j, n_err = 0, n_ok = 0;
        for (o = 0; o < NY; ++o)
            for (sg = 0; sg < 2; ++sg) {
                feasctrl_default_config(&cfg);
                cfg.enable_reset = 0;
                feasctrl_nominal_alpha(alpha);
                alpha[o * (deg + 1) + deg] = sg ? (real)-1e6 : (real)1e6;
                cfg.alpha0 = alpha;
                init_checked(&S, &cfg, "S");
                S_has_u = 0;
                begin("output %d, top coefficient %g: ticks at x0 over the step", o, (double)alpha[o * (deg + 1) + deg]);
                for (j = 0; j <= 12; ++j) {
                    real u[NU], A0[NR * NY], b0[NR], A1[NR * NY], b1[NR];
                    feasctrl_info_t info;
                    char what[160];
                    int st, q0, q1;
                    const real t = (real)j / 12 * feasctrl_t_max();
                    q0 = feasctrl_last_qp(&S, A0, b0, NULL);
                    safe_torque_of_S(safe);
                    poison_u(u);
                    st = feasctrl_step(&S, t, x0, u, &info);
                    if (!known_status(st) || info.status != st) violation(NULL, "t = %g: status %d, info %d", (double)t, st, info.status);
                    if (!torque_ok(u, what, sizeof what)) violation(NULL, "t = %g: %s", (double)t, what);
                    if (st >= 0) { remember(u); n_ok++; continue; }
                    n_err++;
                    if (st == FEASCTRL_ERR_CORRUPTED) { violation(NULL, "t = %g: ERR_CORRUPTED on an undamaged context", (double)t); continue; }
                    if (!same_bits(u, safe, sizeof u)) violation(NULL, "t = %g: status %d: u is not the safe torque", (double)t, st);
                    q1 = feasctrl_last_qp(&S, A1, b1, NULL);
                    if (q0 == FEASCTRL_OK && q1 != FEASCTRL_OK)
                        violation(NULL,
                                  "t = %g: after status %d feasctrl_last_qp returns %d", (double)t, st, q1);
                    else if (q0 != q1 || (q0 == FEASCTRL_OK && (!same_bits(A0, A1, sizeof A0) || !same_bits(b0, b1, sizeof b0))))
                        violation(NULL, "t = %g: status %d changed feasctrl_last_qp (%d -> %d)", (double)t, st, q0, q1);
                }
            }
        printf("extreme trajectories: %d ticks succeeded, %d errors\n", n_ok, n_err);
    }

    category("QP failure (ERR_QP_FAILED)");
    if (!have_qpf) {
        printf("note: the data has no QP-failure case\n");
        return;
    }
    feasctrl_default_config(&cfg);
    cfg.enable_reset = 0;
    feasctrl_nominal_alpha(alpha);
    alpha[qpf_index] = qpf_value;
    cfg.alpha0 = alpha;
    init_checked(&S, &cfg, "S");
    init_checked(&T, &cfg, "T");
    S_has_u = 0;
    begin("alpha0[%d] = %g: ticks at t = %g, %g, then the failing %g, then %g", qpf_index, (double)qpf_value,
          (double)qpf_t[0], (double)qpf_t[1], (double)qpf_t[2], (double)qpf_t[3]);
    twin_tick(qpf_t[0], x0, "history tick 1");
    twin_tick(qpf_t[1], x0, "history tick 2");
    {
        real u[NU], uS[NU], uT[NU];
        feasctrl_info_t info, iS, iT;
        real A0[NR * NY], b0[NR], A1[NR * NY], b1[NR];
        int st, sS, sT, i;
        char what[160];
        feasctrl_last_qp(&S, A0, b0, NULL);
        safe_torque_of_S(safe);
        poison_u(u);
        st = feasctrl_step(&S, qpf_t[2], x0, u, &info);
        if (st != FEASCTRL_ERR_QP_FAILED) {
            printf("note: the QP-failure case gives status %d in this build (the data's library gave -8)\n", st);
            if (!known_status(st) || info.status != st || !torque_ok(u, what, sizeof what)) violation(NULL, "status %d", st);
            return;
        }
        if (!same_bits(u, safe, sizeof u)) violation(NULL, "u is not the safe torque");
        if (info.status != st) violation(NULL, "info.status %d", info.status);
        if (feasctrl_last_qp(&S, A1, b1, NULL) != FEASCTRL_OK)
            violation(NULL, "ERR_QP_FAILED: feasctrl_last_qp returns %d",
                      feasctrl_last_qp(&S, A1, b1, NULL));
        else if (!same_bits(A0, A1, sizeof A0) || !same_bits(b0, b1, sizeof b0))
            violation(NULL, "ERR_QP_FAILED: last_qp b[0] was %g, now %g", (double)b0[0], (double)b1[0]);
        /* README: OSQP is cold-started after -8, so the next tick may differ from
         * the twin's in its iterations, but not in its answer (the QP is solved exactly). */
        sS = feasctrl_step(&S, qpf_t[3], x0, uS, &iS);
        sT = feasctrl_step(&T, qpf_t[3], x0, uT, &iT);
        if (sS != sT) violation(NULL, "next tick status %d, twin %d", sS, sT);
        for (i = 0; i < NU; ++i)
            if (!(fabs(uS[i] - uT[i]) <= 1e-9 * u_max[i]))
                violation(NULL, "next tick u[%d] = %.17g, twin %.17g", i, (double)uS[i], (double)uT[i]);
        printf("QP failure: next tick qp_iter %d (twin %d), max |u - u_twin| checked to 1e-9 u_max\n", iS.qp_iter, iT.qp_iter);
    }
}

/* ---- the OSQP workspace sweep (forked) -------------------------------------------- */

/* One byte of an embedded OSQP workspace flipped per forked child, right after
 * feasctrl_init, then the call that runs that solver: the first tick (which always
 * runs the tick's OSQP: there is no previous active set yet) or, for the reset's
 * workspace, feasctrl_reset_solve (every SQP iteration runs its OSQP). The child
 * reports one outcome; with list = 1 every byte's outcome is printed
 * ("sweep OFFSET OUTCOME", OFFSET from the start of feasctrl_t) so that the test can
 * hold the bytes the library's digest claims to cover to "detected". */
enum { SW_DETECTED = 10, SW_SAME = 11, SW_CHANGED = 12, SW_INVALID = 13 };

static int sweep_child(int sqp, size_t off, const real *u_ref, int st_ref, const real *a_ref) {
    feasctrl_config_t cfg;
    real u[NU], a[NA];
    feasctrl_info_t info;
    feasctrl_reset_info_t ri;
    int st, i, next = 5;
    alarm(2);
    feasctrl_default_config(&cfg);
    cfg.enable_reset = sqp;
    if (feasctrl_init(&S, &cfg) != FEASCTRL_OK) _exit(2);
    ((unsigned char *)&S)[off] ^= 0xff;
    if (sqp) {
        for (i = 0; i < NA; ++i) a[i] = (real)NAN;
        st = feasctrl_reset_solve(&S, tick_t[next], tick_x[next], a, &ri);
        if (!known_status(st)) _exit(SW_INVALID);
        if (st == FEASCTRL_ERR_CORRUPTED) _exit(SW_DETECTED);
        if (st == st_ref && same_bits(a, a_ref, sizeof a)) _exit(SW_SAME);
        /* then a tick with the reset enabled: its torque must still be valid */
    }
    poison_u(u);
    st = feasctrl_step(&S, tick_t[next], tick_x[next], u, &info);
    for (i = 0; i < NU; ++i)
        if (!is_finite(u[i]) || u[i] > u_max[i] || u[i] < -u_max[i]) _exit(SW_INVALID);
    if (!known_status(st) || info.status != st) _exit(SW_INVALID);
    if (st == FEASCTRL_ERR_CORRUPTED) _exit(same_bits(u, zero_u, sizeof u) ? SW_DETECTED : SW_INVALID);
    if (!sqp && st == st_ref && same_bits(u, u_ref, sizeof u)) _exit(SW_SAME);
    _exit(SW_CHANGED);
}

static int run_workspace_sweep(int stride, int sqp, int list) {
    size_t ws0 = sqp ? offsetof(feasctrl_t, qp_sqp) : offsetof(feasctrl_t, qp);
    size_t ws1 = ws0 + (sqp ? sizeof(((feasctrl_t *)0)->qp_sqp) : sizeof(((feasctrl_t *)0)->qp)), off;
    long n[6] = {0}; /* detected, same, changed, invalid, crashed, hung */
    real u_ref[NU], a_ref[NA];
    feasctrl_info_t info;
    feasctrl_reset_info_t ri;
    feasctrl_config_t cfg;
    int st_ref, next = 5;
    feasctrl_default_config(&cfg);
    cfg.enable_reset = sqp;
    init_checked(&T, &cfg, "T");
    if (sqp) {
        st_ref = feasctrl_reset_solve(&T, tick_t[next], tick_x[next], a_ref, &ri);
        printf("sweep reference: feasctrl_reset_solve status %d, SQP status %d, %d iterations\n", st_ref, ri.status,
               ri.iterations);
    } else {
        st_ref = feasctrl_step(&T, tick_t[next], tick_x[next], u_ref, &info);
        printf("sweep reference: first tick status %d, qp_iter %d (OSQP ran: %s)\n", st_ref, info.qp_iter,
               info.qp_iter > 0 ? "yes" : "no");
    }
    fflush(stdout);
    for (off = ws0; off < ws1; off += (size_t)stride) {
        pid_t pid = fork();
        int ws, code, k;
        static const char *const name[6] = {"detected", "same", "changed", "invalid", "crash", "hang"};
        if (pid < 0) { perror("fork"); return 2; }
        if (pid == 0) sweep_child(sqp, off, u_ref, st_ref, a_ref);
        if (waitpid(pid, &ws, 0) < 0) { perror("waitpid"); return 2; }
        code = WIFSIGNALED(ws) ? 128 + WTERMSIG(ws) : WEXITSTATUS(ws);
        k = code >= SW_DETECTED && code <= SW_INVALID ? code - SW_DETECTED : code == 128 + SIGALRM ? 5 : 4;
        n[k]++;
        if (list) printf("sweep %lu %s\n", (unsigned long)off, name[k]);
        else if (k >= 3 && verbose) printf("%s (%d): byte %lu of the workspace\n", name[k], code, (unsigned long)(off - ws0));
    }
    printf("workspace sweep (%s): %lu bytes of %lu (every %d-th) flipped one at a time, then %s: "
           "%ld detected, %ld unchanged, %ld changed but valid, %ld invalid torque/status, %ld crashed, %ld hung (> 2 s)\n",
           sqp ? "the reset's OSQP, qp_sqp" : "the tick's OSQP, qp", (unsigned long)((ws1 - ws0 + (size_t)stride - 1) / (size_t)stride),
           (unsigned long)(ws1 - ws0), stride, sqp ? "feasctrl_reset_solve" : "the first tick", n[0], n[1], n[2], n[3], n[4], n[5]);
    return (n[3] || n[4] || n[5]) ? 1 : 0;
}

/* ---- negative controls --------------------------------------------------------------- */

static int run_selftest(const char *kind) {
    feasctrl_config_t cfg;
    real u[NU];
    feasctrl_info_t info;
    int st;
    feasctrl_default_config(&cfg);
    cfg.enable_reset = 0;
    init_checked(&S, &cfg, "S");
    if (strcmp(kind, "oob") == 0) {
        /* x one element short, on the heap: the library reads x[NX - 1] out of bounds */
        real *x = (real *)malloc(sizeof(real) * (NX - 1));
        if (!x) return 2;
        memcpy(x, tick_x[0], sizeof(real) * (NX - 1));
        st = feasctrl_step(&S, tick_t[0], x, u, &info);
        free(x);
    } else if (strcmp(kind, "misaligned") == 0) {
        static unsigned char buf[sizeof(real) * (NX + 1)];
        real *x = (real *)(void *)(buf + 1);
        memcpy(buf + 1, tick_x[0], sizeof(real) * NX);
        st = feasctrl_step(&S, tick_t[0], x, u, &info);
    } else if (strcmp(kind, "uninit") == 0) {
        /* a state never written: valgrind sees the library branch on it */
        real *x = (real *)malloc(sizeof(real) * NX);
        if (!x) return 2;
        st = feasctrl_step(&S, tick_t[0], x, u, &info);
        free(x);
    } else {
        fprintf(stderr, "unknown selftest %s\n", kind);
        return 2;
    }
    printf("selftest %s: the library returned %d and no tool stopped it\n", kind, st);
    return 0;
}

/* ---- main ---------------------------------------------------------------------------- */

int main(int argc, char **argv) {
    int i, random_n = 150, stride = 1, sweep = 0, sweep_stride = 1, sweep_sqp = 0, sweep_list = 0, bad_exit = 0;
    const char *data = NULL, *selftest = NULL;
    for (i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--random") == 0 && i + 1 < argc) random_n = atoi(argv[++i]);
        else if (strcmp(argv[i], "--seed") == 0 && i + 1 < argc) rng_state = strtoull(argv[++i], NULL, 0) | 1ULL;
        else if (strcmp(argv[i], "--flip-stride") == 0 && i + 1 < argc) stride = atoi(argv[++i]);
        else if (strcmp(argv[i], "--workspace-sweep") == 0) {
            sweep = 1;
            if (i + 1 < argc && argv[i + 1][0] != '-') sweep_stride = atoi(argv[++i]);
        } else if (strcmp(argv[i], "--sweep-sqp") == 0) sweep_sqp = 1;
        else if (strcmp(argv[i], "--sweep-list") == 0) sweep_list = 1;
        else if (strcmp(argv[i], "--selftest") == 0 && i + 1 < argc) selftest = argv[++i];
        else if (strcmp(argv[i], "--verbose") == 0) verbose = 1;
        else if (!data && argv[i][0] != '-') data = argv[i];
        else { fprintf(stderr, "unknown argument %s\n", argv[i]); return 2; }
    }
    if (!data || stride < 1 || sweep_stride < 1 || random_n < 0) {
        fprintf(stderr, "usage: %s DATA [--random N] [--seed S] [--flip-stride K] [--workspace-sweep [K] [--sweep-sqp] [--sweep-list]] "
                        "[--selftest oob|misaligned|uninit] [--verbose]\n", argv[0]);
        return 2;
    }
    read_data(data);
    {
        real um[NU];
        feasctrl_u_max(um);
        category("constants");
        begin("u_max");
        if (!same_bits(um, u_max, sizeof um)) violation(NULL, "feasctrl_u_max differs from the spec's");
    }
    if (selftest) return run_selftest(selftest);
    if (sweep) return run_workspace_sweep(sweep_stride, sweep_sqp, sweep_list);

    run_valid();
    run_random(random_n);
    run_bad_state();
    run_bad_time();
    run_null();
    run_width_and_messages();
    run_uninitialised();
    run_corrupted(stride);
    run_config();
    run_late_errors();

    printf("\n%-62s %8s %8s\n", "category", "cases", "failed");
    for (i = 0; i < n_cats; ++i) printf("%-62s %8ld %8ld\n", cats[i].name, cats[i].tried, cats[i].failed);
    for (i = 0; i < N_KNOWN; ++i) {
        int k, masked = 0;
        for (k = 0; known_bugs[i].masked_by && k < N_KNOWN; ++k)
            if (strcmp(known_bugs[k].tag, known_bugs[i].masked_by) == 0 && known_bugs[k].seen) masked = 1;
        if (known_bugs[i].seen) printf("known bug %s: %ld cases (%s)\n", known_bugs[i].tag, known_bugs[i].seen, known_bugs[i].what);
        else if (masked) printf("note: known bug %s not reached: %s masks it\n", known_bugs[i].tag, known_bugs[i].masked_by);
        else {
            printf("FAIL known bug %s no longer reproduces: remove it from known_bugs[] in %s\n", known_bugs[i].tag, __FILE__);
            bad_exit = 1;
        }
    }
    if (n_fail) printf("FAILED: %ld violations\n", n_fail);
    else if (!bad_exit) {
        long cases = 0;
        for (i = 0; i < n_cats; ++i) cases += cats[i].tried;
        /* what was checked, in one line (the table above has the categories) */
        if (N_KNOWN == 0) printf("OK: no violations: %ld cases in %d categories checked, no known bugs listed\n", cases, n_cats);
        else printf("OK: no violations beyond the %d known bugs: %ld cases in %d categories checked\n", N_KNOWN, cases, n_cats);
    }
    return (n_fail || bad_exit) ? 1 : 0;
}
