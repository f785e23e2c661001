/*
 * The reset map (31): the QCQP (24) set up from the tick's rows and solved by
 * the SQP (sqp.c), its target, and its acceptance test on the step's end.
 */
#include "feasctrl_internal.h"

#include <string.h>

#include "linalg.h"
#include "sqp.h"
#include "width_lp.h"
#include "width_scale.h"

/* ---- the reset: the QCQP (24) by the SQP ---------------------------------- */

/* The QCQP's parameters p (codegen/qcqp.py: QcqpLayout.p_parts) and the start
 * z0 = (alpha, w0), or with the input free (alpha, v0, w0): v0 = mu0 + yddot^d
 * with mu0 the width LP's centre at alpha (mu0 = 0 if that LP fails); w0 the
 * largest margin every row allows there. */
static void reset_setup(feasctrl_t *c, feasctrl_real t, feasctrl_real target, int rate) {
    feasctrl_work_t *w = &c->work;
    feasctrl_sqp_work_t *q = &w->sqp;
    feasctrl_real *p = q->p, w0 = 0, mu0[NY], lp_w = 0;
    int i, first = 1, lp_it = 0, n = NR;
    const feasctrl_real *A = w->A, *b = w->b;
    p[FEASCTRL_QCQP_P_T] = t;
    for (i = 0; i < FEASCTRL_QCQP_P_ALPHA_N; ++i) p[FEASCTRL_QCQP_P_ALPHA + i] = c->alpha[i];
    for (i = 0; i < FEASCTRL_QCQP_P_ETA_N; ++i) p[FEASCTRL_QCQP_P_ETA + i] = w->eta[i];
    for (i = 0; i < FEASCTRL_QCQP_P_RIN_N; ++i) p[FEASCTRL_QCQP_P_RIN + i] = w->Rin[i];
    for (i = 0; i < FEASCTRL_QCQP_P_RIN0_N; ++i) p[FEASCTRL_QCQP_P_RIN0 + i] = w->rin[i];
    /* w's scales: 1 on every row for the paper's width; for the normalised
     * one the width LP's (width_scale.h) on the input rows and, on the CLF
     * row, its V-rate margin (c3/eps) ((V(e) + V_f) w - V_f) at alpha* (sv = 1):
     * the QCQP's rows are the width LP's at alpha*, so its w bounds the
     * guard's width there from below. */
    for (i = 0; i < FEASCTRL_QCQP_P_S_N; ++i)
        p[FEASCTRL_QCQP_P_S + i] = !FEASCTRL_WIDTH_NORMALIZED ? 1 : (i == 0 ? 0 : w->width_scale[i]);
    p[FEASCTRL_QCQP_P_SV] = FEASCTRL_WIDTH_NORMALIZED ? 1 : 0;
    p[FEASCTRL_QCQP_P_OMEGA] = target;
    if (rate) {
        /* the rate guard's QCQP (rate_guard.c): the torque rows within the slew-rate rows (u <= hi:
         * N v + c0 - hi <= 0; u >= lo: lo - N v - c0 <= 0), the input rows' scales times r, the start
         * the rate-aware width LP's centre. The rows go where the input-free form's go (width_A, width_b:
         * nothing reads the plain width's rows there after this tick's guard), not on the stack: this is
         * the reset's path, the library's deepest. */
        for (i = 0; i < NU; ++i) {
            feasctrl_real lo, hi;
            feasctrl_i_torque_bounds(c, 1, i, &lo, &hi);
            p[FEASCTRL_QCQP_P_RIN0 + i] = w->c0[i] - hi;
            p[FEASCTRL_QCQP_P_RIN0 + NU + i] = lo - w->c0[i];
        }
        for (i = 1; i < FEASCTRL_QCQP_P_S_N; ++i) p[FEASCTRL_QCQP_P_S + i] *= (feasctrl_real)FEASCTRL_TORQUE_RATE_MAX;
        feasctrl_i_rate_rows(c, w->width_A, w->width_b);
        A = w->width_A;
        b = w->width_b;
    } else if (FEASCTRL_QCQP_FREE_INPUT && FEASCTRL_WIDTH_NORMALIZED) {
        n = feasctrl_width_rows(w);
        A = w->width_A;
        b = w->width_b;
    }
    for (i = 0; i < NY; ++i) mu0[i] = 0;
    if (FEASCTRL_QCQP_FREE_INPUT &&
        (feasctrl_width_lp(n, NY, A, b, NULL, FEASCTRL_LP_MAX_ITER, &w->lp, &lp_w, mu0, &lp_it) < 0 ||
         !feasctrl_all_finite(NY, mu0)))
        for (i = 0; i < NY; ++i) mu0[i] = 0;
    /* the start: alpha* = alpha (delta = 0 when the step end is kept) */
    for (i = 0; i < FEASCTRL_SQP_NTRAJ; ++i) q->z[i] = FEASCTRL_RESET_KEEP_STEP_END ? 0 : c->alpha[i];
#if FEASCTRL_QCQP_FREE_INPUT
    for (i = 0; i < NY; ++i) q->z[FEASCTRL_SQP_NTRAJ + i] = mu0[i] + w->yd_ddot[i];
#endif
    q->z[FEASCTRL_SQP_NZ - 1] = 0;
    {
        const feasctrl_real *arg[FEASCTRL_GEN_SZ_ARG] = {0};
        feasctrl_real *res[FEASCTRL_GEN_SZ_RES] = {0};
        arg[0] = q->z;
        arg[1] = q->p;
        res[2] = q->g;
        FEASCTRL_GEN_QCQP_EVAL(arg, res, w->iw, w->w, 0);
    }
    for (i = 0; i < NR; ++i) {
        /* the CLF row's margin scale at alpha: s_0 + sv (c3/eps) (V + V_f) */
        feasctrl_real s = q->p[FEASCTRL_QCQP_P_S + i] +
                          (i == 0 ? q->p[FEASCTRL_QCQP_P_SV] * FEASCTRL_C3_OVER_EPS * (w->V + FEASCTRL_V_FLOOR) : 0);
        if (s > 0) {
            feasctrl_real wi = -q->g[i] / s;
            if (first || wi < w0) { w0 = wi; first = 0; }
        }
    }
    q->z[FEASCTRL_SQP_NZ - 1] = w0;
}

