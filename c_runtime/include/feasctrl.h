/*
 * feasctrl: a feasible CLF-QP walking controller (libfeasctrl).
 *
 * Every tick, feasctrl_step() evaluates the robot's generated model,
 * forms the feedback-linearising law (15) u = A_io^-1 (-b_io + mu + yddot^d),
 * solves the QP (19) for the virtual input mu under the RES-CLF row (17) and
 * the input limits mapped into mu (18), and computes the width (11) of that
 * QP's feasible set. See README.md (units, status codes) and docs/feasibility.md (the method).
 *
 * Conventions used everywhere:
 *   x = (q, qdot), q in the URDF's joint order as pin.buildModelFromUrdf
 *   loads it (FEASCTRL_NQ joints); t is the time since the step began (s);
 *   u is the joint torque vector (FEASCTRL_NU), |u_i| <= u_max_i always.
 *
 * The library allocates nothing and keeps no global state: the caller owns
 * every feasctrl_t (static or on the stack), and instances never interact.
 */
#ifndef FEASCTRL_H
#define FEASCTRL_H

#include "feasctrl_real.h"
#include "feasctrl_robot_dims.h"
#ifndef FEASCTRL_CDEF
#include "feasctrl_work.h"
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Status codes: 0 success; > 0 a warning the controller handled (the torque
 * is valid and within bounds); < 0 an error (the torque is the safe value:
 * the last torque this controller returned, or zero before the first one). */
enum feasctrl_status {
    FEASCTRL_OK = 0,
    FEASCTRL_WARN_QP_INFEASIBLE = 1,    /* (19) within the rate rows is empty (width < 0, or the rate rows); mu from the CLF-relaxed QP */
    FEASCTRL_WARN_QP_INACCURATE = 2,    /* no exact QP solution: OSQP's capped iterate used, u clamped */
    FEASCTRL_WARN_ILL_CONDITIONED = 3,  /* A_io nearly singular (pivot ratio < 1e-6); result less accurate */
    FEASCTRL_WARN_WIDTH_INACCURATE = 4, /* the width LP hit its pivot cap or failed its check */
    FEASCTRL_WARN_TORQUE_CLAMPED = 5,   /* u left the bounds by more than rounding and was clamped */
    FEASCTRL_WARN_RESET_FAILED = 6,     /* the guard fired and the reset could not bring the width above
                                           omega*: no alpha* (alpha kept), or one short of it (kept only
                                           if it widened the set; info.reset says which), or the torque and
                                           contact rows alone cap the width below the reset's target, which
                                           no alpha can change (no SQP run: info.sqp_status RESET_NONE), or
                                           alpha* refused by the step-end test ([feasibility].
                                           reset_step_end_max: it moved some y^d_i(T) beyond the bound;
                                           alpha kept, info.reset 0, info.sqp_status the SQP's) */
    FEASCTRL_WARN_CONTACT_RELAXED = 7,  /* torque bounds and contact rows contradict: the contact rows gave
                                           way (info.zeta); the foot would tip */
    FEASCTRL_WARN_CLF_SOFTENED = 8,     /* the soft CLF row ([solver].clf_soft_gain) gave way although (19)
                                           within the rate rows is not empty: mu misses the V-rate bound (17)
                                           by info.delta, so V may rise while the set is feasible */
    FEASCTRL_WARN_LAST = 9,             /* sentinel */
    FEASCTRL_ERR_NULL = -1,             /* a required pointer is NULL */
    FEASCTRL_ERR_NOT_INITIALISED = -2,  /* feasctrl_init() has not succeeded on this context */
    FEASCTRL_ERR_CORRUPTED = -3,        /* the context's guard words, parameters or solver workspace are
                                           damaged, or the context was copied */
    FEASCTRL_ERR_BAD_CONFIG = -4,       /* feasctrl_init(): a configuration field is invalid */
    FEASCTRL_ERR_BAD_STATE = -5,        /* x has NaN/Inf or an absurd magnitude */
    FEASCTRL_ERR_BAD_TIME = -6,         /* t is NaN/Inf or outside [0, t_max] */
    FEASCTRL_ERR_SINGULAR = -7,         /* the decoupling matrix A_io is singular: no law (15) */
    FEASCTRL_ERR_QP_FAILED = -8,        /* even the CLF-relaxed QP gave no usable mu */
    FEASCTRL_ERR_LAST = -9              /* sentinel */
};

