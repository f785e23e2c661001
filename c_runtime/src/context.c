/*
 * The context and its integrity: the robot's dimensions and constants, the
 * configuration and feasctrl_init, the checksums and guard words that catch
 * a damaged or copied context, and forgetting the last torque.
 */
#include "feasctrl_internal.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

#include "linalg.h"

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

/* FNV-1a over 32-bit words in the machine's byte order (a checksum is only compared with one computed
 * on the same machine). Each step is a bijection of h for a given word, so any one changed word
 * changes the result. A word is one load, not four byte loads and shifts: this runs every tick. */
static unsigned long fnv_words(unsigned long h0, const void *data, size_t n) {
    const unsigned char *p = (const unsigned char *)data;
    uint32_t h = (uint32_t)h0; /* the same product mod 2^32 as the unsigned long's, masked */
    size_t i;
    /* four words a pass: one loop test per four (the same steps in the same order) */
    for (i = 0; i + 16 <= n; i += 16) {
        uint32_t w4[4];
        memcpy(w4, p + i, 16);
        h = (h ^ w4[0]) * 16777619u;
        h = (h ^ w4[1]) * 16777619u;
        h = (h ^ w4[2]) * 16777619u;
        h = (h ^ w4[3]) * 16777619u;
    }
    for (; i + 4 <= n; i += 4) {
        uint32_t word;
        memcpy(&word, p + i, 4);
        h = (h ^ word) * 16777619u;
    }
    for (; i < n; ++i) h = (h ^ p[i]) * 16777619u;
    return (unsigned long)h;
}

/* A checksum of the parameters that change only at init and reset: catches
 * an overwritten alpha, omega* or torque bound before it drives the robot. */
unsigned long feasctrl_i_param_checksum(const feasctrl_t *c) {
    unsigned long h = 2166136261UL;
    h = fnv_words(h, c->alpha, sizeof(c->alpha));
    h = fnv_words(h, c->alpha_gait, sizeof(c->alpha_gait));
    h = fnv_words(h, &c->omega_star, sizeof(c->omega_star));
    h = fnv_words(h, &c->enable_reset, sizeof(c->enable_reset));
    h = fnv_words(h, &c->infeasible_policy, sizeof(c->infeasible_policy));
    h = fnv_words(h, &c->reset_budget, sizeof(c->reset_budget));
    h = fnv_words(h, &c->stance, sizeof(c->stance));
    return fnv_words(h, c->u_max, sizeof(c->u_max));
}


/* The last torque is an input of the next tick (the torque-rate term), so
 * it is checked like the parameters, though it changes every tick. */
unsigned long feasctrl_i_u_last_checksum(const feasctrl_t *c) {
    unsigned long h = 2166136261UL;
    h = fnv_words(h, &c->have_u_last, sizeof(c->have_u_last));
    return fnv_words(h, c->u_last, sizeof(c->u_last));
}

int feasctrl_i_check_context(const feasctrl_t *c) {
    if (!c) return FEASCTRL_ERR_NULL;
    if (c->guard_head != GUARD_HEAD) return FEASCTRL_ERR_NOT_INITIALISED;
    if (c->guard_tail != GUARD_TAIL || c->param_check != feasctrl_i_param_checksum(c)) return FEASCTRL_ERR_CORRUPTED;
    if (c->u_last_check != feasctrl_i_u_last_checksum(c)) return FEASCTRL_ERR_CORRUPTED;
    if (!FEASCTRL_QP_TICK_BOUND(&c->qp) || !FEASCTRL_QP_SQP_BOUND(&c->qp_sqp)) return FEASCTRL_ERR_CORRUPTED;
    return FEASCTRL_OK;
}

/* Before OSQP runs on a workspace: its invariant parts and bounding settings
 * intact (a flipped index or pointer there would send OSQP out of bounds). */
int feasctrl_i_tick_solver_intact(const feasctrl_t *c) {
    return FEASCTRL_QP_TICK_DIGEST(&c->qp) == c->qp_digest && FEASCTRL_QP_TICK_SETTINGS_OK(&c->qp);
}

int feasctrl_i_sqp_solver_intact(const feasctrl_t *c) {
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
    cfg->reset_budget = FEASCTRL_RESET_BUDGET_DEFAULT;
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
    if (cfg->reset_budget < 0 || cfg->reset_budget > FEASCTRL_RESET_BUDGET_MAX) return FEASCTRL_ERR_BAD_CONFIG;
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
    c->reset_budget = cfg->reset_budget;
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
    c->param_check = feasctrl_i_param_checksum(c);
    c->u_last_check = feasctrl_i_u_last_checksum(c);
    c->guard_tail = GUARD_TAIL;
    c->guard_head = GUARD_HEAD;
    return FEASCTRL_OK;
}

int feasctrl_set_stance(feasctrl_t *c, int leg) {
    int st = feasctrl_i_check_context(c);
    if (st != FEASCTRL_OK) return st;
    if (leg != 0 && !(leg == 1 && FEASCTRL_HAS_RELABEL)) return FEASCTRL_ERR_BAD_CONFIG;
    /* A reset in flight was set up on the other leg's model. */
    c->work.sqp.run.active = 0;
    c->work.vdot_have = 0; /* V on the other leg's model is not comparable */
    c->stance = leg;
    c->param_check = feasctrl_i_param_checksum(c);
    return FEASCTRL_OK;
}

int feasctrl_forget_torque(feasctrl_t *c) {
    int st = feasctrl_i_check_context(c);
    if (st != FEASCTRL_OK) return st;
    /* An anytime reset in flight goes on: its QCQP was set up at the guard
     * tick and reads no torque; the tick that applies it tests it on its own
     * rows, which have no rate rows after this call. */
    c->have_u_last = 0;
    c->u_last_check = feasctrl_i_u_last_checksum(c);
    return FEASCTRL_OK;
}

#ifdef FEASCTRL_PROFILE
void feasctrl_profile_read(feasctrl_t *c, unsigned long long *ns, int clear) {
    int k;
    if (!c || !ns) return;
    for (k = 0; k < FEASCTRL_PROF_PHASES; ++k) {
        ns[k] = c->work.prof[k];
        if (clear) c->work.prof[k] = 0;
    }
}
#endif
