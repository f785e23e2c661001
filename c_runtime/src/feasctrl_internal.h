/*
 * What the controller's own files (context.c, tick.c, tick_rows.c, tick_qp.c,
 * reset.c, walking.c) share and nobody else sees: the dimensions' short
 * names, the tolerances, the tick QP's stages, the profiling marks, and the
 * functions one file calls in another. Those functions are feasctrl_i_*:
 * global in the static library (which keeps feasctrl_* global), hidden from
 * the shared library's exports (only the public API of feasctrl.h is
 * feasctrl_* there and default-visible).
 */
#ifndef FEASCTRL_INTERNAL_H
#define FEASCTRL_INTERNAL_H

#include "feasctrl.h"

#define GUARD_HEAD 0x46454153UL /* "FEAS" */
#define GUARD_TAIL 0x4354524cUL /* "CTRL" */

/* Trajectory coefficients beyond this (in SI units over a step of seconds)
 * describe no gait: refused at init rather than met as overflowing rows. */
#define FEASCTRL_ALPHA_ABS_MAX ((feasctrl_real)1e6)

/* The spec's [solver].reset_budget (codegen/emit_robot.py), the default of
 * feasctrl_config_t.reset_budget; a robot generated before the field: 0. */
#ifdef FEASCTRL_RESET_BUDGET
#define FEASCTRL_RESET_BUDGET_DEFAULT FEASCTRL_RESET_BUDGET
#else
#define FEASCTRL_RESET_BUDGET_DEFAULT 0
#endif

/* The stance models: 1 ([walking].stance_models = "mirror", or no [walking]) or 2 ("per_leg":
 * FEASCTRL_GEN_MODEL_1 is leg 1's, selected by the context's stance in feasctrl_i_eval_model). */
#ifndef FEASCTRL_STANCE_MODELS
#define FEASCTRL_STANCE_MODELS 1
#endif

/* [walking.placement] (capture-point foot placement in feasctrl_begin_step): emitted only with the section. */
#ifndef FEASCTRL_HAS_PLACEMENT
#define FEASCTRL_HAS_PLACEMENT 0
#endif

/* The rate guard ([feasibility].rate_guard_until > 0, rate_guard_omega; rate_guard.c): emitted only with
 * the option; without it 0, and the tick never calls it. */
#ifndef FEASCTRL_RATE_GUARD_UNTIL
#define FEASCTRL_RATE_GUARD_UNTIL 0
#endif
#ifndef FEASCTRL_RATE_GUARD_OMEGA
#define FEASCTRL_RATE_GUARD_OMEGA 0
#endif

/* The CLF row soft on every tick ([solver].clf_soft_gain > 0): emitted only with the option; 0 the hard row. */
#ifndef FEASCTRL_CLF_SOFT_GAIN
#define FEASCTRL_CLF_SOFT_GAIN 0
#endif
/* The cost |mu - K mu_nom|^2 ([solver].clf_feedback_gain > 0; K / (2 eps)): 0 the paper's min mu'mu. */
#ifndef FEASCTRL_CLF_FEEDBACK
#define FEASCTRL_CLF_FEEDBACK 0
#endif

#define NQ FEASCTRL_NQ
#define NU FEASCTRL_NU
#define NY FEASCTRL_NY
#define NR FEASCTRL_NROWS
#define NIN FEASCTRL_NIN
#define NZ FEASCTRL_QP_TICK_NZ
#define NC FEASCTRL_QP_TICK_NC
/* The shared layouts (feasctrl_robot_layout.h, generated from codegen/records.py:
 * QcqpLayout, TickQpLayout): the QCQP's p and the tick QP's rows and columns are
 * filled and read through its FEASCTRL_QCQP_P_* and FEASCTRL_QP_TICK_* names only.
 * What this code assumes of them beyond the names is checked here, at compile
 * time: a generated layout it cannot fill does not build. */
