#include "sqp.h"

#include <float.h>
#include <string.h>

#include "linalg.h"
#include "qp_refine.h"

#define NZ FEASCTRL_SQP_NZ
#define NG FEASCTRL_SQP_NG

/* The subproblem's pattern (feasctrl_robot_layout.h, generated from codegen/records.py
 * SqpQpLayout, the pattern the embedded OSQP was set up with): what subproblem_form()'s fill
 * assumes of it is checked here, at compile time. OSQP's sizes are the QCQP's; P's dense
 * columns, then the diagonal; A's dense rows in every column, then the target row (the only
 * other row, after them) in one column, so its value lands at FEASCTRL_QP_SQP_AX_TARGET. */
#define SQP_LAYOUT_CHECK(name, cond) typedef char feasctrl_sqp_layout_check_##name[(cond) ? 1 : -1]
#define SQP_PD FEASCTRL_QP_SQP_P_DENSE_COLS
#define SQP_AD FEASCTRL_QP_SQP_A_DENSE_ROWS
SQP_LAYOUT_CHECK(sizes, FEASCTRL_QP_SQP_NZ == NZ && FEASCTRL_QP_SQP_NC == NG);
SQP_LAYOUT_CHECK(p_pattern, SQP_PD <= NZ && FEASCTRL_QP_SQP_NNZ_P == SQP_PD * (SQP_PD + 1) / 2 + (NZ - SQP_PD));
SQP_LAYOUT_CHECK(a_rows, FEASCTRL_QP_SQP_ROW_TARGET == SQP_AD && SQP_AD + 1 == NG);
SQP_LAYOUT_CHECK(a_pattern, FEASCTRL_QP_SQP_COL_TARGET >= 0 && FEASCTRL_QP_SQP_COL_TARGET < NZ &&
                            FEASCTRL_QP_SQP_NNZ_A == NZ * SQP_AD + 1 &&
                            FEASCTRL_QP_SQP_AX_TARGET == (FEASCTRL_QP_SQP_COL_TARGET + 1) * SQP_AD);

/* Constants as feasctrl_real, so a float build does no double arithmetic. */
#define R_(v) ((feasctrl_real)(v))
#define ARMIJO R_(1e-4)
#define MERIT_ULPS R_(16 * (sizeof(feasctrl_real) == sizeof(float) ? FLT_EPSILON : DBL_EPSILON))
#define LS_STEPS 30

static feasctrl_real absval(feasctrl_real v) { return v < 0 ? -v : v; }

static void eval(const feasctrl_real *z, const feasctrl_real *p, feasctrl_real *f, feasctrl_real *grad,
                 feasctrl_real *g, feasctrl_real *Jg, int *iw, feasctrl_real *cw) {
    const feasctrl_real *arg[FEASCTRL_GEN_SZ_ARG] = {0};
    feasctrl_real *res[FEASCTRL_GEN_SZ_RES] = {0};
    arg[0] = z;
    arg[1] = p;
    res[0] = f;
    res[1] = grad;
    res[2] = g;
    res[3] = Jg;
    FEASCTRL_GEN_QCQP_EVAL(arg, res, iw, cw, 0);
}

static void hessian(const feasctrl_real *z, const feasctrl_real *lam, const feasctrl_real *p, feasctrl_real *H,
                    feasctrl_real *Hc, int *iw, feasctrl_real *cw) {
    const feasctrl_real *arg[FEASCTRL_GEN_SZ_ARG] = {0};
    feasctrl_real *res[FEASCTRL_GEN_SZ_RES] = {0};
    arg[0] = z;
    arg[1] = lam;
    arg[2] = p;
    res[0] = H;
    res[1] = Hc;
    FEASCTRL_GEN_QCQP_HESS(arg, res, iw, cw, 0);
}

static feasctrl_real violation_of(const feasctrl_real *g) {
    feasctrl_real v = 0;
    int i;
    for (i = 0; i < NG; ++i)
        if (g[i] > v) v = g[i];
    return v;
}

