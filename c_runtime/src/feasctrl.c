/*
 * The controller tick: model -> feedback linearisation (15) -> rows (17)-(18)
 * -> width (11) -> QP (19) -> torque. See feasctrl.h for the contract.
 */
#include "feasctrl.h"

#include <math.h>
#include <string.h>

#include "linalg.h"
#include "qp_refine.h"
#include "sqp.h"
#include "width_lp.h"
#include "width_scale.h"

#define GUARD_HEAD 0x46454153UL /* "FEAS" */
#define GUARD_TAIL 0x4354524cUL /* "CTRL" */

/* Trajectory coefficients beyond this (in SI units over a step of seconds)
 * describe no gait: refused at init rather than met as overflowing rows. */
#define FEASCTRL_ALPHA_ABS_MAX ((feasctrl_real)1e6)

#define NQ FEASCTRL_NQ
#define NU FEASCTRL_NU
#define NY FEASCTRL_NY
#define NR FEASCTRL_NROWS
#define NIN FEASCTRL_NIN
#define NZ FEASCTRL_QP_TICK_NZ
#define NC FEASCTRL_QP_TICK_NC
#define ROW_DELTA (1 + NU + FEASCTRL_NZMP)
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

static feasctrl_real absval(feasctrl_real v) { return v < 0 ? -v : v; }

#ifdef FEASCTRL_PROFILE
#define PROF_START(c) ((c)->work.prof_last = feasctrl_profile_clock())
#define PROF_MARK(c, k)                                                     \
    do {                                                                    \
        unsigned long long now_ = feasctrl_profile_clock();                 \
        (c)->work.prof[k] += now_ - (c)->work.prof_last;                    \
        (c)->work.prof_last = now_;                                         \
    } while (0)

void feasctrl_profile_read(feasctrl_t *c, unsigned long long *ns, int clear) {
    int k;
    if (!c || !ns) return;
    for (k = 0; k < FEASCTRL_PROF_PHASES; ++k) {
        ns[k] = c->work.prof[k];
        if (clear) c->work.prof[k] = 0;
    }
}
#else
#define PROF_START(c) ((void)0)
#define PROF_MARK(c, k) ((void)0)
#endif

/* ---- dimensions and constants ------------------------------------------ */

int feasctrl_nq(void) { return NQ; }
int feasctrl_nx(void) { return FEASCTRL_NX; }
int feasctrl_nu(void) { return NU; }
int feasctrl_ny(void) { return NY; }
int feasctrl_nalpha(void) { return FEASCTRL_NALPHA; }
int feasctrl_nrows(void) { return NR; }
const char *feasctrl_robot_name(void) { return FEASCTRL_ROBOT_NAME; }
feasctrl_real feasctrl_step_duration(void) { return FEASCTRL_STEP_DURATION; }
feasctrl_real feasctrl_t_max(void) { return FEASCTRL_T_MAX; }

void feasctrl_u_max(feasctrl_real *u_max) {
    if (u_max) memcpy(u_max, FEASCTRL_U_MAX, sizeof(feasctrl_real) * NU);
}

void feasctrl_nominal_alpha(feasctrl_real *alpha) {
    if (alpha) memcpy(alpha, FEASCTRL_ALPHA_NOMINAL, sizeof(feasctrl_real) * FEASCTRL_NALPHA);
}

void feasctrl_nominal_state(feasctrl_real *x) {
    if (x) memcpy(x, FEASCTRL_X_NOMINAL, sizeof(feasctrl_real) * FEASCTRL_NX);
}

/* ---- context integrity --------------------------------------------------- */

/* FNV-1a, 32-bit words, over bytes. */
static unsigned long fnv_words(unsigned long h, const void *data, size_t n) {
    const unsigned char *p = (const unsigned char *)data;
    size_t i;
    for (i = 0; i + 4 <= n; i += 4) {
        unsigned long word = (unsigned long)p[i] | ((unsigned long)p[i + 1] << 8) | ((unsigned long)p[i + 2] << 16) |
                             ((unsigned long)p[i + 3] << 24);
        h = ((h ^ word) * 16777619UL) & 0xffffffffUL;
    }
    for (; i < n; ++i) h = ((h ^ p[i]) * 16777619UL) & 0xffffffffUL;
    return h;
}

/* A checksum of the parameters that change only at init and reset: catches
 * an overwritten alpha, omega* or torque bound before it drives the robot. */
static unsigned long param_checksum(const feasctrl_t *c) {
    unsigned long h = 2166136261UL;
    h = fnv_words(h, c->alpha, sizeof(c->alpha));
    h = fnv_words(h, c->alpha_gait, sizeof(c->alpha_gait));
    h = fnv_words(h, &c->omega_star, sizeof(c->omega_star));
    h = fnv_words(h, &c->enable_reset, sizeof(c->enable_reset));
    h = fnv_words(h, &c->infeasible_policy, sizeof(c->infeasible_policy));
    return fnv_words(h, c->u_max, sizeof(c->u_max));
}


/* The last torque is an input of the next tick (the torque-rate term), so
 * it is checked like the parameters, though it changes every tick. */
static unsigned long u_last_checksum(const feasctrl_t *c) {
    unsigned long h = 2166136261UL;
    h = fnv_words(h, &c->have_u_last, sizeof(c->have_u_last));
    return fnv_words(h, c->u_last, sizeof(c->u_last));
}

static int check_context(const feasctrl_t *c) {
    if (!c) return FEASCTRL_ERR_NULL;
    if (c->guard_head != GUARD_HEAD) return FEASCTRL_ERR_NOT_INITIALISED;
    if (c->guard_tail != GUARD_TAIL || c->param_check != param_checksum(c)) return FEASCTRL_ERR_CORRUPTED;
    if (c->u_last_check != u_last_checksum(c)) return FEASCTRL_ERR_CORRUPTED;
    if (!FEASCTRL_QP_TICK_BOUND(&c->qp) || !FEASCTRL_QP_SQP_BOUND(&c->qp_sqp)) return FEASCTRL_ERR_CORRUPTED;
    return FEASCTRL_OK;
}

/* Before OSQP runs on a workspace: its invariant parts and bounding settings
 * intact (a flipped index or pointer there would send OSQP out of bounds). */
static int tick_solver_intact(const feasctrl_t *c) {
    return FEASCTRL_QP_TICK_DIGEST(&c->qp) == c->qp_digest && FEASCTRL_QP_TICK_SETTINGS_OK(&c->qp);
}

