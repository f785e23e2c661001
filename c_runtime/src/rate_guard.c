/*
 * The rate guard ([feasibility].rate_guard_until, rate_guard_omega; docs/mujoco.md, "A guard that sees the
 * slew-rate rows"). Most failed MuJoCo walks never have the width (11) below omega*: their tick QP is
 * emptied by the slew-rate rows |u - u_prev| <= r u_max ([solver].torque_rate_max = r), which the width
 * leaves out, mostly in a step's first ticks after feasctrl_begin_step. The *rate-aware width* is the
 * width LP over the rows the tick QP has at stage 0: the CLF row as the normalised width has it, the
 * torque rows within the rate rows (box intersected with u_prev +- r u_max, feasctrl_i_torque_bounds), the
 * contact rows; every input row's scale (width_scale.h) times r, so that w is a fraction of the per-tick
 * rate range (the torque rows alone cap it in [0.5, 1]). In a step's first rate_guard_until seconds, where
 * it is at or below rate_guard_omega, the reset runs at once on the QCQP (24) whose input rows are the
 * rate-tightened ones, with the normal reset's target rule at rate_guard_omega and its acceptance tests
 * (the SQP's, reset_step_end_max), then the promise on the rate-aware width. The Python prototype is
 * sim_harness/rate_guard_study.py (RateGuardController with --guard-until).
 */
#include "feasctrl_internal.h"

#include <math.h>
#include <string.h>

#include "linalg.h"
#include "width_lp.h"
#include "width_scale.h"

void feasctrl_i_rate_rows(const feasctrl_t *c, feasctrl_real *A, feasctrl_real *b) {
    const feasctrl_work_t *w = &c->work;
    const feasctrl_real r = (feasctrl_real)FEASCTRL_TORQUE_RATE_MAX;
    int i;
    for (i = 0; i < NR; ++i) {
        feasctrl_real bi = w->b[i], s = w->width_scale[i], lo, hi;
        if (i == 0) {
            bi += FEASCTRL_C3_OVER_EPS * (feasctrl_real)FEASCTRL_V_FLOOR; /* the V-rate margin above V_f */
        } else if (i <= NU) {
            feasctrl_i_torque_bounds(c, 1, i - 1, &lo, &hi);
            bi = hi - w->u0[i - 1];
        } else if (i <= 2 * NU) {
            feasctrl_i_torque_bounds(c, 1, i - 1 - NU, &lo, &hi);
            bi = w->u0[i - 1 - NU] - lo;
        }
        if (!(s > 0)) s = 1;
        if (i > 0) s *= r;
        feasctrl_width_row(w->A + i * NY, bi, bi, s, A + i * NY, b + i);
    }
}

feasctrl_real feasctrl_i_rate_width(feasctrl_t *c, feasctrl_real *cap, int *lp_iter, int *flags) {
    feasctrl_work_t *w = &c->work;
    feasctrl_real A[NR * NY], b[NR], width = 0;
    int it = 0;
    feasctrl_i_rate_rows(c, A, b);
    /* the cold LP: the tick's warm basis (w->lp.warm_basis) is the plain width's, left as it is */
    if (feasctrl_width_lp(NR, NY, A, b, NULL, FEASCTRL_LP_MAX_ITER, &w->lp, &width, NULL, &it) < 0)
        *flags |= 1 << FEASCTRL_WARN_WIDTH_INACCURATE;
    *lp_iter += it;
    if (cap) {
        it = 0;
        if (feasctrl_width_lp(NR - 1, NY, A + NY, b + 1, NULL, FEASCTRL_LP_MAX_ITER, &w->lp, cap, NULL, &it) < 0)
            *flags |= 1 << FEASCTRL_WARN_WIDTH_INACCURATE;
        *lp_iter += it;
    }
    return width;
}