/* The convergence test's feasibility. Double: every row within tol (absolute). Float
 * (FEASCTRL_SQP_RELATIVE_VIOLATION, on with FEASCTRL_USE_FLOAT): row i within FEASCTRL_SQP_VIOLATION_REL
 * (or tol) times its size 1 + sum_j |dg_i/dz_j| |z_j|, over eps what rounding z to float moves g_i by.
 * On biped3d's hybrid run those terms reach 8e2-5e3 and the float rows move by 1e-3 between iterations:
 * with the absolute 1e-5 every reset ran to the cap (firmware/README.md, "Float on biped3d"). */
#ifndef FEASCTRL_SQP_RELATIVE_VIOLATION
#ifdef FEASCTRL_USE_FLOAT
#define FEASCTRL_SQP_RELATIVE_VIOLATION 1
#else
#define FEASCTRL_SQP_RELATIVE_VIOLATION 0
#endif
#endif
#ifndef FEASCTRL_SQP_VIOLATION_REL
#define FEASCTRL_SQP_VIOLATION_REL 1e-4
#endif

/* The convergence test's predicted decrease, relative to |f|: tol in double; in float min(tol,
 * FEASCTRL_SQP_PRED_REL), since tol there is SQP_TOL's float floor 1e-5, which stopped biped3d's first reset
 * one iteration early (the step it skipped, 5.4e-5 in alpha, left its torques 2e-4 u_max from double's for
 * the rest of the step; measured on the host float build, firmware/README.md "Float on biped3d"). */
#ifndef FEASCTRL_SQP_PRED_REL
#define FEASCTRL_SQP_PRED_REL 1e-6
#endif
#ifdef FEASCTRL_USE_FLOAT
#define PRED_TOL(tol) ((tol) < R_(FEASCTRL_SQP_PRED_REL) ? (tol) : R_(FEASCTRL_SQP_PRED_REL))
#else
#define PRED_TOL(tol) (tol)
#endif

static int feasible_within(const feasctrl_sqp_work_t *w, feasctrl_real tol) {
#if FEASCTRL_SQP_RELATIVE_VIOLATION
    const feasctrl_real rel = tol > R_(FEASCTRL_SQP_VIOLATION_REL) ? tol : R_(FEASCTRL_SQP_VIOLATION_REL);
    int i, j;
    for (i = 0; i < NG; ++i) {
        feasctrl_real size = 1;
        for (j = 0; j < NZ; ++j) size += absval(w->Jg[i + j * NG]) * absval(w->z[j]);
        if (w->g[i] > rel * size) return 0;
    }
    return 1;
#else
    return violation_of(w->g) <= tol;
#endif
}

static feasctrl_real merit(feasctrl_real f, const feasctrl_real *g, feasctrl_real nu) {
    feasctrl_real s = 0;
    int i;
    for (i = 0; i < NG; ++i)
        if (g[i] > 0) s += g[i];
    return f + nu * s;
}

/* What the merit at (z, f, Jg) rounds by, over eps: |f| + nu sum_i (1 + sum_j |dg_i/dz_j| |z_j|), as above. */
static feasctrl_real merit_scale(const feasctrl_real *z, feasctrl_real f, const feasctrl_real *Jg, feasctrl_real nu) {
    feasctrl_real a = 0;
    int i, j;
    for (i = 0; i < NG; ++i) {
        a += 1;
        for (j = 0; j < NZ; ++j) a += absval(Jg[i + j * NG]) * absval(z[j]);
    }
    return absval(f) + nu * a;
}

/* d = L^-T (z' - v), from the unit form's answer in w->z_try. */
static void unit_to_step(feasctrl_sqp_work_t *w) {
    int i, k;
    for (i = 0; i < NZ; ++i) w->z_try[i] -= w->v[i];
    for (i = NZ - 1; i >= 0; --i) {
        feasctrl_real acc = w->z_try[i];
        for (k = i + 1; k < NZ; ++k) acc -= w->H[k + i * NZ] * w->d[k];
        w->d[i] = acc / w->H[i + i * NZ];
    }
}