#define FEASCTRL_LAYOUT_CHECK(name, cond) typedef char feasctrl_layout_check_##name[(cond) ? 1 : -1]
FEASCTRL_LAYOUT_CHECK(p_alpha, FEASCTRL_QCQP_P_ALPHA_N == FEASCTRL_NALPHA);
FEASCTRL_LAYOUT_CHECK(p_eta, FEASCTRL_QCQP_P_ETA_N == FEASCTRL_NETA);
FEASCTRL_LAYOUT_CHECK(p_rin, FEASCTRL_QCQP_P_RIN_N == FEASCTRL_NIN * FEASCTRL_NY);
FEASCTRL_LAYOUT_CHECK(p_rin0, FEASCTRL_QCQP_P_RIN0_N == FEASCTRL_NIN);
FEASCTRL_LAYOUT_CHECK(p_s, FEASCTRL_QCQP_P_S_N == FEASCTRL_NROWS);
FEASCTRL_LAYOUT_CHECK(p_scalars, FEASCTRL_QCQP_P_T_N == 1 && FEASCTRL_QCQP_P_SV_N == 1 && FEASCTRL_QCQP_P_OMEGA_N == 1);
FEASCTRL_LAYOUT_CHECK(p_size, FEASCTRL_QCQP_P_END == FEASCTRL_QCQP_NP);
/* z's trajectory variables (feasctrl_work.h): alpha*, or delta with reset_keep "step_end". */
FEASCTRL_LAYOUT_CHECK(sqp_ntraj, FEASCTRL_SQP_NTRAJ == (FEASCTRL_RESET_KEEP_STEP_END
                                                        ? FEASCTRL_NY * FEASCTRL_RESET_KEEP_NB : FEASCTRL_NALPHA));
/* A mu column holds the rows CLF, torque, ZMP, which are rows 0 .. ROW_DELTA - 1. */
FEASCTRL_LAYOUT_CHECK(mu_column, FEASCTRL_QP_TICK_COL_MU == 0 && FEASCTRL_QP_TICK_ROW_CLF == 0 &&
                                 FEASCTRL_QP_TICK_MU_NNZ == FEASCTRL_QP_TICK_ROW_DELTA);
FEASCTRL_LAYOUT_CHECK(tick_rows, FEASCTRL_QP_TICK_ROW_ZMP - FEASCTRL_QP_TICK_ROW_TORQUE == FEASCTRL_NU &&
                                 FEASCTRL_QP_TICK_ROW_DELTA - FEASCTRL_QP_TICK_ROW_ZMP == FEASCTRL_NZMP);
FEASCTRL_LAYOUT_CHECK(delta_column, FEASCTRL_QP_TICK_DELTA_NNZ == 2 && FEASCTRL_QP_TICK_COL_DELTA == FEASCTRL_NY);
FEASCTRL_LAYOUT_CHECK(has_zeta, FEASCTRL_QP_TICK_HAS_ZETA == (FEASCTRL_NZMP > 0));
#if FEASCTRL_QP_TICK_HAS_ZETA
FEASCTRL_LAYOUT_CHECK(zeta_column, FEASCTRL_QP_TICK_ZETA_NNZ == FEASCTRL_NZMP + 1 &&
                                   FEASCTRL_QP_TICK_AX_ZETA == FEASCTRL_QP_TICK_AX_DELTA + FEASCTRL_QP_TICK_DELTA_NNZ);
#endif
/* P's dense upper triangle is the mu block (the torque-rate term couples every mu; tick_cost
 * fills it), then the relaxations' diagonal. */
FEASCTRL_LAYOUT_CHECK(tick_p, FEASCTRL_QP_TICK_P_DENSE_COLS == FEASCTRL_NY &&
                              FEASCTRL_QP_TICK_PX_DIAG == FEASCTRL_NY * (FEASCTRL_NY + 1) / 2 &&
                              FEASCTRL_QP_TICK_NNZ_P == FEASCTRL_QP_TICK_PX_DIAG + FEASCTRL_QP_TICK_NZ - FEASCTRL_NY);
#define ROW_CLF FEASCTRL_QP_TICK_ROW_CLF
#define ROW_TORQUE FEASCTRL_QP_TICK_ROW_TORQUE
#define ROW_ZMP FEASCTRL_QP_TICK_ROW_ZMP
#define ROW_DELTA FEASCTRL_QP_TICK_ROW_DELTA
#define COL_DELTA FEASCTRL_QP_TICK_COL_DELTA
#if FEASCTRL_QP_TICK_HAS_ZETA
#define ROW_ZETA FEASCTRL_QP_TICK_ROW_ZETA
#define COL_ZETA FEASCTRL_QP_TICK_COL_ZETA
#endif
/* The tick QP's stages, in the order its rows give way: the QP (19) within
 * the slew-rate rows; the CLF row relaxed; the rate rows dropped (only when
 * they were on); the contact rows relaxed. */
#define STAGE_CLF 1
#define STAGE_RATE 2
#define STAGE_CONTACT 3
#define MAX_STAGE (FEASCTRL_NZMP > 0 ? STAGE_CONTACT : STAGE_RATE)
#define FEASCTRL_REFINE_MAX_ITER (4 * NC)

#ifdef FEASCTRL_USE_FLOAT
/* The spec's SQP tolerance (1e-9) is below float resolution: the float SQP
 * would always run to its iteration cap. */
