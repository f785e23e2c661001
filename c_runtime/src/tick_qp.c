/*
 * The tick QP (19) and its relaxations: the data in codegen/tick_qp.py's
 * layout, the cost with the torque-rate term, the unit form, and the solve
 * (the warm active-set method, else the embedded OSQP and the refinement).
 */
#include "feasctrl_internal.h"

#include <math.h>
#include <string.h>

#include "linalg.h"
#define FEASCTRL_SIZED_FIXED 1 /* linalg_sized.h at constant sizes only: its loops unrolled */
#include "linalg_sized.h"
#include "qp_refine.h"
#include "width_lp.h"

/* ---- the tick QP ------------------------------------------------------------- */

/* The slew-rate rows |u_i - u_prev,i| <= r u_max,i (r = FEASCTRL_TORQUE_RATE_MAX)
 * are on when r > 0, every bound is finite and there is a last torque in
 * this step's labels: within a step, and across a leg swap (begin_step
 * relabels it, [walking] robots only). */
int feasctrl_i_rate_rows_on(const feasctrl_t *c) {
    feasctrl_real r = (feasctrl_real)FEASCTRL_TORQUE_RATE_MAX;
    int i;
    if (!(r > 0) || c->have_u_last == 0 || (c->have_u_last == 1 && !FEASCTRL_HAS_RELABEL)) return 0;
    for (i = 0; i < NU; ++i) {
        feasctrl_real d = r * c->u_max[i];
        if (!feasctrl_all_finite(1, &d) || !feasctrl_all_finite(1, &c->u_last[i])) return 0;
    }
    return 1;
}

/* Torque row i's bounds: the box, within u_prev +- r u_max when the rate rows are on (never empty:
 * u_prev is within the box). */
void feasctrl_i_torque_bounds(const feasctrl_t *c, int rate, int i, feasctrl_real *lo, feasctrl_real *hi) {
    *lo = -c->u_max[i];
    *hi = c->u_max[i];
    if (rate) {
        feasctrl_real d = (feasctrl_real)FEASCTRL_TORQUE_RATE_MAX * c->u_max[i];
        if (c->u_last[i] - d > *lo) *lo = c->u_last[i] - d;
        if (c->u_last[i] + d < *hi) *hi = c->u_last[i] + d;
    }
}

/* The tick QP's bounds at a stage (the only data that differ between a tick's stages). */
static void build_bounds(feasctrl_t *c, int stage) {
    feasctrl_work_t *w = &c->work;
    int i, rate = stage < STAGE_RATE && feasctrl_i_rate_rows_on(c);
    w->qp_l[ROW_CLF] = -OSQP_INFTY;
    w->qp_u[ROW_CLF] = w->b_clf;
    for (i = 0; i < NU; ++i) {
        feasctrl_real lo, hi;
        feasctrl_i_torque_bounds(c, rate, i, &lo, &hi);
        w->qp_l[ROW_TORQUE + i] = lo - w->u0[i];
        w->qp_u[ROW_TORQUE + i] = hi - w->u0[i];
    }
    for (i = 0; i < FEASCTRL_NZMP; ++i) {
        w->qp_l[ROW_ZMP + i] = -OSQP_INFTY;
        w->qp_u[ROW_ZMP + i] = w->b[1 + 2 * NU + i];
    }
    w->qp_l[ROW_DELTA] = 0;
    w->qp_u[ROW_DELTA] = stage >= STAGE_CLF ? OSQP_INFTY : 0;
#if FEASCTRL_QP_TICK_HAS_ZETA
    w->qp_l[ROW_ZETA] = 0;
    w->qp_u[ROW_ZETA] = stage >= STAGE_CONTACT ? OSQP_INFTY : 0;
#endif
}

/* The QP data in codegen/tick_qp.py's layout over z = (mu, delta[, zeta]).
 * stage 0: the QP (19) within the rate rows; STAGE_CLF: the CLF row relaxed;
 * STAGE_RATE: the rate rows dropped too; STAGE_CONTACT: the contact rows too.
 * The rate rows tighten the torque rows' bounds to the intersection of the
 * box and u_prev +- r u_max (never empty: u_prev is within the box). */
