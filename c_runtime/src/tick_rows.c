/*
 * The tick's rows: the generated model, the feedback-linearising law (15),
 * the rows (17)-(18) of the QP (19), and their width (11).
 */
#include "feasctrl_internal.h"

#include <stddef.h>
#include <string.h>

#include "linalg.h"
#define FEASCTRL_SIZED_FIXED 1 /* linalg_sized.h at constant sizes only: its loops unrolled */
#include "linalg_sized.h"
#include "width_lp.h"
#include "width_scale.h"

void feasctrl_i_eval_model(feasctrl_t *c, const feasctrl_real *x) {
    feasctrl_work_t *w = &c->work;
    const feasctrl_real *arg[FEASCTRL_GEN_SZ_ARG] = {0};
    feasctrl_real *res[FEASCTRL_GEN_SZ_RES] = {0};
    arg[0] = x;
    arg[1] = x + NQ;
    res[0] = w->D;
    res[1] = w->h;
    res[2] = w->y;
    res[3] = w->J;
    res[4] = w->Jdqd;
#if FEASCTRL_NZMP > 0
    res[5] = w->W;
    res[6] = w->w0;
#endif
#if FEASCTRL_STANCE_MODELS > 1
    /* The context's stance leg picks the model. */
    switch (c->stance) {
    case 1:
        FEASCTRL_GEN_MODEL_1(arg, res, w->iw, w->w, 0);
        break;
    default:
        FEASCTRL_GEN_MODEL(arg, res, w->iw, w->w, 0);
        break;
    }
#else
    FEASCTRL_GEN_MODEL(arg, res, w->iw, w->w, 0);
#endif
}

static void eval_clf(feasctrl_work_t *w) {
    const feasctrl_real *arg[FEASCTRL_GEN_SZ_ARG] = {0};
    feasctrl_real *res[FEASCTRL_GEN_SZ_RES] = {0};
    arg[0] = w->eta;
    res[0] = &w->V;
    res[1] = w->a_clf;
    res[2] = &w->b_clf;
    FEASCTRL_GEN_CLF(arg, res, w->iw, w->w, 0);
}

/* The law (15) in v = mu + yddot^d: u = N v + c0 with N = A_io^-1 = D J^-1 and
 * c0 = h - N Jdot qdot; only J is factorised, never D. Independent of alpha. */
/* the law needs J square and fully actuated (N = D J^-1, NU x NY from NQ x NQ): N's storage holds NQ x NU */
FEASCTRL_LAYOUT_CHECK(law_square, FEASCTRL_NQ == FEASCTRL_NY && FEASCTRL_NU == FEASCTRL_NQ);
static void linearise(feasctrl_work_t *w) {
    int i, j;
    /* Row i of N solves J' n_i = D[:, i] (D is symmetric): all NU at once, N's column-major storage being
     * the right sides' row-major block (N[i + j NU] = entry j of the i-th) */
    for (i = 0; i < NU; ++i)
        for (j = 0; j < NQ; ++j) w->N[i + j * NU] = w->D[j + i * NQ];
    feasctrl_lu_solve_t_multi_sized(NQ, w->LU, w->piv, w->N, NU, NU);
    for (i = 0; i < NU; ++i) {
        feasctrl_real s = w->h[i];
        for (j = 0; j < NY; ++j) s -= w->N[i + j * NU] * w->Jdqd[j];
        w->c0[i] = s;
    }
}