/* The subproblem's unit form (H = L L', L in w->H): C = A L^-T in w->A itself, its bounds in
 * w->unit_l/u, v = L^-1 grad in w->v. Rows i0 <= i < i1: the first call (i0 = 0) also fills OSQP's
 * values and the rows A = Jg; later calls go on with the next rows (the anytime reset spreads the
 * form over SQP_FORM_PHASES phases, the same arithmetic as one call). */
static void subproblem_form(feasctrl_sqp_work_t *w, const feasctrl_real *Huse, int i0, int i1) {
    int i, j, k;
    if (i0 == 0) {
        /* OSQP's values in its pattern (FEASCTRL_QP_SQP_*), column by column. P: the upper triangle
         * of the dense columns, the diagonal of the others; A: the dense rows, then the target row in
         * its column. */
        for (k = 0, j = 0; j < NZ; ++j)
            for (i = (j < SQP_PD ? 0 : j); i <= j; ++i) w->qp_Px[k++] = Huse[i + j * NZ];
        for (k = 0, j = 0; j < NZ; ++j) {
            for (i = 0; i < SQP_AD; ++i) w->qp_Ax[k++] = w->Jg[i + j * NG];
            if (j == FEASCTRL_QP_SQP_COL_TARGET) w->qp_Ax[k++] = w->Jg[FEASCTRL_QP_SQP_ROW_TARGET + j * NG];
        }
        for (i = 0; i < NG; ++i) {
            w->qp_l[i] = -OSQP_INFTY;
            w->qp_u[i] = -w->g[i];
            for (j = 0; j < NZ; ++j) w->A[i * NZ + j] = w->Jg[i + j * NG];
        }
        feasctrl_qp_unit_shift(NZ, w->H, w->grad, w->v);
    }
    feasctrl_i_sqp_unit_rows(i0, i1, w->H, w->v, w->A, w->qp_l, w->qp_u, w->unit_l, w->unit_u);
}

/* The QP subproblem at w->z from its unit form (subproblem_form): its step in w->d and multipliers
 * in w->y. rw is scratch only (the tick's QP uses it between the anytime reset's phases). */
static int subproblem_solve(feasctrl_sqp_work_t *w, feasctrl_qp_sqp_ws_t *qp, feasctrl_refine_work_t *rw,
                            const unsigned long *digest) {
    OSQPSolver *s = &qp->ws_solver;
    int i, j, k, st, rit = 0, rst;
    if (FEASCTRL_QP_WARM_ACTIVE_SET) {
        /* The active-set method from the previous subproblem's active set
         * (none at the first iteration: it is exact from any start). */
        for (i = 0; i < NZ; ++i) w->z_try[i] = w->v[i];   /* d = 0 */
        rst = feasctrl_qp_refine(NZ, NG, w->A, w->unit_l, w->unit_u, w->z_try, w->y, 4 * NG, &rit, rw);
        if (rst == FEASCTRL_REFINE_OK) {
            unit_to_step(w);
            return 0;
        }
        if (rst == FEASCTRL_REFINE_INFEASIBLE) return -1;
    }
    /* OSQP's workspace intact before OSQP runs on it (the anytime reset: it sat in the context since the
     * guard tick's check; -2: overwritten) */
    if (digest && !(FEASCTRL_QP_SQP_DIGEST(qp) == *digest && FEASCTRL_QP_SQP_SETTINGS_OK(qp))) return -2;
    if (osqp_update_data_mat(s, w->qp_Px, NULL, FEASCTRL_QP_SQP_NNZ_P, w->qp_Ax, NULL, FEASCTRL_QP_SQP_NNZ_A) != 0)
        return -1;
    if (osqp_update_data_vec(s, w->grad, w->qp_l, w->qp_u) != 0) return -1;
    osqp_solve(s);
    st = (int)s->info->status_val;
    for (j = 0; j < NZ; ++j) w->d[j] = s->solution->x[j];
    for (i = 0; i < NG; ++i) w->y[i] = s->solution->y[i];
    if (!feasctrl_all_finite(NZ, w->d) || !feasctrl_all_finite(NG, w->y)) {
        for (j = 0; j < NZ; ++j) w->d[j] = 0;
        for (i = 0; i < NG; ++i) w->y[i] = 0;
    }
    /* Exact answer, warm-started by OSQP: z' = L' d + v. */
    for (i = 0; i < NZ; ++i) {
        feasctrl_real acc = w->v[i];
        for (k = i; k < NZ; ++k) acc += w->H[k + i * NZ] * w->d[k];
        w->z_try[i] = acc;
    }
    rst = feasctrl_qp_refine(NZ, NG, w->A, w->unit_l, w->unit_u, w->z_try, w->y, 4 * NG, &rit, rw);
    if (rst == FEASCTRL_REFINE_OK) {
        unit_to_step(w);
        return 0;
    }
    if (rst == FEASCTRL_REFINE_INFEASIBLE || st == OSQP_PRIMAL_INFEASIBLE || st == OSQP_PRIMAL_INFEASIBLE_INACCURATE)
        return -1;
    return st == OSQP_SOLVED ? 0 : -1;
}

