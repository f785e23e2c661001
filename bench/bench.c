/*
 * The benchmark's C driver (make bench; see bench/README.md). It links
 * libfeasctrl.a, the plain build or the profiling one (PROFILE=1), and times
 * with clock_gettime(CLOCK_MONOTONIC) around each call, inside C.
 *
 *   bench tick  SAMPLES OUT REPS DUMP ENABLE_RESET U_MAX_0 .. U_MAX_{NU-1}
 *       replay the recorded (t, x) of a closed-loop step, in order, through
 *       ONE context per repetition (feasctrl_init before each, untimed), so
 *       the warm starts are those of the loop; one untimed warm-up
 *       repetition first. Per tick: the ns of feasctrl_step and, in a
 *       profiling build, its six phases (feasctrl_profile_read).
 *   bench model SAMPLES OUT REPS DUMP
 *       the generated model function feasctrl_<robot>_model alone, at every
 *       recorded state, REPS times.
 *   bench width LPS OUT REPS DUMP
 *       feasctrl_width on every LP (rows A mu <= b, row scales), REPS times:
 *       the library's width LP alone, on exactly the data HiGHS is given.
 *   bench reset INSTANCES OUT REPS DUMP
 *       feasctrl_reset_solve on every instance, REPS times, each on a context
 *       initialised just before (untimed), so no solve warm-starts another.
 *
 * DUMP = 1 (under valgrind --tool=callgrind --toggle-collect=feasctrl_step):
 * a callgrind dump after every tick, named "tick K", as firmware/plat_host.c
 * does for make icount. Use REPS = 1 there.
 *
 * SAMPLES: firmware/fwtools.py's format: "FCSAMP01", uint32 nx, uint32 n,
 * n records (t, x[nx]) of little-endian doubles.
 * INSTANCES: "FCRESET1", uint32 nx, uint32 nu, uint32 n, u_max[nu], then n
 * records (t, omega_star, x[nx]) of little-endian doubles.
 * LPS: "FCWIDTH1", uint32 nrows, uint32 ny, uint32 n, then n records
 * (A[nrows * ny] row-major, b[nrows], scales[nrows]) of little-endian doubles.
 * OUT (little-endian, host order): "FCBENCH1", int32 mode (0 tick, 1 model,
 * 2 reset, 3 width), int32 n, int32 reps, int32 nphase (6 in a profiling build, else 0),
 * int32 nu, int32 nalpha, uint64 clock_overhead_ns (median of back-to-back
 * clock reads), then uint64 ns[reps][n], then uint64 phase_ns[reps][n][nphase],
 * then per item (from the last repetition):
 *   tick:  int32 status, reset, qp_relaxed, qp_iter, lp_iter, sqp_iter; double width, u[nu]
 *   model: double checksum (sum of the outputs: the calls cannot be dropped)
 *   reset: int32 return, status, iterations; double objective, w, violation, alpha_star[nalpha]
 *   width: int32 return, iterations; double width
 */
#define _GNU_SOURCE /* sched_setaffinity */
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "feasctrl.h"
#include BENCH_CASADI_H

#ifdef BENCH_CALLGRIND
#include <valgrind/callgrind.h>
#endif

typedef unsigned long long u64;

static u64 now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (u64)ts.tv_sec * 1000000000ULL + (u64)ts.tv_nsec;
}

#ifdef FEASCTRL_PROFILE
/* The clock the profiling build reads at its phase marks. */
unsigned long long feasctrl_profile_clock(void) { return now_ns(); }
#define NPHASE FEASCTRL_PROF_PHASES
#else
#define NPHASE 0
#endif

static void dump(int on, unsigned long k) {
#ifdef BENCH_CALLGRIND
    if (on) {
        char name[32];
        sprintf(name, "tick %lu", k);
        CALLGRIND_DUMP_STATS_AT(name);
    }
#else
    (void)on;
    (void)k;
#endif
}