/* The input rows (18) as R v + r <= 0: A_u = [I; -I] on u = N v + c0, then the ZMP rows. */
static void input_rows(feasctrl_t *c) {
    feasctrl_work_t *w = &c->work;
    int i, j;
    for (i = 0; i < NU; ++i) {
        for (j = 0; j < NY; ++j) {
            w->Rin[i + j * NIN] = w->N[i + j * NU];
            w->Rin[NU + i + j * NIN] = -w->N[i + j * NU];
        }
        w->rin[i] = w->c0[i] - c->u_max[i];
        w->rin[NU + i] = -w->c0[i] - c->u_max[i];
    }
#if FEASCTRL_NZMP > 0
    /* Contact rows C w <= d with w = W qddot + w0 and qddot = J^-1 (v - Jdot qdot):
     * R_c = C W J^-1, r_c = C (w0 - W J^-1 Jdot qdot) - d. */
    {
        int k, r;
        feasctrl_real wv[6], WJ[6 * NQ];
        /* the rows of W J^-1, all six at once: W's column-major storage is their right sides' row-major block */
        for (j = 0; j < 6 * NQ; ++j) WJ[j] = w->W[j];
        feasctrl_lu_solve_t_multi_sized(NQ, w->LU, w->piv, WJ, 6, 6);
        for (r = 0; r < 6; ++r) {
            feasctrl_real s = w->w0[r];
            for (j = 0; j < NY; ++j) {
                w->Wj[r * NY + j] = WJ[r + j * 6];
                s -= WJ[r + j * 6] * w->Jdqd[j];
            }
            wv[r] = s;
        }
        for (k = 0; k < FEASCTRL_NZMP; ++k) {
            const feasctrl_real *Ck = FEASCTRL_ZMP_C + 6 * k;
            feasctrl_real s = -FEASCTRL_ZMP_D[k];
            for (j = 0; j < NY; ++j) {
                feasctrl_real a = 0;
                for (r = 0; r < 6; ++r) a += Ck[r] * w->Wj[r * NY + j];
                w->Rin[2 * NU + k + j * NIN] = a;
            }
            for (r = 0; r < 6; ++r) s += Ck[r] * wv[r];
            w->rin[2 * NU + k] = s;
        }
    }
#endif
}

/* The tracking error eta = (y - y^d, J qdot - ydot^d) and u0 = N yddot^d + c0 (the law at mu = 0). */
static void errors_for_alpha(feasctrl_work_t *w, const feasctrl_real *qd) {
    int i, j;
    for (i = 0; i < NY; ++i) {
        /* feasctrl_wide: J qdot - ydot^d in double where a float build asks for it (feasctrl_real.h):
         * |J qdot| is up to 1e3 times |eta|, so its float sum's rounding is eta's largest error */
        feasctrl_wide s = 0;
        for (j = 0; j < NQ; ++j) s += (feasctrl_wide)w->J[i + j * NY] * qd[j];
        w->eta[i] = w->y[i] - w->yd[i];
        w->eta[NY + i] = (feasctrl_real)(s - w->yd_dot[i]);
    }
    for (i = 0; i < NU; ++i) {
        feasctrl_real s = w->c0[i];
        for (j = 0; j < NY; ++j) s += w->N[i + j * NU] * w->yd_ddot[j];
        w->u0[i] = s;
    }
}

/* The rows A mu <= b of (10): the CLF row (17), then the input rows (18) in mu. */
static void build_rows(feasctrl_work_t *w) {
    int i, j;
    for (j = 0; j < NY; ++j) w->A[j] = w->a_clf[j];
    w->b[0] = w->b_clf;
    for (i = 0; i < NIN; ++i) {
        feasctrl_real s = -w->rin[i];
        for (j = 0; j < NY; ++j) {
            w->A[(1 + i) * NY + j] = w->Rin[i + j * NIN];
            s -= w->Rin[i + j * NIN] * w->yd_ddot[j];
        }
        w->b[1 + i] = s;
    }
}

/* The state's part of a tick: the law's N and c0 and the input rows. The
 * model (eval_model) and the LU of J must be current. */
void feasctrl_i_rows_for_state(feasctrl_t *c) {
    linearise(&c->work);
    input_rows(c);
}