/* The SQP as a sequence of phases (sqp.h): each call of a phase does what one
 * stretch of the plain loop did, in the same order on the same data, so the
 * iterates do not depend on how the phases are spread over calls. */
enum { PH_HESS = 0, PH_QP = 1, PH_LS = 2, PH_HCHOOSE = 3, PH_QPFORM = 4, PH_START = 5 };

/* The subproblem's unit form, O(NG NZ^2 / 2) multiply-adds, is its own phases where it exceeds
 * FEASCTRL_SQP_FORM_WORK of them (biped3d: 31 rows x 1 326 = 41 k, 2 phases; it was 71 % of its
 * subproblem's phase); else it stays in the subproblem's phase (biped2d: 4.2 k). */
#ifndef FEASCTRL_SQP_FORM_WORK
#define FEASCTRL_SQP_FORM_WORK 24000
#endif
#define SQP_FORM_ROW_WORK (NZ * (NZ + 1) / 2)
#define SQP_FORM_PHASES ((NG * SQP_FORM_ROW_WORK + FEASCTRL_SQP_FORM_WORK - 1) / FEASCTRL_SQP_FORM_WORK)
#define SQP_FORM_ROWS ((NG + SQP_FORM_PHASES - 1) / SQP_FORM_PHASES)

void feasctrl_sqp_begin(feasctrl_sqp_work_t *w) {
    feasctrl_sqp_run_t *r = &w->run;
    int i;
    for (i = 0; i < NG; ++i) w->lam[i] = 0;
    r->nu = 1;
    r->it = 0;
    r->phase = PH_START;
    r->ls = 0;
    r->step = 1;
    r->phi0 = r->D = 0;
    r->status = FEASCTRL_SQP_RUNNING;
    r->phases = 0;
    r->qrow = 0;
}

/* The next iteration's start: its tests and the Hessian's evaluation (its factorisation is the next phase;
 * before, they were one phase, 250 k M7 instructions on biped3d). */
static int hessian_phase(feasctrl_sqp_work_t *w, int *iw, feasctrl_real *cw, int max_iter) {
    feasctrl_sqp_run_t *r = &w->run;
    r->phase = PH_HESS;
    if (r->it < 0) return FEASCTRL_RESET_NUMERICAL; /* overwritten state */
    if (r->it >= max_iter) return FEASCTRL_RESET_MAX_ITER;
    if (!feasctrl_all_finite(NZ, w->grad) || !feasctrl_all_finite(NG, w->g)) return FEASCTRL_RESET_NUMERICAL;
    hessian(w->z, w->lam, w->p, w->H, w->Hc, iw, cw);
    r->hstage = 0;
    r->phase = PH_HCHOOSE;
    return FEASCTRL_SQP_RUNNING;
}

