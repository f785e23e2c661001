#include "width_scale.h"

#include <math.h>

#include "linalg.h"

#define NQ FEASCTRL_NQ
#define NU FEASCTRL_NU
#define NY FEASCTRL_NY
#define NR FEASCTRL_NROWS

#ifdef FEASCTRL_USE_FLOAT
static feasctrl_real sqrt_r(feasctrl_real v) { return sqrtf(v); }
#else
static feasctrl_real sqrt_r(feasctrl_real v) { return sqrt(v); }
#endif

static feasctrl_real absval(feasctrl_real v) { return v < 0 ? -v : v; }

/* eta = (y - y^d, J qdot - ydot^d) zero to rounding, component by component. */
static int eta_negligible(const feasctrl_work_t *w, const feasctrl_real *qd) {
    int i, j;
    for (i = 0; i < NY; ++i) {
        feasctrl_real va = 0; /* the magnitude of the terms of J qdot */
        for (j = 0; j < NQ; ++j) va += absval(w->J[i + j * NY] * qd[j]);
        if (absval(w->eta[i]) > FEASCTRL_ETA_ROUND * (1 + absval(w->y[i]) + absval(w->yd[i]))) return 0;
        if (absval(w->eta[NY + i]) > FEASCTRL_ETA_ROUND * (1 + va + absval(w->yd_dot[i]))) return 0;
    }
    return 1;
}

/* |diag(u_max) D^-1 g| for g (NQ, overwritten): a torque-space normal D^-1 g in normalised torque. */
static feasctrl_real normalised_norm(const feasctrl_work_t *w, const feasctrl_real *u_max, feasctrl_real *g) {
    feasctrl_real s = 0;
    int i;
    feasctrl_chol_solve(NQ, w->Dchol, g);
    for (i = 0; i < NQ; ++i) s += (u_max[i] * g[i]) * (u_max[i] * g[i]);
    return sqrt_r(s);
}

int feasctrl_width_scales(feasctrl_work_t *w, const feasctrl_real *qd, const feasctrl_real *u_max) {
    int i, j;
    feasctrl_real g[NQ], clf_normal, kappa;
    for (i = 0; i < NR; ++i) w->width_scale[i] = 1;
    w->clf_negligible = 0;
    for (i = 0; i < NQ * NQ; ++i) w->Dchol[i] = w->D[i];
    if (feasctrl_chol_factor(NQ, w->Dchol) != 0) return -1;
    /* The CLF row in torque: a' mu = a' J D^-1 u + ..., its normal D^-1 J' a. */
    for (i = 0; i < NQ; ++i) {
        feasctrl_real acc = 0;
        for (j = 0; j < NY; ++j) acc += w->J[j + i * NY] * w->a_clf[j];
        g[i] = acc;
    }
    clf_normal = normalised_norm(w, u_max, g);
    kappa = FEASCTRL_C3_OVER_EPS * w->V;
    if (kappa < clf_normal / (feasctrl_real)FEASCTRL_CLF_STEEP_MAX) kappa = clf_normal / (feasctrl_real)FEASCTRL_CLF_STEEP_MAX;
    w->width_scale[0] = kappa;
    w->clf_negligible = eta_negligible(w, qd) || !(kappa > 0);
    for (i = 0; i < NU; ++i) w->width_scale[1 + i] = w->width_scale[1 + NU + i] = u_max[i];
#if FEASCTRL_NZMP > 0
    /* Contact rows in u: C W D^-1 u <= ...; their normals D^-1 W' C_k'. */
    {
        int k, r;
        for (k = 0; k < FEASCTRL_NZMP; ++k) {
            const feasctrl_real *Ck = FEASCTRL_ZMP_C + 6 * k;
            for (j = 0; j < NQ; ++j) {
                feasctrl_real a = 0;
                for (r = 0; r < 6; ++r) a += w->W[r + j * 6] * Ck[r];
                g[j] = a;
            }
            w->width_scale[1 + 2 * NU + k] = normalised_norm(w, u_max, g);
        }
    }
#endif
    return 0;
}

int feasctrl_width_rows(feasctrl_work_t *w) {
    int i, j, n = 0;
    for (i = 0; i < NR; ++i) {
        feasctrl_real s = w->width_scale[i];
        if (i == 0 && w->clf_negligible) continue;
        if (!(s > 0)) {
            /* A zero normal (a contact row the torques cannot move): kept unscaled. */
            s = 1;
        }
        for (j = 0; j < NY; ++j) w->width_A[n * NY + j] = w->A[i * NY + j] / s;
        w->width_b[n] = w->b[i] / s;
        ++n;
    }
    return n;
}