static void build_qp(feasctrl_t *c, int stage) {
    feasctrl_work_t *w = &c->work;
    int i, j;
    /* OSQP's A values, column by column (FEASCTRL_QP_TICK_*: a mu column holds every row
     * from the CLF row to the last ZMP row, so a row's index is its place in the column). */
    for (j = 0; j < NY; ++j) {
        feasctrl_real *col = w->qp_Ax + (FEASCTRL_QP_TICK_COL_MU + j) * FEASCTRL_QP_TICK_MU_NNZ;
        col[ROW_CLF] = w->a_clf[j];
        for (i = 0; i < NU; ++i) col[ROW_TORQUE + i] = w->N[i + j * NU];
        for (i = 0; i < FEASCTRL_NZMP; ++i) col[ROW_ZMP + i] = w->Rin[2 * NU + i + j * NIN];
    }
    w->qp_Ax[FEASCTRL_QP_TICK_AX_DELTA] = -1;    /* delta's column: the CLF row, then delta's own */
    w->qp_Ax[FEASCTRL_QP_TICK_AX_DELTA + 1] = 1;
#if FEASCTRL_QP_TICK_HAS_ZETA
    for (i = 0; i < FEASCTRL_NZMP; ++i) w->qp_Ax[FEASCTRL_QP_TICK_AX_ZETA + i] = -1; /* the ZMP rows, then zeta's */
    w->qp_Ax[FEASCTRL_QP_TICK_AX_ZETA + FEASCTRL_NZMP] = 1;
#endif
    build_bounds(c, stage);
    /* The same constraints, dense and row-major, for the refinement. */
    for (i = 0; i < NC * NZ; ++i) w->qp_C[i] = 0;
    for (j = 0; j < NY; ++j) w->qp_C[ROW_CLF * NZ + FEASCTRL_QP_TICK_COL_MU + j] = w->a_clf[j];
    w->qp_C[ROW_CLF * NZ + COL_DELTA] = -1;
    for (i = 0; i < NU; ++i)
        for (j = 0; j < NY; ++j) w->qp_C[(ROW_TORQUE + i) * NZ + FEASCTRL_QP_TICK_COL_MU + j] = w->N[i + j * NU];
#if FEASCTRL_QP_TICK_HAS_ZETA
    for (i = 0; i < FEASCTRL_NZMP; ++i) {
        for (j = 0; j < NY; ++j)
            w->qp_C[(ROW_ZMP + i) * NZ + FEASCTRL_QP_TICK_COL_MU + j] = w->Rin[2 * NU + i + j * NIN];
        w->qp_C[(ROW_ZMP + i) * NZ + COL_ZETA] = -1;
    }
#endif
    w->qp_C[ROW_DELTA * NZ + COL_DELTA] = 1;
#if FEASCTRL_QP_TICK_HAS_ZETA
    w->qp_C[ROW_ZETA * NZ + COL_ZETA] = 1;
#endif
}

/* The tick QP's cost 1/2 z'Pz + q'z over z = (mu, delta[, zeta]): mu'mu, the
 * relaxations' weights, and the torque-rate term lambda_w |S (N mu + u0 - u_prev)|^2,
 * S = diag(u_max)^-1 (codegen/tick_qp.py). It acts where the bounds bind:
 * lambda_w = lambda s(width), s rising linearly from 0 at the width
 * FEASCTRL_RATE_ONSET to 1 at FEASCTRL_RATE_FULL, so a roomy step keeps
 * the exact linearisation (a rate term there lags the feed-forward, and the
 * gait's step map loses its fixed point). None on a context's or a step's
 * first tick. P in qp_Px (the OSQP pattern, FEASCTRL_QP_TICK_P_*: upper triangle of
 * the mu block, then the diagonal), its Cholesky factor in qp_L, q in qp_q. */
#ifdef FEASCTRL_USE_FLOAT
#define FEASCTRL_QP_SQRT sqrtf
#else
#define FEASCTRL_QP_SQRT sqrt
#endif

/* The tick QP's cost without the torque-rate term (weight 0 this tick, or no last torque):
 * P diagonal, q = 0 (tick_cost); the feedback target (FEASCTRL_CLF_FEEDBACK) has q != 0. */
static int qp_cost_is_diagonal(const feasctrl_t *c) {
    return !(c->work.rate_weight > 0 && c->have_u_last == 2) && !(FEASCTRL_CLF_FEEDBACK > 0);
}