/* Configuration of feasctrl_init(); start from feasctrl_default_config(). */
typedef struct {
    const feasctrl_real *alpha0; /* FEASCTRL_NALPHA trajectory parameters; NULL: the robot's nominal alpha */
    feasctrl_real omega_star;    /* guard threshold omega* of (29)-(30); NaN: the robot's default        */
    int enable_reset;            /* 1: hybrid feasibility controller; 0: plain CLF-QP                    */
    const feasctrl_real *u_max;  /* FEASCTRL_NU torque bounds (> 0); NULL: the robot's (the URDF's)       */
    int infeasible_policy;       /* what a tick does when (19) is empty (width < 0): FEASCTRL_POLICY_*    */
    int reset_budget;            /* the reset's work per tick, in SQP phases (0 <= b <= FEASCTRL_RESET_BUDGET_MAX):
                                    0: immediate (the whole SQP on the guard tick); b > 0: anytime (below).
                                    Default: the spec's [solver].reset_budget                             */
} feasctrl_config_t;

/* The anytime reset (feasctrl_config_t.reset_budget = b > 0). When the guard
 * fires, that tick sets the QCQP (24) up from its own state and t (one phase)
 * and the SQP then runs at most b phases per tick (the set-up counts as one on
 * the guard tick); a phase is the start (the QCQP and the first Hessian
 * evaluated), one candidate Hessian's Cholesky factorisation, a share of the
 * subproblem's unit form, the QP subproblem with the convergence test, or one
 * line-search trial (one QCQP evaluation; an accepted one also evaluates the
 * next Hessian) (c_runtime/src/sqp.h). Meanwhile every tick runs its QP on
 * the current alpha as usual (the relaxed QP where the width is low) and
 * reports info.sqp_status FEASCTRL_RESET_PENDING, info.sqp_iter the iterations
 * done so far; the guard starts no new SQP while one is in flight. The tick
 * whose phases finish the SQP applies its answer exactly as an immediate reset
 * would (the same tests: usable, reset_step_end_max, the width after the
 * reset on that tick's rows) and reports its status and iterations. The
 * iterates are those of the immediate SQP from the same guard tick, bit for bit.
 * feasctrl_begin_step, feasctrl_reset_solve and feasctrl_init cancel an SQP
 * in flight; feasctrl_forget_torque does not (the QCQP reads no torque). */
#define FEASCTRL_RESET_BUDGET_MAX 1000

/* feasctrl_config_t.infeasible_policy. RELAXED (the default): the CLF-relaxed
 * QP with the input rows hard (status 1). NAIVE: the paper's unmodified
 * CLF-QP as a baseline: the input rows are dropped, mu is the CLF QP's own
 * minimiser in closed form (mu = 0 if b_CLF >= 0, else the minimum-norm
 * point a b_CLF / |a|^2 of the row a' mu <= b_CLF), and u is clipped to the
 * bounds (status 1). */
#define FEASCTRL_POLICY_RELAXED 0
#define FEASCTRL_POLICY_NAIVE 1

