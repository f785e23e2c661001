/*
 * Exact solution of a small QP, warm-started by OSQP, in unit-Hessian form:
 *
 *     min 1/2 |z|^2   s.t.   l <= C z <= u      (C dense nc x nz, row-major)
 *
 * Any strictly convex QP  min 1/2 x'Hx + q'x  s.t. l <= A x <= u  takes this
 * form with H = L L', z = L'x + L^-1 q, C = A L^-T and the bounds shifted by
 * C L^-1 q; feasctrl_qp_unit_diag() and feasctrl_qp_unit_dense() below do
 * that transformation for a diagonal and a dense H.
 *
 * OSQP's ADMM finds the active set quickly but converges slowly to it on
 * some small QPs (OSQP issues 243, 270), notably at the vertex solutions of
 * the CLF-relaxed QP when every torque saturates. This refinement is the
 * dual active-set method of Goldfarb and Idnani (Math. Prog. 27, 1983) on
 * the one-sided constraints (C_i z <= u_i, -C_i z <= -l_i), started from
 * OSQP's active set (pruned to a dual-feasible, independent set): when
 * OSQP's guess is right it only solves one equality-constrained QP (OSQP's
 * own "polish", which its embedded mode lacks); when it is not, each step
 * adds the most violated constraint, dropping any whose multiplier reaches
 * zero, and ends at the exact solution. Its iterations are capped.
 */
#ifndef FEASCTRL_QP_REFINE_H
#define FEASCTRL_QP_REFINE_H

#include "feasctrl_work.h"

enum feasctrl_refine_status {
    FEASCTRL_REFINE_OK = 0,          /* z, y are the exact solution (to rounding) */
    FEASCTRL_REFINE_INFEASIBLE = 1,  /* the constraints are inconsistent: z, y unchanged */
    FEASCTRL_REFINE_CAP = 2,         /* iteration cap: z, y unchanged */
    FEASCTRL_REFINE_NUMERICAL = 3,   /* a factorisation failed: z, y unchanged */
    FEASCTRL_REFINE_PAUSED = 4       /* feasctrl_qp_refine_paused only: paused, to be resumed */
};

/* z (nz) and y (nc, OSQP's convention: y_i > 0 at the upper bound, < 0 at
 * the lower) are OSQP's answer on entry and the exact one on FEASCTRL_REFINE_OK.
 * *iters counts active-set changes after the warm start. */
int feasctrl_qp_refine(int nz, int nc, const feasctrl_real *C, const feasctrl_real *l, const feasctrl_real *u,
                       feasctrl_real *z, feasctrl_real *y, int max_iter, int *iters, feasctrl_refine_work_t *w);

/* feasctrl_qp_refine in two calls: the first (resume = 0, the warm start from z, y) pauses where a new
 * step would start after ``pause`` steps (FEASCTRL_REFINE_PAUSED, *iters the steps taken; z, y
 * unchanged); the second (resume = 1, w untouched since, max_iter less those steps, pause >=
 * max_iter) takes the same steps on from there. Together: the path of one feasctrl_qp_refine call, bit
 * for bit. */
int feasctrl_qp_refine_paused(int nz, int nc, const feasctrl_real *C, const feasctrl_real *l, const feasctrl_real *u,
                              feasctrl_real *z, feasctrl_real *y, int max_iter, int pause, int resume, int *iters,
                              feasctrl_refine_work_t *w);

/* The unit form of  min 1/2 x' diag(p) x  s.t. l <= A x <= u  (A row-major):
 * C = A diag(p)^-1/2; the bounds are unchanged; z = diag(p)^1/2 x. */
void feasctrl_qp_unit_diag(int nz, int nc, const feasctrl_real *p, const feasctrl_real *A, feasctrl_real *C);

/* The unit form of  min 1/2 x'Hx + q'x  s.t. l <= A x <= u  with H = L L'
 * (L lower, column-major nz x nz; A row-major): C = A L^-T, v = L^-1 q,
 * lt/ut = l/u + C v (bounds beyond +-1e20 stay infinite). */
void feasctrl_qp_unit_dense(int nz, int nc, const feasctrl_real *L, const feasctrl_real *q, const feasctrl_real *A,
                            const feasctrl_real *l, const feasctrl_real *u, feasctrl_real *C, feasctrl_real *v,
                            feasctrl_real *lt, feasctrl_real *ut);

/* feasctrl_qp_unit_dense at the tick QP's sizes (FEASCTRL_QP_TICK_NZ, _NC), to the same bits, through T
 * (NZ x NC scratch, column-major; not overlapping C or A). */
void feasctrl_qp_unit_dense_tick(const feasctrl_real *L, const feasctrl_real *q, const feasctrl_real *A,
                                 const feasctrl_real *l, const feasctrl_real *u, feasctrl_real *C, feasctrl_real *T,
                                 feasctrl_real *v, feasctrl_real *lt, feasctrl_real *ut);

/* feasctrl_qp_unit_dense in pieces, to the same bits: v = L^-1 q (feasctrl_qp_unit_shift), then
 * rows i0 <= i < i1 of C, lt, ut (feasctrl_qp_unit_rows; C may be A itself: row i is formed in
 * place), so the unit form of a large QP can be spread over calls. */
void feasctrl_qp_unit_shift(int nz, const feasctrl_real *L, const feasctrl_real *q, feasctrl_real *v);
void feasctrl_qp_unit_rows(int nz, int i0, int i1, const feasctrl_real *L, const feasctrl_real *v,
                           const feasctrl_real *A, const feasctrl_real *l, const feasctrl_real *u, feasctrl_real *C,
                           feasctrl_real *lt, feasctrl_real *ut);

/* The bounds of feasctrl_qp_unit_rows alone, from its C (rows i0 <= i < i1) and v, to the same bits:
 * for other bounds of the same rows. */
void feasctrl_qp_unit_bounds(int nz, int i0, int i1, const feasctrl_real *C, const feasctrl_real *v,
                             const feasctrl_real *l, const feasctrl_real *u, feasctrl_real *lt, feasctrl_real *ut);

#endif /* FEASCTRL_QP_REFINE_H */