/* Everything of a tick that depends on alpha: trajectory, error, CLF row, rows. */
void feasctrl_i_rows_for_alpha(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x) {
    feasctrl_work_t *w = &c->work;
    feasctrl_i_eval_traj(c->alpha, t, w->yd, w->yd_dot, w->yd_ddot, w->iw, w->w);
    errors_for_alpha(w, x + NQ);
    eval_clf(w);
    build_rows(w);
}

/* The width (11) of this tick's rows: the paper's as they stand, or the
 * normalised one (width_scale.h: torque rows in fractions of u_max, the CLF
 * row in V-rate units above the floor V_f). */
feasctrl_real feasctrl_i_width_now(feasctrl_t *c, int *lp_iter, int *flags) {
    feasctrl_work_t *w = &c->work;
    feasctrl_real width = 0;
    int st, n = NR, in_mu = 1;
    const feasctrl_real *A = w->A, *b = w->b;
    if (FEASCTRL_WIDTH_NORMALIZED) {
        int bad = feasctrl_width_scales(w, c->u_max) != 0;
        if (bad) *flags |= 1 << FEASCTRL_WARN_WIDTH_INACCURATE;
        /* in normalised torque where the build says so (width_scale.h), else in mu */
        n = (FEASCTRL_WIDTH_TORQUE_SPACE && !bad) ? feasctrl_width_rows_torque(w, c->u_max) : -1;
        in_mu = n < 0;
        if (n < 0) n = feasctrl_width_rows(w);
        A = w->width_A;
        b = w->width_b;
    }
    st = feasctrl_width_lp_warm(n, NY, A, b, NULL, FEASCTRL_LP_MAX_ITER, &w->lp, &width, w->width_mu, lp_iter);
    if (st < 0) *flags |= 1 << FEASCTRL_WARN_WIDTH_INACCURATE;
    /* the centre, for stage 0's witness (tick_stage0.c): only a point in mu of an optimal LP */
    w->have_width_mu = in_mu && st == FEASCTRL_LP_OPTIMAL;
    return width;
}

/* The margin of the input rows alone (torque and contact rows: the width
 * LP's rows but the CLF row). mu ranges over all of R^m and u = N (mu + ...) + h
 * over all of R^n, so this margin is the state's: alpha moves only the CLF
 * row, and no reset can raise the width above it. Evaluated after width_now
 * (its scaled rows). */
feasctrl_real feasctrl_i_input_margin(feasctrl_t *c, int *flags) {
    feasctrl_work_t *w = &c->work;
    feasctrl_real margin = 0;
    int iters = 0;
    const feasctrl_real *A = FEASCTRL_WIDTH_NORMALIZED ? w->width_A : w->A;
    const feasctrl_real *b = FEASCTRL_WIDTH_NORMALIZED ? w->width_b : w->b;
    if (feasctrl_width_lp(NR - 1, NY, A + NY, b + 1, NULL, FEASCTRL_LP_MAX_ITER, &w->lp, &margin, NULL, &iters) < 0)
        *flags |= 1 << FEASCTRL_WARN_WIDTH_INACCURATE;
    return margin;
}

int feasctrl_i_rows_at(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x) {
    feasctrl_work_t *w = &c->work;
    if (!feasctrl_all_finite(1, &t) || t < 0 || t > FEASCTRL_T_MAX) return FEASCTRL_ERR_BAD_TIME;
    if (!feasctrl_all_finite(FEASCTRL_NX, x)) return FEASCTRL_ERR_BAD_STATE;
    feasctrl_i_eval_model(c, x);
    memcpy(w->LU, w->J, sizeof(w->LU));
    if (!(feasctrl_lu_factor(NQ, w->LU, w->piv) > SINGULAR_RATIO)) return FEASCTRL_ERR_SINGULAR;
    feasctrl_i_rows_for_state(c);
    feasctrl_i_rows_for_alpha(c, t, x);
    if (FEASCTRL_WIDTH_NORMALIZED) (void)feasctrl_width_scales(w, c->u_max);
    return FEASCTRL_OK;
}