/* What a tick did. Every field is written by every call of feasctrl_step(). */
typedef struct {
    int status;                /* same as the return value of feasctrl_step                        */
    feasctrl_real width;       /* signed width (11) of the QP's feasible set (the row w >= 0 left
                                  out: < 0 says by how much the set is empty); +INFINITY: unbounded;
                                  NaN on an error tick (status < 0: no width was computed)           */
    int reset;                 /* 1 when this tick re-solved alpha                                   */
    feasctrl_real V;           /* CLF value V = eta' P_eps eta                                       */
    int qp_iter;               /* ADMM iterations of the tick's QP                                   */
    int qp_relaxed;            /* 1: the CLF row was relaxed (status 1): the QP (19) within the slew-
                                  rate rows was empty, either because (19) itself is (width < 0) or
                                  because the rate rows keep u from its set this tick (width >= 0);
                                  rate_relaxed and status 7 / zeta say what gave way further. With
                                  [solver].clf_soft_gain > 0 (the CLF row soft on every tick): 1 where
                                  (19) is empty (width < 0) or the rate rows gave way                 */
    int qp_refined;            /* 1: the QP solution is exact (active-set refinement of OSQP's)     */
    int refine_iter;           /* active-set changes the refinement needed after OSQP               */
    feasctrl_real delta;       /* CLF relaxation of the relaxed QP (0 for (19) itself; with
                                  clf_soft_gain > 0 the soft row's, on every tick)                    */
    feasctrl_real zeta;        /* contact-row relaxation (0 unless status 7)                         */
    int lp_iter;               /* simplex pivots of the width LP                                     */
    feasctrl_real pivot_ratio; /* min/max |pivot| of the LU of J_y: a cheap conditioning figure     */
    int guard;                 /* 1: the guard (29)-(30) was met (width <= omega*, resets enabled)   */
    int sqp_status;            /* enum feasctrl_reset_status of this tick's reset (-1: none)         */
    int sqp_iter;              /* SQP iterations of this tick's reset                                */
    feasctrl_real qcqp_w;      /* the margin w the QCQP (24) reached (0 without a reset)             */
    feasctrl_real width_before;/* the width before this tick's reset (= width without one; NaN on error) */
    feasctrl_real mu[FEASCTRL_NY];  /* the virtual input mu of (15)                                  */
    int rate_relaxed;          /* 1: the slew-rate rows |u - u_prev| <= r u_max gave way (the torque box
                                  and contact rows could not be met within them); 0 otherwise       */
    int sqp_phases;            /* SQP phases this tick ran (the anytime reset's unit of work, set-up included;
                                  0: none; the immediate reset counts its phases too)               */
    feasctrl_real vdot_model;  /* the V-rate the model predicts at this tick's mu (the QP's, before any clamp):
                                  2 eta' P_eps (F eta + G mu); <= -(c3/eps) V where the CLF row holds; NaN on
                                  an error tick                                                     */
    feasctrl_real vdot_gap;    /* the plant against the model: (V - V_last) / (t - t_last) minus the last
                                  tick's vdot_model, the last tick being this step's last successful one
                                  at the same alpha, at least 1 us before; NaN where there is none (a
                                  context's or a step's first tick, a reset tick, an error tick). Large
                                  and positive: the plant does not move as the model says (an unmodelled
                                  contact, a push, a slip)                                          */
} feasctrl_info_t;

/* How a reset's SQP ended (info.sqp_status). A reset is applied when the SQP
 * converged, or when it stopped at a feasible point meeting the target. */
enum feasctrl_reset_status {
    FEASCTRL_RESET_NONE = -1,        /* no reset this tick */
    FEASCTRL_RESET_CONVERGED = 0,    /* KKT point to the tolerance */
    FEASCTRL_RESET_MAX_ITER = 1,     /* iteration cap */
    FEASCTRL_RESET_LINESEARCH = 2,   /* the line search found no decrease */
    FEASCTRL_RESET_QP_FAILED = 3,    /* a subproblem was infeasible or unsolved */
    FEASCTRL_RESET_NUMERICAL = 4,    /* a non-finite value, or no definite Hessian */
    FEASCTRL_RESET_PENDING = 5       /* anytime reset (reset_budget > 0): its SQP is in flight on this tick;
                                        alpha unchanged, the answer comes on a later tick */
};

/* One solve of the QCQP (24), from feasctrl_reset_solve(). */
typedef struct {
    int status;                /* enum feasctrl_reset_status, or a negative feasctrl_status */
    int iterations;            /* SQP iterations */
    feasctrl_real objective;   /* (alpha* - alpha)' (T'T + rho Gamma) (alpha* - alpha) */
    feasctrl_real w;           /* the margin reached */
    feasctrl_real violation;   /* max(0, max_i g_i) at the answer */
} feasctrl_reset_info_t;

