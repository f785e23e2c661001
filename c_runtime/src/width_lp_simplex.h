/*
 * The dense simplex both width LP solvers use (width_lp.c: the cold two-phase solve;
 * width_lp_warm.c: the warm start from the last basis): the tableau, its pivot, the phase-2
 * costs and the primal point. Private to those two files; static inline so that each compiles
 * only what it calls.
 */
#ifndef FEASCTRL_WIDTH_LP_SIMPLEX_H
#define FEASCTRL_WIDTH_LP_SIMPLEX_H

#include "width_lp.h"

#include <math.h>
#include <string.h>

#include "linalg.h"
#include "linalg_sized.h"

#ifdef FEASCTRL_USE_FLOAT
#define LP_TOL_PIVOT 1e-6f
#define LP_TOL_COST 1e-6f
#define LP_TOL_FEAS 1e-5f
#define LP_TOL_CHECK 1e-4f
#else
#define LP_TOL_PIVOT 1e-9
#define LP_TOL_COST 1e-12
#define LP_TOL_FEAS 1e-11
#define LP_TOL_CHECK 1e-8
#endif

#define LP_STRIDE (FEASCTRL_LP_COLS + 1)
/* simplex()'s rule for a warm start's repair (below): Dantzig's entering column, Harris's leaving row */
#define LP_RULE_DANTZIG 2
#define T_(r, j) (w->T[(r) * LP_STRIDE + (j)])

static inline feasctrl_real absval(feasctrl_real v) { return v < 0 ? -v : v; }

/* The basis' LU and its solves: linalg_sized.h's bodies at the size of every width LP the library
 * solves (R = NY + 1, FEASCTRL_LP_ROWS), compiled for that size; linalg.c's at any other. */
static inline feasctrl_real lp_lu_factor(int R, feasctrl_real *B, int *piv) {
    return R == FEASCTRL_LP_ROWS ? feasctrl_lu_factor_sized(FEASCTRL_LP_ROWS, B, piv) : feasctrl_lu_factor(R, B, piv);
}

static inline void lp_lu_solve(int R, const feasctrl_real *B, const int *piv, feasctrl_real *x) {
    if (R == FEASCTRL_LP_ROWS) feasctrl_lu_solve_sized(FEASCTRL_LP_ROWS, B, piv, x);
    else feasctrl_lu_solve(R, B, piv, x);
}

static inline void lp_lu_solve_t(int R, const feasctrl_real *B, const int *piv, feasctrl_real *x) {
    if (R == FEASCTRL_LP_ROWS) feasctrl_lu_solve_t_sized(FEASCTRL_LP_ROWS, B, piv, x);
    else feasctrl_lu_solve_t(R, B, piv, x);
}

static inline void pivot(feasctrl_lp_work_t *w, int R, int C, int r, int j) {
    int rr, k;
    feasctrl_real p = T_(r, j);
    for (k = 0; k <= C; ++k) T_(r, k) /= p;
    T_(r, j) = 1;
    for (rr = 0; rr < R; ++rr) {
        feasctrl_real f;
        if (rr == r) continue;
        f = T_(rr, j);
        if (f == 0) continue;
        for (k = 0; k <= C; ++k) T_(rr, k) -= f * T_(r, k);
        T_(rr, j) = 0;
    }
    {
        feasctrl_real f = w->obj[j];
        if (f != 0) {
            for (k = 0; k <= C; ++k) w->obj[k] -= f * T_(r, k);
            w->obj[j] = 0;
        }
    }
    w->basis[r] = j;
}

/* Entering column: Bland's rule (the lowest-index improving column), which
 * keeps this degenerate dual from cycling. Leaving row: Harris's two-pass
 * ratio test, which among the rows that block within a feasibility
 * tolerance takes the largest pivot: tiny pivots are what ruin a tableau.
 * strict = 1: Bland's leaving rule too; strict = LP_RULE_DANTZIG: the most negative reduced cost
 * enters instead (no guarantee against cycling: only the warm start's repair uses it, within
 * its cap, and a repair at its cap solves cold). Returns 0 optimal, 1 unbounded, -1 cap. */
