/*
 * The private parts of feasctrl_t: per-tick scratch, sized at generation
 * time so nothing is allocated. Firmware never touches these fields; they
 * are in a header only because feasctrl_t must be a complete type for the
 * caller to own its storage.
 */
#ifndef FEASCTRL_WORK_H
#define FEASCTRL_WORK_H

#include "feasctrl_real.h"
#include "feasctrl_robot.h"

/* Phases of a tick timed by a profiling build (make build PROFILE=1). */
#define FEASCTRL_PROF_PHASES 6

/* The width LP (11) solved as its dual by a dense simplex tableau:
 * (NY + 1) equality rows over NROWS structural and NY + 1 artificial columns. */
#define FEASCTRL_LP_ROWS (FEASCTRL_NY + 1)
#define FEASCTRL_LP_COLS (FEASCTRL_NROWS + FEASCTRL_LP_ROWS)

typedef struct {
    feasctrl_real T[FEASCTRL_LP_ROWS * (FEASCTRL_LP_COLS + 1)]; /* tableau, row-major, last column the rhs */
    feasctrl_real obj[FEASCTRL_LP_COLS + 1];                     /* reduced costs (and -objective)        */
    feasctrl_real scale[FEASCTRL_NROWS];                         /* dual column scaling                   */
    feasctrl_real A[FEASCTRL_NROWS * FEASCTRL_NY];               /* rows as solved (normalised or not)    */
    feasctrl_real b[FEASCTRL_NROWS];
    feasctrl_real B[FEASCTRL_LP_ROWS * FEASCTRL_LP_ROWS];        /* final basis, for the exact re-solve   */
    feasctrl_real pi[FEASCTRL_LP_ROWS];                          /* (mu, w) of the primal                 */
    int piv[FEASCTRL_LP_ROWS];
    int basis[FEASCTRL_LP_ROWS];
    /* The warm start (feasctrl_width_lp_warm): the last optimal basis of the tick's width LP
     * and its size; warm_n = 0: none. A hint only: it is validated before use. */
    int warm_basis[FEASCTRL_LP_ROWS];
    int warm_n, warm_m;
    int n_kept; /* rows the last solve kept (those with a nonzero scale) */
} feasctrl_lp_work_t;

/* The exact active-set refinement of a QP solution (see qp_refine.c), sized
 * for the larger of the tick's QP and the SQP's subproblem; at most NZ
 * independent sides are active. */
#define FEASCTRL_QPMAX(a, b) ((a) > (b) ? (a) : (b))
#define FEASCTRL_REFINE_NZ FEASCTRL_QPMAX(FEASCTRL_QP_TICK_NZ, FEASCTRL_QP_SQP_NZ)
#define FEASCTRL_REFINE_NC FEASCTRL_QPMAX(FEASCTRL_QP_TICK_NC, FEASCTRL_QP_SQP_NC)

typedef struct {
    feasctrl_real C[FEASCTRL_REFINE_NC * FEASCTRL_REFINE_NZ];     /* constraints in unit form, row-major */
    feasctrl_real l[FEASCTRL_REFINE_NC], u[FEASCTRL_REFINE_NC];   /* their bounds */
    feasctrl_real QR[FEASCTRL_REFINE_NZ * FEASCTRL_REFINE_NZ];    /* QR of the active normals */
    feasctrl_real tau[FEASCTRL_REFINE_NZ];
    feasctrl_real lam[FEASCTRL_REFINE_NZ];
    feasctrl_real r[FEASCTRL_REFINE_NZ];
    feasctrl_real z[FEASCTRL_REFINE_NZ];
    feasctrl_real d[FEASCTRL_REFINE_NZ];
    int act[FEASCTRL_REFINE_NZ];   /* active sides: 2 i (upper of row i), 2 i + 1 (lower) */
    int na;
} feasctrl_refine_work_t;

/* The reset: an SQP on the QCQP (24) over z = (alpha* or delta, [v], w) (see sqp.c). */
#define FEASCTRL_SQP_NZ FEASCTRL_QCQP_NZ
#define FEASCTRL_SQP_NG FEASCTRL_QCQP_NG
/* [feasibility].reset_keep: "step_end" defines these in feasctrl_robot.h (z's trajectory variables are
 * delta, alpha* = alpha + Z delta); "none" (the paper's reset: z's are alpha*) does not. */