static int sqp_solver_intact(const feasctrl_t *c) {
    return FEASCTRL_QP_SQP_DIGEST(&c->qp_sqp) == c->sqp_digest && FEASCTRL_QP_SQP_SETTINGS_OK(&c->qp_sqp);
}

/* ---- configuration -------------------------------------------------------- */

void feasctrl_default_config(feasctrl_config_t *cfg) {
    if (!cfg) return;
    cfg->alpha0 = NULL;
    cfg->omega_star = (feasctrl_real)NAN;
    cfg->enable_reset = 1;
    cfg->u_max = NULL;
    cfg->infeasible_policy = FEASCTRL_POLICY_RELAXED;
}

int feasctrl_init(feasctrl_t *c, const feasctrl_config_t *cfg) {
    feasctrl_real omega;
    if (!c) return FEASCTRL_ERR_NULL;
    c->guard_head = 0;
    if (!cfg) return FEASCTRL_ERR_NULL;
    if (cfg->alpha0) {
        int i;
        if (!feasctrl_all_finite(FEASCTRL_NALPHA, cfg->alpha0)) return FEASCTRL_ERR_BAD_CONFIG;
        for (i = 0; i < FEASCTRL_NALPHA; ++i)
            if (absval(cfg->alpha0[i]) > FEASCTRL_ALPHA_ABS_MAX) return FEASCTRL_ERR_BAD_CONFIG;
    }
    omega = cfg->omega_star;
    if (omega != omega) omega = FEASCTRL_OMEGA_STAR_DEFAULT;       /* NaN: the robot's default */
    if (!feasctrl_all_finite(1, &omega) || omega < 0) return FEASCTRL_ERR_BAD_CONFIG;
    if (cfg->enable_reset != 0 && cfg->enable_reset != 1) return FEASCTRL_ERR_BAD_CONFIG;
    if (cfg->infeasible_policy != FEASCTRL_POLICY_RELAXED && cfg->infeasible_policy != FEASCTRL_POLICY_NAIVE)
        return FEASCTRL_ERR_BAD_CONFIG;
    if (cfg->u_max) {
        int i;
        if (!feasctrl_all_finite(NU, cfg->u_max)) return FEASCTRL_ERR_BAD_CONFIG;
        for (i = 0; i < NU; ++i)
            if (!(cfg->u_max[i] > 0)) return FEASCTRL_ERR_BAD_CONFIG;
    }

    memset(c, 0, sizeof(*c));
    memcpy(c->alpha, cfg->alpha0 ? cfg->alpha0 : FEASCTRL_ALPHA_NOMINAL, sizeof(c->alpha));
    memcpy(c->alpha_gait, c->alpha, sizeof(c->alpha));
    memcpy(c->u_max, cfg->u_max ? cfg->u_max : FEASCTRL_U_MAX, sizeof(c->u_max));
    c->omega_star = omega;
    c->enable_reset = cfg->enable_reset;
    c->infeasible_policy = cfg->infeasible_policy;
    FEASCTRL_QP_TICK_BIND(&c->qp);
    FEASCTRL_QP_SQP_BIND(&c->qp_sqp);
#ifdef FEASCTRL_USE_FLOAT
    /* The set-up's tolerances (1e-7, 1e-6) are below float resolution; OSQP
     * only has to find the active set, the refinement makes the answer exact. */
    c->qp.ws_settings.eps_abs = c->qp.ws_settings.eps_rel = 1e-4f;
    c->qp_sqp.ws_settings.eps_abs = c->qp_sqp.ws_settings.eps_rel = 1e-4f;
#endif
    c->qp_digest = FEASCTRL_QP_TICK_DIGEST(&c->qp);
    c->sqp_digest = FEASCTRL_QP_SQP_DIGEST(&c->qp_sqp);
    c->param_check = param_checksum(c);
    c->u_last_check = u_last_checksum(c);
    c->guard_tail = GUARD_TAIL;
    c->guard_head = GUARD_HEAD;
    return FEASCTRL_OK;
}

static void eval_model(feasctrl_work_t *w, const feasctrl_real *x);

/* Per output i: alpha_{i,0}, alpha_{i,1} from the post-impact outputs, the
 * middle coefficients the gait's, and the top three solving a 3 x 3 system
 * so that y^d, ydot^d, yddot^d (T) equal the gait's (codegen/trajectory.py
 * refit_alpha is the same rule in numpy). */
