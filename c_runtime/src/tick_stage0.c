/*
 * The tick QP's stage 0 (the QP (19) within the slew-rate rows) decided without the active-set
 * method where it pauses (tick_qp.c): a point of its set shows it is not empty, the width LP's
 * basis that it is (a Farkas certificate), and the next stage starts from the certificate's sides.
 */
#include "feasctrl_internal.h"

#include <stddef.h>

#include "width_lp.h"

#ifndef FEASCTRL_QP_STAGE0_LP_MAX_ITER
#define FEASCTRL_QP_STAGE0_LP_MAX_ITER (NY + 1)
#endif

/* Stage 0's set, {mu : the CLF row, the torque rows within the rate rows, the contact rows}, is the
 * width LP's rows in mu (w->A, before the normalised width's scales) with other right sides: the CLF
 * row's own b (no V-rate margin), the torque rows' bounds of feasctrl_i_torque_bounds, the contact rows'. Only b
 * changes, so the width LP's optimal basis is a feasible start for that LP's dual, and its objective
 * is a Farkas certificate candidate at once (width_lp_empty.c). Returns 1 when the LP proves the set
 * empty (cert: the certificate's weight per row), else 0: the active-set method decides, as before. */

int feasctrl_i_stage0_empty(feasctrl_t *c, feasctrl_real *cert, int *iters) {
    feasctrl_work_t *w = &c->work;
    feasctrl_real b2[NR];
    int i, rate = feasctrl_i_rate_rows_on(c);
    b2[0] = w->b[0];
    for (i = 0; i < NU; ++i) {
        feasctrl_real lo, hi;
        feasctrl_i_torque_bounds(c, rate, i, &lo, &hi);
        b2[1 + i] = hi - w->u0[i];
        b2[1 + NU + i] = w->u0[i] - lo;
    }
    for (i = 1 + 2 * NU; i < NR; ++i) b2[i] = w->b[i];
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