/* The reset's target w >= omega_target: omega* FEASCTRL_RESET_TARGET_RATIO,
 * lowered (reset_input "free" only) to halfway between omega* and the input
 * rows' margin w_in where that is below it (no alpha raises the width above w_in). The target is
 * above omega* whenever w_in is, so a reset that reaches it leaves the width
 * above the guard's threshold. Returns 0 where w_in <= omega* (no reset can), else 1. */
int feasctrl_i_reset_target(const feasctrl_t *c, feasctrl_real w_in, feasctrl_real *target) {
    return feasctrl_i_reset_target_at(c->omega_star, w_in, target);
}

int feasctrl_i_reset_target_at(feasctrl_real omega, feasctrl_real w_in, feasctrl_real *target) {
    *target = omega * FEASCTRL_RESET_TARGET_RATIO;
    /* With mu = -K e (reset_input "lqr") a target lowered towards w_in needs
     * metres of change of y^d (docs/mujoco.md, "Why the resets failed on MuJoCo"): no
     * reset there unless the target itself is below w_in. */
    if (!FEASCTRL_QCQP_FREE_INPUT) return w_in > *target;
    if (!(w_in > omega)) return 0;
    if (!(*target < w_in)) *target = omega + (feasctrl_real)0.5 * (w_in - omega);
    return 1;
}

void feasctrl_i_reset_alpha(const feasctrl_t *c, feasctrl_real *alpha_star) {
    const feasctrl_real *z = c->work.sqp.z;
    int i;
#if FEASCTRL_RESET_KEEP_STEP_END
    /* alpha*_i = alpha_i + Z_b delta_i per output (Z_b row-major, (DEGREE + 1) x KEEP_NB) */
    const feasctrl_real *alpha = c->work.sqp.p + FEASCTRL_QCQP_P_ALPHA;
    int j, k;
    for (i = 0; i < NY; ++i)
        for (j = 0; j <= FEASCTRL_DEGREE; ++j) {
            feasctrl_real s = alpha[i * (FEASCTRL_DEGREE + 1) + j];
            for (k = 0; k < FEASCTRL_RESET_KEEP_NB; ++k)
                s += FEASCTRL_RESET_Z[j * FEASCTRL_RESET_KEEP_NB + k] * z[i * FEASCTRL_RESET_KEEP_NB + k];
            alpha_star[i * (FEASCTRL_DEGREE + 1) + j] = s;
        }
#else
    for (i = 0; i < FEASCTRL_NALPHA; ++i) alpha_star[i] = z[i];
#endif
}

/* The reset's acceptance test on the step end ([feasibility].reset_step_end_max
 * > 0): the largest |y^d_i(T_e; alpha*) - y^d_i(T_e; alpha)| over the outputs,
 * T_e the step's end (t itself past it). The QCQP (24) asks only for the
 * least change of alpha that widens the CLF row at t; on a walking robot the
 * step end is the footfall and the state at touchdown, and a reset that moves
 * it by decimetres is refused (docs/mujoco.md, "Walking on MuJoCo"). */
