/*
 * The controller tick: model -> feedback linearisation (15) -> rows (17)-(18)
 * -> width (11) -> guard and reset (31) -> QP (19) -> torque. See feasctrl.h
 * for the contract; the rows are tick_rows.c's, the QP tick_qp.c's, the
 * reset reset.c's.
 */
#include "feasctrl_internal.h"

#include <math.h>
#include <string.h>

#include "linalg.h"
#define FEASCTRL_SIZED_FIXED 1 /* linalg_sized.h at constant sizes only: its loops unrolled */
#include "linalg_sized.h"
#include "qp_refine.h"
#include "sqp.h"
#include "width_lp.h"

/* ---- the tick ------------------------------------------------------------- */

static void safe_torque(const feasctrl_t *c, feasctrl_real *u) {
    int i;
    if (!u) return;
    for (i = 0; i < NU; ++i) {
        feasctrl_real v = 0, um = FEASCTRL_U_MAX[i];
        if (c && c->guard_head == GUARD_HEAD && c->have_u_last) {
            v = c->u_last[i];
            um = c->u_max[i];
        }
        if (v != v || um != um) v = 0;
        u[i] = v > um ? um : (v < -um ? -um : v);
    }
}

static int fail(const feasctrl_t *c, int status, feasctrl_real *u, feasctrl_info_t *info) {
    safe_torque(c, u);
    if (info) {
        memset(info, 0, sizeof(*info));
        info->status = status;
        info->sqp_status = FEASCTRL_RESET_NONE;
        /* no width was computed: NaN, not a zero width that reads as "on the edge" */
        info->width = info->width_before = (feasctrl_real)NAN;
        info->vdot_model = info->vdot_gap = (feasctrl_real)NAN;
    }
    return status;
}

/* FEASCTRL_POLICY_NAIVE, the paper's CLF-QP without its input rows: min
 * mu'mu s.t. a' mu <= b (17) alone, in closed form; the caller clips u. The
 * multipliers are zero (no QP was solved); delta and zeta are 0. */
static void naive_clf_mu(feasctrl_work_t *w) {
    feasctrl_real aa = 0, s;
    int j;
    for (j = 0; j < NY; ++j) aa += w->a_clf[j] * w->a_clf[j];
    s = (w->b_clf >= 0 || !(aa > 0)) ? 0 : w->b_clf / aa;
    for (j = 0; j < NZ; ++j) w->qp_z[j] = 0;
    for (j = 0; j < NY; ++j) w->qp_z[j] = s * w->a_clf[j];
    for (j = 0; j < NC; ++j) w->qp_y[j] = 0;
}