/* One phase; returns FEASCTRL_SQP_RUNNING or the final status. */
static int sqp_phase(feasctrl_sqp_work_t *w, feasctrl_qp_sqp_ws_t *qp, feasctrl_refine_work_t *rw, int *iw,
                     feasctrl_real *cw, int max_iter, feasctrl_real tol, const unsigned long *digest) {
    feasctrl_sqp_run_t *r = &w->run;
    int i;
    if (r->phase == PH_START) {
        /* the QCQP at the start, then the first Hessian (one phase: the set-up's tick has the set-up's work) */
        eval(w->z, w->p, &w->f, w->grad, w->g, w->Jg, iw, cw);
        return hessian_phase(w, iw, cw, max_iter);
    }
    if (r->phase == PH_HESS) return hessian_phase(w, iw, cw, max_iter);
    if (r->phase == PH_HCHOOSE) {
        /* each factorisation of a candidate is a phase (the Hessian's evaluation is the phase before) */
        int h = feasctrl_i_sqp_hessian_step(w, w->Huse);
        if (h < 0) return FEASCTRL_RESET_NUMERICAL;
        if (h == 0) {
            r->phase = SQP_FORM_PHASES > 1 ? PH_QPFORM : PH_QP;
            r->qrow = 0;
        }
        return FEASCTRL_SQP_RUNNING;
    }
    if (r->phase == PH_QPFORM) {
        /* SQP_FORM_ROWS rows of the subproblem's unit form */
        int i1 = r->qrow + SQP_FORM_ROWS;
        if (r->qrow < 0 || r->qrow >= NG) return FEASCTRL_RESET_NUMERICAL; /* overwritten state */
        if (i1 > NG) i1 = NG;
        subproblem_form(w, w->Huse, r->qrow, i1);
        r->qrow = i1;
        if (i1 == NG) r->phase = PH_QP;
        return FEASCTRL_SQP_RUNNING;
    }
    if (r->phase == PH_QP) {
        feasctrl_real dmax = 0, zmax = 0, ymax = 0, pred;
        int sp;
        if (SQP_FORM_PHASES <= 1) subproblem_form(w, w->Huse, 0, NG);
        else if (r->qrow != NG) return FEASCTRL_RESET_NUMERICAL; /* the form not done: overwritten state */
        sp = subproblem_solve(w, qp, rw, digest);
        if (sp == -2) return FEASCTRL_SQP_CORRUPTED;
        if (sp != 0) return FEASCTRL_RESET_QP_FAILED;
        for (i = 0; i < NZ; ++i) {
            if (absval(w->d[i]) > dmax) dmax = absval(w->d[i]);
            if (absval(w->z[i]) > zmax) zmax = absval(w->z[i]);
        }
        /* Converged when feasible and either the step or the decrease the
         * subproblem predicts is negligible: the predicted decrease is blind
         * to the directions the regulariser barely prices, where the step
         * itself stays at rounding level. */
        pred = 0;
        for (i = 0; i < NZ; ++i) {
            feasctrl_real hd = 0;
            int k;
            for (k = 0; k < NZ; ++k) hd += w->Huse[i + k * NZ] * w->d[k];
            pred -= w->grad[i] * w->d[i] + R_(0.5) * w->d[i] * hd;
        }
        if (feasible_within(w, tol) && (dmax <= tol * (1 + zmax) || pred <= PRED_TOL(tol) * absval(w->f) + R_(1e-15))) {
            for (i = 0; i < NG; ++i) w->lam[i] = w->y[i] > 0 ? w->y[i] : 0;
            return FEASCTRL_RESET_CONVERGED;
        }
        /* l1 merit: the penalty must exceed the multipliers for d to descend. */
        for (i = 0; i < NG; ++i)
            if (w->y[i] > ymax) ymax = w->y[i];
        if (r->nu < R_(1.5) * ymax) r->nu = R_(1.5) * ymax;
        r->phi0 = merit(w->f, w->g, r->nu);
        r->D = -r->nu * (merit(0, w->g, 1));
        for (i = 0; i < NZ; ++i) r->D += w->grad[i] * w->d[i];
        r->step = 1;
        r->ls = 0;
        r->phase = PH_LS;
        return FEASCTRL_SQP_RUNNING;
    }
    if (r->phase == PH_LS && r->ls >= 0 && r->ls < LS_STEPS) {
        /* One trial of the backtracking line search. */
        feasctrl_real t = r->step, phi;
        for (i = 0; i < NZ; ++i) w->z_try[i] = w->z[i] + t * w->d[i];
        eval(w->z_try, w->p, &w->f_try, w->grad_try, w->g_try, w->Jg_try, iw, cw);
        phi = merit(w->f_try, w->g_try, r->nu) - MERIT_ULPS * merit_scale(w->z_try, w->f_try, w->Jg_try, r->nu);
        /* Armijo, the merit's rounding allowed: else rounding picks the branch where the decrease asked is below
         * it (biped3d, 9.5e-12 against f = 4.9e-3: the M7 and the host parted, alpha* 4e-4 apart, both converged) */
        if (feasctrl_all_finite(1, &w->f_try) && feasctrl_all_finite(NG, w->g_try) &&
            phi <= r->phi0 + ARMIJO * t * r->D) {
            memcpy(w->z, w->z_try, sizeof(w->z));
            w->f = w->f_try;
            memcpy(w->grad, w->grad_try, sizeof(w->grad));
            memcpy(w->g, w->g_try, sizeof(w->g));
            memcpy(w->Jg, w->Jg_try, sizeof(w->Jg));
            for (i = 0; i < NG; ++i) w->lam[i] = w->y[i] > 0 ? w->y[i] : 0;
            ++r->it;
            /* the accepted trial and the next Hessian's evaluation are one phase (55 k + 150 k M7 on biped3d) */
            return hessian_phase(w, iw, cw, max_iter);
        }
        r->step = t * R_(0.5);
        if (++r->ls >= LS_STEPS) return FEASCTRL_RESET_LINESEARCH;
        return FEASCTRL_SQP_RUNNING;
    }
    return FEASCTRL_RESET_NUMERICAL; /* a phase out of range: the state was overwritten */
}

