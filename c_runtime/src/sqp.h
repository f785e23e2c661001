/*
 * The reset map (31): an Ipopt-free SQP on the feasible-parameter QCQP (24)
 *
 *     min_z f(z)  s.t.  g(z) <= 0,      z = (alpha*, w)
 *
 * (codegen/qcqp.py derives f, g, their derivatives and the Lagrangian's
 * Hessian). Each iteration solves the QP subproblem
 *
 *     min_d 1/2 d'H d + grad f' d   s.t.   g + Jg d <= 0
 *
 * by the generated embedded OSQP, made exact by the active-set refinement
 * (qp_refine.c), with H the exact Hessian of the Lagrangian where it is
 * positive definite and otherwise its convexified form (the CLF row's
 * curvature W replaced by its positive semidefinite part W+). The step is
 * globalised by a backtracking Armijo line search on the exact l1 merit
 * function f + nu sum max(0, g_i), nu >= 1.5 max lambda_i. The iteration
 * count is capped, so a reset returns in bounded time.
 */
#ifndef FEASCTRL_SQP_H
#define FEASCTRL_SQP_H

#include "feasctrl.h"
#include "feasctrl_work.h"

/* Solve from w->z (the initial point) with parameters w->p; on return w->z
 * and w->lam hold the last iterate and multipliers, *iters the iterations
 * and *violation max(0, max g_i) at w->z. iw and cw are CasADi scratch.
 * Returns how the SQP ended: an enum feasctrl_reset_status of feasctrl.h
 * (CONVERGED, MAX_ITER, LINESEARCH, QP_FAILED or NUMERICAL; never NONE), the
 * value feasctrl_info_t.sqp_status and feasctrl_reset_info_t.status report. */
int feasctrl_sqp_solve(feasctrl_sqp_work_t *w, feasctrl_qp_sqp_ws_t *qp, feasctrl_refine_work_t *rw, int *iw,
                       feasctrl_real *cw, int max_iter, feasctrl_real tol, int *iters, feasctrl_real *violation);

/* The same SQP in phases, for the anytime reset (a bounded amount of work per
 * call). A phase is one of: the start (the QCQP evaluated at w->z, then the first
 * Hessian's evaluation), one candidate Hessian's Cholesky factorisation (the exact
 * one, else each shifted one its own phase; a candidate whose diagonal rules it
 * out costs none), a share of the rows of the QP subproblem's unit form (where
 * that form exceeds FEASCTRL_SQP_FORM_WORK multiply-adds; else it is part of the
 * next phase), the QP subproblem with the convergence test, one trial of the line
 * search (one evaluation of the QCQP; an accepted one also evaluates the next
 * iteration's Hessian). feasctrl_sqp_begin only sets the state up (the multipliers
 * zeroed: w->z and w->p are read by the first phase); feasctrl_sqp_advance runs
 * at most max_phases phases (<= 0: to the end) and returns
 * FEASCTRL_SQP_RUNNING while the SQP is not done, else the status
 * feasctrl_sqp_solve would return; *phases (may be NULL) receives the phases
 * run. feasctrl_sqp_solve is begin + advance to the end: the iterates are the
 * same however the phases are spread over calls, bit for bit. */
#define FEASCTRL_SQP_RUNNING FEASCTRL_RESET_PENDING
/* digest (may be NULL: no check): OSQP's workspace must digest to *digest
 * (and its bounding settings hold) before OSQP runs on it, else the SQP
 * stops with FEASCTRL_SQP_CORRUPTED. */
#define FEASCTRL_SQP_CORRUPTED (-100)
void feasctrl_sqp_begin(feasctrl_sqp_work_t *w);
int feasctrl_sqp_advance(feasctrl_sqp_work_t *w, feasctrl_qp_sqp_ws_t *qp, feasctrl_refine_work_t *rw, int *iw,
                         feasctrl_real *cw, int max_iter, feasctrl_real tol, int max_phases, int *phases,
                         const unsigned long *digest);
/* sqp_hessian.c: the next candidate Hessian (w->H, w->Hc evaluated; Huse the one used) factorised in w->H:
 * 0 done, 1 another candidate's factorisation to try (the next phase), -1 none is definite. w->run.hstage = 0
 * starts from the exact one. */
int feasctrl_i_sqp_hessian_step(feasctrl_sqp_work_t *w, feasctrl_real *Huse);
/* sqp_hessian.c: feasctrl_qp_unit_rows(NZ, i0, i1, L, v, A, l, u, A, lt, ut) (qp_refine.h) to the same bits. */
void feasctrl_i_sqp_unit_rows(int i0, int i1, const feasctrl_real *L, const feasctrl_real *v, feasctrl_real *A,
                              const feasctrl_real *l, const feasctrl_real *u, feasctrl_real *lt, feasctrl_real *ut);
/* max(0, max g_i) at w->z. */
feasctrl_real feasctrl_sqp_violation(const feasctrl_sqp_work_t *w);

#endif /* FEASCTRL_SQP_H */