static inline int simplex(feasctrl_lp_work_t *w, int R, int C, int n_enter, int *iters, int max_iter, int strict) {
    for (;;) {
        int j, r, enter = -1, leave = -1;
        feasctrl_real theta = 0, big = 0;
        if (strict == LP_RULE_DANTZIG) {
            /* Dantzig's rule: the most negative reduced cost */
            feasctrl_real dmin = -LP_TOL_COST;
            for (j = 0; j < n_enter; ++j)
                if (w->obj[j] < dmin) { dmin = w->obj[j]; enter = j; }
        } else {
            for (j = 0; j < n_enter; ++j) {
                if (w->obj[j] < -LP_TOL_COST) { enter = j; break; }
            }
        }
        if (enter < 0) return 0;
        if (*iters >= max_iter) return -1;
        for (r = 0; r < R; ++r) {
            feasctrl_real a = T_(r, enter);
            if (a > LP_TOL_PIVOT) {
                feasctrl_real ratio = (T_(r, C) + LP_TOL_FEAS) / a;
                if (leave < 0 || ratio < theta) { theta = ratio; leave = r; }
            }
        }
        if (leave < 0) return 1;
        leave = -1;
        if (strict == 1) {
            /* Bland's leaving rule: the least ratio, ties to the lowest basic index (terminates). */
            for (r = 0; r < R; ++r) {
                feasctrl_real a = T_(r, enter);
                if (a > LP_TOL_PIVOT) {
                    feasctrl_real ratio = T_(r, C) / a;
                    if (leave < 0 || ratio < big - LP_TOL_FEAS ||
                        (ratio <= big + LP_TOL_FEAS && w->basis[r] < w->basis[leave])) {
                        if (leave < 0 || ratio < big) big = ratio;
                        leave = r;
                    }
                }
            }
            big = 0;
        } else {
            for (r = 0; r < R; ++r) {
                feasctrl_real a = T_(r, enter);
                if (a > LP_TOL_PIVOT && T_(r, C) / a <= theta && (leave < 0 || a > big)) {
                    big = a;
                    leave = r;
                }
            }
        }
        pivot(w, R, C, leave, enter);
        /* Harris may step a basic variable a little below zero: clip it. */
        for (r = 0; r < R; ++r)
            if (T_(r, C) < 0) T_(r, C) = 0;
        ++*iters;
    }
}

/* The rows as solved: copied, divided by their scales (the dual columns' scaling is column_scales').
 * Returns the number n of rows kept (> 0), or -1 (empty: *width set) / -2 (unbounded). */
static inline int setup_rows(int nr, int m, const feasctrl_real *A, const feasctrl_real *b, const feasctrl_real *scales,
                      feasctrl_lp_work_t *w, feasctrl_real *lower) {
    int n = 0, i, j;
    feasctrl_real smax = 0;
    w->n_kept = 0;
    if (scales)
        for (i = 0; i < nr; ++i)
            if (scales[i] > smax) smax = scales[i];
    *lower = 0;
    if (!scales) {
        /* every row kept as it is (x 1 is x): copied, and the least b_i */
        memcpy(w->A, A, sizeof(feasctrl_real) * (size_t)(nr * m));
        memcpy(w->b, b, sizeof(feasctrl_real) * (size_t)nr);
        for (i = 0; i < nr; ++i)
            if (i == 0 || w->b[i] < *lower) *lower = w->b[i];
        w->n_kept = nr;
        return nr > 0 ? nr : -2;
    }
    for (i = 0; i < nr; ++i) {
        feasctrl_real s = 1;
        if (scales) {
            if (!(scales[i] > LP_TOL_PIVOT * (smax > 1 ? smax : 1))) {
                /* b_i within rounding of 0 counts as 0: at eta = 0 (a first tick at the nominal
                 * state) the CLF row is 1e-13 mu <= -1e-26, satisfied by mu = 0 to rounding */
                if (b[i] < -LP_TOL_FEAS) return -1;
                continue; /* 0 mu <= b_i, b_i >= 0 (to rounding): no constraint on w */
            }
            s = 1 / scales[i];
        }
        for (j = 0; j < m; ++j) w->A[n * m + j] = A[i * m + j] * s;
        w->b[n] = b[i] * s;
        if (n == 0 || w->b[n] < *lower) *lower = w->b[n]; /* mu = 0 gives w = min b_i */
        ++n;
    }
    w->n_kept = n;
    if (n == 0) return -2;
    return n;
}

/* The dual columns [a_i; 1] of setup_rows' n rows scaled to unit max-norm (y_i = s_i y'_i leaves the
 * LP unchanged): w->scale, which only the tableau (dual_col's scaled columns, the phase-2 costs) and
 * the float build's warm test read. Apart from setup_rows so that a warm basis found optimal
 * without a tableau skips it (biped3d: 1.6 k x86 instructions of a median tick). */
static inline void column_scales(feasctrl_lp_work_t *w, int n, int m) {
    int i, j;
    for (i = 0; i < n; ++i) {
        feasctrl_real s = 1;
        for (j = 0; j < m; ++j)
            if (absval(w->A[i * m + j]) > s) s = absval(w->A[i * m + j]);
        w->scale[i] = 1 / s;
    }
}

