/*
 * layout_probe: what the C runtime filled into the layouts it shares with the
 * generator, for tests/test_layout.py. One tick (resets off) at a state off the
 * nominal one, the same tick again, then one feasctrl_reset_solve there; printed, one array a line
 * ("name v0 v1 ..."): the tick QP's OSQP values (qp_Ax), its dense rows (qp_C),
 * bounds (qp_l, qp_u) and the pieces they are made of (a_clf, b_clf, N, Rin);
 * after the same tick again (a last torque now), its cost's OSQP values (qp_Px)
 * and dense form (qp_L: its strict upper triangle is P's, the rest the factor)
 * with the rate term's pieces (rate_weight, N2, u_max) and that tick's CLF row (a_clf2); then the QCQP's p and
 * its pieces (alpha, eta, Rin, rin, width_scale), V, omega*, and the SQP's
 * last subproblem's OSQP values (sqp_Px, sqp_Ax) with the dense matrices they
 * are made of (sqp_Huse, sqp_Jg). Reads the context's private fields: a test tool, never an example.
 *
 *   layout_probe T DV DV2   tick at t = T from the nominal state with every
 *                           velocity raised by DV (the second tick: by DV2)
 */
#include <stdio.h>
#include <stdlib.h>
#include "feasctrl.h"

static feasctrl_t ctx;

static void put(const char *name, const feasctrl_real *v, int n) {
    int i;
    printf("%s", name);
    for (i = 0; i < n; ++i) printf(" %.17g", (double)v[i]);
    printf("\n");
}

int main(int argc, char **argv) {
    feasctrl_config_t cfg;
    feasctrl_info_t info, info2;
    feasctrl_reset_info_t r;
    feasctrl_real x[FEASCTRL_NX], x2[FEASCTRL_NX], u[FEASCTRL_NU], a[FEASCTRL_NALPHA], t, dv, dv2, v[2];
    const feasctrl_work_t *w = &ctx.work;
    int i, st;
    if (argc != 4) return 64;
    t = (feasctrl_real)atof(argv[1]);
    dv = (feasctrl_real)atof(argv[2]);
    dv2 = (feasctrl_real)atof(argv[3]);
    feasctrl_default_config(&cfg);
    cfg.enable_reset = 0;
    if (feasctrl_init(&ctx, &cfg) != FEASCTRL_OK) return 2;
    feasctrl_nominal_state(x);
    for (i = 0; i < FEASCTRL_NQ; ++i) x[FEASCTRL_NQ + i] += dv;
    st = feasctrl_step(&ctx, t, x, u, &info);
    printf("step_status %d\nqp_relaxed %d\n", st, info.qp_relaxed);
    if (st < 0) return 3;
    put("qp_Ax", w->qp_Ax, FEASCTRL_QP_TICK_NNZ_A);
    put("qp_C", w->qp_C, FEASCTRL_QP_TICK_NC * FEASCTRL_QP_TICK_NZ);
    put("qp_l", w->qp_l, FEASCTRL_QP_TICK_NC);
    put("qp_u", w->qp_u, FEASCTRL_QP_TICK_NC);
    put("a_clf", w->a_clf, FEASCTRL_NY);
    put("b_clf", &w->b_clf, 1);
    put("N", w->N, FEASCTRL_NU * FEASCTRL_NY);
    put("tick_Rin", w->Rin, FEASCTRL_NIN * FEASCTRL_NY);
    put("tick_b", w->b, FEASCTRL_NROWS);
    /* A tick again, now with a last torque, at the velocities raised by DV2 instead: the cost's
     * torque-rate term where the robot has one and the width is below its onset (rate_weight > 0). */
    for (i = 0; i < FEASCTRL_NQ; ++i) x2[i] = x[i];
    for (i = 0; i < FEASCTRL_NQ; ++i) x2[FEASCTRL_NQ + i] = x[FEASCTRL_NQ + i] - dv + dv2;
    st = feasctrl_step(&ctx, t, x2, u, &info2);
    printf("step2_status %d\n", st);
    if (st < 0) return 5;
    put("qp_Px", w->qp_Px, FEASCTRL_QP_TICK_NNZ_P);
    put("qp_L", w->qp_L, FEASCTRL_QP_TICK_NZ * FEASCTRL_QP_TICK_NZ);
    put("rate_weight", &w->rate_weight, 1);
    put("N2", w->N, FEASCTRL_NU * FEASCTRL_NY);
    put("a_clf2", w->a_clf, FEASCTRL_NY);
    put("u_max", ctx.u_max, FEASCTRL_NU);
    st = feasctrl_reset_solve(&ctx, t, x, a, &r);
    printf("reset_status %d\nsqp_status %d\n", st, r.status);
    if (st < 0) return 4;
    put("sqp_Px", w->sqp.qp_Px, FEASCTRL_QP_SQP_NNZ_P);
    put("sqp_Ax", w->sqp.qp_Ax, FEASCTRL_QP_SQP_NNZ_A);
    put("sqp_Huse", w->sqp.Huse, FEASCTRL_SQP_NZ * FEASCTRL_SQP_NZ);
    put("sqp_Jg", w->sqp.Jg, FEASCTRL_SQP_NG * FEASCTRL_SQP_NZ);
    put("p", w->sqp.p, FEASCTRL_QCQP_NP);
    put("alpha", ctx.alpha, FEASCTRL_NALPHA);
    put("eta", w->eta, FEASCTRL_NETA);
    put("Rin", w->Rin, FEASCTRL_NIN * FEASCTRL_NY);
    put("rin", w->rin, FEASCTRL_NIN);
    put("width_scale", w->width_scale, FEASCTRL_NROWS);
    v[0] = info.V;
    v[1] = ctx.omega_star;
    put("V_omega_star", v, 2);
    return 0;
}
