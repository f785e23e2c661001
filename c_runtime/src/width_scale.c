#include "width_scale.h"

#include <math.h>

#include "linalg.h"
#define FEASCTRL_SIZED_FIXED 1 /* linalg_sized.h at constant sizes only: its loops unrolled */
#include "linalg_sized.h"

#define NQ FEASCTRL_NQ
#define NU FEASCTRL_NU
#define NY FEASCTRL_NY
#define NR FEASCTRL_NROWS

#if FEASCTRL_NZMP > 0
#ifdef FEASCTRL_USE_FLOAT
static feasctrl_real sqrt_r(feasctrl_real v) { return sqrtf(v); }
#else
static feasctrl_real sqrt_r(feasctrl_real v) { return sqrt(v); }
#endif

/* g = W' C_k' (NQ): the contact row k's normal in qddot (the wrench map W, 6 x NQ, column-major). */
static void contact_normal(const feasctrl_work_t *w, int k, feasctrl_real *g) {
    const feasctrl_real *Ck = FEASCTRL_ZMP_C + 6 * k;
    int j, r;
    for (j = 0; j < NQ; ++j) {
        feasctrl_real a = 0;
        for (r = 0; r < 6; ++r) a += w->W[r + j * 6] * Ck[r];
        g[j] = a;
    }
}

#endif

int feasctrl_width_scales(feasctrl_work_t *w, const feasctrl_real *u_max) {
    int i;
    for (i = 0; i < NR; ++i) w->width_scale[i] = 1;
    /* The CLF row: kappa (V + V_f), positive whatever eta. */
    w->width_scale[0] = FEASCTRL_C3_OVER_EPS * (w->V + (feasctrl_real)FEASCTRL_V_FLOOR);
    for (i = 0; i < NU; ++i) w->width_scale[1 + i] = w->width_scale[1 + NU + i] = u_max[i];
#if FEASCTRL_NZMP > 0
    /* Contact rows in u: C W D^-1 u <= ...; their normals D^-1 W' C_k'. */
    for (i = 0; i < NQ * NQ; ++i) w->Dchol[i] = w->D[i];
    if (feasctrl_chol_factor_sized(NQ, w->Dchol) != 0) {
        for (i = 1 + 2 * NU; i < NR; ++i) w->width_scale[i] = 1;
        return -1;
    }
    {
        /* each row's torque-space normal D^-1 W' C_k', all NZMP by one multi-right-side solve, and its
         * norm in normalised torque |diag(u_max) D^-1 W' C_k'| */
        int k, j;
        feasctrl_real g[NQ], G[NQ * FEASCTRL_NZMP];
        for (k = 0; k < FEASCTRL_NZMP; ++k) {
            contact_normal(w, k, g);
            for (j = 0; j < NQ; ++j) G[j * FEASCTRL_NZMP + k] = g[j];
        }
        feasctrl_chol_solve_multi_sized(NQ, w->Dchol, G, FEASCTRL_NZMP, FEASCTRL_NZMP);
        for (k = 0; k < FEASCTRL_NZMP; ++k) {
            feasctrl_real s = 0;
            for (j = 0; j < NQ; ++j) s += (u_max[j] * G[j * FEASCTRL_NZMP + k]) * (u_max[j] * G[j * FEASCTRL_NZMP + k]);
            w->width_scale[1 + 2 * NU + k] = sqrt_r(s);
        }
    }
#endif
    return 0;
}

int feasctrl_width_rows(feasctrl_work_t *w) {
    int i;
    for (i = 0; i < NR; ++i) {
        feasctrl_real s = w->width_scale[i];
        feasctrl_real shift = i == 0 ? FEASCTRL_C3_OVER_EPS * (feasctrl_real)FEASCTRL_V_FLOOR : 0;
        if (!(s > 0)) s = 1;
        feasctrl_width_row(w->A + i * NY, w->b[i] + shift, w->b[i], s, w->width_A + i * NY, w->width_b + i);
    }
    return NR;
}