/* Dual column k (structural k < n: [a_k; 1], times the column scale if ``scaled``;
 * artificial k = n + r: e_r), component j. */
static inline feasctrl_real dual_col(const feasctrl_lp_work_t *w, int n, int m, int k, int j, int scaled) {
    feasctrl_real e;
    if (k >= n) return (j == k - n) ? 1 : 0;
    e = (j < m) ? w->A[k * m + j] : 1;
    return scaled ? e * w->scale[k] : e;
}

/* The primal point from the basis in w->basis: col(k)' pi = cost(k) for every basic k (unscaled
 * columns), then every row checked at (mu, w) within ``tol`` relative. Returns OPTIMAL or NUMERICAL;
 * w->B holds the basis' LU afterwards (``factored``: it does already). ``fallback``: the width reported when the factorisation fails. */
static inline int primal_point(int n, int m, feasctrl_lp_work_t *w, feasctrl_real tol, feasctrl_real fallback,
                        feasctrl_real *width, feasctrl_real *mu, int factored) {
    const int R = m + 1;
    int i, j, r;
    for (r = 0; r < R; ++r) {
        int k = w->basis[r];
        if (!factored)
            for (j = 0; j < R; ++j) w->B[r + j * R] = dual_col(w, n, m, k, j, 0);
        w->pi[r] = (k < n) ? w->b[k] : 0;
    }
    if (!factored && lp_lu_factor(R, w->B, w->piv) <= 0) {
        *width = fallback;
        return FEASCTRL_LP_NUMERICAL;
    }
    lp_lu_solve(R, w->B, w->piv, w->pi);
    *width = w->pi[m];
    if (mu)
        for (j = 0; j < m; ++j) mu[j] = w->pi[j];
    /* Check: every row holds at (mu, w), to rounding: s <= tol (1 + mag). The row's scale mag >= 0 is
     * summed only where s > tol, since tol (1 + mag) >= tol (and a NaN s or mag fails neither test):
     * the same verdict on every row, without the scale's sum on the rows that hold (nearly all). */
    for (i = 0; i < n; ++i) {
        feasctrl_real s = w->pi[m] - w->b[i], mag;
        for (j = 0; j < m; ++j) s += w->A[i * m + j] * w->pi[j];
        if (!(s > tol)) continue;
        mag = absval(w->b[i]) + absval(w->pi[m]);
        for (j = 0; j < m; ++j) mag += absval(w->A[i * m + j] * w->pi[j]);
        if (s > tol * (1 + mag)) return FEASCTRL_LP_NUMERICAL;
    }
    return FEASCTRL_LP_OPTIMAL;
}

/* Phase 2 from a (dual-)feasible basis in w->basis with its tableau T: minimise b'y over the
 * structural columns, then the primal point. ``it`` counts pivots. */
/* Phase 2's reduced costs (and -objective in obj[C]) of the tableau's basis. */
static inline void phase2_costs(int n, int m, feasctrl_lp_work_t *w) {
    const int R = m + 1, C = n + R;
    int j, r;
    /* obj_j = c_j - sum_r c_B(r) T_rj with c_k = b_k scale_k, the terms subtracted in the order of r for
     * every j; r outermost, so that the columns j (a row of T) are updated side by side. */
    for (j = 0; j <= C; ++j) w->obj[j] = (j < n) ? w->b[j] * w->scale[j] : 0;
    for (r = 0; r < R; ++r) {
        int k = w->basis[r];
        feasctrl_real cb;
        if (k >= n) continue;
        cb = w->b[k] * w->scale[k];
        for (j = 0; j <= C; ++j) w->obj[j] -= cb * T_(r, j);
    }
}

static inline int phase2(int n, int m, feasctrl_real lower, int max_iter, feasctrl_lp_work_t *w, feasctrl_real *width,
                  feasctrl_real *mu, int *it, int strict) {
    const int R = m + 1, C = n + R;
    int status;
    phase2_costs(n, m, w);
    status = simplex(w, R, C, n, it, max_iter, strict);
    if (status < 0) {
        /* In phase 2 the objective is an upper bound; mu = 0 always gives a lower one. */
        *width = lower;
        return FEASCTRL_LP_ITER_LIMIT;
    }
    if (status > 0) {
        /* An unbounded dual means an empty primal, which cannot happen (w -> -inf is always feasible). */
        *width = lower;
        return FEASCTRL_LP_NUMERICAL;
    }
    return primal_point(n, m, w, LP_TOL_CHECK, -w->obj[C], width, mu, 0);
}

#endif /* FEASCTRL_WIDTH_LP_SIMPLEX_H */