FEASCTRL_LAYOUT_CHECK(rate_products_fit, NU * NY <= FEASCTRL_REFINE_NC * FEASCTRL_REFINE_NZ);
static void tick_cost(feasctrl_t *c, feasctrl_real width) {
    feasctrl_work_t *w = &c->work;
    feasctrl_real *H = w->qp_L, *Ns = w->refine.C, lam = (feasctrl_real)FEASCTRL_TORQUE_RATE_WEIGHT;
    int i, j, k;
    for (i = 0; i < NZ * NZ; ++i) H[i] = 0;
    for (i = 0; i < NZ; ++i) { H[i + i * NZ] = 1; w->qp_q[i] = 0; }
    H[COL_DELTA + COL_DELTA * NZ] = FEASCTRL_RELAX_WEIGHT;
    if (FEASCTRL_CLF_SOFT_GAIN > 0) {
        /* The CLF row soft on every tick: p |a|^2 = GAIN, so the QP's conditioning does not follow |a|
         * (the hard row's minimum-norm point runs off where a turns against a bound's normal; docs/figures.md,
         * "Where the chaos starts"); |a|^2 floored where the row vanishes (eta = 0). */
        feasctrl_real aa = 0, floor_aa = (feasctrl_real)1e-12;
        for (j = 0; j < NY; ++j) aa += w->a_clf[j] * w->a_clf[j];
        H[COL_DELTA + COL_DELTA * NZ] = (feasctrl_real)FEASCTRL_CLF_SOFT_GAIN / (aa > floor_aa ? aa : floor_aa);
    }
#if FEASCTRL_QP_TICK_HAS_ZETA
    H[COL_ZETA + COL_ZETA * NZ] = FEASCTRL_CONTACT_RELAX_WEIGHT;
#endif
    if (width >= (feasctrl_real)FEASCTRL_RATE_ONSET || !(width == width)) lam = 0;
    else if (width > (feasctrl_real)FEASCTRL_RATE_FULL)
        lam *= ((feasctrl_real)FEASCTRL_RATE_ONSET - width) /
               ((feasctrl_real)FEASCTRL_RATE_ONSET - (feasctrl_real)FEASCTRL_RATE_FULL);
    /* Finite terms only (a bound of 1e-300 N m would overflow lambda / u_max^2): else no rate term. */
    /* Ns[i NY + k] = s_i N_ik, the product each of the term's sums starts from (s_i N_ik N_ij is (s_i N_ik) N_ij
     * in C), in rw->C: the unit form, formed after the cost, overwrites it. */
    if (lam > 0 && c->have_u_last == 2)
        for (i = 0; i < NU; ++i) {
            feasctrl_real si = lam / (c->u_max[i] * c->u_max[i]), di = si * (w->u0[i] - c->u_last[i]);
            for (j = 0; j < NY; ++j) {
                Ns[i * NY + j] = si * w->N[i + j * NU];
                di += Ns[i * NY + j] * w->N[i + j * NU];
            }
            if (!feasctrl_all_finite(1, &di)) lam = 0;
        }
    w->rate_weight = lam;
    /* |mu - K mu_nom|^2 with mu_nom = -a / (2 eps): q = (K / (2 eps)) a (its constant term dropped) */
    if (FEASCTRL_CLF_FEEDBACK > 0)
        for (j = 0; j < NY; ++j) w->qp_q[j] = (feasctrl_real)FEASCTRL_CLF_FEEDBACK * w->a_clf[j];
    if (lam > 0 && c->have_u_last == 2) {
        for (i = 0; i < NU; ++i) {
            feasctrl_real di = lam / (c->u_max[i] * c->u_max[i]) * (w->u0[i] - c->u_last[i]);
            for (j = 0; j < NY; ++j) w->qp_q[j] += w->N[i + j * NU] * di;
        }
        /* H_kj += s_i N_ik N_ij over i in order, for each entry (the columns' entries side by side) */
        for (j = 0; j < NY; ++j) {
            feasctrl_real *hj = H + j * NZ;
            for (i = 0; i < NU; ++i) {
                const feasctrl_real nij = w->N[i + j * NU], *ns = Ns + i * NY;
                for (k = 0; k <= j; ++k) hj[k] += ns[k] * nij;
            }
        }
        for (j = 0; j < NY; ++j)
            for (k = 0; k < j; ++k) H[j + k * NZ] = H[k + j * NZ];
    }
    for (k = 0, j = 0; j < NZ; ++j)
        for (i = (j < FEASCTRL_QP_TICK_P_DENSE_COLS ? 0 : j); i <= j; ++i) w->qp_Px[k++] = H[i + j * NZ];
    /* I + PSD: positive definite; the factor overwrites H's lower triangle. Without the rate
     * term H is diagonal and q = 0: its factor is the square roots (what the Cholesky gives). */
    if (qp_cost_is_diagonal(c))
        for (i = 0; i < NZ; ++i) H[i + i * NZ] = FEASCTRL_QP_SQRT(H[i + i * NZ]);
    else
        (void)feasctrl_chol_factor_sized(NZ, H);
}