int feasctrl_begin_step(feasctrl_t *c, const feasctrl_real *x) {
#define K_ (FEASCTRL_DEGREE + 1)
    feasctrl_work_t *w;
    feasctrl_real alpha[FEASCTRL_NALPHA], M[9], ref[3], ratio;
    const feasctrl_real T = FEASCTRL_STEP_DURATION;
    int piv[3], i, j, r, st = check_context(c);
    if (st != FEASCTRL_OK) return st;
    if (!x) return FEASCTRL_ERR_NULL;
    if (FEASCTRL_DEGREE < 4) return FEASCTRL_ERR_BAD_CONFIG;
    if (!feasctrl_all_finite(FEASCTRL_NX, x)) return FEASCTRL_ERR_BAD_STATE;
    for (i = 0; i < FEASCTRL_NX; ++i)
        if (absval(x[i]) > FEASCTRL_X_ABS_MAX[i]) return FEASCTRL_ERR_BAD_STATE;
    w = &c->work;
    eval_model(w, x);
    /* M (column-major): row r is the r-th derivative at T of the top three monomials. */
    for (j = 0; j < 3; ++j) {
        int p = K_ - 3 + j;
        feasctrl_real tp = 1, d1, d2;
        for (r = 0; r < p - 2; ++r) tp *= T; /* T^(p-2) */
        d2 = (feasctrl_real)(p * (p - 1)) * tp;
        d1 = (feasctrl_real)p * tp * T;
        M[0 + 3 * j] = tp * T * T;
        M[1 + 3 * j] = d1;
        M[2 + 3 * j] = d2;
    }
    ratio = feasctrl_lu_factor(3, M, piv);
    if (!(ratio > SINGULAR_RATIO)) return FEASCTRL_ERR_BAD_CONFIG;
    for (i = 0; i < NY; ++i) {
        const feasctrl_real *g = c->alpha_gait + i * K_;
        feasctrl_real *a = alpha + i * K_, yd = 0;
        for (j = 0; j < NQ; ++j) yd += w->J[i + j * NY] * x[NQ + j];
        for (j = 0; j < K_; ++j) a[j] = (j >= 2 && j < K_ - 3) ? g[j] : 0;
        a[0] = w->y[i];
        a[1] = yd;
        /* What the top three must add at T: the gait's value minus the rest's. */
        ref[0] = ref[1] = ref[2] = 0;
        for (j = 0; j < K_; ++j) {
            feasctrl_real tj = 1, e = g[j] - a[j];
            int k;
            for (k = 0; k < j - 2; ++k) tj *= T; /* T^(j-2) */
            if (j >= 2) {
                ref[0] += e * tj * T * T;
                ref[1] += e * (feasctrl_real)j * tj * T;
                ref[2] += e * (feasctrl_real)(j * (j - 1)) * tj;
            } else if (j == 1) {
                ref[0] += e * T;
                ref[1] += e;
            } else {
                ref[0] += e;
            }
        }
        feasctrl_lu_solve(3, M, piv, ref);
        for (j = 0; j < 3; ++j) a[K_ - 3 + j] = ref[j];
    }
    if (!feasctrl_all_finite(FEASCTRL_NALPHA, alpha)) return FEASCTRL_ERR_BAD_STATE;
    for (i = 0; i < FEASCTRL_NALPHA; ++i)
        if (absval(alpha[i]) > FEASCTRL_ALPHA_ABS_MAX) return FEASCTRL_ERR_BAD_STATE;
    memcpy(c->alpha, alpha, sizeof(alpha));
    c->param_check = param_checksum(c);
    /* The last torque was the other leg assignment's. A step begins at the leg swap x+ = (R q, R qdot)
     * ([walking]): torques are generalised forces on q, and R is a signed permutation (R^-T = R), so the
     * last torque in the new labels is R u_last, and the slew-rate rows hold across the touchdown too
     * (a real motor's torque is continuous there). The torque-rate cost stays off on the step's first
     * tick (have_u_last 1); without [walking] the last torque is dropped from the rate rows as well. */
#if FEASCTRL_HAS_RELABEL
    if (c->have_u_last) {
        feasctrl_real v[NU];
        for (i = 0; i < NU; ++i) {
            v[i] = 0;
            for (j = 0; j < NU; ++j) v[i] += FEASCTRL_RELABEL[i * NU + j] * c->u_last[j];
            /* within the new joint's bound (the legs' bounds may differ): the rate box stays non-empty */
            if (v[i] > c->u_max[i]) v[i] = c->u_max[i];
            if (v[i] < -c->u_max[i]) v[i] = -c->u_max[i];
        }
        memcpy(c->u_last, v, sizeof(v));
        c->have_u_last = 1;
    }
#else
    if (c->have_u_last) c->have_u_last = 1;
#endif
    c->u_last_check = u_last_checksum(c);
    return FEASCTRL_OK;
#undef K_
}

int feasctrl_forget_torque(feasctrl_t *c) {
    int st = check_context(c);
    if (st != FEASCTRL_OK) return st;
    c->have_u_last = 0;
    c->u_last_check = u_last_checksum(c);
    return FEASCTRL_OK;
}

int feasctrl_relabel_state(const feasctrl_real *x_in, feasctrl_real *x_out) {
    feasctrl_real y[FEASCTRL_NX];
    int i, j, h;
    if (!x_in || !x_out) return FEASCTRL_ERR_NULL;
    if (!FEASCTRL_HAS_RELABEL) return FEASCTRL_ERR_BAD_CONFIG;
    if (!feasctrl_all_finite(FEASCTRL_NX, x_in)) return FEASCTRL_ERR_BAD_STATE;
#if FEASCTRL_HAS_RELABEL
    for (h = 0; h < 2; ++h)
        for (i = 0; i < NQ; ++i) {
            feasctrl_real v = 0;
            for (j = 0; j < NQ; ++j) v += FEASCTRL_RELABEL[i * NQ + j] * x_in[h * NQ + j];
            y[h * NQ + i] = v;
        }
#else
    (void)i, (void)j, (void)h;
    memset(y, 0, sizeof(y));
#endif
    memcpy(x_out, y, sizeof(y));
    return FEASCTRL_OK;
}

void feasctrl_get_alpha(const feasctrl_t *c, feasctrl_real *alpha) {
    if (!alpha) return;
    if (check_context(c) != FEASCTRL_OK) {
        memset(alpha, 0, sizeof(feasctrl_real) * FEASCTRL_NALPHA);
        return;
    }
    memcpy(alpha, c->alpha, sizeof(c->alpha));
}

/* ---- generated functions -------------------------------------------------- */

static void eval_traj(const feasctrl_real *alpha, feasctrl_real t, feasctrl_real *yd, feasctrl_real *yd_dot,
                      feasctrl_real *yd_ddot, int *iw, feasctrl_real *w) {
    const feasctrl_real *arg[FEASCTRL_GEN_SZ_ARG] = {0};
    feasctrl_real *res[FEASCTRL_GEN_SZ_RES] = {0};
    arg[0] = &t;
    arg[1] = alpha;
    res[0] = yd;
    res[1] = yd_dot;
    res[2] = yd_ddot;
    FEASCTRL_GEN_TRAJ(arg, res, iw, w, 0);
}

int feasctrl_desired(const feasctrl_t *c, feasctrl_real t, feasctrl_real *yd, feasctrl_real *yd_dot,
                     feasctrl_real *yd_ddot) {
    int iw[FEASCTRL_GEN_SZ_IW];
    feasctrl_real w[FEASCTRL_GEN_SZ_W];
    int st = check_context(c);
    if (st != FEASCTRL_OK) return st;
    if (!feasctrl_all_finite(1, &t)) return FEASCTRL_ERR_BAD_TIME;
    eval_traj(c->alpha, t, yd, yd_dot, yd_ddot, iw, w);
    return FEASCTRL_OK;
}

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
    }
    return status;
}

