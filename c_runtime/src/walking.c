/*
 * Walking: the desired outputs y^d(t; alpha) (the generated trajectory), a
 * step's start (alpha re-fitted to the post-impact state, the last torque
 * relabelled), and the leg swap of the state.
 */
#include "feasctrl_internal.h"

#include <string.h>

#include "linalg.h"

/* ---- the desired outputs y^d(t; alpha) ------------------------------------ */

void feasctrl_i_eval_traj(const feasctrl_real *alpha, feasctrl_real t, feasctrl_real *yd, feasctrl_real *yd_dot,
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
    int st = feasctrl_i_check_context(c);
    if (st != FEASCTRL_OK) return st;
    if (!feasctrl_all_finite(1, &t)) return FEASCTRL_ERR_BAD_TIME;
    feasctrl_i_eval_traj(c->alpha, t, yd, yd_dot, yd_ddot, iw, w);
    return FEASCTRL_OK;
}

#if FEASCTRL_HAS_PLACEMENT
/* [walking.placement]: the change of the step-end conditions (dend[3 i + r]: the r-th derivative of output
 * i at T). Per pair (COM output c, swing foot output f), in deviations from the gait on the linear inverted
 * pendulum: the capture point's deviation xi0 at the step's start grows to e xi0 at T; the swing foot
 * lands s = GAIN e xi0 (clamped to [MIN_SHIFT, MAX_SHIFT]) from the gait's footfall, a constant ZMP offset dp takes
 * the rest (0 with GAIN 1 unclamped), and the COM ends on that pendulum (robot/trajectory.py
 * placement_end_shift is the same rule in numpy and says it in full). */
static void placement_end_shift(const feasctrl_real *gait, const feasctrl_work_t *w, const feasctrl_real *x,
                                feasctrl_real *dend) {
    const int pairs[2 * FEASCTRL_PLACEMENT_NPAIRS] = FEASCTRL_PLACEMENT_PAIRS;
    const feasctrl_real om = FEASCTRL_PLACEMENT_OMEGA, ch = FEASCTRL_PLACEMENT_COSH, sh = FEASCTRL_PLACEMENT_SINH;
    const feasctrl_real e = ch + sh; /* exp(OMEGA T): the capture point's growth over the step */
    const feasctrl_real hi[FEASCTRL_PLACEMENT_NPAIRS] = FEASCTRL_PLACEMENT_MAX_SHIFT;
    const feasctrl_real lo[FEASCTRL_PLACEMENT_NPAIRS] = FEASCTRL_PLACEMENT_MIN_SHIFT;
    int p, j;
    for (j = 0; j < 3 * NY; ++j) dend[j] = 0;
    for (p = 0; p < FEASCTRL_PLACEMENT_NPAIRS; ++p) {
        const int ic = pairs[2 * p], jf = pairs[2 * p + 1];
        const feasctrl_real *g = gait + ic * (FEASCTRL_DEGREE + 1);
        feasctrl_real v = 0, dc0, dv0, xi0, dp, dc, dv, s;
        for (j = 0; j < NQ; ++j) v += w->J[ic + j * NY] * x[NQ + j];
        dc0 = w->y[ic] - g[0];
        dv0 = FEASCTRL_PLACEMENT_VELOCITY_WEIGHT * (v - g[1]);
        xi0 = dc0 + dv0 / om;
        s = FEASCTRL_PLACEMENT_GAIN * e * xi0;
        if (s > hi[p]) s = hi[p];
        if (s < lo[p]) s = lo[p];
        dp = (e * xi0 - s) / (e - 1);
        dc = dp + (dc0 - dp) * ch + dv0 / om * sh;
        dv = (dc0 - dp) * om * sh + dv0 * ch;
        dend[3 * ic] = dc;
        dend[3 * ic + 1] = dv;
        dend[3 * ic + 2] = om * om * (dc - dp);
        dend[3 * jf] = s;
    }
}
#endif

/* Per output i: alpha_{i,0}, alpha_{i,1} from the post-impact outputs, the
 * middle coefficients the gait's, and the top three solving a 3 x 3 system
 * so that y^d, ydot^d, yddot^d (T) equal the gait's, moved by [walking.placement]
 * if the spec has it (robot/trajectory.py refit_alpha is the same rule in numpy). */
int feasctrl_begin_step(feasctrl_t *c, const feasctrl_real *x) {
#define K_ (FEASCTRL_DEGREE + 1)
    feasctrl_work_t *w;
    feasctrl_real alpha[FEASCTRL_NALPHA], M[9], ref[3], ratio;
    const feasctrl_real T = FEASCTRL_STEP_DURATION;
    int piv[3], i, j, r, leg, st = feasctrl_i_check_context(c);
    if (st != FEASCTRL_OK) return st;
    /* A new step: an anytime reset in flight was set up on the old step's clock and alpha. */
    c->work.sqp.run.active = 0;
    if (!x) return FEASCTRL_ERR_NULL;
    if (FEASCTRL_DEGREE < 4) return FEASCTRL_ERR_BAD_CONFIG;
    if (!feasctrl_all_finite(FEASCTRL_NX, x)) return FEASCTRL_ERR_BAD_STATE;
    for (i = 0; i < FEASCTRL_NX; ++i)
        if (absval(x[i]) > FEASCTRL_X_ABS_MAX[i]) return FEASCTRL_ERR_BAD_STATE;
    w = &c->work;
    /* The leg swap: x is the new stance leg's state, evaluated on its model (an error restores the leg). */
    leg = c->stance;
    if (FEASCTRL_HAS_RELABEL) c->stance = leg ^ 1;
    feasctrl_i_eval_model(c, x);
#if FEASCTRL_HAS_PLACEMENT
    feasctrl_real dend[3 * NY];
    placement_end_shift(c->alpha_gait, w, x, dend);
#endif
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
    if (!(ratio > SINGULAR_RATIO)) {
        c->stance = leg;
        return FEASCTRL_ERR_BAD_CONFIG;
    }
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
#if FEASCTRL_HAS_PLACEMENT
        for (j = 0; j < 3; ++j) ref[j] += dend[3 * i + j];
#endif
        feasctrl_lu_solve(3, M, piv, ref);
        for (j = 0; j < 3; ++j) a[K_ - 3 + j] = ref[j];
    }
    st = feasctrl_all_finite(FEASCTRL_NALPHA, alpha) ? FEASCTRL_OK : FEASCTRL_ERR_BAD_STATE;
    for (i = 0; i < FEASCTRL_NALPHA && st == FEASCTRL_OK; ++i)
        if (absval(alpha[i]) > FEASCTRL_ALPHA_ABS_MAX) st = FEASCTRL_ERR_BAD_STATE;
    if (st != FEASCTRL_OK) {
        c->stance = leg;
        return st;
    }
    memcpy(c->alpha, alpha, sizeof(alpha));
    c->param_check = feasctrl_i_param_checksum(c);
    w->vdot_have = 0; /* another alpha and stance leg: V is not comparable across them */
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
    c->u_last_check = feasctrl_i_u_last_checksum(c);
    return FEASCTRL_OK;
#undef K_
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
    if (feasctrl_i_check_context(c) != FEASCTRL_OK) {
        memset(alpha, 0, sizeof(feasctrl_real) * FEASCTRL_NALPHA);
        return;
    }
    memcpy(alpha, c->alpha, sizeof(c->alpha));
}