int feasctrl_i_rate_guard(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x, feasctrl_real *width,
                          int *lp_iter, int *flags, feasctrl_rate_guard_out_t *o) {
    feasctrl_work_t *w = &c->work;
    const feasctrl_real omega = (feasctrl_real)FEASCTRL_RATE_GUARD_OMEGA;
    feasctrl_real w_r, w_in = 0, target = 0, w_after, alpha_star[FEASCTRL_NALPHA], alpha_old[FEASCTRL_NALPHA];
    int i, usable = 0, tried;
    w_r = feasctrl_i_rate_width(c, &w_in, lp_iter, flags);
    if (!(w_r <= omega)) return 0; /* not fired: the normal guard decides */
    o->guard = 1;
    if (!feasctrl_i_reset_target_at(omega, w_in, &target)) {
        /* the rate-tightened input rows alone cap the rate-aware width at or below its threshold: no SQP */
        *flags |= 1 << FEASCTRL_WARN_RESET_FAILED;
        return 1;
    }
    if (!feasctrl_i_sqp_solver_intact(c)) return -1;
    o->sqp_st = feasctrl_i_reset_solve_rate(c, t, target, &o->sqp_iter, &o->viol, &usable);
    o->sqp_phases = 1 + w->sqp.run.phases;
    feasctrl_i_reset_alpha(c, alpha_star);
    /* An SQP stopped short (its iteration cap: the input-free QCQP is nonconvex, and the SQP's convexified
     * Hessian converges slowly on it) is tried as well, but kept only where the rate-aware width at its
     * alpha* is above the threshold, measured below (the promise itself, not the QCQP's w). */
    tried = feasctrl_all_finite(FEASCTRL_NALPHA, alpha_star);
    if (tried && FEASCTRL_RESET_STEP_END_MAX > 0 &&
        !(feasctrl_i_step_end_change(c, t, alpha_star) <= (feasctrl_real)FEASCTRL_RESET_STEP_END_MAX))
        tried = 0;
    if (!tried) {
        *flags |= 1 << FEASCTRL_WARN_RESET_FAILED;
        return 1;
    }
    memcpy(alpha_old, c->alpha, sizeof(alpha_old));
    for (i = 0; i < FEASCTRL_NALPHA; ++i) c->alpha[i] = alpha_star[i];
    c->param_check = feasctrl_i_param_checksum(c);
    o->qcqp_w = w->sqp.z[FEASCTRL_SQP_NZ - 1];
    o->reset = 1;
    feasctrl_i_rows_for_alpha(c, t, x);
    *width = feasctrl_i_width_now(c, lp_iter, flags); /* also the scales at alpha* (the CLF row's V) */
    w_after = feasctrl_i_rate_width(c, NULL, lp_iter, flags);
    /* The promise: the rate-aware width at alpha* above the threshold; short of it a warning, and alpha*
     * kept only if it widened the rate-aware set. */
    if (!(w_after > omega)) {
        *flags |= 1 << FEASCTRL_WARN_RESET_FAILED;
        if (!usable || !(w_after > w_r)) {
            memcpy(c->alpha, alpha_old, sizeof(alpha_old));
            c->param_check = feasctrl_i_param_checksum(c);
            o->reset = 0;
            feasctrl_i_rows_for_alpha(c, t, x);
            *width = feasctrl_i_width_now(c, lp_iter, flags);
        }
    }
    return 1;
}

int feasctrl_rate_width(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x, feasctrl_real *width,
                        feasctrl_real *input_cap) {
    feasctrl_real cap = (feasctrl_real)NAN, wr = (feasctrl_real)NAN;
    int st = feasctrl_i_check_context(c), flags = 0, it = 0;
    if (st != FEASCTRL_OK) return st;
    if (!x || !width) return FEASCTRL_ERR_NULL;
    if (!FEASCTRL_WIDTH_NORMALIZED || !((feasctrl_real)FEASCTRL_TORQUE_RATE_MAX > 0)) return FEASCTRL_ERR_BAD_CONFIG;
    if ((st = feasctrl_i_rows_at(c, t, x)) != FEASCTRL_OK) return st;
    c->work.have_qp = 0; /* the scratch no longer holds the last tick's QP */
    if (feasctrl_i_rate_rows_on(c)) wr = feasctrl_i_rate_width(c, &cap, &it, &flags);
    *width = wr;
    if (input_cap) *input_cap = cap;
    return flags ? FEASCTRL_WARN_WIDTH_INACCURATE : FEASCTRL_OK;
}