#define SQP_TOL (FEASCTRL_SQP_TOL > 1e-5f ? (feasctrl_real)FEASCTRL_SQP_TOL : 1e-5f)
#define SINGULAR_RATIO 1e-6f
#define ILL_RATIO 1e-4f
#define CLAMP_TOL 1e-4f
#define WIDTH_TOL 1e-5f
#else
#define SQP_TOL FEASCTRL_SQP_TOL
#define SINGULAR_RATIO 1e-12
#define ILL_RATIO 1e-6
#define CLAMP_TOL 1e-6
#define WIDTH_TOL 1e-9
#endif

/* WARN_CLF_SOFTENED: the soft row gave way by more than this times (1 + max(1, |b|_inf)). One value in
 * both precisions (float's rounding of delta stays below it), so that a float build reports what the
 * double one does except on the few ticks where delta crosses it; the reference uses the same. */
#define CLF_SOFTENED_TOL ((feasctrl_real)1e-4)

static inline feasctrl_real absval(feasctrl_real v) { return v < 0 ? -v : v; }

#ifdef FEASCTRL_PROFILE
#define PROF_START(c) ((c)->work.prof_last = feasctrl_profile_clock())
#define PROF_MARK(c, k)                                                     \
    do {                                                                    \
        unsigned long long now_ = feasctrl_profile_clock();                 \
        (c)->work.prof[k] += now_ - (c)->work.prof_last;                    \
        (c)->work.prof_last = now_;                                         \
    } while (0)
#else
#define PROF_START(c) ((void)0)
#define PROF_MARK(c, k) ((void)0)
#endif

#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif

/* ---- context.c: integrity ---------------------------------------------------- */

/* Checksum of the parameters that change only at init and reset (alpha, the
 * gait's alpha, omega*, enable_reset, the policy, u_max): c->param_check. */
unsigned long feasctrl_i_param_checksum(const feasctrl_t *c);
/* Checksum of have_u_last and u_last: c->u_last_check. */
unsigned long feasctrl_i_u_last_checksum(const feasctrl_t *c);
/* FEASCTRL_OK, or why c may not be used (NULL, not initialised, corrupted). */
int feasctrl_i_check_context(const feasctrl_t *c);
/* The tick's / the SQP's OSQP workspace intact (digest and bounding settings as bound). */
int feasctrl_i_tick_solver_intact(const feasctrl_t *c);
int feasctrl_i_sqp_solver_intact(const feasctrl_t *c);

/* ---- tick_rows.c: the model, the law (15) and the rows -------------------- */

/* The generated model at x: D, h, y, J, Jdot qdot (and W, w0 with contact rows). */
/* The model at x, into c->work: of the context's stance leg. */
void feasctrl_i_eval_model(feasctrl_t *c, const feasctrl_real *x);
/* The state's part of a tick: the law's N and c0 and the input rows (model and LU of J current). */
void feasctrl_i_rows_for_state(feasctrl_t *c);
/* Everything of a tick that depends on alpha: trajectory, error, CLF row, rows. */
void feasctrl_i_rows_for_alpha(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x);
/* The rows at (t, x) outside a tick, for the calls that solve what a tick would there
 * (feasctrl_reset_solve, feasctrl_rate_width): t and x checked, the model, J's LU, the rows and, for the
 * normalised width, their scales. Returns FEASCTRL_OK or the error status. */
int feasctrl_i_rows_at(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x);
/* The width (11) of this tick's rows; the margin of the input rows alone (after width_now). */
feasctrl_real feasctrl_i_width_now(feasctrl_t *c, int *lp_iter, int *flags);
feasctrl_real feasctrl_i_input_margin(feasctrl_t *c, int *flags);

/* ---- walking.c: the trajectory --------------------------------------------- */

/* y^d, ydot^d, yddot^d at t for alpha (the generated trajectory function). */
void feasctrl_i_eval_traj(const feasctrl_real *alpha, feasctrl_real t, feasctrl_real *yd, feasctrl_real *yd_dot,
                          feasctrl_real *yd_ddot, int *iw, feasctrl_real *w);

/* ---- reset.c: the reset ------------------------------------------------------- */

/* The reset's target w >= omega_target; 0 where no reset can reach above omega*. */
int feasctrl_i_reset_target(const feasctrl_t *c, feasctrl_real w_in, feasctrl_real *target);
/* alpha* of the SQP's current z (c->work.sqp.z): z's first NALPHA entries, or with reset_keep "step_end"
 * alpha + Z delta, alpha the QCQP's own (its p, set up at the guard tick). */