#ifdef FEASCTRL_CDEF
typedef struct { ...; } feasctrl_t;
#else
/* A controller context. A complete type so the caller can own the storage;
 * its fields are private: use only the functions below. It holds pointers
 * into itself (the embedded solvers' workspaces), so never copy or move an
 * initialised context: initialise it where it will live (a copy is refused
 * with FEASCTRL_ERR_CORRUPTED). */
typedef struct {
    unsigned long guard_head;
    feasctrl_real alpha[FEASCTRL_NALPHA];
    feasctrl_real alpha_gait[FEASCTRL_NALPHA]; /* alpha0 of the config: where every step must end */
    feasctrl_real omega_star;
    int enable_reset;
    int infeasible_policy;       /* FEASCTRL_POLICY_* (fills the padding before u_max on LP64) */
    int reset_budget;            /* feasctrl_config_t.reset_budget */
    int stance;                  /* the step's stance leg: 0 the spec's, 1 the other (feasctrl_begin_step swaps it) */
    feasctrl_real u_max[FEASCTRL_NU];
    unsigned long param_check;   /* checksum of the fields above */
    unsigned long qp_digest;     /* the solvers' invariant parts, as bound (checked before OSQP runs) */
    unsigned long sqp_digest;
    int have_u_last;             /* 0: none; 1: a torque (a past step's); 2: this step's (the torque-rate term's) */
    feasctrl_real u_last[FEASCTRL_NU];
    unsigned long u_last_check;  /* checksum of have_u_last and u_last: the torque-rate term reads them */
    feasctrl_qp_tick_ws_t qp;    /* the tick QP's embedded OSQP (generated) */
    feasctrl_qp_sqp_ws_t qp_sqp; /* the reset SQP's subproblem OSQP (generated) */
    feasctrl_work_t work;        /* per-tick scratch and the last tick's QP data */
    unsigned long guard_tail;
} feasctrl_t;
#endif

/* Dimensions of the robot this library was generated for. */
int feasctrl_nq(void);
int feasctrl_nx(void);
int feasctrl_nu(void);
int feasctrl_ny(void);
int feasctrl_nalpha(void);
/* Rows of the constraint set (10): 1 CLF row, then 2 NU torque rows, then ZMP rows. */
int feasctrl_nrows(void);
/* The robot's name, e.g. "biped2d". */
const char *feasctrl_robot_name(void);
/* Step duration T and the largest t feasctrl_step() accepts (s). */
feasctrl_real feasctrl_step_duration(void);
feasctrl_real feasctrl_t_max(void);
/* Copy the torque bounds u_max (FEASCTRL_NU) / the nominal alpha (FEASCTRL_NALPHA). */
void feasctrl_u_max(feasctrl_real *u_max);
void feasctrl_nominal_alpha(feasctrl_real *alpha);
/* Copy the robot's nominal post-impact state x0 = (q0, q0dot) (FEASCTRL_NX): the state on the
 * nominal trajectory at t = 0 (y^a(q0) = y^d(0), J q0dot = ydot^d(0), so eta = 0 and V = 0), from
 * codegen (the IK branch of scenario.toml's [initial].q_guess). A first tick needs no Python:
 * feasctrl_nominal_state(x); feasctrl_step(c, 0, x, u, &info) gives FEASCTRL_OK with V = 0. */
void feasctrl_nominal_state(feasctrl_real *x);

/* Fill *cfg with the defaults: nominal alpha, the robot's omega* and torque bounds, reset enabled. */
void feasctrl_default_config(feasctrl_config_t *cfg);

/* Initialise *c (any prior content is overwritten). Returns FEASCTRL_OK, or
 * FEASCTRL_ERR_NULL / FEASCTRL_ERR_BAD_CONFIG (alpha0 with NaN/Inf, omega*
 * negative or infinite, enable_reset not 0/1, u_max not finite and > 0,
 * infeasible_policy not a FEASCTRL_POLICY_*),
 * leaving *c uninitialised. */
