/*
 * Replay recorded controller inputs through ONE feasctrl_t, in order, and
 * write what every tick returned with full precision. The same source runs
 * bare metal under QEMU (startup.c + semihost.c) and hosted (plat_host.c).
 *
 *   replay SAMPLES OUT [BUDGET]
 *
 * SAMPLES (little-endian, written by firmware/fwtools.py record):
 *   8 bytes "FCSAMP02", uint32 nx, uint32 n, uint32 nu, int32 enable_reset,
 *   double omega_star (NaN: the robot's), nu doubles u_max (all NaN: the
 *   robot's), then n records of (t, x[0..nx-1]) as IEEE-754 doubles.
 *   The older "FCSAMP01" (uint32 nx, uint32 n, the records) means
 *   enable_reset = 0 and the robot's omega* and u_max.
 * OUT (text, one line each):
 *   feasctrl-replay robot=R real=double|float sizeof_ctx=B nx=NX nu=NU nalpha=NA n=N
 *   config enable_reset=E omega_star=default|HEX u_max=default|HEX,..,HEX reset_budget=B
 *   calib insn=I counts=C stack_region=S
 *   tick K STATUS WIDTH U0 .. U{NU-1} STACK COUNTS QP_ITER LP_ITER REFINE_ITER RESET GUARD SQP_STATUS SQP_ITER
 *   alpha K A0 .. A{NA-1}            (after every tick K that reset alpha)
 *   prof K P0 .. P5                  (a PROFILE=1 library only: the timer counts of tick K's
 *                                     phases, feasctrl_profile_read; 0 without a timer)
 *   done ticks=N stack_max=B counts_max=C
 * where WIDTH, U, A and the config's reals are feasctrl_real bit patterns in
 * hex (exact), STACK the bytes of stack feasctrl_step used (0 where not
 * measured), COUNTS the timer counts over the tick (0 where there is no
 * timer), then the tick's OSQP iterations, width-LP pivots, refinement
 * steps, and info.reset, info.guard, info.sqp_status, info.sqp_iter.
 *
 * The context is initialised from feasctrl_default_config() with alpha0 =
 * NULL and the samples' enable_reset, omega_star and u_max: the
 * configuration of the host run that was recorded. BUDGET (a decimal
 * integer >= 0), when given, overrides feasctrl_config_t.reset_budget (the
 * anytime reset: SQP phases per tick; the samples file does not carry it, so
 * the host run must have been recorded with the same value).
 */
#include <stdint.h>
#include <string.h>

#include "feasctrl.h"
#include "fw_platform.h"

static feasctrl_t ctrl; /* caller-owned storage, as firmware would keep it */

#ifdef FEASCTRL_PROFILE
/* The clock a profiling library reads (feasctrl.h): the platform's timer counts, not ns. */
unsigned long long feasctrl_profile_clock(void) { return plat_clock(); }
#endif

/* ---- tiny formatting (no printf: none on the target) ------------------ */

typedef struct {
    char buf[2048]; /* a tick line is about 17 (NU + 1) + 100 characters, an alpha line 17 NA + 20 */
    size_t n;
    int overflow;   /* something did not fit: emit() refuses the line */
} line_t;

static void put_char(line_t *l, char c) {
    if (l->n + 1 < sizeof(l->buf))
        l->buf[l->n++] = c;
    else
        l->overflow = 1;
}

static void put_str(line_t *l, const char *s) {
    while (*s) put_char(l, *s++);
}

static void put_udec(line_t *l, unsigned long v) {
    char tmp[24];
    int k = 0;
    do {
        tmp[k++] = (char)('0' + v % 10);
        v /= 10;
    } while (v && k < (int)sizeof(tmp));
    while (k > 0) put_char(l, tmp[--k]);
}

static void put_dec(line_t *l, long v) {
    if (v < 0) {
        put_str(l, "-");
        put_udec(l, (unsigned long)(-(v + 1)) + 1);
    } else {
        put_udec(l, (unsigned long)v);
    }
}

static void put_hex_bytes(line_t *l, const void *p, size_t size) {
    static const char digits[] = "0123456789abcdef";
    const unsigned char *b = (const unsigned char *)p;
    size_t i;
    uint16_t probe = 1;
    int little = *(const unsigned char *)&probe == 1;
    /* most significant byte first, whatever the byte order */
    for (i = 0; i < size; ++i) {
        unsigned char c = b[little ? size - 1 - i : i];
        put_char(l, digits[c >> 4]);
        put_char(l, digits[c & 15]);
    }
}

static void put_real(line_t *l, feasctrl_real v) {
    put_str(l, " ");
    put_hex_bytes(l, &v, sizeof(v));
}

static int emit(int h, line_t *l) {
    int r;
    l->buf[l->n++] = '\n'; /* put_char always leaves room for it */
    r = l->overflow ? -1 : plat_write(h, l->buf, l->n);
    l->n = 0;
    l->overflow = 0;
    return r;
}