/* The unit form of qp_unit_dense for a diagonal L and q = 0, to the same bits: row i of C is
 * A_i divided by L's diagonal (the forward substitution's off-diagonal terms are all zero),
 * v = 0 and the bounds unshifted. */
static void qp_unit_diag_form(feasctrl_work_t *w) {
    feasctrl_refine_work_t *rw = &w->refine;
    int i, k;
    for (k = 0; k < NZ; ++k) w->qp_v[k] = 0;
    for (i = 0; i < NC; ++i) {
        for (k = 0; k < NZ; ++k) rw->C[i * NZ + k] = w->qp_C[i * NZ + k] / w->qp_L[k + k * NZ];
        rw->l[i] = w->qp_l[i];
        rw->u[i] = w->qp_u[i];
    }
}

/* The unit form with a dense L (qp_unit_dense). rw->C is sized for the larger of the tick's QP and the
 * SQP's subproblem but holds only the tick's unit form (the SQP's is in its own rows, sqp.A): where it is
 * twice the tick's, its tail is the tick-sized kernel's column-major scratch. */
#define TICK_UNIT_SCRATCH (FEASCTRL_REFINE_NC * FEASCTRL_REFINE_NZ >= 2 * NC * NZ)
static void unit_dense(feasctrl_work_t *w) {
    feasctrl_refine_work_t *rw = &w->refine;
#if TICK_UNIT_SCRATCH
    feasctrl_qp_unit_dense_tick(w->qp_L, w->qp_q, w->qp_C, w->qp_l, w->qp_u, rw->C, rw->C + NC * NZ, w->qp_v, rw->l,
                                rw->u);
#else
    feasctrl_qp_unit_dense(NZ, NC, w->qp_L, w->qp_q, w->qp_C, w->qp_l, w->qp_u, rw->C, w->qp_v, rw->l, rw->u);
#endif
}

/* z' = L' z + v and back: the unit form of qp_unit_dense. */
static void to_unit(const feasctrl_work_t *w, const feasctrl_real *z, feasctrl_real *zt) {
    int i, k;
    for (i = 0; i < NZ; ++i) {
        feasctrl_real acc = w->qp_v[i];
        for (k = i; k < NZ; ++k) acc += w->qp_L[k + i * NZ] * z[k];
        zt[i] = acc;
    }
}

static void from_unit(const feasctrl_work_t *w, const feasctrl_real *zt, feasctrl_real *z) {
    int i, k;
    for (i = NZ - 1; i >= 0; --i) {
        feasctrl_real acc = zt[i] - w->qp_v[i];
        for (k = i + 1; k < NZ; ++k) acc -= w->qp_L[k + i * NZ] * z[k];
        z[i] = acc / w->qp_L[i + i * NZ];
    }
}

/* ---- stage 0 decided by the width LP (tick_stage0.c) --------------------------- */

/* Stage 0 (the QP (19) within the rate rows) is often empty where the width says it is not (the
 * rate rows and the CLF row's own bound are not the width's rows): on biped3d's hybrid runs on 62-81
 * of ~530 ticks, which the active-set method proves in 8-22 steps before stage 1. With
 * FEASCTRL_QP_STAGE0_LP (1; 0: the method alone, as before) stage 0 pauses after
 * FEASCTRL_QP_STAGE0_STEPS steps (most non-empty stage 0s are solved by then) and the width LP's
 * basis decides (tick_stage0.c), in at most FEASCTRL_QP_STAGE0_LP_MAX_ITER pivots, whether it is empty: a skip only
 * on the LP's Farkas certificate, never on a guess. The pause's cost: 4 steps against the LP alone
 * on every tick (its pivots cost about what the method's steps do); 2 or 6 measured, 4 kept. */