#ifndef FEASCTRL_RESET_KEEP_STEP_END
#define FEASCTRL_RESET_KEEP_STEP_END 0
#define FEASCTRL_RESET_KEEP_NB 0
#endif
/* z = (alpha* | delta, [v], w): the trajectory variables are z's first FEASCTRL_SQP_NTRAJ entries. */
#define FEASCTRL_SQP_NTRAJ (FEASCTRL_SQP_NZ - 1 - (FEASCTRL_QCQP_FREE_INPUT ? FEASCTRL_NY : 0))

/* Where the SQP is between its phases (sqp.h): what the plain loop kept in
 * locals, so that an anytime reset can stop after any phase and go on at a
 * later tick. active: an anytime reset is in flight (its SQP set up at a
 * guard tick, its answer not yet applied). */
typedef struct {
    feasctrl_real nu, step, phi0, D; /* the merit's penalty; the line search's step, merit and slope */
    feasctrl_real hshift, hdmax;     /* the Hessian's choice: the next shift, the diagonal's max (stage 2) */
    int it, phase, ls, status;      /* iterations done, next phase, line-search trial, status (RUNNING) */
    int hstage, hk;                 /* the Hessian's choice: which candidate, which shift */
    int qrow;                       /* the subproblem's unit form: its rows done (split over phases) */
    int phases;                     /* phases run since the set-up */
    int active;
} feasctrl_sqp_run_t;

typedef struct {
    feasctrl_sqp_run_t run;
    feasctrl_real p[FEASCTRL_QCQP_NP];                          /* the QCQP's parameters */
    feasctrl_real z[FEASCTRL_SQP_NZ], z_try[FEASCTRL_SQP_NZ], d[FEASCTRL_SQP_NZ];
    feasctrl_real f, f_try;
    feasctrl_real grad[FEASCTRL_SQP_NZ], grad_try[FEASCTRL_SQP_NZ];
    feasctrl_real g[FEASCTRL_SQP_NG], g_try[FEASCTRL_SQP_NG];
    feasctrl_real Jg[FEASCTRL_SQP_NG * FEASCTRL_SQP_NZ], Jg_try[FEASCTRL_SQP_NG * FEASCTRL_SQP_NZ]; /* column-major */
    feasctrl_real H[FEASCTRL_SQP_NZ * FEASCTRL_SQP_NZ];         /* Hessian of the Lagrangian, then its factor L */
    feasctrl_real Hc[FEASCTRL_SQP_NZ * FEASCTRL_SQP_NZ];        /* its convexified form */
    feasctrl_real Huse[FEASCTRL_SQP_NZ * FEASCTRL_SQP_NZ];      /* the one the subproblem uses */
    feasctrl_real lam[FEASCTRL_SQP_NG];
    feasctrl_real A[FEASCTRL_SQP_NG * FEASCTRL_SQP_NZ];         /* the subproblem's rows, row-major, then
                                                                   their unit form C = A L^-T in place */
    feasctrl_real unit_l[FEASCTRL_SQP_NG], unit_u[FEASCTRL_SQP_NG]; /* the unit form's bounds */
    feasctrl_real qp_Px[FEASCTRL_QP_SQP_NNZ_P], qp_Ax[FEASCTRL_QP_SQP_NNZ_A];
    feasctrl_real qp_l[FEASCTRL_QP_SQP_NC], qp_u[FEASCTRL_QP_SQP_NC];
    feasctrl_real v[FEASCTRL_SQP_NZ], y[FEASCTRL_SQP_NG];
} feasctrl_sqp_work_t;