static void eval_model(feasctrl_work_t *w, const feasctrl_real *x) {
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
    FEASCTRL_GEN_MODEL(arg, res, w->iw, w->w, 0);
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
static void linearise(feasctrl_work_t *w) {
    int i, j;
    for (i = 0; i < NU; ++i) {
        /* Row i of N solves J' n_i = D[:, i] (D is symmetric). */
        for (j = 0; j < NQ; ++j) w->tmp[j] = w->D[j + i * NQ];
        feasctrl_lu_solve_t(NQ, w->LU, w->piv, w->tmp);
        for (j = 0; j < NY; ++j) w->N[i + j * NU] = w->tmp[j];
    }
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
        feasctrl_real wv[6];
        for (r = 0; r < 6; ++r) {
            feasctrl_real s = w->w0[r];
            for (j = 0; j < NQ; ++j) w->tmp[j] = w->W[r + j * 6];
            feasctrl_lu_solve_t(NQ, w->LU, w->piv, w->tmp);   /* row r of W J^-1 */
            for (j = 0; j < NY; ++j) {
                w->Wj[r * NY + j] = w->tmp[j];
                s -= w->tmp[j] * w->Jdqd[j];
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
        feasctrl_real s = 0;
        for (j = 0; j < NQ; ++j) s += w->J[i + j * NY] * qd[j];
        w->eta[i] = w->y[i] - w->yd[i];
        w->eta[NY + i] = s - w->yd_dot[i];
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
static void rows_for_state(feasctrl_t *c) {
    linearise(&c->work);
    input_rows(c);
}

/* Everything of a tick that depends on alpha: trajectory, error, CLF row, rows. */
static void rows_for_alpha(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x) {
    feasctrl_work_t *w = &c->work;
    eval_traj(c->alpha, t, w->yd, w->yd_dot, w->yd_ddot, w->iw, w->w);
    errors_for_alpha(w, x + NQ);
    eval_clf(w);
    build_rows(w);
}

/* The width (11) of this tick's rows: the paper's as they stand, or the
 * normalised one (width_scale.h: torque rows in fractions of u_max, the CLF
 * row in V-rate units above the floor V_f). */
static feasctrl_real width_now(feasctrl_t *c, int *lp_iter, int *flags) {
    feasctrl_work_t *w = &c->work;
    feasctrl_real width = 0;
    int st, n = NR;
    const feasctrl_real *A = w->A, *b = w->b;
    if (FEASCTRL_WIDTH_NORMALIZED) {
        if (feasctrl_width_scales(w, c->u_max) != 0) *flags |= 1 << FEASCTRL_WARN_WIDTH_INACCURATE;
        n = feasctrl_width_rows(w);
        A = w->width_A;
        b = w->width_b;
    }
    st = feasctrl_width_lp_warm(n, NY, A, b, NULL, FEASCTRL_LP_MAX_ITER, &w->lp, &width, NULL, lp_iter);
    if (st < 0) *flags |= 1 << FEASCTRL_WARN_WIDTH_INACCURATE;
    return width;
}

/* The margin of the input rows alone (torque and contact rows: the width
 * LP's rows but the CLF row). mu ranges over all of R^m and u = N (mu + ...) + h
 * over all of R^n, so this margin is the state's: alpha moves only the CLF
 * row, and no reset can raise the width above it. Evaluated after width_now
 * (its scaled rows). */
static feasctrl_real input_margin(feasctrl_t *c, int *flags) {
    feasctrl_work_t *w = &c->work;
    feasctrl_real margin = 0;
    int iters = 0;
    const feasctrl_real *A = FEASCTRL_WIDTH_NORMALIZED ? w->width_A : w->A;
    const feasctrl_real *b = FEASCTRL_WIDTH_NORMALIZED ? w->width_b : w->b;
    if (feasctrl_width_lp(NR - 1, NY, A + NY, b + 1, NULL, FEASCTRL_LP_MAX_ITER, &w->lp, &margin, NULL, &iters) < 0)
        *flags |= 1 << FEASCTRL_WARN_WIDTH_INACCURATE;
    return margin;
}

/* ---- the reset: the QCQP (24) by the SQP ---------------------------------- */

/* The QCQP's parameters p (codegen/qcqp.py: QcqpLayout.p_parts) and the start
 * z0 = (alpha, w0), or with the input free (alpha, v0, w0): v0 = mu0 + yddot^d
 * with mu0 the width LP's centre at alpha (mu0 = 0 if that LP fails); w0 the
 * largest margin every row allows there. */
static void reset_setup(feasctrl_t *c, feasctrl_real t, feasctrl_real target) {
    feasctrl_work_t *w = &c->work;
    feasctrl_sqp_work_t *q = &w->sqp;
    feasctrl_real *p = q->p, w0 = 0, mu0[NY], lp_w = 0;
    int i, k = 0, first = 1, lp_it = 0, n = NR;
    const feasctrl_real *A = w->A, *b = w->b;
    p[k++] = t;
    for (i = 0; i < FEASCTRL_NALPHA; ++i) p[k++] = c->alpha[i];
    for (i = 0; i < FEASCTRL_NETA; ++i) p[k++] = w->eta[i];
    for (i = 0; i < NIN * NY; ++i) p[k++] = w->Rin[i];
    for (i = 0; i < NIN; ++i) p[k++] = w->rin[i];
    /* w's scales: 1 on every row for the paper's width; for the normalised
     * one the width LP's (width_scale.h) on the input rows and, on the CLF
     * row, its V-rate margin (c3/eps) ((V(e) + V_f) w - V_f) at alpha* (sv = 1):
     * the QCQP's rows are the width LP's at alpha*, so its w bounds the
     * guard's width there from below. */
    for (i = 0; i < NR; ++i) p[k++] = !FEASCTRL_WIDTH_NORMALIZED ? 1 : (i == 0 ? 0 : w->width_scale[i]);
    p[k++] = FEASCTRL_WIDTH_NORMALIZED ? 1 : 0;
    p[k++] = target;
    if (FEASCTRL_QCQP_FREE_INPUT && FEASCTRL_WIDTH_NORMALIZED) {
        n = feasctrl_width_rows(w);
        A = w->width_A;
        b = w->width_b;
    }
    for (i = 0; i < NY; ++i) mu0[i] = 0;
    if (FEASCTRL_QCQP_FREE_INPUT &&
        (feasctrl_width_lp(n, NY, A, b, NULL, FEASCTRL_LP_MAX_ITER, &w->lp, &lp_w, mu0, &lp_it) < 0 ||
         !feasctrl_all_finite(NY, mu0)))
        for (i = 0; i < NY; ++i) mu0[i] = 0;
    for (i = 0; i < FEASCTRL_NALPHA; ++i) q->z[i] = c->alpha[i];
#if FEASCTRL_QCQP_FREE_INPUT
    for (i = 0; i < NY; ++i) q->z[FEASCTRL_NALPHA + i] = mu0[i] + w->yd_ddot[i];
#endif
    q->z[FEASCTRL_SQP_NZ - 1] = 0;
    {
        const feasctrl_real *arg[FEASCTRL_GEN_SZ_ARG] = {0};
        feasctrl_real *res[FEASCTRL_GEN_SZ_RES] = {0};
        arg[0] = q->z;
        arg[1] = q->p;
        res[2] = q->g;
        FEASCTRL_GEN_QCQP_EVAL(arg, res, w->iw, w->w, 0);
    }
    for (i = 0; i < NR; ++i) {
        /* the CLF row's margin scale at alpha: s_0 + sv (c3/eps) (V + V_f) */
        feasctrl_real s =
            q->p[k - 2 - NR + i] + (i == 0 ? q->p[k - 2] * FEASCTRL_C3_OVER_EPS * (w->V + FEASCTRL_V_FLOOR) : 0);
        if (s > 0) {
            feasctrl_real wi = -q->g[i] / s;
            if (first || wi < w0) { w0 = wi; first = 0; }
        }
    }
    q->z[FEASCTRL_SQP_NZ - 1] = w0;
}

/* The reset's target w >= omega_target: omega* FEASCTRL_RESET_TARGET_RATIO,
 * lowered (reset_input "free" only) to halfway between omega* and the input
 * rows' margin w_in where that is below it (no alpha raises the width above w_in). The target is
 * above omega* whenever w_in is, so a reset that reaches it leaves the width
 * above the guard's threshold. Returns 0 where w_in <= omega* (no reset can), else 1. */
static int reset_target(const feasctrl_t *c, feasctrl_real w_in, feasctrl_real *target) {
    *target = c->omega_star * FEASCTRL_RESET_TARGET_RATIO;
    /* With mu = -K e (reset_input "lqr") a target lowered towards w_in needs
     * metres of change of y^d (README "Why the resets failed on MuJoCo"): no
     * reset there unless the target itself is below w_in. */
    if (!FEASCTRL_QCQP_FREE_INPUT) return w_in > *target;
    if (!(w_in > c->omega_star)) return 0;
    if (!(*target < w_in)) *target = c->omega_star + (feasctrl_real)0.5 * (w_in - c->omega_star);
    return 1;
}

/* The reset's acceptance test on the step end ([feasibility].reset_step_end_max
 * > 0): the largest |y^d_i(T_e; alpha*) - y^d_i(T_e; alpha)| over the outputs,
 * T_e the step's end (t itself past it). The QCQP (24) asks only for the
 * least change of alpha that widens the CLF row at t; on a walking robot the
 * step end is the footfall and the state at touchdown, and a reset that moves
 * it by decimetres is refused (README "Walking on MuJoCo"). */
static feasctrl_real step_end_change(feasctrl_t *c, feasctrl_real t, const feasctrl_real *alpha_star) {
    feasctrl_work_t *w = &c->work;
    feasctrl_real te = t > FEASCTRL_STEP_DURATION ? t : FEASCTRL_STEP_DURATION;
    feasctrl_real y0[NY], y1[NY], v[NY], a[NY], d = 0;
    int i;
    eval_traj(c->alpha, te, y0, v, a, w->iw, w->w);
    eval_traj(alpha_star, te, y1, v, a, w->iw, w->w);
    for (i = 0; i < NY; ++i) {
        feasctrl_real e = absval(y1[i] - y0[i]);
        if (!(e <= d)) d = e; /* NaN counts as the largest */
    }
    return d;
}

/* Runs the SQP; the answer is in c->work.sqp.z. Returns the reset status and
 * whether the answer may be applied (converged, or feasible and on target). */
static int reset_solve(feasctrl_t *c, feasctrl_real t, feasctrl_real target, int *iters, feasctrl_real *viol,
                       int *usable) {
    feasctrl_work_t *w = &c->work;
    int st;
    reset_setup(c, t, target);
    st = feasctrl_sqp_solve(&w->sqp, &c->qp_sqp, &w->refine, w->iw, w->w, FEASCTRL_SQP_ITER_CAP, SQP_TOL,
                            iters, viol);
    *usable = feasctrl_all_finite(FEASCTRL_SQP_NZ, w->sqp.z) &&
              (st == FEASCTRL_SQP_CONVERGED || *viol <= SQP_TOL);
    return st;
}

int feasctrl_reset_solve(feasctrl_t *c, feasctrl_real t, const feasctrl_real *x, feasctrl_real *alpha_star,
                         feasctrl_reset_info_t *r) {
    feasctrl_work_t *w;
    feasctrl_real ratio, viol = 0;
    int st = check_context(c), i, iters = 0, usable = 0;
    if (st != FEASCTRL_OK) return st;
    if (!x || !alpha_star) return FEASCTRL_ERR_NULL;
    if (!feasctrl_all_finite(1, &t) || t < 0 || t > FEASCTRL_T_MAX) return FEASCTRL_ERR_BAD_TIME;
    if (!feasctrl_all_finite(FEASCTRL_NX, x)) return FEASCTRL_ERR_BAD_STATE;
    w = &c->work;
    eval_model(w, x);
    memcpy(w->LU, w->J, sizeof(w->LU));
    ratio = feasctrl_lu_factor(NQ, w->LU, w->piv);
    if (!(ratio > SINGULAR_RATIO)) return FEASCTRL_ERR_SINGULAR;
    rows_for_state(c);
    rows_for_alpha(c, t, x);
    if (FEASCTRL_WIDTH_NORMALIZED) (void)feasctrl_width_scales(w, c->u_max);
    if (!sqp_solver_intact(c)) return FEASCTRL_ERR_CORRUPTED;
    st = reset_solve(c, t, c->omega_star * FEASCTRL_RESET_TARGET_RATIO, &iters, &viol, &usable);
    for (i = 0; i < FEASCTRL_NALPHA; ++i) alpha_star[i] = w->sqp.z[i];
    if (r) {
        r->status = st;
        r->iterations = iters;
        r->objective = w->sqp.f;
        r->w = w->sqp.z[FEASCTRL_SQP_NZ - 1];
        r->violation = viol;
    }
    w->have_qp = 0; /* the scratch no longer holds the last tick's QP */
    return FEASCTRL_OK;
}

/* ---- the tick QP ------------------------------------------------------------- */

/* The slew-rate rows |u_i - u_prev,i| <= r u_max,i (r = FEASCTRL_TORQUE_RATE_MAX)
 * are on when r > 0, every bound is finite and there is a last torque in
 * this step's labels: within a step, and across a leg swap (begin_step
 * relabels it, [walking] robots only). */
static int rate_rows_on(const feasctrl_t *c) {
    feasctrl_real r = (feasctrl_real)FEASCTRL_TORQUE_RATE_MAX;
    int i;
    if (!(r > 0) || c->have_u_last == 0 || (c->have_u_last == 1 && !FEASCTRL_HAS_RELABEL)) return 0;
    for (i = 0; i < NU; ++i) {
        feasctrl_real d = r * c->u_max[i];
        if (!feasctrl_all_finite(1, &d) || !feasctrl_all_finite(1, &c->u_last[i])) return 0;
    }
    return 1;
}

/* The QP data in codegen/tick_qp.py's layout over z = (mu, delta[, zeta]).
 * stage 0: the QP (19) within the rate rows; STAGE_CLF: the CLF row relaxed;
 * STAGE_RATE: the rate rows dropped too; STAGE_CONTACT: the contact rows too.
 * The rate rows tighten the torque rows' bounds to the intersection of the
 * box and u_prev +- r u_max (never empty: u_prev is within the box). */
static void build_qp(feasctrl_t *c, int stage) {
    feasctrl_work_t *w = &c->work;
    int i, j, k = 0, rate = stage < STAGE_RATE && rate_rows_on(c);
    for (j = 0; j < NY; ++j) {
        w->qp_Ax[k++] = w->a_clf[j];
        for (i = 0; i < NU; ++i) w->qp_Ax[k++] = w->N[i + j * NU];
        for (i = 0; i < FEASCTRL_NZMP; ++i) w->qp_Ax[k++] = w->Rin[2 * NU + i + j * NIN];
    }
    w->qp_Ax[k++] = -1;
    w->qp_Ax[k++] = 1;
#if FEASCTRL_NZMP > 0
    for (i = 0; i < FEASCTRL_NZMP; ++i) w->qp_Ax[k++] = -1;
    w->qp_Ax[k++] = 1;
#endif
    w->qp_l[0] = -OSQP_INFTY;
    w->qp_u[0] = w->b_clf;
    for (i = 0; i < NU; ++i) {
        feasctrl_real lo = -c->u_max[i], hi = c->u_max[i];
        if (rate) {
            feasctrl_real d = (feasctrl_real)FEASCTRL_TORQUE_RATE_MAX * c->u_max[i];
            if (c->u_last[i] - d > lo) lo = c->u_last[i] - d;
            if (c->u_last[i] + d < hi) hi = c->u_last[i] + d;
        }
        w->qp_l[1 + i] = lo - w->u0[i];
        w->qp_u[1 + i] = hi - w->u0[i];
    }
    for (i = 0; i < FEASCTRL_NZMP; ++i) {
        w->qp_l[1 + NU + i] = -OSQP_INFTY;
        w->qp_u[1 + NU + i] = w->b[1 + 2 * NU + i];
    }
    w->qp_l[ROW_DELTA] = 0;
    w->qp_u[ROW_DELTA] = stage >= STAGE_CLF ? OSQP_INFTY : 0;
#if FEASCTRL_NZMP > 0
    w->qp_l[ROW_DELTA + 1] = 0;
    w->qp_u[ROW_DELTA + 1] = stage >= STAGE_CONTACT ? OSQP_INFTY : 0;
#endif
    /* The same constraints, dense and row-major, for the refinement. */
    for (i = 0; i < NC * NZ; ++i) w->qp_C[i] = 0;
    for (j = 0; j < NY; ++j) w->qp_C[j] = w->a_clf[j];
    w->qp_C[NY] = -1;
    for (i = 0; i < NU; ++i)
        for (j = 0; j < NY; ++j) w->qp_C[(1 + i) * NZ + j] = w->N[i + j * NU];
    for (i = 0; i < FEASCTRL_NZMP; ++i) {
        for (j = 0; j < NY; ++j) w->qp_C[(1 + NU + i) * NZ + j] = w->Rin[2 * NU + i + j * NIN];
        w->qp_C[(1 + NU + i) * NZ + NY + 1] = -1;
    }
    w->qp_C[ROW_DELTA * NZ + NY] = 1;
#if FEASCTRL_NZMP > 0
    w->qp_C[(ROW_DELTA + 1) * NZ + NY + 1] = 1;
#endif
}

/* The tick QP's cost 1/2 z'Pz + q'z over z = (mu, delta[, zeta]): mu'mu, the
 * relaxations' weights, and the torque-rate term lambda_w |S (N mu + u0 - u_prev)|^2,
 * S = diag(u_max)^-1 (codegen/tick_qp.py). It acts where the bounds bind:
 * lambda_w = lambda s(width), s rising linearly from 0 at the width
 * FEASCTRL_RATE_ONSET to 1 at FEASCTRL_RATE_FULL, so a roomy step keeps
 * the exact linearisation (a rate term there lags the feed-forward, and the
 * gait's step map loses its fixed point). None on a context's or a step's
 * first tick. P in qp_Px (the OSQP pattern: upper triangle of the mu block,
 * then the diagonal), its Cholesky factor in qp_L, q in qp_q. */
#ifdef FEASCTRL_USE_FLOAT
#define FEASCTRL_QP_SQRT sqrtf
#else
#define FEASCTRL_QP_SQRT sqrt
#endif

/* The tick QP's cost without the torque-rate term (weight 0 this tick, or no last torque):
 * P diagonal, q = 0 (tick_cost). */
static int qp_cost_is_diagonal(const feasctrl_t *c) {
    return !(c->work.rate_weight > 0 && c->have_u_last == 2);
}

static void tick_cost(feasctrl_t *c, feasctrl_real width) {
    feasctrl_work_t *w = &c->work;
    feasctrl_real *H = w->qp_L, lam = (feasctrl_real)FEASCTRL_TORQUE_RATE_WEIGHT;
    int i, j, k;
    for (i = 0; i < NZ * NZ; ++i) H[i] = 0;
    for (i = 0; i < NZ; ++i) { H[i + i * NZ] = 1; w->qp_q[i] = 0; }
    H[NY + NY * NZ] = FEASCTRL_RELAX_WEIGHT;
#if FEASCTRL_NZMP > 0
    H[(NY + 1) + (NY + 1) * NZ] = FEASCTRL_CONTACT_RELAX_WEIGHT;
#endif
    if (width >= (feasctrl_real)FEASCTRL_RATE_ONSET || !(width == width)) lam = 0;
    else if (width > (feasctrl_real)FEASCTRL_RATE_FULL)
        lam *= ((feasctrl_real)FEASCTRL_RATE_ONSET - width) /
               ((feasctrl_real)FEASCTRL_RATE_ONSET - (feasctrl_real)FEASCTRL_RATE_FULL);
    /* Finite terms only (a bound of 1e-300 N m would overflow lambda / u_max^2): else no rate term. */
    if (lam > 0 && c->have_u_last == 2)
        for (i = 0; i < NU; ++i) {
            feasctrl_real si = lam / (c->u_max[i] * c->u_max[i]), di = si * (w->u0[i] - c->u_last[i]);
            for (j = 0; j < NY; ++j) di += si * w->N[i + j * NU] * w->N[i + j * NU];
            if (!feasctrl_all_finite(1, &di)) lam = 0;
        }
    w->rate_weight = lam;
    if (lam > 0 && c->have_u_last == 2) {
        for (i = 0; i < NU; ++i) {
            feasctrl_real si = lam / (c->u_max[i] * c->u_max[i]);
            feasctrl_real di = si * (w->u0[i] - c->u_last[i]);
            for (j = 0; j < NY; ++j) {
                feasctrl_real nij = w->N[i + j * NU];
                w->qp_q[j] += nij * di;
                for (k = 0; k <= j; ++k) H[k + j * NZ] += w->N[i + k * NU] * si * nij;
            }
        }
        for (j = 0; j < NY; ++j)
            for (k = 0; k < j; ++k) H[j + k * NZ] = H[k + j * NZ];
    }
    for (k = 0, j = 0; j < NZ; ++j)
        for (i = (j < NY ? 0 : j); i <= j; ++i) w->qp_Px[k++] = H[i + j * NZ];
    /* I + PSD: positive definite; the factor overwrites H's lower triangle. Without the rate
     * term H is diagonal and q = 0: its factor is the square roots (what the Cholesky gives). */
    if (qp_cost_is_diagonal(c))
        for (i = 0; i < NZ; ++i) H[i + i * NZ] = FEASCTRL_QP_SQRT(H[i + i * NZ]);
    else
        (void)feasctrl_chol_factor(NZ, H);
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

/* Solve the tick QP exactly. Warm path: the active-set method started from
 * the previous tick's active set (for the same stage), which is what OSQP's
 * own warm start converges to but without ADMM's iterations. Cold path (the
 * first tick, a new stage, or a warm path that failed): the embedded OSQP,
 * then the same refinement from OSQP's answer. Returns OSQP's status value
 * (OSQP_SOLVED on the warm path), or -1 when OSQP refused the data;
 * *refine_status says whether z is exact; *iters counts ADMM iterations. */
static int solve_qp(feasctrl_t *c, int stage, feasctrl_real width, int *iters, int *refine_status,
                    int *refine_iters) {
    feasctrl_work_t *w = &c->work;
    feasctrl_refine_work_t *rw = &w->refine;
    OSQPSolver *s = &c->qp.ws_solver;
    feasctrl_real zt[NZ];
    int i, st;
    build_qp(c, stage);
    tick_cost(c, width);
    /* Unit form with P = L L': z' = L' z + v (qp_unit_dense). */
    if (qp_cost_is_diagonal(c))
        qp_unit_diag_form(w);
    else
        feasctrl_qp_unit_dense(NZ, NC, w->qp_L, w->qp_q, w->qp_C, w->qp_l, w->qp_u, rw->C, w->qp_v, rw->l, rw->u);
    *iters = 0;
    if (FEASCTRL_QP_WARM_ACTIVE_SET && w->have_qp) {
        /* The dual active-set method (Goldfarb-Idnani) from the last QP's active set, also across
         * a change of stage: it prunes the guess to a dual-feasible independent set, and from any
         * such set it ends at the exact optimum or proves the rows inconsistent, within its cap.
         * OSQP only when it does not finish (cap, factorisation), and on a first tick (no last
         * QP; the OSQP workspace's digest is checked there). On biped3d the stage changes were 11
         * of 532 ticks at ~3 M instructions each (OSQP's 200 iterations), the tick's p99. */
        feasctrl_real yt[NC];
        to_unit(w, w->qp_z, zt);
        memcpy(yt, w->qp_y, sizeof(yt));
        *refine_status = feasctrl_qp_refine(NZ, NC, rw->C, rw->l, rw->u, zt, yt, FEASCTRL_REFINE_MAX_ITER,
                                            refine_iters, rw);
        if (*refine_status == FEASCTRL_REFINE_OK) {
            from_unit(w, zt, w->qp_z);
            memcpy(w->qp_y, yt, sizeof(yt));
            return OSQP_SOLVED;
        }
        if (*refine_status == FEASCTRL_REFINE_INFEASIBLE) return OSQP_PRIMAL_INFEASIBLE;
        *refine_iters = 0;
    }
    if (!tick_solver_intact(c)) {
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
    int guard = 0, reset = 0, sqp_st = FEASCTRL_RESET_NONE, sqp_iter = 0, rate_relaxed = 0;
    feasctrl_real zeta = 0;

    st = check_context(c);
    if (st != FEASCTRL_OK) return fail(st == FEASCTRL_ERR_CORRUPTED ? NULL : c, st, u, info);
    if (!x || !u) return fail(c, FEASCTRL_ERR_NULL, u, info);
    if (!feasctrl_all_finite(1, &t) || t < 0 || t > FEASCTRL_T_MAX) return fail(c, FEASCTRL_ERR_BAD_TIME, u, info);
    if (!feasctrl_all_finite(FEASCTRL_NX, x)) return fail(c, FEASCTRL_ERR_BAD_STATE, u, info);
    for (i = 0; i < FEASCTRL_NX; ++i)
        if (absval(x[i]) > FEASCTRL_X_ABS_MAX[i]) return fail(c, FEASCTRL_ERR_BAD_STATE, u, info);

    w = &c->work;
    PROF_START(c);
    eval_model(w, x);
    PROF_MARK(c, 0);
    memcpy(w->LU, w->J, sizeof(w->LU));
    ratio = feasctrl_lu_factor(NQ, w->LU, w->piv);
    if (!(ratio > SINGULAR_RATIO)) return fail(c, FEASCTRL_ERR_SINGULAR, u, info);
    if (ratio < ILL_RATIO) flags |= 1 << FEASCTRL_WARN_ILL_CONDITIONED;
    rows_for_state(c);
    rows_for_alpha(c, t, x);
    if (!feasctrl_all_finite(NR * NY, w->A) || !feasctrl_all_finite(NR, w->b))
        return fail(c, FEASCTRL_ERR_SINGULAR, u, info);
    PROF_MARK(c, 1);

    /* The width (11) of the rows; the guard (29)-(30); the reset map (31). */
    width = width_before = width_now(c, &lp_iter, &flags);
    PROF_MARK(c, 2);
    if (c->enable_reset && width <= c->omega_star) {
        int usable = 0;
        feasctrl_real w_in = input_margin(c, &flags), target = 0;
        guard = 1;
        if (!sqp_solver_intact(c)) return fail(NULL, FEASCTRL_ERR_CORRUPTED, u, info);
        if (!reset_target(c, w_in, &target)) {
            /* The torque and contact rows alone cap the width at or below
             * omega*: no alpha lifts it above the guard's threshold (alpha
             * moves only the CLF row), so no SQP is run (sqp_status NONE),
             * alpha is kept and the tick warns. */
            flags |= 1 << FEASCTRL_WARN_RESET_FAILED;
        } else {
            sqp_st = reset_solve(c, t, target, &sqp_iter, &viol, &usable);
        }
        /* The acceptance test: alpha* refused (kept alpha, status 6) where it
         * moves the step end beyond the bound. */
        if (sqp_st != FEASCTRL_RESET_NONE && usable && FEASCTRL_RESET_STEP_END_MAX > 0 &&
            !(step_end_change(c, t, w->sqp.z) <= (feasctrl_real)FEASCTRL_RESET_STEP_END_MAX))
            usable = 0;
        if (sqp_st != FEASCTRL_RESET_NONE && usable) {
            feasctrl_real alpha_old[FEASCTRL_NALPHA];
            memcpy(alpha_old, c->alpha, sizeof(alpha_old));
            for (i = 0; i < FEASCTRL_NALPHA; ++i) c->alpha[i] = w->sqp.z[i];
            qcqp_w = w->sqp.z[FEASCTRL_SQP_NZ - 1];
            c->param_check = param_checksum(c);
            reset = 1;
            rows_for_alpha(c, t, x);
            width = width_now(c, &lp_iter, &flags);
            /* The promise: the guard's own width at alpha* above omega*. Short of
             * it (the QCQP's w bounds the width from below and its target is
             * above omega*, so only an inexact solve gets here): a warning, and
             * alpha* kept only if it widened the set. */
            if (!(width > c->omega_star)) {
                flags |= 1 << FEASCTRL_WARN_RESET_FAILED;
                if (!(width > width_before)) {
                    memcpy(c->alpha, alpha_old, sizeof(alpha_old));
                    c->param_check = param_checksum(c);
                    reset = 0;
                    rows_for_alpha(c, t, x);
                    width = width_now(c, &lp_iter, &flags);
                }
            }
        } else if (sqp_st != FEASCTRL_RESET_NONE) {
            flags |= 1 << FEASCTRL_WARN_RESET_FAILED;
        }
    }
    PROF_MARK(c, 3);
    for (i = 0; i < NR; ++i)
        if (absval(w->b[i]) > bmax) bmax = absval(w->b[i]);
    stage = (width >= -WIDTH_TOL * bmax) ? 0 : 1;

    for (;;) {
        int more = 0, more_ref = 0;
        if (stage > 0 && c->infeasible_policy == FEASCTRL_POLICY_NAIVE) {
            naive_clf_mu(w);
            qp_st = OSQP_SOLVED;
            ref_st = FEASCTRL_REFINE_OK;
            break;
        }
        qp_st = solve_qp(c, stage, width, &more, &ref_st, &more_ref);
        qp_iter += more;
        ref_iter += more_ref;
        if (qp_st == -2) break;
        /* The width said feasible to rounding, or the relaxed set is still
         * empty (torque bounds against contact rows): relax one step more. */
        if (stage < MAX_STAGE && (ref_st == FEASCTRL_REFINE_INFEASIBLE || qp_st == OSQP_PRIMAL_INFEASIBLE)) {
            int next = stage + 1;
            if (next == STAGE_RATE && !rate_rows_on(c)) ++next; /* no rate rows to drop */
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
    relaxed = stage > 0;
    rate_relaxed = stage >= STAGE_RATE && rate_rows_on(c);
    if (ref_st != FEASCTRL_REFINE_OK && qp_st != OSQP_SOLVED) flags |= 1 << FEASCTRL_WARN_QP_INACCURATE;
    if (relaxed) flags |= 1 << FEASCTRL_WARN_QP_INFEASIBLE;
    delta = w->qp_z[NY];
#if FEASCTRL_NZMP > 0
    zeta = w->qp_z[NY + 1];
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
    c->u_last_check = u_last_checksum(c);

    /* Multipliers in the paper's rows: OSQP's y_i > 0 is the upper torque row,
     * y_i < 0 the lower one. */
    w->lambda[0] = w->qp_y[0] > 0 ? w->qp_y[0] : 0;
    for (i = 0; i < NU; ++i) {
        feasctrl_real yi = w->qp_y[1 + i];
        w->lambda[1 + i] = yi > 0 ? yi : 0;
        w->lambda[1 + NU + i] = yi < 0 ? -yi : 0;
    }
    for (i = 0; i < FEASCTRL_NZMP; ++i) w->lambda[1 + 2 * NU + i] = w->qp_y[1 + NU + i] > 0 ? w->qp_y[1 + NU + i] : 0;
    memcpy(w->A_last, w->A, sizeof(w->A));
    memcpy(w->b_last, w->b, sizeof(w->b));
    w->have_last = 1;
    w->have_qp = 1;
    w->qp_relaxed_last = stage;

    status = FEASCTRL_OK;
    {
        static const int priority[] = {FEASCTRL_WARN_CONTACT_RELAXED, FEASCTRL_WARN_QP_INFEASIBLE,
                                       FEASCTRL_WARN_RESET_FAILED,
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
        info->delta = relaxed ? delta : 0;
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
    }
    PROF_MARK(c, 5);
    return status;
}

int feasctrl_last_qp(const feasctrl_t *c, feasctrl_real *A, feasctrl_real *b, feasctrl_real *lambda) {
    int st = check_context(c);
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