#ifndef FEASCTRL_QP_STAGE0_LP
#define FEASCTRL_QP_STAGE0_LP 1
#endif
#ifndef FEASCTRL_QP_STAGE0_STEPS
#define FEASCTRL_QP_STAGE0_STEPS 4
#endif

/* The warm path's two fall-backs before OSQP (both 1; 0 gives the earlier path): RETRY_COLD, a warm
 * set that fails to factorise is followed by the active-set method from no set; NEXT_FROM_PROOF, a
 * stage proven empty hands its last active set to the next stage's warm start. Either changes the
 * path to the QP's unique solution, not the solution (to rounding). */
#ifndef FEASCTRL_QP_RETRY_COLD
#define FEASCTRL_QP_RETRY_COLD 1
#endif
#ifndef FEASCTRL_QP_NEXT_FROM_PROOF
#define FEASCTRL_QP_NEXT_FROM_PROOF 1
#endif

/* Solve the tick QP exactly. Warm path: the active-set method started from
 * the previous tick's active set (for the same stage), which is what OSQP's
 * own warm start converges to but without ADMM's iterations. Cold path (the
 * first tick, a new stage, or a warm path that failed): the embedded OSQP,
 * then the same refinement from OSQP's answer. Returns OSQP's status value
 * (OSQP_SOLVED on the warm path), or -1 when OSQP refused the data;
 * *refine_status says whether z is exact; *iters counts ADMM iterations. */