typedef struct {
    /* CasADi call buffers */
    int iw[FEASCTRL_GEN_SZ_IW];
    feasctrl_real w[FEASCTRL_GEN_SZ_W];
    /* the model at (q, qdot); matrices column-major as CasADi emits them */
    feasctrl_real D[FEASCTRL_NQ * FEASCTRL_NQ];
    feasctrl_real h[FEASCTRL_NQ];
    feasctrl_real y[FEASCTRL_NY];
    feasctrl_real J[FEASCTRL_NY * FEASCTRL_NQ];
    feasctrl_real Jdqd[FEASCTRL_NY];
#if FEASCTRL_NZMP > 0
    feasctrl_real W[6 * FEASCTRL_NQ];      /* contact wrench w = W qddot + w0 (column-major 6 x NQ) */
    feasctrl_real w0[6];
    feasctrl_real Wj[6 * FEASCTRL_NY];     /* W J^-1 (row-major 6 x NY): w = Wj v + (w0 - Wj Jdot qdot) */
#endif
    feasctrl_real yd[FEASCTRL_NY], yd_dot[FEASCTRL_NY], yd_ddot[FEASCTRL_NY];
    feasctrl_real eta[FEASCTRL_NETA];
    feasctrl_real V, a_clf[FEASCTRL_NY], b_clf;
    /* LU of J (column-major) and N = A_io^-1 = D J^-1 (column-major NU x NY), u = N mu + u0 */
    feasctrl_real LU[FEASCTRL_NQ * FEASCTRL_NQ];
    int piv[FEASCTRL_NQ];
    feasctrl_real N[FEASCTRL_NU * FEASCTRL_NY];
    feasctrl_real u0[FEASCTRL_NU];
    feasctrl_real c0[FEASCTRL_NU];                      /* h - N Jdot qdot: u = N v + c0, v = mu + yddot^d */
    /* the input rows (18) in v: R v + r <= 0 (R column-major NIN x NY) */
    feasctrl_real Rin[FEASCTRL_NIN * FEASCTRL_NY];
    feasctrl_real rin[FEASCTRL_NIN];
    feasctrl_real tmp[FEASCTRL_NQ];
    /* the rows A mu <= b of (10), row-major, as this tick builds them */
    feasctrl_real A[FEASCTRL_NROWS * FEASCTRL_NY];
    feasctrl_real b[FEASCTRL_NROWS];
    /* the last successful tick's rows and multipliers (feasctrl_last_qp) */
    feasctrl_real A_last[FEASCTRL_NROWS * FEASCTRL_NY];
    feasctrl_real b_last[FEASCTRL_NROWS];
    feasctrl_real lambda[FEASCTRL_NROWS];
    int have_last;   /* A_last, b_last, lambda hold a successful tick's QP */
    int have_qp;     /* the warm start (qp_z, qp_y, the active set) is this context's last QP's */
    /* OSQP data of the tick QP */
    feasctrl_real qp_Ax[FEASCTRL_QP_TICK_NNZ_A];
    feasctrl_real qp_l[FEASCTRL_QP_TICK_NC], qp_u[FEASCTRL_QP_TICK_NC];
    feasctrl_real qp_z[FEASCTRL_QP_TICK_NZ], qp_y[FEASCTRL_QP_TICK_NC];
    int qp_relaxed_last;
    /* the last successful tick's V, the model's V-rate and its clock (info.vdot_gap); vdot_have 0: none
     * to compare with (a context's first tick, a new step or stance leg) */
    feasctrl_real vdot_V, vdot_model, vdot_t;
    int vdot_have;
    feasctrl_real qp_C[FEASCTRL_QP_TICK_NC * FEASCTRL_QP_TICK_NZ]; /* the tick QP's rows, row-major */
    feasctrl_real qp_Px[FEASCTRL_QP_TICK_NNZ_P];                    /* its cost's P (OSQP pattern), q */
    feasctrl_real qp_q[FEASCTRL_QP_TICK_NZ];
    feasctrl_real qp_L[FEASCTRL_QP_TICK_NZ * FEASCTRL_QP_TICK_NZ];  /* Cholesky factor of P (column-major) */
    feasctrl_real qp_v[FEASCTRL_QP_TICK_NZ];                        /* the unit form's shift L^-1 q */
    feasctrl_real width_scale[FEASCTRL_NROWS];           /* the normalised width's row scales (width_scale.h) */
    feasctrl_real width_A[FEASCTRL_NROWS * FEASCTRL_NY]; /* the rows as the width LP solves them */
    feasctrl_real width_b[FEASCTRL_NROWS];
    feasctrl_real width_mu[FEASCTRL_NY];    /* the width LP's centre in mu (have_width_mu): stage 0's witness */
    int have_width_mu;
    feasctrl_real rate_weight;                           /* this tick's torque-rate weight (width-scheduled) */
    feasctrl_real Dchol[FEASCTRL_NQ * FEASCTRL_NQ];
    feasctrl_lp_work_t lp;
    feasctrl_refine_work_t refine;
    feasctrl_sqp_work_t sqp;
#ifdef FEASCTRL_PROFILE
    unsigned long long prof_last;           /* feasctrl_profile_clock() at the last mark */
    unsigned long long prof[FEASCTRL_PROF_PHASES];
#endif
} feasctrl_work_t;

#endif /* FEASCTRL_WORK_H */