int feasctrl_init(feasctrl_t *c, const feasctrl_config_t *cfg);

/* One controller tick at time t (s since the step began) and state x
 * (FEASCTRL_NX). Writes the torque u (FEASCTRL_NU) and, if info is not NULL,
 * *info. Returns a status code (see enum feasctrl_status). u is always
 * finite and within bounds when u is not NULL. A tick that returns an error
 * leaves the context as it was. */
int feasctrl_step(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x, feasctrl_real *u,
                  feasctrl_info_t *info);

/* Solve the QCQP (24) at (t, x) for the context's current alpha and omega*,
 * as a reset would, without changing the context's controller state (only
 * its scratch space and solver warm starts). alpha_star (FEASCTRL_NALPHA)
 * receives the answer. For tests, benchmarks and what-if studies. Returns a
 * feasctrl_status (>= 0: the solve ran; see r->status). */
int feasctrl_reset_solve(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x, feasctrl_real *alpha_star,
                         feasctrl_reset_info_t *r);

/* The rate-aware width at (t, x) for the current alpha and last torque: the width LP (11) over the rows
 * the tick QP has at stage 0 (the CLF row; the torque rows within the slew-rate rows |u - u_prev| <=
 * r u_max, [solver].torque_rate_max = r; the contact rows), the normalised width's scales with every input
 * row's times r (docs/mujoco.md, "A guard that sees the slew-rate rows"), which the rate guard
 * ([feasibility].rate_guard_until) compares with its threshold; *input_cap (may be NULL) the input rows'
 * alone. NaN for both when the tick would have no rate rows (no last torque). Overwrites the controller's
 * scratch, not its state. Returns FEASCTRL_OK, FEASCTRL_WARN_WIDTH_INACCURATE, or an error
 * (FEASCTRL_ERR_BAD_CONFIG: the library's width is not the normalised one, or r = 0). For tests and
 * what-if studies. */
int feasctrl_rate_width(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x, feasctrl_real *width,
                        feasctrl_real *input_cap);

/* Begin a new step at the post-impact state x (FEASCTRL_NX), already
 * relabelled so that the new stance leg is the model's stance leg: the
 * caller's step clock restarts at t = 0, and alpha is re-fitted so that the
 * desired outputs start at the outputs of x (y^d(0) = y(q), ydot^d(0) = J qdot:
 * eta = 0, the CLF starts at zero) and end as the configured gait's alpha0
 * does (y^d, ydot^d, yddot^d at t = T); see docs/walking.md. Returns
 * FEASCTRL_OK, or an error (FEASCTRL_ERR_BAD_STATE for an x that gives no
 * usable trajectory; FEASCTRL_ERR_BAD_CONFIG when the robot's polynomials
 * have degree < 4) leaving alpha as it was. */
int feasctrl_begin_step(feasctrl_t *c, const feasctrl_real *x);

/* The stance leg: feasctrl_init starts on leg 0 (the spec's stance leg, the
 * model's), and every feasctrl_begin_step of a robot with [walking] swaps it
 * before it re-fits alpha (x is then the other leg's state). With
 * [walking].stance_models = "per_leg" leg 1 has its own model (the robot's
 * mirror image: docs/walking.md), with "mirror" both legs share the one
 * model and the leg is bookkeeping only. feasctrl_set_stance sets it (0 or 1)
 * for the step in progress, e.g. before a first feasctrl_begin_step on a state
 * of leg 0 (set 1, so the swap gives 0), and cancels a reset in flight.
 * Returns FEASCTRL_OK, the context's error, or FEASCTRL_ERR_BAD_CONFIG (leg
 * not 0 or 1, or 1 on a robot without [walking]). */
int feasctrl_set_stance(feasctrl_t *c, int leg);

/* Forget the last torque: the next tick has neither the slew-rate rows
 * |u - u_prev| <= r u_max ([solver].torque_rate_max) nor the torque-rate
 * cost. feasctrl_begin_step keeps the last torque (relabelled by the leg swap),
 * so that the rate limit holds across a touchdown on a plant whose impact
 * lasts (a real foot, MuJoCo); call this after it where the impact is an
 * instantaneous map that makes the torque jump (the welded plant's ideal
 * impact), or whenever the last torque no longer applies. Returns FEASCTRL_OK
 * or the context's error. */