feasctrl_real feasctrl_i_step_end_change(feasctrl_t *c, feasctrl_real t, const feasctrl_real *alpha_star) {
    feasctrl_work_t *w = &c->work;
    feasctrl_real te = t > FEASCTRL_STEP_DURATION ? t : FEASCTRL_STEP_DURATION;
    feasctrl_real y0[NY], y1[NY], v[NY], a[NY], d = 0;
    int i;
    feasctrl_i_eval_traj(c->alpha, te, y0, v, a, w->iw, w->w);
    feasctrl_i_eval_traj(alpha_star, te, y1, v, a, w->iw, w->w);
    for (i = 0; i < NY; ++i) {
        feasctrl_real e = absval(y1[i] - y0[i]);
        if (!(e <= d)) d = e; /* NaN counts as the largest */
    }
    return d;
}

void feasctrl_i_reset_start(feasctrl_t *c, feasctrl_real t, feasctrl_real target) {
    feasctrl_work_t *w = &c->work;
    reset_setup(c, t, target, 0);
    feasctrl_sqp_begin(&w->sqp);
    w->sqp.run.active = 1;
}

int feasctrl_i_reset_advance(feasctrl_t *c, int max_phases, int *phases, int *iters, feasctrl_real *viol,
                             int *usable) {
    feasctrl_work_t *w = &c->work;
    /* The immediate reset (max_phases 0) runs on the workspace its tick just checked; an anytime one checks
     * it before each OSQP call (the digest is ~2/3 of a tick on biped3d, and OSQP runs only where the
     * active-set method does not finish). */
    int st = feasctrl_sqp_advance(&w->sqp, &c->qp_sqp, &w->refine, w->iw, w->w, FEASCTRL_SQP_ITER_CAP, SQP_TOL,
                                  max_phases, phases, max_phases > 0 ? &c->sqp_digest : NULL);
    *iters = w->sqp.run.it;
    *usable = 0;
    if (st == FEASCTRL_RESET_PENDING) return st;
    w->sqp.run.active = 0;
    if (st == FEASCTRL_SQP_CORRUPTED) return st;
    *viol = feasctrl_sqp_violation(&w->sqp);
    *usable = feasctrl_all_finite(FEASCTRL_SQP_NZ, w->sqp.z) &&
              (st == FEASCTRL_RESET_CONVERGED || *viol <= SQP_TOL);
    return st;
}

/* Runs the SQP to its end (the immediate reset); the answer is in
 * c->work.sqp.z. Returns the reset status and whether the answer may be
 * applied (converged, or feasible and on target). */
static int reset_solve(feasctrl_t *c, feasctrl_real t, feasctrl_real target, int rate, int *iters,
                       feasctrl_real *viol, int *usable) {
    feasctrl_work_t *w = &c->work;
    int st;
    reset_setup(c, t, target, rate);
    st = feasctrl_sqp_solve(&w->sqp, &c->qp_sqp, &w->refine, w->iw, w->w, FEASCTRL_SQP_ITER_CAP, SQP_TOL,
                            iters, viol);
    w->sqp.run.active = 0;
    *usable = feasctrl_all_finite(FEASCTRL_SQP_NZ, w->sqp.z) &&
              (st == FEASCTRL_RESET_CONVERGED || *viol <= SQP_TOL);
    return st;
}

int feasctrl_i_reset_solve(feasctrl_t *c, feasctrl_real t, feasctrl_real target, int *iters, feasctrl_real *viol,
                           int *usable) {
    return reset_solve(c, t, target, 0, iters, viol, usable);
}

int feasctrl_i_reset_solve_rate(feasctrl_t *c, feasctrl_real t, feasctrl_real target, int *iters,
                                feasctrl_real *viol, int *usable) {
    return reset_solve(c, t, target, 1, iters, viol, usable);
}

int feasctrl_reset_solve(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x, feasctrl_real *alpha_star,
                         feasctrl_reset_info_t *r) {
    feasctrl_work_t *w = &c->work;
    feasctrl_real viol = 0;
    int st = feasctrl_i_check_context(c), iters = 0, usable = 0;
    if (st != FEASCTRL_OK) return st;
    if (!x || !alpha_star) return FEASCTRL_ERR_NULL;
    if ((st = feasctrl_i_rows_at(c, t, x)) != FEASCTRL_OK) return st;
    if (!feasctrl_i_sqp_solver_intact(c)) return FEASCTRL_ERR_CORRUPTED;
    /* the SQP's state is the anytime reset's: one in flight is cancelled */
    st = feasctrl_i_reset_solve(c, t, c->omega_star * FEASCTRL_RESET_TARGET_RATIO, &iters, &viol, &usable);
    feasctrl_i_reset_alpha(c, alpha_star);
    if (r) {
        r->status = st;
        r->iterations = iters;
        r->objective = w->sqp.f;
        r->w = w->sqp.z[FEASCTRL_SQP_NZ - 1];
        r->violation = viol;
    }
    w->have_qp = 0; /* the scratch no longer holds the last tick's QP */
    return FEASCTRL_OK;
}