int feasctrl_i_solve_qp(feasctrl_t *c, int stage, feasctrl_real width, int again, int *iters, int *refine_status,
                        int *refine_iters) {
    feasctrl_work_t *w = &c->work;
    feasctrl_refine_work_t *rw = &w->refine;
    OSQPSolver *s = &c->qp.ws_solver;
    feasctrl_real zt[NZ];
    int i, st;
    if (again) {
        /* The tick's next stage: the same rows, cost and unit form (rw->C, qp_v), other bounds:
         * only they are formed again, to the same bits (on biped3d about 25 k M7 instructions of
         * the rows, the cost's factor and the unit form's rows per stage). */
        build_bounds(c, stage);
        if (qp_cost_is_diagonal(c))
            for (i = 0; i < NC; ++i) {
                rw->l[i] = w->qp_l[i];
                rw->u[i] = w->qp_u[i];
            }
        else
            feasctrl_qp_unit_bounds(NZ, 0, NC, rw->C, w->qp_v, w->qp_l, w->qp_u, rw->l, rw->u);
    } else {
        build_qp(c, stage);
        tick_cost(c, width);
        /* Unit form with P = L L': z' = L' z + v (qp_unit_dense). */
        if (qp_cost_is_diagonal(c))
            qp_unit_diag_form(w);
        else
            unit_dense(w);
    }
    *iters = 0;
    if (FEASCTRL_QP_WARM_ACTIVE_SET && w->have_qp) {
        /* The dual active-set method (Goldfarb-Idnani) from the last QP's active set, also across
         * a change of stage: it prunes the guess to a dual-feasible independent set, and from any
         * such set it ends at the exact optimum or proves the rows inconsistent, within its cap.
         * OSQP only when it does not finish (cap, factorisation), and on a first tick (no last
         * QP; the OSQP workspace's digest is checked there). On biped3d the stage changes were 11
         * of 532 ticks at ~3 M instructions each (OSQP's 200 iterations), the tick's p99. */
        feasctrl_real yt[NC];
        /* stage 0 pauses after its first steps for the width LP (FEASCTRL_QP_STAGE0_LP) */
        int pause = (FEASCTRL_QP_STAGE0_LP && stage == 0) ? FEASCTRL_QP_STAGE0_STEPS : FEASCTRL_REFINE_MAX_ITER;
        int cert_proof = 0;
        to_unit(w, w->qp_z, zt);
        memcpy(yt, w->qp_y, sizeof(yt));
        *refine_status = feasctrl_qp_refine_paused(NZ, NC, rw->C, rw->l, rw->u, zt, yt, FEASCTRL_REFINE_MAX_ITER,
                                                   pause, 0, refine_iters, rw);
        if (*refine_status == FEASCTRL_REFINE_PAUSED) {
            /* Stage 0 past its first steps: the width LP decides whether it is empty (then the next
             * stage starts from its certificate). Not proven empty: the method's own steps go on from
             * where they paused, the path of an unpaused call bit for bit. An empty stage 0 took the
             * method 8-22 steps to prove on biped3d (10-15 k M7 instructions each), the LP's pivots
             * about 5-8 k each, 1-10 of them. */
            feasctrl_real cert[NR];
            int lp_it = 0, done = *refine_iters;
            if (feasctrl_i_stage0_empty(c, cert, &lp_it)) {
                feasctrl_i_stage0_start_from_cert(c, cert);
                cert_proof = 1;
                *refine_status = FEASCTRL_REFINE_INFEASIBLE;
            } else {
                *refine_status = feasctrl_qp_refine_paused(NZ, NC, rw->C, rw->l, rw->u, zt, yt,
                                                           FEASCTRL_REFINE_MAX_ITER - done, FEASCTRL_REFINE_MAX_ITER,
                                                           1, refine_iters, rw);
                *refine_iters += done;
            }
        }
        if (FEASCTRL_QP_RETRY_COLD && *refine_status == FEASCTRL_REFINE_NUMERICAL) {
            /* The warm set's factorisation failed (dependent sides): once more from the unit form's
             * unconstrained minimum z = 0 with no multipliers, before OSQP's ADMM (200 iterations,
             * 2.8 M M7 instructions on biped3d). */
            for (i = 0; i < NZ; ++i) zt[i] = 0;
            for (i = 0; i < NC; ++i) yt[i] = 0;
            *refine_status = feasctrl_qp_refine(NZ, NC, rw->C, rw->l, rw->u, zt, yt, FEASCTRL_REFINE_MAX_ITER,
                                                refine_iters, rw);
        }
        if (*refine_status == FEASCTRL_REFINE_OK) {
            from_unit(w, zt, w->qp_z);
            memcpy(w->qp_y, yt, sizeof(yt));
            return OSQP_SOLVED;
        }
        if (*refine_status == FEASCTRL_REFINE_INFEASIBLE) {
            if (FEASCTRL_QP_NEXT_FROM_PROOF && !cert_proof) {
                /* The next stage (the same cost and rows, a bound relaxed) starts from where this
                 * stage's proof ended: its active sides and multipliers, its point. */
                int a;
                for (i = 0; i < NZ; ++i) zt[i] = rw->z[i];
                from_unit(w, zt, w->qp_z);
                for (i = 0; i < NC; ++i) w->qp_y[i] = 0;
                for (a = 0; a < rw->na; ++a)
                    w->qp_y[rw->act[a] / 2] += ((rw->act[a] & 1) ? -1 : 1) * rw->lam[a];
            }
            return OSQP_PRIMAL_INFEASIBLE;
        }
        *refine_iters = 0;
    }
    if (!feasctrl_i_tick_solver_intact(c)) {
        *refine_status = FEASCTRL_REFINE_NUMERICAL;
        return -2;
    }
    if (osqp_update_data_mat(s, w->qp_Px, NULL, FEASCTRL_QP_TICK_NNZ_P, w->qp_Ax, NULL, FEASCTRL_QP_TICK_NNZ_A) != 0)
        return -1;
    if (osqp_update_data_vec(s, w->qp_q, w->qp_l, w->qp_u) != 0) return -1;
    osqp_solve(s);
    st = (int)s->info->status_val;
    *iters = (int)s->info->iter;
    for (i = 0; i < NZ; ++i) w->qp_z[i] = s->solution->x[i];
    for (i = 0; i < NC; ++i) w->qp_y[i] = s->solution->y[i];
    if (!feasctrl_all_finite(NZ, w->qp_z) || !feasctrl_all_finite(NC, w->qp_y)) {
        for (i = 0; i < NZ; ++i) w->qp_z[i] = 0;
        for (i = 0; i < NC; ++i) w->qp_y[i] = 0;
    }
    to_unit(w, w->qp_z, zt);
    *refine_status = feasctrl_qp_refine(NZ, NC, rw->C, rw->l, rw->u, zt, w->qp_y, FEASCTRL_REFINE_MAX_ITER,
                                        refine_iters, rw);
    if (*refine_status == FEASCTRL_REFINE_OK) {
        from_unit(w, zt, w->qp_z);
        /* Hand the exact answer back to OSQP as its next warm start. */
        osqp_warm_start(s, w->qp_z, w->qp_y);
    }
    return st;
}