static double le_double(const unsigned char *p) {
    uint64_t bits = 0;
    double v;
    int i;
    for (i = 7; i >= 0; --i) bits = (bits << 8) | p[i];
    memcpy(&v, &bits, sizeof(v));
    return v;
}

static uint32_t le_u32(const unsigned char *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* ---- the replay ------------------------------------------------------------ */

static int fail(const char *what) {
    plat_log(what);
    return 1;
}

/* One tick, bracketed by the platform's measurement. plat_tick_begin() and
 * feasctrl_step() are called from the same function and neither takes stack
 * arguments, so both see the same stack pointer: the depth measured below it
 * is feasctrl_step's (with everything it calls, the C library's included). */
static int tick(feasctrl_real t, const feasctrl_real *x, feasctrl_real *u, feasctrl_info_t *info,
                plat_tick_cost_t *cost) {
    int st;
    plat_tick_begin();
    st = feasctrl_step(&ctrl, t, x, u, info);
    plat_tick_end(cost);
    return st;
}

/* The configuration a samples file carries (FCSAMP02), or FCSAMP01's. */
static int read_config(int in, int v2, feasctrl_config_t *cfg, feasctrl_real *u_max, int *have_omega,
                       int *have_u_max) {
    unsigned char b[8 + 8 * FEASCTRL_NU];
    double v;
    int i, nan = 0;
    feasctrl_default_config(cfg);
    cfg->alpha0 = NULL;
    cfg->enable_reset = 0;
    *have_omega = *have_u_max = 0;
    if (!v2) return 0;
    if (plat_read(in, b, 8) != 0) return -1;
    if (le_u32(b) != FEASCTRL_NU) return -1;
    cfg->enable_reset = (int)(int32_t)le_u32(b + 4); /* feasctrl_init refuses anything but 0/1 */
    if (plat_read(in, b, sizeof(b)) != 0) return -1;
    v = le_double(b);
    if (v == v) {
        cfg->omega_star = (feasctrl_real)v;
        *have_omega = 1;
    }
    for (i = 0; i < FEASCTRL_NU; ++i) {
        v = le_double(b + 8 + 8 * i);
        nan += v != v;
        u_max[i] = (feasctrl_real)v;
    }
    if (nan == 0) {
        cfg->u_max = u_max;
        *have_u_max = 1;
    } else if (nan != FEASCTRL_NU) {
        return -1; /* some bounds given, some not */
    }
    return 0;
}

/* A decimal integer in [0, 1000000]: 0, or -1 for anything else. */
static int parse_budget(const char *s, int *v) {
    long acc = 0;
    if (!*s) return -1;
    for (; *s; ++s) {
        if (*s < '0' || *s > '9') return -1;
        acc = 10 * acc + (*s - '0');
        if (acc > 1000000L) return -1;
    }
    *v = (int)acc;
    return 0;
}

int replay_main(void) {
    char *argv[5];
    unsigned char head[16], rec[8 * (1 + FEASCTRL_NX)];
    feasctrl_config_t cfg;
    feasctrl_real x[FEASCTRL_NX], u[FEASCTRL_NU], u_max[FEASCTRL_NU], alpha[FEASCTRL_NALPHA];
    feasctrl_info_t info;
    plat_tick_cost_t cost;
    unsigned long k, n, stack_max = 0, counts_max = 0, calib_insn = 0, calib_counts;
    int in, out, i, st, v2, have_omega, have_u_max, argc, budget = -1;
    line_t l;

    l.n = 0;
    l.overflow = 0;
    argc = plat_args(argv, 5);
    if (argc != 3 && argc != 4) return fail("usage: replay SAMPLES OUT [BUDGET]");
    if (argc == 4 && parse_budget(argv[3], &budget) != 0)
        return fail("replay: BUDGET must be a decimal integer >= 0");
    in = plat_open(argv[1], 0);
    if (in < 0) return fail("replay: cannot open the samples file");
    if (plat_read(in, head, sizeof(head)) != 0) return fail("replay: the samples file is short");
    v2 = memcmp(head, "FCSAMP02", 8) == 0;
    if (!v2 && memcmp(head, "FCSAMP01", 8) != 0) return fail("replay: not a samples file (magic FCSAMP02)");
    if (le_u32(head + 8) != FEASCTRL_NX) return fail("replay: the samples' nx is not this robot's");
    n = le_u32(head + 12);
    if (read_config(in, v2, &cfg, u_max, &have_omega, &have_u_max) != 0)
        return fail("replay: bad configuration in the samples file (nu, or u_max partly NaN)");
    if (budget >= 0) cfg.reset_budget = budget;
    out = plat_open(argv[2], 1);
    if (out < 0) return fail("replay: cannot open the output file");

    st = feasctrl_init(&ctrl, &cfg);
    if (st != FEASCTRL_OK) return fail("replay: feasctrl_init refused the samples' configuration");

    put_str(&l, "feasctrl-replay robot=");
    put_str(&l, feasctrl_robot_name());
    put_str(&l, sizeof(feasctrl_real) == sizeof(double) ? " real=double" : " real=float");
    put_str(&l, " sizeof_ctx=");
    put_udec(&l, (unsigned long)sizeof(feasctrl_t));
    put_str(&l, " nx=");
    put_udec(&l, FEASCTRL_NX);
    put_str(&l, " nu=");
    put_udec(&l, FEASCTRL_NU);
    put_str(&l, " nalpha=");
    put_udec(&l, FEASCTRL_NALPHA);
    put_str(&l, " n=");
    put_udec(&l, n);
    if (emit(out, &l) != 0) return fail("replay: write failed");
    put_str(&l, "config enable_reset=");
    put_dec(&l, cfg.enable_reset);
    put_str(&l, " omega_star=");
    if (have_omega)
        put_hex_bytes(&l, &cfg.omega_star, sizeof(cfg.omega_star));
    else
        put_str(&l, "default");
    put_str(&l, " u_max=");
    if (!have_u_max) put_str(&l, "default");
    for (i = 0; have_u_max && i < FEASCTRL_NU; ++i) {
        if (i) put_str(&l, ",");
        put_hex_bytes(&l, &u_max[i], sizeof(u_max[i]));
    }
    put_str(&l, " reset_budget=");
    put_dec(&l, cfg.reset_budget);
    if (emit(out, &l) != 0) return fail("replay: write failed");
    calib_counts = plat_timer_calibrate(&calib_insn);
    put_str(&l, "calib insn=");
    put_udec(&l, calib_insn);
    put_str(&l, " counts=");
    put_udec(&l, calib_counts);
    put_str(&l, " stack_region=");
    put_udec(&l, plat_stack_size());
    if (emit(out, &l) != 0) return fail("replay: write failed");

    for (k = 0; k < n; ++k) {
        if (plat_read(in, rec, sizeof(rec)) != 0) return fail("replay: the samples file is short");
        for (i = 0; i < FEASCTRL_NX; ++i) x[i] = (feasctrl_real)le_double(rec + 8 * (1 + i));
        st = tick((feasctrl_real)le_double(rec), x, u, &info, &cost);
        if (cost.stack_bytes > stack_max) stack_max = cost.stack_bytes;
        if (cost.timer_counts > counts_max) counts_max = cost.timer_counts;
        put_str(&l, "tick ");
        put_udec(&l, k);
        put_str(&l, " ");
        put_dec(&l, st);
        put_real(&l, info.width);
        for (i = 0; i < FEASCTRL_NU; ++i) put_real(&l, u[i]);
        put_str(&l, " ");
        put_udec(&l, cost.stack_bytes);
        put_str(&l, " ");
        put_udec(&l, cost.timer_counts);
        put_str(&l, " ");
        put_dec(&l, info.qp_iter);
        put_str(&l, " ");
        put_dec(&l, info.lp_iter);
        put_str(&l, " ");
        put_dec(&l, info.refine_iter);
        put_str(&l, " ");
        put_dec(&l, info.reset);
        put_str(&l, " ");
        put_dec(&l, info.guard);
        put_str(&l, " ");
        put_dec(&l, info.sqp_status);
        put_str(&l, " ");
        put_dec(&l, info.sqp_iter);
        if (emit(out, &l) != 0) return fail("replay: write failed");
#ifdef FEASCTRL_PROFILE
        {
            unsigned long long prof[FEASCTRL_PROF_PHASES];
            feasctrl_profile_read(&ctrl, prof, 1);
            put_str(&l, "prof ");
            put_udec(&l, k);
            for (i = 0; i < FEASCTRL_PROF_PHASES; ++i) {
                put_str(&l, " ");
                put_udec(&l, (unsigned long)prof[i]);
            }
            if (emit(out, &l) != 0) return fail("replay: write failed");
        }
#endif
        if (info.reset) {
            feasctrl_get_alpha(&ctrl, alpha);
            put_str(&l, "alpha ");
            put_udec(&l, k);
            for (i = 0; i < FEASCTRL_NALPHA; ++i) put_real(&l, alpha[i]);
            if (emit(out, &l) != 0) return fail("replay: write failed");
        }
    }
    put_str(&l, "done ticks=");
    put_udec(&l, n);
    put_str(&l, " stack_max=");
    put_udec(&l, stack_max);
    put_str(&l, " counts_max=");
    put_udec(&l, counts_max);
    if (emit(out, &l) != 0) return fail("replay: write failed");
    plat_close(out);
    plat_close(in);
    plat_log("replay: done");
    return 0;
}