/* One row g' u <= beta in mu's place: divided by its scale s (as feasctrl_width_rows does; a
 * zero or absurd scale keeps the row unscaled) and written as row i of width_A, width_b in u~:
 * (diag(u_max) g)' u~ <= beta. */
static void torque_row(feasctrl_work_t *w, const feasctrl_real *u_max, int i, const feasctrl_real *g,
                       feasctrl_real beta) {
    feasctrl_real s = w->width_scale[i];
    int j;
    if (!(s > 0)) s = 1;
    for (j = 0; j < NU; ++j) w->width_A[i * NU + j] = (u_max[j] * g[j]) / s;
    w->width_b[i] = beta / s;
    if (!feasctrl_all_finite(NU, w->width_A + i * NU) || !feasctrl_all_finite(1, w->width_b + i)) {
        for (j = 0; j < NU; ++j) w->width_A[i * NU + j] = u_max[j] * g[j];
        w->width_b[i] = beta;
    }
}

int feasctrl_width_rows_torque(feasctrl_work_t *w, const feasctrl_real *u_max) {
    typedef char feasctrl_check_fully_actuated[(NU == NQ && NY == NQ) ? 1 : -1]; /* u = D qddot + h */
    feasctrl_real g[NQ], beta;
    int i, j;
    (void)sizeof(feasctrl_check_fully_actuated);
#if FEASCTRL_NZMP == 0 /* else feasctrl_width_scales factored D */
    for (i = 0; i < NQ * NQ; ++i) w->Dchol[i] = w->D[i];
    if (feasctrl_chol_factor_sized(NQ, w->Dchol) != 0) return -1;
#endif
    /* The CLF row a' mu <= b, mu = J D^-1 (u - h) + Jdot qdot - yddot^d: g = D^-1 J' a,
     * beta = b + g' h + a' (yddot^d - Jdot qdot), then the V-rate margin's shift kappa V_f. */
    for (j = 0; j < NQ; ++j) {
        feasctrl_real s = 0;
        for (i = 0; i < NY; ++i) s += w->J[i + j * NY] * w->a_clf[i];
        g[j] = s;
    }
    feasctrl_chol_solve_sized(NQ, w->Dchol, g);
    beta = w->b_clf;
    for (i = 0; i < NY; ++i) beta += w->a_clf[i] * (w->yd_ddot[i] - w->Jdqd[i]);
    for (j = 0; j < NQ; ++j) beta += g[j] * w->h[j];
    torque_row(w, u_max, 0, g, beta + FEASCTRL_C3_OVER_EPS * (feasctrl_real)FEASCTRL_V_FLOOR);
    /* The torque rows: +-u~_i <= 1, exactly. */
    for (i = 0; i < NU; ++i) {
        for (j = 0; j < NU; ++j) {
            w->width_A[(1 + i) * NU + j] = i == j ? 1 : 0;
            w->width_A[(1 + NU + i) * NU + j] = i == j ? -1 : 0;
        }
        w->width_b[1 + i] = w->width_b[1 + NU + i] = 1;
    }
#if FEASCTRL_NZMP > 0
    /* The contact rows C_k (W qddot + w0) <= d_k, qddot = D^-1 (u - h): g = D^-1 W' C_k',
     * beta = d_k - C_k w0 + g' h (alpha does not enter). */
    {
        int k, r;
        for (k = 0; k < FEASCTRL_NZMP; ++k) {
            const feasctrl_real *Ck = FEASCTRL_ZMP_C + 6 * k;
            contact_normal(w, k, g);
            feasctrl_chol_solve_sized(NQ, w->Dchol, g);
            beta = FEASCTRL_ZMP_D[k];
            for (r = 0; r < 6; ++r) beta -= Ck[r] * w->w0[r];
            for (j = 0; j < NQ; ++j) beta += g[j] * w->h[j];
            torque_row(w, u_max, 1 + 2 * NU + k, g, beta);
        }
    }
#endif
    return NR;
}
