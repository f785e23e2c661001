/*
 * The tick QP's stage 0 (the QP (19) within the slew-rate rows) decided without the active-set
 * method where it pauses (tick_qp.c): a point of its set shows it is not empty, the width LP's
 * basis that it is (a Farkas certificate), and the next stage starts from the certificate's sides.
 */
#include "feasctrl_internal.h"

#include <stddef.h>
#include <string.h>

#include "linalg.h"
#include "linalg_sized.h"
#include "width_lp.h"

#ifndef FEASCTRL_QP_STAGE0_LP_MAX_ITER
#define FEASCTRL_QP_STAGE0_LP_MAX_ITER (NY + 1)
#endif
/* 1: a point of the set is looked for before the LP (stage0_has_point); 0: the LP alone. */
#ifndef FEASCTRL_QP_STAGE0_WITNESS
#define FEASCTRL_QP_STAGE0_WITNESS 1
#endif

/* Stage 0's set, {mu : the CLF row, the torque rows within the rate rows, the contact rows}, is the
 * width LP's rows in mu (w->A, before the normalised width's scales) with other right sides b2: the
 * CLF row's own b (no V-rate margin), the torque rows' bounds lo, hi of feasctrl_i_torque_bounds, the
 * contact rows'. */
static void stage0_b(const feasctrl_t *c, feasctrl_real *b2, feasctrl_real *lo, feasctrl_real *hi) {
    const feasctrl_work_t *w = &c->work;
    int i, rate = feasctrl_i_rate_rows_on(c);
    b2[0] = w->b[0];
    for (i = 0; i < NU; ++i) {
        feasctrl_i_torque_bounds(c, rate, i, &lo[i], &hi[i]);
        b2[1 + i] = hi[i] - w->u0[i];
        b2[1 + NU + i] = w->u0[i] - lo[i];
    }
    for (i = 1 + 2 * NU; i < NR; ++i) b2[i] = w->b[i];
}

/* A candidate point of stage 0's set: its torque u = N mu + u0, mu, and every row's residual
 * (A mu - b2: the torque rows' from u directly, so a corner of the box is exactly on it; the CLF
 * and contact rows' from mu). */
typedef struct {
    feasctrl_real u[NU], mu[NY], r[NR];
} stage0_point_t;

/* p->r from p->u and p->mu; 1 when every row holds as evaluated. */
static int evaluate(const feasctrl_work_t *w, const feasctrl_real *b2, const feasctrl_real *lo,
                    const feasctrl_real *hi, stage0_point_t *p) {
    int i, j, in = 1;
    for (i = 0; i < NR; ++i) {
        feasctrl_real s;
        if (i >= 1 && i < 1 + NU) {
            s = p->u[i - 1] - hi[i - 1];
        } else if (i >= 1 + NU && i < 1 + 2 * NU) {
            s = lo[i - 1 - NU] - p->u[i - 1 - NU];
        } else {
            s = -b2[i];
            for (j = 0; j < NY; ++j) s += w->A[i * NY + j] * p->mu[j];
        }
        p->r[i] = s;
        if (!(s <= 0)) in = 0;
    }
    return in;
}

/* A point of the segment between a and b: each row is affine along it, so the interval where all
 * hold is exact; its middle is evaluated again. 1 when it holds. */
static int on_segment(const feasctrl_work_t *w, const feasctrl_real *b2, const feasctrl_real *lo,
                      const feasctrl_real *hi, const stage0_point_t *a, const stage0_point_t *b) {
    feasctrl_real l = 0, h = 1, t;
    stage0_point_t p;
    int i;
    for (i = 0; i < NR; ++i) {
        if (a->r[i] > 0 && b->r[i] > 0) return 0;
        if (a->r[i] > 0 || b->r[i] > 0) {
            t = a->r[i] / (a->r[i] - b->r[i]);
            if (a->r[i] > 0 && t > l) l = t;
            if (b->r[i] > 0 && t < h) h = t;
        }
    }
    if (!(l <= h)) return 0;
    t = (l + h) / 2;
    for (i = 0; i < NU; ++i) p.u[i] = a->u[i] + t * (b->u[i] - a->u[i]);
    for (i = 0; i < NY; ++i) p.mu[i] = a->mu[i] + t * (b->mu[i] - a->mu[i]);
    return evaluate(w, b2, lo, hi, &p);
}

/* A point of stage 0's set, which shows it is not empty for a few hundred multiply-adds (the LP's
 * proof attempt costs ~35 k x86 instructions plus 5.9 k a pivot on biped3d): the corner of the
 * torque box within the rate rows where the CLF row is least (its normal in torque N^-T a), else
 * the segment from the last torque (the rate box's centre) to the width LP's centre (w->width_mu,
 * which meets the CLF row's own bound and the contact rows, rarely the rate rows). On biped3d's
 * recorded plain run (530 ticks: 224 paused stage 0s, 117 not empty, 105 proven empty by the LP)
 * the corner was a point at 54 of the 117 and the segment at 27 more (hybrid run: 35 and 4 of 49);
 * the last QP's point, the last torque and the centre alone at none (the CLF row has moved; the
 * centre is far from the last torque). None of the proven-empty ones has one: a point's rows
 * hold as evaluated, so the LP's certificate could not have proven the set empty (to its tolerance). */