/* Not inlined into feasctrl_sqp_solve: the immediate reset's stack path (step -> reset_solve -> sqp_solve ->
 * sqp_advance -> ...) stays the deepest, the one the static bound names. */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
int feasctrl_sqp_advance(feasctrl_sqp_work_t *w, feasctrl_qp_sqp_ws_t *qp, feasctrl_refine_work_t *rw, int *iw,
                         feasctrl_real *cw, int max_iter, feasctrl_real tol, int max_phases, int *phases,
                         const unsigned long *digest) {
    feasctrl_sqp_run_t *r = &w->run;
    int n = 0;
    while (r->status == FEASCTRL_SQP_RUNNING && (max_phases <= 0 || n < max_phases)) {
        r->status = sqp_phase(w, qp, rw, iw, cw, max_iter, tol, digest);
        ++n;
        ++r->phases;
    }
    if (phases) *phases = n;
    return r->status;
}

int feasctrl_sqp_solve(feasctrl_sqp_work_t *w, feasctrl_qp_sqp_ws_t *qp, feasctrl_refine_work_t *rw, int *iw,
                       feasctrl_real *cw, int max_iter, feasctrl_real tol, int *iters, feasctrl_real *violation) {
    int status;
    feasctrl_sqp_begin(w);
    status = feasctrl_sqp_advance(w, qp, rw, iw, cw, max_iter, tol, 0, NULL, NULL);
    *iters = w->run.it;
    *violation = violation_of(w->g);
    return status;
}

feasctrl_real feasctrl_sqp_violation(const feasctrl_sqp_work_t *w) { return violation_of(w->g); }