int feasctrl_forget_torque(feasctrl_t *c);

/* The leg swap of the robot's spec ([walking]): x_out = (R q, R qdot) for
 * x_in = (q, qdot) (FEASCTRL_NX each; they may be the same array), the
 * pre-impact state in the new stance leg's coordinates. Returns FEASCTRL_OK,
 * FEASCTRL_ERR_NULL, FEASCTRL_ERR_BAD_STATE (x_in not finite; x_out
 * untouched) or FEASCTRL_ERR_BAD_CONFIG (the spec has no [walking]). */
int feasctrl_relabel_state(const feasctrl_real *x_in, feasctrl_real *x_out);

/* The trajectory parameters alpha in use (FEASCTRL_NALPHA). */
void feasctrl_get_alpha(const feasctrl_t *c, feasctrl_real *alpha);

/* The desired outputs y^d, ydot^d, yddot^d (FEASCTRL_NY each; any may be NULL)
 * at time t under the context's current alpha. Returns a status code. */
int feasctrl_desired(const feasctrl_t *c, feasctrl_real t, feasctrl_real *yd, feasctrl_real *yd_dot,
                     feasctrl_real *yd_ddot);

/* The last successful tick's QP in the paper's form A mu <= b of (10)/(19):
 * A (FEASCTRL_NROWS x FEASCTRL_NY, row-major), b (FEASCTRL_NROWS), and the
 * multipliers lambda >= 0 of those rows at the solution (FEASCTRL_NROWS);
 * any pointer may be NULL. Returns a status code (FEASCTRL_ERR_NOT_INITIALISED
 * before the first successful tick). */
int feasctrl_last_qp(const feasctrl_t *c, feasctrl_real *A, feasctrl_real *b, feasctrl_real *lambda);

/* The signed width (11) of any rows A mu <= b (nrows <= feasctrl_nrows(),
 * A row-major nrows x FEASCTRL_NY), each row divided by scales[i] (NULL: the
 * paper's width), by the library's own exact LP; mu (may be NULL) receives
 * the centre. A utility for tests and diagnostics; it uses c's scratch space
 * only, so c needs no initialisation and its controller state is not
 * touched. Returns FEASCTRL_OK or FEASCTRL_WARN_WIDTH_INACCURATE, or
 * FEASCTRL_ERR_NULL / FEASCTRL_ERR_BAD_CONFIG (nrows out of range, a
 * non-finite value, a negative scale). A scale of 0 marks a row of zero
 * norm, as the normalised width meets it: 0 <= b_i (no constraint), or,
 * for b_i < 0, an empty set (width -INFINITY). */
int feasctrl_width(feasctrl_t *c, const feasctrl_real *A, const feasctrl_real *b, int nrows,
                   const feasctrl_real *scales, feasctrl_real *width, feasctrl_real *mu, int *iters);

#ifdef FEASCTRL_PROFILE
/* Profiling builds only (make build PROFILE=1): the application supplies a
 * monotonic clock in nanoseconds, and the library accumulates the time of
 * each phase of feasctrl_step into the context. Phases: 0 the generated model
 * (D, h, y, J, Jdot qdot), 1 the law and the rows (LU of J, N, u0,
 * trajectory, CLF), 2 the width LP, 3 the reset (SQP), 4 the QP (OSQP and the
 * refinement), 5 the rest (torque, bookkeeping). feasctrl_profile_read copies
 * the totals (ns) and, if clear, zeroes them. */
unsigned long long feasctrl_profile_clock(void);
void feasctrl_profile_read(feasctrl_t *c, unsigned long long *ns, int clear);
#endif

/* A static, human-readable text for a status code. */
const char *feasctrl_status_message(int status);

#ifdef __cplusplus
}
#endif

#endif /* FEASCTRL_H */