static int stage0_has_point(const feasctrl_t *c, const feasctrl_real *b2, const feasctrl_real *lo,
                            const feasctrl_real *hi) {
#if FEASCTRL_NU == FEASCTRL_NY
    const feasctrl_work_t *w = &c->work;
    feasctrl_real M[NU * NY], g[NY];
    stage0_point_t q, p1, pc;
    int piv[NY], i, j;
    memcpy(M, w->N, sizeof(M));
    if (!(feasctrl_lu_factor_sized(NY, M, piv) > SINGULAR_RATIO)) return 0;
    for (i = 0; i < NY; ++i) g[i] = w->A[i];
    feasctrl_lu_solve_t_sized(NY, M, piv, g);
    for (i = 0; i < NU; ++i) {
        q.u[i] = g[i] > 0 ? lo[i] : hi[i];
        q.mu[i] = q.u[i] - w->u0[i];
    }
    feasctrl_lu_solve_sized(NY, M, piv, q.mu);
    if (evaluate(w, b2, lo, hi, &q)) return 1;
    if (!c->have_u_last || !w->have_width_mu) return 0;
    for (i = 0; i < NU; ++i) {
        p1.u[i] = p1.mu[i] = c->u_last[i];
        p1.mu[i] -= w->u0[i];
        pc.u[i] = w->u0[i];
        for (j = 0; j < NY; ++j) pc.u[i] += w->N[i + j * NU] * w->width_mu[j];
    }
    feasctrl_lu_solve_sized(NY, M, piv, p1.mu);
    for (i = 0; i < NY; ++i) pc.mu[i] = w->width_mu[i];
    if (evaluate(w, b2, lo, hi, &p1) || evaluate(w, b2, lo, hi, &pc)) return 1;
    return on_segment(w, b2, lo, hi, &p1, &pc);
#else
    (void)c, (void)b2, (void)lo, (void)hi;
    return 0;
#endif
}

/* Whether stage 0's set is empty. A point of it first (stage0_has_point); else the width LP's optimal
 * basis, a feasible start for the dual of the LP over b2 (only b changes), whose objective is a
 * Farkas certificate candidate at once (width_lp_empty.c). Returns 1 when the LP proves the set empty
 * (cert: the certificate's weight per row), else 0: the active-set method decides, as before. */
int feasctrl_i_stage0_empty(feasctrl_t *c, feasctrl_real *cert, int *iters) {
    feasctrl_work_t *w = &c->work;
    feasctrl_real b2[NR], lo[NU], hi[NU];
    stage0_b(c, b2, lo, hi);
    if (FEASCTRL_QP_STAGE0_WITNESS && stage0_has_point(c, b2, lo, hi)) return 0;
    return feasctrl_width_lp_empty(NR, NY, w->A, b2, FEASCTRL_WIDTH_NORMALIZED ? w->width_scale : NULL,
                                   FEASCTRL_QP_STAGE0_LP_MAX_ITER, &w->lp, cert, iters) == 1;
}

/* The next stage's warm start where the LP proved stage 0 empty: the certificate's sides alone (the
 * rows that conflict with the CLF row, which the relaxed stage's optimum holds active), at the last
 * tick's point. The warm start takes a side whose multiplier exceeds its slack (here: 1e30), then
 * prunes the set to an independent, dual-feasible one: the path changes, not the QP's unique
 * solution. Over the 81 + 62 empty stage 0s of biped3d's two recorded hybrid runs the relaxed
 * stage takes 310 + 218 steps in all, against 447 + 310 after the proof (its last set handed on,
 * FEASCTRL_QP_NEXT_FROM_PROOF), and 551 + 392 with the certificate's sides over the last tick's set. */
void feasctrl_i_stage0_start_from_cert(feasctrl_t *c, const feasctrl_real *cert) {
    feasctrl_work_t *w = &c->work;
    const feasctrl_real big = (feasctrl_real)1e30;
    int i;
    for (i = 0; i < NC; ++i) w->qp_y[i] = 0;
    if (cert[0] > 0) w->qp_y[ROW_CLF] = big;
    for (i = 0; i < NU; ++i) {
        if (cert[1 + i] > 0) w->qp_y[ROW_TORQUE + i] = big;
        else if (cert[1 + NU + i] > 0) w->qp_y[ROW_TORQUE + i] = -big;
    }
    for (i = 0; i < FEASCTRL_NZMP; ++i)
        if (cert[1 + 2 * NU + i] > 0) w->qp_y[ROW_ZMP + i] = big;
}

