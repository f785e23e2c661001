#include "width_lp.h"

#include <math.h>

#include "linalg.h"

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
#define T_(r, j) (w->T[(r) * LP_STRIDE + (j)])

static feasctrl_real absval(feasctrl_real v) { return v < 0 ? -v : v; }

static void pivot(feasctrl_lp_work_t *w, int R, int C, int r, int j) {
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
 * Returns 0 optimal, 1 unbounded, -1 cap. */
static int simplex(feasctrl_lp_work_t *w, int R, int C, int n_enter, int *iters, int max_iter, int strict) {
    for (;;) {
        int j, r, enter = -1, leave = -1;
        feasctrl_real theta = 0, big = 0;
        for (j = 0; j < n_enter; ++j) {
            if (w->obj[j] < -LP_TOL_COST) { enter = j; break; }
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
        if (strict) {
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

static int solve(int nr, int m, const feasctrl_real *A, const feasctrl_real *b, const feasctrl_real *scales,
                 int max_iter, feasctrl_lp_work_t *w, feasctrl_real *width, feasctrl_real *mu, int *iters, int strict) {
    const int R = m + 1;
    int n = 0, i, j, r, C, status, it = 0;
    feasctrl_real lower = 0, smax = 0;

    /* The rows as solved: copied, divided by their scales. */
    if (scales)
        for (i = 0; i < nr; ++i)
            if (scales[i] > smax) smax = scales[i];
    for (i = 0; i < nr; ++i) {
        feasctrl_real s = 1;
        if (scales) {
            if (!(scales[i] > LP_TOL_PIVOT * (smax > 1 ? smax : 1))) {
                /* b_i within rounding of 0 counts as 0: at eta = 0 (a first tick at the nominal
                 * state) the CLF row is 1e-13 mu <= -1e-26, satisfied by mu = 0 to rounding */
                if (b[i] < -LP_TOL_FEAS) {
                    *width = -INFINITY;
                    if (iters) *iters = 0;
                    return FEASCTRL_LP_EMPTY;
                }
                continue; /* 0 mu <= b_i, b_i >= 0 (to rounding): no constraint on w */
            }
            s = 1 / scales[i];
        }
        for (j = 0; j < m; ++j) w->A[n * m + j] = A[i * m + j] * s;
        w->b[n] = b[i] * s;
        if (n == 0 || w->b[n] < lower) lower = w->b[n]; /* mu = 0 gives w = min b_i */
        ++n;
    }
    if (n == 0) {
        *width = INFINITY;
        if (iters) *iters = 0;
        return FEASCTRL_LP_UNBOUNDED;
    }
    C = n + R;

    /* Dual columns [a_i; 1] scaled to unit max-norm (y_i = s_i y'_i leaves the LP unchanged). */
    for (i = 0; i < n; ++i) {
        feasctrl_real s = 1;
        for (j = 0; j < m; ++j)
            if (absval(w->A[i * m + j]) > s) s = absval(w->A[i * m + j]);
        w->scale[i] = 1 / s;
        for (r = 0; r < m; ++r) T_(r, i) = w->A[i * m + r] * w->scale[i];
        T_(m, i) = w->scale[i];
    }
    for (r = 0; r < R; ++r) {
        for (j = n; j < C; ++j) T_(r, j) = (j - n == r) ? 1 : 0;
        T_(r, C) = (r == m) ? 1 : 0;
        w->basis[r] = n + r;
    }

    /* Phase 1: minimise the sum of the artificials. */
    for (j = 0; j <= C; ++j) {
        feasctrl_real s = 0;
        for (r = 0; r < R; ++r) s += T_(r, j);
        w->obj[j] = (j >= n && j < C) ? 0 : -s;
    }
    status = simplex(w, R, C, C, &it, max_iter, strict);
    if (status < 0) goto capped;
    if (-w->obj[C] > LP_TOL_FEAS) {
        /* The dual is infeasible: the primal's w is unbounded. */
        *width = INFINITY;
        if (iters) *iters = it;
        return FEASCTRL_LP_UNBOUNDED;
    }
    /* Drive the artificials out of the basis; a row left with one is redundant. */
    for (r = 0; r < R; ++r) {
        if (w->basis[r] < n) continue;
        for (j = 0; j < n; ++j) {
            if (absval(T_(r, j)) > LP_TOL_PIVOT) {
                pivot(w, R, C, r, j);
                break;
            }
        }
    }

    /* Phase 2: minimise b'y over the structural columns only. */
    for (j = 0; j <= C; ++j) {
        feasctrl_real s = (j < n) ? w->b[j] * w->scale[j] : 0;
        for (r = 0; r < R; ++r) {
            int k = w->basis[r];
            if (k < n) s -= w->b[k] * w->scale[k] * T_(r, j);
        }
        w->obj[j] = s;
    }
    status = simplex(w, R, C, n, &it, max_iter, strict);
    if (status < 0) goto capped;
    if (status > 0) {
        /* An unbounded dual means an empty primal, which cannot happen (w -> -inf is always feasible). */
        *width = lower;
        if (iters) *iters = it;
        return FEASCTRL_LP_NUMERICAL;
    }

    /* The primal point from the optimal basis: col(k)' pi = cost(k) for every basic k. */
    for (r = 0; r < R; ++r) {
        int k = w->basis[r];
        for (j = 0; j < R; ++j) {
            feasctrl_real e;
            if (k < n) e = (j < m) ? w->A[k * m + j] : 1;
            else e = (j == k - n) ? 1 : 0;
            w->B[r + j * R] = e;
        }
        w->pi[r] = (k < n) ? w->b[k] : 0;
    }
    if (feasctrl_lu_factor(R, w->B, w->piv) <= 0) {
        *width = -w->obj[C];
        if (iters) *iters = it;
        return FEASCTRL_LP_NUMERICAL;
    }
    feasctrl_lu_solve(R, w->B, w->piv, w->pi);
    *width = w->pi[m];
    if (mu)
        for (j = 0; j < m; ++j) mu[j] = w->pi[j];
    if (iters) *iters = it;
    /* Check: every row holds at (mu, w), to rounding. */
    for (i = 0; i < n; ++i) {
        feasctrl_real s = w->pi[m] - w->b[i], mag = absval(w->b[i]) + absval(w->pi[m]);
        for (j = 0; j < m; ++j) {
            s += w->A[i * m + j] * w->pi[j];
            mag += absval(w->A[i * m + j] * w->pi[j]);
        }
        if (s > LP_TOL_CHECK * (1 + mag)) return FEASCTRL_LP_NUMERICAL;
    }
    return FEASCTRL_LP_OPTIMAL;

capped:
    /* In phase 2 the objective is an upper bound; mu = 0 always gives a lower one. */
    *width = lower;
    if (iters) *iters = it;
    return FEASCTRL_LP_ITER_LIMIT;
}

/* Harris's ratio test first (large pivots, accurate); it gives up Bland's
 * guarantee of termination, and on some degenerate duals it cycles (biped3d's
 * flat walk: 1000 pivots, where 47 suffice): after 3 (rows + columns) pivots,
 * or a failed check, once more from the start with Bland's leaving rule too
 * (which terminates), within max_iter pivots. */
int feasctrl_width_lp(int nr, int m, const feasctrl_real *A, const feasctrl_real *b, const feasctrl_real *scales,
                      int max_iter, feasctrl_lp_work_t *w, feasctrl_real *width, feasctrl_real *mu, int *iters) {
    int first = 3 * (nr + m + 1) < max_iter ? 3 * (nr + m + 1) : max_iter;
    int it1 = 0, it2 = 0, st = solve(nr, m, A, b, scales, first, w, width, mu, &it1, 0);
    if (st == FEASCTRL_LP_ITER_LIMIT || st == FEASCTRL_LP_NUMERICAL) {
        feasctrl_real w1 = *width;
        int st2 = solve(nr, m, A, b, scales, max_iter, w, width, mu, &it2, 1);
        if (st2 == FEASCTRL_LP_ITER_LIMIT || st2 == FEASCTRL_LP_NUMERICAL) *width = w1;
        else st = st2;
    }
    if (iters) *iters = it1 + it2;
    return st;
}