int feasctrl_step(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x, feasctrl_real *u, feasctrl_info_t *info) {
    feasctrl_work_t *w;
    feasctrl_real ratio, width, width_before, bmax = 1, delta, qcqp_w = 0, viol = 0;
    int st, i, j, lp_iter = 0, relaxed, stage, qp_st = 0, qp_iter = 0, ref_st = 0, ref_iter = 0, flags = 0, status;
    int guard = 0, reset = 0, sqp_st = FEASCTRL_RESET_NONE, sqp_iter = 0, rate_relaxed = 0, usable = 0, sqp_phases = 0;
    int empty19;
    int solved_once, rate_guard = 0;
    feasctrl_real zeta = 0;

    st = feasctrl_i_check_context(c);
    if (st != FEASCTRL_OK) return fail(st == FEASCTRL_ERR_CORRUPTED ? NULL : c, st, u, info);
    if (!x || !u) return fail(c, FEASCTRL_ERR_NULL, u, info);
    if (!feasctrl_all_finite(1, &t) || t < 0 || t > FEASCTRL_T_MAX) return fail(c, FEASCTRL_ERR_BAD_TIME, u, info);
    if (!feasctrl_all_finite(FEASCTRL_NX, x)) return fail(c, FEASCTRL_ERR_BAD_STATE, u, info);
    for (i = 0; i < FEASCTRL_NX; ++i)
        if (absval(x[i]) > FEASCTRL_X_ABS_MAX[i]) return fail(c, FEASCTRL_ERR_BAD_STATE, u, info);

    w = &c->work;
    PROF_START(c);
    feasctrl_i_eval_model(c, x);
    PROF_MARK(c, 0);
    memcpy(w->LU, w->J, sizeof(w->LU));
    ratio = feasctrl_lu_factor_sized(NQ, w->LU, w->piv);
    if (!(ratio > SINGULAR_RATIO)) return fail(c, FEASCTRL_ERR_SINGULAR, u, info);
    if (ratio < ILL_RATIO) flags |= 1 << FEASCTRL_WARN_ILL_CONDITIONED;
    feasctrl_i_rows_for_state(c);
    feasctrl_i_rows_for_alpha(c, t, x);
    if (!feasctrl_all_finite(NR * NY, w->A) || !feasctrl_all_finite(NR, w->b))
        return fail(c, FEASCTRL_ERR_SINGULAR, u, info);
    PROF_MARK(c, 1);

    /* The width (11) of the rows; the guard (29)-(30); the reset map (31). */
    width = width_before = feasctrl_i_width_now(c, &lp_iter, &flags);
    PROF_MARK(c, 2);
    /* An SQP in flight has status RUNNING and exists only with a budget: anything else is overwritten
     * scratch, and no SQP is in flight (never an answer applied from it). */
    if (w->sqp.run.active && (c->reset_budget <= 0 || w->sqp.run.status != FEASCTRL_SQP_RUNNING))
        w->sqp.run.active = 0;
    if (FEASCTRL_RATE_GUARD_UNTIL > 0 && c->enable_reset && !w->sqp.run.active && c->reset_budget == 0 &&
        t < (feasctrl_real)FEASCTRL_RATE_GUARD_UNTIL && feasctrl_i_rate_rows_on(c)) {
        /* The rate guard (rate_guard.c), in a step's first ticks: where it fires, it decides this tick's
         * reset (its own acceptance tests); where not, the normal guard below. */
        feasctrl_rate_guard_out_t o = {0, 0, FEASCTRL_RESET_NONE, 0, 0, 0, 0};
        rate_guard = feasctrl_i_rate_guard(c, t, x, &width, &lp_iter, &flags, &o);
        if (rate_guard < 0) return fail(NULL, FEASCTRL_ERR_CORRUPTED, u, info);
        guard = o.guard;
        reset = o.reset;
        sqp_st = o.sqp_st;
        sqp_iter = o.sqp_iter;
        sqp_phases = o.sqp_phases;
        viol = o.viol;
        qcqp_w = o.qcqp_w;
    }
    if (rate_guard) {
        /* done: the rate guard's reset and its tests */
    } else if (c->enable_reset && w->sqp.run.active) {
        /* An anytime reset in flight: its next phases, within the budget. */
        guard = width <= c->omega_star;
        sqp_st = feasctrl_i_reset_advance(c, c->reset_budget, &sqp_phases, &sqp_iter, &viol, &usable);
        if (sqp_st == FEASCTRL_SQP_CORRUPTED) return fail(NULL, FEASCTRL_ERR_CORRUPTED, u, info);
    } else if (c->enable_reset && width <= c->omega_star) {
        feasctrl_real w_in = feasctrl_i_input_margin(c, &flags), target = 0;
        guard = 1;
        /* The SQP's OSQP workspace is checked before OSQP runs on it: here for the immediate reset,
         * which runs on it at once; an anytime reset checks it in the subproblem before each OSQP
         * call (feasctrl_i_reset_advance), so its guard tick, whose set-up does not touch it,
         * skips the digest (on biped3d 302 k of the set-up tick's 930 k x86 instructions). */
        if (c->reset_budget == 0 && !feasctrl_i_sqp_solver_intact(c))
            return fail(NULL, FEASCTRL_ERR_CORRUPTED, u, info);
        if (!feasctrl_i_reset_target(c, w_in, &target)) {
            /* The torque and contact rows alone cap the width at or below
             * omega*: no alpha lifts it above the guard's threshold (alpha
             * moves only the CLF row), so no SQP is run (sqp_status NONE),
             * alpha is kept and the tick warns. */
            flags |= 1 << FEASCTRL_WARN_RESET_FAILED;
        } else {
            /* The set-up is the first phase; immediate (budget 0): all the others too. */
            if (c->reset_budget == 0) {
                sqp_st = feasctrl_i_reset_solve(c, t, target, &sqp_iter, &viol, &usable);
                sqp_phases = 1 + w->sqp.run.phases;
            } else {
                /* anytime: the set-up, then up to budget - 1 phases on this tick */
                feasctrl_i_reset_start(c, t, target);
                sqp_st = FEASCTRL_RESET_PENDING;
                if (c->reset_budget > 1)
                    sqp_st = feasctrl_i_reset_advance(c, c->reset_budget - 1, &sqp_phases, &sqp_iter, &viol,
                                                      &usable);
                ++sqp_phases;
                if (sqp_st == FEASCTRL_SQP_CORRUPTED) return fail(NULL, FEASCTRL_ERR_CORRUPTED, u, info);
            }
        }
    }
    if (!rate_guard && sqp_st != FEASCTRL_RESET_NONE && sqp_st != FEASCTRL_RESET_PENDING) {
        /* The reset's answer, on the tick whose phases finished the SQP. */
        /* The acceptance test: alpha* refused (kept alpha, status 6) where it
         * moves the step end beyond the bound. */
        feasctrl_real alpha_star[FEASCTRL_NALPHA];
        feasctrl_i_reset_alpha(c, alpha_star);
        if (usable && FEASCTRL_RESET_STEP_END_MAX > 0 &&
            !(feasctrl_i_step_end_change(c, t, alpha_star) <= (feasctrl_real)FEASCTRL_RESET_STEP_END_MAX))
            usable = 0;
        if (usable) {
            feasctrl_real alpha_old[FEASCTRL_NALPHA];
            memcpy(alpha_old, c->alpha, sizeof(alpha_old));
            for (i = 0; i < FEASCTRL_NALPHA; ++i) c->alpha[i] = alpha_star[i];
            qcqp_w = w->sqp.z[FEASCTRL_SQP_NZ - 1];
            c->param_check = feasctrl_i_param_checksum(c);
            reset = 1;
            feasctrl_i_rows_for_alpha(c, t, x);
            width = feasctrl_i_width_now(c, &lp_iter, &flags);
            /* The promise: the guard's own width at alpha* above omega*. Short of
             * it (the QCQP's w bounds the width from below and its target is
             * above omega*, so only an inexact solve gets here): a warning, and
             * alpha* kept only if it widened the set. */
            if (!(width > c->omega_star)) {
                flags |= 1 << FEASCTRL_WARN_RESET_FAILED;
                if (!(width > width_before)) {
                    memcpy(c->alpha, alpha_old, sizeof(alpha_old));
                    c->param_check = feasctrl_i_param_checksum(c);
                    reset = 0;
                    feasctrl_i_rows_for_alpha(c, t, x);
                    width = feasctrl_i_width_now(c, &lp_iter, &flags);
                }
            }
        } else {
            flags |= 1 << FEASCTRL_WARN_RESET_FAILED;
        }
    }
    PROF_MARK(c, 3);
    for (i = 0; i < NR; ++i)
        if (absval(w->b[i]) > bmax) bmax = absval(w->b[i]);
    /* (19) is empty where the width is below 0 (to rounding); with the soft CLF row the tick starts at the
     * CLF-relaxed stage whatever the width, and the warning and the naive policy follow the width. */
    empty19 = !(width >= -WIDTH_TOL * bmax);
    stage = (empty19 || FEASCTRL_CLF_SOFT_GAIN > 0) ? 1 : 0;

    for (solved_once = 0;;) {
        int more = 0, more_ref = 0;
        if ((FEASCTRL_CLF_SOFT_GAIN > 0 ? empty19 : stage > 0) && c->infeasible_policy == FEASCTRL_POLICY_NAIVE) {
            naive_clf_mu(w);
            qp_st = OSQP_SOLVED;
            ref_st = FEASCTRL_REFINE_OK;
            break;
        }
        qp_st = feasctrl_i_solve_qp(c, stage, width, solved_once, &more, &ref_st, &more_ref);
        solved_once = 1;
        qp_iter += more;
        ref_iter += more_ref;
        if (qp_st == -2) break;
        /* The width said feasible to rounding, or the relaxed set is still
         * empty (torque bounds against contact rows): relax one step more. */
        if (stage < MAX_STAGE && (ref_st == FEASCTRL_REFINE_INFEASIBLE || qp_st == OSQP_PRIMAL_INFEASIBLE)) {
            int next = stage + 1;
            if (next == STAGE_RATE && !feasctrl_i_rate_rows_on(c)) ++next; /* no rate rows to drop */
            if (next > MAX_STAGE) break;
            stage = next;
            continue;
        }
        break;
    }
    if (qp_st == -2) return fail(NULL, FEASCTRL_ERR_CORRUPTED, u, info);
    if (ref_st != FEASCTRL_REFINE_OK &&
        (qp_st < 0 || !(qp_st == OSQP_SOLVED || qp_st == OSQP_SOLVED_INACCURATE || qp_st == OSQP_MAX_ITER_REACHED))) {
        osqp_cold_start(&c->qp.ws_solver);
        w->have_qp = 0;
        return fail(c, FEASCTRL_ERR_QP_FAILED, u, info);
    }
    relaxed = FEASCTRL_CLF_SOFT_GAIN > 0 ? (empty19 || stage > 1) : stage > 0;
    rate_relaxed = stage >= STAGE_RATE && feasctrl_i_rate_rows_on(c);
    if (ref_st != FEASCTRL_REFINE_OK && qp_st != OSQP_SOLVED) flags |= 1 << FEASCTRL_WARN_QP_INACCURATE;
    if (relaxed) flags |= 1 << FEASCTRL_WARN_QP_INFEASIBLE;
    delta = w->qp_z[COL_DELTA];
    /* the soft row traded V's rate for |mu - target| on a tick whose set is not empty: say so */
    if (FEASCTRL_CLF_SOFT_GAIN > 0 && !relaxed && delta > CLF_SOFTENED_TOL * (1 + bmax)) flags |= 1 << FEASCTRL_WARN_CLF_SOFTENED;
#if FEASCTRL_QP_TICK_HAS_ZETA
    zeta = w->qp_z[COL_ZETA];
    if (stage == STAGE_CONTACT && zeta > CLAMP_TOL * (1 + bmax)) flags |= 1 << FEASCTRL_WARN_CONTACT_RELAXED;
#endif
    PROF_MARK(c, 4);

    /* u = N mu + u0, (15); held within the bounds whatever the QP's accuracy. */
    {
        feasctrl_real un[NU];
        for (i = 0; i < NU; ++i) {
            feasctrl_real s = w->u0[i], um = c->u_max[i];
            for (j = 0; j < NY; ++j) s += w->N[i + j * NU] * w->qp_z[j];
            if (s > um || s < -um) {
                if (absval(s) - um > CLAMP_TOL * um) flags |= 1 << FEASCTRL_WARN_TORQUE_CLAMPED;
                s = s > um ? um : -um;
            }
            un[i] = s;
        }
        if (!feasctrl_all_finite(NU, un)) {
            w->have_qp = 0;
            return fail(c, FEASCTRL_ERR_QP_FAILED, u, info);
        }
        memcpy(u, un, sizeof(un));
        memcpy(c->u_last, un, sizeof(un));
    }
    c->have_u_last = 2;
    c->u_last_check = feasctrl_i_u_last_checksum(c);

    /* Multipliers in the paper's rows: OSQP's y_i > 0 is the upper torque row,
     * y_i < 0 the lower one. */
    w->lambda[0] = w->qp_y[ROW_CLF] > 0 ? w->qp_y[ROW_CLF] : 0;
    for (i = 0; i < NU; ++i) {
        feasctrl_real yi = w->qp_y[ROW_TORQUE + i];
        w->lambda[1 + i] = yi > 0 ? yi : 0;
        w->lambda[1 + NU + i] = yi < 0 ? -yi : 0;
    }
    for (i = 0; i < FEASCTRL_NZMP; ++i)
        w->lambda[1 + 2 * NU + i] = w->qp_y[ROW_ZMP + i] > 0 ? w->qp_y[ROW_ZMP + i] : 0;
    memcpy(w->A_last, w->A, sizeof(w->A));
    memcpy(w->b_last, w->b, sizeof(w->b));
    w->have_last = 1;
    w->have_qp = 1;
    w->qp_relaxed_last = stage;

    /* The model's V-rate at the QP's mu, and the plant's since the last comparable tick against it. */
    {
        feasctrl_real vdot = -w->b_clf - FEASCTRL_C3_OVER_EPS * w->V, gap = (feasctrl_real)NAN;
        for (j = 0; j < NY; ++j) vdot += w->a_clf[j] * w->qp_z[j];
        /* at least 1 us apart: a finite difference over less is rounding, and could overflow */
        if (w->vdot_have && !reset && t - w->vdot_t >= (feasctrl_real)1e-6)
            gap = (w->V - w->vdot_V) / (t - w->vdot_t) - w->vdot_model;
        w->vdot_V = w->V;
        w->vdot_model = vdot;
        w->vdot_t = t;
        w->vdot_have = 1;
        if (info) {
            info->vdot_model = vdot;
            info->vdot_gap = gap;
        }
    }

    status = FEASCTRL_OK;
    {
        static const int priority[] = {FEASCTRL_WARN_CONTACT_RELAXED, FEASCTRL_WARN_QP_INFEASIBLE,
                                       FEASCTRL_WARN_RESET_FAILED, FEASCTRL_WARN_CLF_SOFTENED,
                                       FEASCTRL_WARN_QP_INACCURATE, FEASCTRL_WARN_TORQUE_CLAMPED,
                                       FEASCTRL_WARN_ILL_CONDITIONED, FEASCTRL_WARN_WIDTH_INACCURATE};
        for (i = 0; i < (int)(sizeof(priority) / sizeof(priority[0])); ++i)
            if (flags & (1 << priority[i])) { status = priority[i]; break; }
    }
    if (info) {
        info->status = status;
        info->width = width;
        info->reset = reset;
        info->V = w->V;
        info->qp_iter = qp_iter;
        info->qp_relaxed = relaxed;
        info->qp_refined = ref_st == FEASCTRL_REFINE_OK;
        info->refine_iter = ref_iter;
        info->delta = (relaxed || FEASCTRL_CLF_SOFT_GAIN > 0) ? delta : 0;
        info->zeta = zeta;
        info->lp_iter = lp_iter;
        info->pivot_ratio = ratio;
        info->guard = guard;
        info->sqp_status = sqp_st;
        info->sqp_iter = sqp_iter;
        info->qcqp_w = qcqp_w;
        info->width_before = width_before;
        for (j = 0; j < NY; ++j) info->mu[j] = w->qp_z[j];
        info->rate_relaxed = rate_relaxed;
        info->sqp_phases = sqp_phases;
    }
    PROF_MARK(c, 5);
    return status;
}