void feasctrl_i_reset_alpha(const feasctrl_t *c, feasctrl_real *alpha_star);
/* The largest change of y^d at the step's end that alpha_star makes. */
feasctrl_real feasctrl_i_step_end_change(feasctrl_t *c, feasctrl_real t, const feasctrl_real *alpha_star);
/* The SQP on the QCQP (24); the answer in c->work.sqp.z; *usable: it may be applied. */
int feasctrl_i_reset_solve(feasctrl_t *c, feasctrl_real t, feasctrl_real target, int *iters, feasctrl_real *viol,
                           int *usable);
/* The anytime reset: set the QCQP up at this tick's rows and start its SQP
 * (c->work.sqp.run.active = 1); then at most max_phases (> 0) phases per call.
 * feasctrl_i_reset_advance returns FEASCTRL_RESET_PENDING while the SQP is
 * not done, else its status with *viol and *usable as feasctrl_i_reset_solve's
 * (and the reset no longer active), or FEASCTRL_SQP_CORRUPTED (sqp.h) when
 * the SQP's OSQP workspace was overwritten; *iters the iterations so far,
 * *phases the phases run. */
void feasctrl_i_reset_start(feasctrl_t *c, feasctrl_real t, feasctrl_real target);
int feasctrl_i_reset_advance(feasctrl_t *c, int max_phases, int *phases, int *iters, feasctrl_real *viol,
                             int *usable);

/* The reset's target at a threshold omega (feasctrl_i_reset_target's rule with omega in omega*'s place). */
int feasctrl_i_reset_target_at(feasctrl_real omega, feasctrl_real w_in, feasctrl_real *target);
/* feasctrl_i_reset_solve on the QCQP whose input rows are the rate-tightened ones (rate_guard.c): the
 * torque rows' r within the slew-rate rows, the input rows' scales times [solver].torque_rate_max. */
int feasctrl_i_reset_solve_rate(feasctrl_t *c, feasctrl_real t, feasctrl_real target, int *iters,
                                feasctrl_real *viol, int *usable);

/* ---- rate_guard.c: the guard on the rate-aware width ----------------------------- */

/* What a rate guard tick did, for the tick's info. */
typedef struct {
    int guard, reset, sqp_st, sqp_iter, sqp_phases;
    feasctrl_real viol, qcqp_w;
} feasctrl_rate_guard_out_t;
/* The rate-aware width's rows (NROWS x NY, row-major, the width LP's form: every row divided by its scale,
 * the input rows' scales times r), the torque rows within the slew-rate rows; the rows and the normalised
 * width's scales (w->width_scale) of this tick must be current and the rate rows on. */
void feasctrl_i_rate_rows(const feasctrl_t *c, feasctrl_real *A, feasctrl_real *b);
/* The rate-aware width, and (cap not NULL) its input rows' alone; the LPs' pivots added to *lp_iter. */
feasctrl_real feasctrl_i_rate_width(feasctrl_t *c, feasctrl_real *cap, int *lp_iter, int *flags);
/* The rate guard on this tick (rows and plain width current, rate rows on, reset enabled, immediate):
 * 0 not fired (the normal guard decides), 1 fired (o, *width, *flags as the tick reports them), -1 the
 * SQP's OSQP workspace overwritten. */
int feasctrl_i_rate_guard(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x, feasctrl_real *width,
                          int *lp_iter, int *flags, feasctrl_rate_guard_out_t *o);

/* ---- tick_qp.c: the tick QP --------------------------------------------------- */

/* 1 when the slew-rate rows are on this tick. */
int feasctrl_i_rate_rows_on(const feasctrl_t *c);
/* Torque row i's bounds at this tick: the box, within u_prev +- r u_max when rate (the rate rows on). */
void feasctrl_i_torque_bounds(const feasctrl_t *c, int rate, int i, feasctrl_real *lo, feasctrl_real *hi);
/* Build and solve the tick QP at a stage: OSQP's status value (or -1, -2). again: the tick's next
 * stage after a call at another stage (its rows, cost and unit form kept, only the bounds new). */
int feasctrl_i_solve_qp(feasctrl_t *c, int stage, feasctrl_real width, int again, int *iters, int *refine_status,
                        int *refine_iters);

/* ---- tick_stage0.c: stage 0 decided without the active-set method ------------ */

/* 1 when the width LP's basis proves stage 0's set empty (cert: the Farkas certificate's weight per
 * row of the width LP's rows), else 0 (not empty, or not proven). */
int feasctrl_i_stage0_empty(feasctrl_t *c, feasctrl_real *cert, int *iters);
/* The next stage's warm start (c->work.qp_y) from the certificate's sides. */
void feasctrl_i_stage0_start_from_cert(feasctrl_t *c, const feasctrl_real *cert);

#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

#endif /* FEASCTRL_INTERNAL_H */