static int die(const char *what) {
    fprintf(stderr, "bench: %s\n", what);
    return 2;
}

static int cmp_u64(const void *a, const void *b) {
    u64 x = *(const u64 *)a, y = *(const u64 *)b;
    return x < y ? -1 : x > y;
}

static u64 clock_overhead(void) {
    enum { K = 2001 };
    static u64 d[K];
    int i;
    for (i = 0; i < K; ++i) {
        u64 a = now_ns();
        d[i] = now_ns() - a;
    }
    qsort(d, K, sizeof(d[0]), cmp_u64);
    return d[K / 2];
}

/* Read a whole file; *len receives its size. */
static unsigned char *slurp(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    unsigned char *buf;
    long n;
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fseek(f, 0, SEEK_SET);
    buf = malloc(n > 0 ? (size_t)n : 1);
    if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    fclose(f);
    *len = (size_t)n;
    return buf;
}

static uint32_t rd_u32(const unsigned char *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static double rd_f64(const unsigned char *p) {
    double v;
    memcpy(&v, p, sizeof(v)); /* x86-64 / little-endian hosts only: the benchmark runs there */
    return v;
}

static void put_i32(FILE *f, int v) {
    int32_t w = (int32_t)v;
    fwrite(&w, sizeof(w), 1, f);
}

static void put_f64(FILE *f, double v) { fwrite(&v, sizeof(v), 1, f); }

static feasctrl_t ctx; /* caller-owned, static, as firmware keeps it */

int main(int argc, char **argv) {
    int mode, reps, dump_on, r, i, nitem, nx = FEASCTRL_NX;
    size_t len;
    unsigned char *in;
    const unsigned char *rec;
    u64 *ns, *ph, overhead;
    FILE *out;
    feasctrl_config_t cfg;
    feasctrl_real u_max[FEASCTRL_NU];
    int enable_reset = 0, reset_budget = -1;
    size_t stride;

    if (argc < 6) return die("usage: bench tick|model|reset IN OUT REPS DUMP [ENABLE_RESET U_MAX... [RESET_BUDGET]]");
    mode = !strcmp(argv[1], "tick")    ? 0
           : !strcmp(argv[1], "model") ? 1
           : !strcmp(argv[1], "reset") ? 2
           : !strcmp(argv[1], "width") ? 3
                                       : -1;
    if (mode < 0) return die("mode must be tick, model, reset or width");
    reps = atoi(argv[4]);
    dump_on = atoi(argv[5]);
    if (reps < 1) return die("REPS must be >= 1");
    if (dump_on && reps != 1) return die("DUMP = 1 needs REPS = 1");
    in = slurp(argv[2], &len);
    if (!in) return die("cannot read the input file");
    feasctrl_u_max(u_max);
    if (mode == 2) {
        if (len < 20 || memcmp(in, "FCRESET1", 8) || (int)rd_u32(in + 8) != nx || (int)rd_u32(in + 12) != FEASCTRL_NU)
            return die("not an instances file of this robot (FCRESET1, nx, nu)");
        nitem = (int)rd_u32(in + 16);
        for (i = 0; i < FEASCTRL_NU; ++i) u_max[i] = (feasctrl_real)rd_f64(in + 20 + 8 * i);
        rec = in + 20 + 8 * FEASCTRL_NU;
        stride = 8 * (size_t)(2 + nx);
    } else if (mode == 3) {
        if (len < 20 || memcmp(in, "FCWIDTH1", 8) || (int)rd_u32(in + 8) != FEASCTRL_NROWS ||
            (int)rd_u32(in + 12) != FEASCTRL_NY)
            return die("not an LP file of this robot (FCWIDTH1, nrows, ny)");
        nitem = (int)rd_u32(in + 16);
        rec = in + 20;
        stride = 8 * (size_t)(FEASCTRL_NROWS * (FEASCTRL_NY + 2));
    } else {
        if (len < 16 || memcmp(in, "FCSAMP01", 8) || (int)rd_u32(in + 8) != nx)
            return die("not a samples file of this robot (FCSAMP01, nx)");
        nitem = (int)rd_u32(in + 12);
        rec = in + 16;
        stride = 8 * (size_t)(1 + nx);
    }
    if (len < (size_t)(rec - in) + stride * (size_t)nitem) return die("the input file is short");
    if (mode == 0) {
        if (argc != 7 + FEASCTRL_NU && argc != 8 + FEASCTRL_NU)
            return die("tick needs ENABLE_RESET, NU bounds and optionally RESET_BUDGET");
        enable_reset = atoi(argv[6]);
        for (i = 0; i < FEASCTRL_NU; ++i) u_max[i] = (feasctrl_real)strtod(argv[7 + i], NULL);
        /* feasctrl_config_t.reset_budget (0: immediate, b > 0: anytime); without it the spec's default */
        if (argc == 8 + FEASCTRL_NU) reset_budget = atoi(argv[7 + FEASCTRL_NU]);
    }

    if (getenv("BENCH_CPU")) {
        /* BENCH_CPU=k: the whole run on core k (no migration between ticks); unset: the scheduler's choice */
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(atoi(getenv("BENCH_CPU")), &set);
        if (sched_setaffinity(0, sizeof(set), &set) != 0) return die("sched_setaffinity failed (BENCH_CPU)");
    }
    overhead = clock_overhead();
    ns = calloc((size_t)reps * (size_t)nitem, sizeof(u64));
    ph = calloc((size_t)reps * (size_t)nitem * (NPHASE ? NPHASE : 1), sizeof(u64));
    out = fopen(argv[3], "wb");
    if (!ns || !ph || !out) return die("out of memory, or cannot write the output file");
    fwrite("FCBENCH1", 1, 8, out);
    put_i32(out, mode);
    put_i32(out, nitem);
    put_i32(out, reps);
    put_i32(out, NPHASE);
    put_i32(out, FEASCTRL_NU);
    put_i32(out, FEASCTRL_NALPHA);
    fwrite(&overhead, sizeof(overhead), 1, out);

    if (mode == 0) {
        static feasctrl_info_t info[1];
        feasctrl_real x[FEASCTRL_NX], u[FEASCTRL_NU];
        int *ist = calloc((size_t)nitem * 6, sizeof(int));
        double *wid = calloc((size_t)nitem * (1 + FEASCTRL_NU), sizeof(double));
        if (!ist || !wid) return die("out of memory");
        feasctrl_default_config(&cfg);
        cfg.enable_reset = enable_reset;
        if (reset_budget >= 0) cfg.reset_budget = reset_budget;
        cfg.u_max = u_max;
        /* r = -1: the warm-up (none under callgrind: one pass, every tick dumped) */
        for (r = dump_on ? 0 : -1; r < reps; ++r) {
            int k;
            if (feasctrl_init(&ctx, &cfg) != FEASCTRL_OK) return die("feasctrl_init failed");
#ifdef FEASCTRL_PROFILE
            {
                u64 junk[NPHASE];
                feasctrl_profile_read(&ctx, junk, 1);
            }
#endif
            for (k = 0; k < nitem; ++k) {
                const unsigned char *p = rec + stride * (size_t)k;
                feasctrl_real t = (feasctrl_real)rd_f64(p);
                u64 t0, t1;
                int st;
                for (i = 0; i < nx; ++i) x[i] = (feasctrl_real)rd_f64(p + 8 * (1 + i));
                t0 = now_ns();
                st = feasctrl_step(&ctx, t, x, u, info);
                t1 = now_ns();
                dump(dump_on, (unsigned long)k);
                if (r < 0) continue;
                ns[(size_t)r * nitem + k] = t1 - t0;
#ifdef FEASCTRL_PROFILE
                feasctrl_profile_read(&ctx, ph + ((size_t)r * nitem + k) * NPHASE, 1);
#endif
                if (r == reps - 1) {
                    int *s = ist + 6 * k;
                    s[0] = st;
                    s[1] = info->reset;
                    s[2] = info->qp_relaxed;
                    s[3] = info->qp_iter;
                    s[4] = info->lp_iter;
                    s[5] = info->sqp_iter;
                    wid[(1 + FEASCTRL_NU) * k] = (double)info->width;
                    for (i = 0; i < FEASCTRL_NU; ++i) wid[(1 + FEASCTRL_NU) * k + 1 + i] = (double)u[i];
                }
            }
        }
        fwrite(ns, sizeof(u64), (size_t)reps * nitem, out);
        fwrite(ph, sizeof(u64), (size_t)reps * nitem * NPHASE, out);
        for (i = 0; i < nitem; ++i) {
            int j;
            for (j = 0; j < 6; ++j) put_i32(out, ist[6 * i + j]);
            for (j = 0; j < 1 + FEASCTRL_NU; ++j) put_f64(out, wid[(1 + FEASCTRL_NU) * i + j]);
        }
    } else if (mode == 1) {
        static feasctrl_real q[FEASCTRL_NQ], qd[FEASCTRL_NQ], D[FEASCTRL_NQ * FEASCTRL_NQ], h[FEASCTRL_NQ],
            y[FEASCTRL_NY], J[FEASCTRL_NY * FEASCTRL_NQ], Jdqd[FEASCTRL_NY];
        static feasctrl_real w[BENCH_MODEL_SZ_W > 0 ? BENCH_MODEL_SZ_W : 1];
        static int iw[BENCH_MODEL_SZ_IW > 0 ? BENCH_MODEL_SZ_IW : 1];
#if FEASCTRL_NZMP > 0
        static feasctrl_real W[6 * FEASCTRL_NQ], w0[6];
#endif
        /* Every slot NULL first: CasADi writes an output only where its pointer is non-NULL, and the
         * slots past the outputs are its own scratch. (An uninitialised res[5], res[6] on a robot
         * with contact rows, whose model also returns the wrench W, w0, was a write through a stack
         * garbage pointer: the intermittent SIGSEGV of `bench model`, under callgrind and without.) */
        const feasctrl_real *arg[BENCH_MODEL_SZ_ARG] = {0};
        feasctrl_real *res[BENCH_MODEL_SZ_RES] = {0};
        double sum = 0;
        int k;
        arg[0] = q;
        arg[1] = qd;
        res[0] = D;
        res[1] = h;
        res[2] = y;
        res[3] = J;
        res[4] = Jdqd;
#if FEASCTRL_NZMP > 0
        /* the wrench too, as the tick's eval_model asks for it: the floor is the same call */
        res[5] = W;
        res[6] = w0;
#endif
        for (r = -1; r < reps; ++r) {
            for (k = 0; k < nitem; ++k) {
                const unsigned char *p = rec + stride * (size_t)k;
                u64 t0, t1;
                for (i = 0; i < FEASCTRL_NQ; ++i) {
                    q[i] = (feasctrl_real)rd_f64(p + 8 * (1 + i));
                    qd[i] = (feasctrl_real)rd_f64(p + 8 * (1 + FEASCTRL_NQ + i));
                }
                t0 = now_ns();
                BENCH_MODEL(arg, res, iw, w, 0);
                t1 = now_ns();
                if (r < 0) continue;
                ns[(size_t)r * nitem + k] = t1 - t0;
                if (r == reps - 1) sum += D[0] + h[0] + y[0] + J[0] + Jdqd[0];
            }
        }
        fwrite(ns, sizeof(u64), (size_t)reps * nitem, out);
        put_f64(out, sum);
    } else if (mode == 3) {
        static feasctrl_real A[FEASCTRL_NROWS * FEASCTRL_NY], b[FEASCTRL_NROWS], sc[FEASCTRL_NROWS];
        feasctrl_real width = 0;
        int k, it = 0, ret = 0;
        double *res_w = malloc(sizeof(double) * (size_t)(nitem > 0 ? nitem : 1));
        int *res_i = malloc(2 * sizeof(int) * (size_t)(nitem > 0 ? nitem : 1));
        if (!res_w || !res_i) return die("out of memory");
        for (k = 0; k < nitem; ++k) {
            const unsigned char *p = rec + stride * (size_t)k;
            for (i = 0; i < FEASCTRL_NROWS * FEASCTRL_NY; ++i) A[i] = (feasctrl_real)rd_f64(p + 8 * i);
            p += 8 * FEASCTRL_NROWS * FEASCTRL_NY;
            for (i = 0; i < FEASCTRL_NROWS; ++i) {
                b[i] = (feasctrl_real)rd_f64(p + 8 * i);
                sc[i] = (feasctrl_real)rd_f64(p + 8 * (FEASCTRL_NROWS + i));
            }
            for (r = -1; r < reps; ++r) {
                u64 t0, t1;
                t0 = now_ns();
                ret = feasctrl_width(&ctx, A, b, FEASCTRL_NROWS, sc, &width, NULL, &it);
                t1 = now_ns();
                if (r >= 0) ns[(size_t)r * nitem + k] = t1 - t0;
            }
            res_w[k] = (double)width;
            res_i[2 * k] = ret;
            res_i[2 * k + 1] = it;
        }
        fwrite(ns, sizeof(u64), (size_t)reps * nitem, out);
        for (k = 0; k < nitem; ++k) {
            put_i32(out, res_i[2 * k]);
            put_i32(out, res_i[2 * k + 1]);
            put_f64(out, res_w[k]);
        }
    } else {
        feasctrl_reset_info_t ri;
        feasctrl_real x[FEASCTRL_NX], a[FEASCTRL_NALPHA];
        size_t item = 3 * sizeof(int32_t) + (3 + FEASCTRL_NALPHA) * sizeof(double);
        unsigned char *res = malloc(item * (size_t)(nitem > 0 ? nitem : 1));
        int k;
        if (!res) return die("out of memory");
        for (k = 0; k < nitem; ++k) {
            const unsigned char *p = rec + stride * (size_t)k;
            feasctrl_real t = (feasctrl_real)rd_f64(p);
            int32_t iv[3];
            double dv[3 + FEASCTRL_NALPHA];
            int ret = 0;
            for (i = 0; i < nx; ++i) x[i] = (feasctrl_real)rd_f64(p + 8 * (2 + i));
            feasctrl_default_config(&cfg);
            cfg.enable_reset = 1;
            cfg.u_max = u_max;
            cfg.omega_star = (feasctrl_real)rd_f64(p + 8);
            memset(&ri, 0, sizeof(ri));
            for (r = -1; r < reps; ++r) {
                u64 t0, t1;
                if (feasctrl_init(&ctx, &cfg) != FEASCTRL_OK) return die("feasctrl_init failed (reset)");
                t0 = now_ns();
                ret = feasctrl_reset_solve(&ctx, t, x, a, &ri);
                t1 = now_ns();
                if (r >= 0) ns[(size_t)r * nitem + k] = t1 - t0;
            }
            iv[0] = ret;
            iv[1] = ri.status;
            iv[2] = ri.iterations;
            dv[0] = (double)ri.objective;
            dv[1] = (double)ri.w;
            dv[2] = (double)ri.violation;
            for (i = 0; i < FEASCTRL_NALPHA; ++i) dv[3 + i] = (double)a[i];
            memcpy(res + item * (size_t)k, iv, sizeof(iv));
            memcpy(res + item * (size_t)k + sizeof(iv), dv, sizeof(dv));
        }
        fwrite(ns, sizeof(u64), (size_t)reps * nitem, out);
        fwrite(res, 1, item * (size_t)nitem, out);
        free(res);
    }
    if (fclose(out) != 0) return die("write failed");
    free(in);
    return 0;
}