int feasctrl_last_qp(const feasctrl_t *c, feasctrl_real *A, feasctrl_real *b, feasctrl_real *lambda) {
    int st = feasctrl_i_check_context(c);
    if (st != FEASCTRL_OK) return st;
    if (!c->work.have_last) return FEASCTRL_ERR_NOT_INITIALISED;
    if (A) memcpy(A, c->work.A_last, sizeof(c->work.A_last));
    if (b) memcpy(b, c->work.b_last, sizeof(c->work.b_last));
    if (lambda) memcpy(lambda, c->work.lambda, sizeof(c->work.lambda));
    return FEASCTRL_OK;
}

int feasctrl_width(feasctrl_t *c, const feasctrl_real *A, const feasctrl_real *b, int nrows,
                   const feasctrl_real *scales, feasctrl_real *width, feasctrl_real *mu, int *iters) {
    int st;
    if (!c || !A || !b || !width) return FEASCTRL_ERR_NULL;
    if (nrows < 1 || nrows > NR) return FEASCTRL_ERR_BAD_CONFIG;
    if (!feasctrl_all_finite(nrows * NY, A) || !feasctrl_all_finite(nrows, b) ||
        (scales && !feasctrl_all_finite(nrows, scales)))
        return FEASCTRL_ERR_BAD_CONFIG;
    if (scales) {
        int i;
        for (i = 0; i < nrows; ++i)
            if (!(scales[i] >= 0)) return FEASCTRL_ERR_BAD_CONFIG; /* a negative scale would flip the row */
    }
    st = feasctrl_width_lp(nrows, NY, A, b, scales, FEASCTRL_LP_MAX_ITER, &c->work.lp, width, mu, iters);
    return st < 0 ? FEASCTRL_WARN_WIDTH_INACCURATE : FEASCTRL_OK;
}
