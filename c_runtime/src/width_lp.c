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
/* simplex()'s rule for a warm start's repair (below): Dantzig's entering column, Harris's leaving row */
#define LP_RULE_DANTZIG 2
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
 * strict = 1: Bland's leaving rule too; strict = LP_RULE_DANTZIG: the most negative reduced cost
 * enters instead (no guarantee against cycling: only the warm start's repair uses it, within
 * its cap, and a repair at its cap solves cold). Returns 0 optimal, 1 unbounded, -1 cap. */
static int simplex(feasctrl_lp_work_t *w, int R, int C, int n_enter, int *iters, int max_iter, int strict) {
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

/* The rows as solved: copied, divided by their scales, and the dual columns' scaling.
 * Returns the number n of rows kept (> 0), or -1 (empty: *width set) / -2 (unbounded). */
static int setup_rows(int nr, int m, const feasctrl_real *A, const feasctrl_real *b, const feasctrl_real *scales,
                      feasctrl_lp_work_t *w, feasctrl_real *lower) {
    int n = 0, i, j;
    feasctrl_real smax = 0;
    w->n_kept = 0;
    if (scales)
        for (i = 0; i < nr; ++i)
            if (scales[i] > smax) smax = scales[i];
    *lower = 0;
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
    /* Dual columns [a_i; 1] scaled to unit max-norm (y_i = s_i y'_i leaves the LP unchanged). */
    for (i = 0; i < n; ++i) {
        feasctrl_real s = 1;
        for (j = 0; j < m; ++j)
            if (absval(w->A[i * m + j]) > s) s = absval(w->A[i * m + j]);
        w->scale[i] = 1 / s;
    }
    return n;
}

/* Dual column k (structural k < n: [a_k; 1], times the column scale if ``scaled``;
 * artificial k = n + r: e_r), component j. */
static feasctrl_real dual_col(const feasctrl_lp_work_t *w, int n, int m, int k, int j, int scaled) {
    feasctrl_real e;
    if (k >= n) return (j == k - n) ? 1 : 0;
    e = (j < m) ? w->A[k * m + j] : 1;
    return scaled ? e * w->scale[k] : e;
}

/* The primal point from the basis in w->basis: col(k)' pi = cost(k) for every basic k (unscaled
 * columns), then every row checked at (mu, w) within ``tol`` relative. Returns OPTIMAL or NUMERICAL;
 * w->B holds the basis' LU afterwards (``factored``: it does already). ``fallback``: the width reported when the factorisation fails. */
static int primal_point(int n, int m, feasctrl_lp_work_t *w, feasctrl_real tol, feasctrl_real fallback,
                        feasctrl_real *width, feasctrl_real *mu, int factored) {
    const int R = m + 1;
    int i, j, r;
    for (r = 0; r < R; ++r) {
        int k = w->basis[r];
        if (!factored)
            for (j = 0; j < R; ++j) w->B[r + j * R] = dual_col(w, n, m, k, j, 0);
        w->pi[r] = (k < n) ? w->b[k] : 0;
    }
    if (!factored && feasctrl_lu_factor(R, w->B, w->piv) <= 0) {
        *width = fallback;
        return FEASCTRL_LP_NUMERICAL;
    }
    feasctrl_lu_solve(R, w->B, w->piv, w->pi);
    *width = w->pi[m];
    if (mu)
        for (j = 0; j < m; ++j) mu[j] = w->pi[j];
    /* Check: every row holds at (mu, w), to rounding. */
    for (i = 0; i < n; ++i) {
        feasctrl_real s = w->pi[m] - w->b[i], mag = absval(w->b[i]) + absval(w->pi[m]);
        for (j = 0; j < m; ++j) {
            s += w->A[i * m + j] * w->pi[j];
            mag += absval(w->A[i * m + j] * w->pi[j]);
        }
        if (s > tol * (1 + mag)) return FEASCTRL_LP_NUMERICAL;
    }
    return FEASCTRL_LP_OPTIMAL;
}

/* Phase 2 from a (dual-)feasible basis in w->basis with its tableau T: minimise b'y over the
 * structural columns, then the primal point. ``it`` counts pivots. */
/* Phase 2's reduced costs (and -objective in obj[C]) of the tableau's basis. */
static void phase2_costs(int n, int m, feasctrl_lp_work_t *w) {
    const int R = m + 1, C = n + R;
    int j, r;
    for (j = 0; j <= C; ++j) {
        feasctrl_real s = (j < n) ? w->b[j] * w->scale[j] : 0;
        for (r = 0; r < R; ++r) {
            int k = w->basis[r];
            if (k < n) s -= w->b[k] * w->scale[k] * T_(r, j);
        }
        w->obj[j] = s;
    }
}

static int phase2(int n, int m, feasctrl_real lower, int max_iter, feasctrl_lp_work_t *w, feasctrl_real *width,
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

static int solve(int nr, int m, const feasctrl_real *A, const feasctrl_real *b, const feasctrl_real *scales,
                 int max_iter, feasctrl_lp_work_t *w, feasctrl_real *width, feasctrl_real *mu, int *iters, int strict) {
    const int R = m + 1;
    int n, j, r, C, status, it = 0;
    feasctrl_real lower;

    n = setup_rows(nr, m, A, b, scales, w, &lower);
    if (iters) *iters = 0;
    if (n == -1) {
        *width = -INFINITY;
        return FEASCTRL_LP_EMPTY;
    }
    if (n == -2) {
        *width = INFINITY;
        return FEASCTRL_LP_UNBOUNDED;
    }
    C = n + R;
    for (j = 0; j < n; ++j)
        for (r = 0; r < R; ++r) T_(r, j) = dual_col(w, n, m, j, r, 1);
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
    if (status < 0) {
        *width = lower;
        if (iters) *iters = it;
        return FEASCTRL_LP_ITER_LIMIT;
    }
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
    status = phase2(n, m, lower, max_iter, w, width, mu, &it, strict);
    if (iters) *iters = it;
    return status;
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

/* The warm start. A basis of the dual is optimal when it is feasible (its multipliers
 * y_B = B^-1 e_{m+1} >= 0, an artificial basic only at 0) and its primal point (mu, w),
 * B' (mu, w) = c_B, satisfies every row: then the width is w and no pivot is needed. Between
 * two ticks the active rows of the width LP rarely change, so the last tick's optimal basis is
 * checked first (one R x R LU, two solves, one pass over the rows, against a cold start's two
 * phases of pivots over the R x (n + R) tableau); a feasible but not optimal basis starts phase 2
 * from its tableau; anything else (another size, an invalid or singular basis, a failed
 * phase 2) solves cold. The optimality check is the simplex's own (reduced costs of the scaled
 * columns down to LP_TOL_COST relative), not the looser final check, so a warm answer is one a
 * cold solve would accept as optimal. */
#ifdef FEASCTRL_USE_FLOAT
#define LP_TOL_RATIO 1e-5f
#else
#define LP_TOL_RATIO 1e-12
#endif

static int warm_basis_usable(const feasctrl_lp_work_t *w, int n, int m) {
    const int R = m + 1;
    int r, q;
    if (w->warm_n != n || w->warm_m != m || n <= 0) return 0;
    for (r = 0; r < R; ++r) {
        if (w->warm_basis[r] < 0 || w->warm_basis[r] >= n + R) return 0;
        for (q = 0; q < r; ++q)
            if (w->warm_basis[q] == w->warm_basis[r]) return 0;
    }
    return 1;
}

/* The dual simplex on the tableau of a basis whose reduced costs are >= 0 (its primal point
 * satisfies every row) but some basic y < 0: the most negative basic leaves, the entering column
 * keeps the reduced costs >= 0 (least ratio, ties to the larger pivot). Returns 0 when every basic y
 * is >= 0, 1 when no column can enter (the dual LP infeasible), -1 at the cap. */
static int dual_simplex(feasctrl_lp_work_t *w, int R, int C, int n, int *iters, int max_iter) {
    for (;;) {
        int r, j, leave = -1, enter = -1;
        feasctrl_real most = -LP_TOL_FEAS, best = 0, big = 0;
        for (r = 0; r < R; ++r)
            if (T_(r, C) < most) { most = T_(r, C); leave = r; }
        if (leave < 0) return 0;
        if (w->basis[leave] >= n) return 1; /* an artificial at a nonzero value: not this method's case */
        if (*iters >= max_iter) return -1;
        for (j = 0; j < n; ++j) {
            feasctrl_real a = T_(leave, j);
            if (a < -LP_TOL_PIVOT) {
                feasctrl_real d = w->obj[j] > 0 ? w->obj[j] : 0, ratio = d / -a;
                if (enter < 0 || ratio < best - LP_TOL_COST || (ratio <= best + LP_TOL_COST && -a > big)) {
                    if (enter < 0 || ratio < best) best = ratio;
                    big = -a;
                    enter = j;
                }
            }
        }
        if (enter < 0) return 1;
        pivot(w, R, C, leave, enter);
        ++*iters;
    }
}

/* The warm basis' multiplier of basic r as its feasibility is judged: y_k of the unscaled column,
 * or in the float build y_k / scale_k, the multiplier of the scaled column the simplex works on
 * (FEASCTRL_LP_WARM_SCALED_Y). A row of large norm (the CLF row in normalised torque: ~1e4 on biped3d)
 * has a tiny unscaled y: -9e-6 passed the test, although its scaled y (-0.09) says the basis is
 * not optimal, and the float build kept a basis whose width was 2.6e-3 short of the optimum.
 * The double build keeps the unscaled test (its results bit for bit). */
#ifndef FEASCTRL_LP_WARM_SCALED_Y
#ifdef FEASCTRL_USE_FLOAT
#define FEASCTRL_LP_WARM_SCALED_Y 1
#else
#define FEASCTRL_LP_WARM_SCALED_Y 0
#endif
#endif

static feasctrl_real warm_y(const feasctrl_lp_work_t *w, int n, int r) {
    int k = w->basis[r];
    return (FEASCTRL_LP_WARM_SCALED_Y && k < n) ? w->obj[r] / w->scale[k] : w->obj[r];
}

/* A phase 1 from the tableau of a basis that is neither feasible (some basic y < 0) nor dual
 * feasible, instead of a cold start's two phases from the artificial basis: between two ticks the
 * optimal basis changes by a few columns, so a few pivots from the last one repair it. One
 * artificial column q, B^-1 q = -1 on the rows with y < 0 (q = -sum of those basic columns), enters
 * at the most negative row: every basic value is then >= 0 (the single-artificial method), and the
 * simplex minimises its value t over the structural columns. t = 0 (q out of the basis, pivoted out
 * if it stays at 0) is a feasible basis for phase 2. The column q takes artificial 0's place in the
 * tableau, which only a basis holding an artificial needs: such a basis is refused, as are a phase 1
 * at its cap or with t > 0 (those solve cold). Returns 0 feasible, 1 refused. */
static int repair_phase1(feasctrl_lp_work_t *w, int R, int n, int *iters, int max_iter) {
    const int C = n + R, q = n;
    int r, j, leave = -1;
    feasctrl_real most = 0, big = 0;
    for (r = 0; r < R; ++r) {
        if (w->basis[r] >= n) return 1;
        if (T_(r, C) < most) { most = T_(r, C); leave = r; }
    }
    if (leave < 0) return 0;
    for (r = 0; r < R; ++r) T_(r, q) = T_(r, C) < 0 ? -1 : 0;
    for (j = 0; j <= C; ++j) w->obj[j] = 0;
    w->obj[q] = 1;
    pivot(w, R, C, leave, q);
    for (r = 0; r < R; ++r)
        if (T_(r, C) < 0) T_(r, C) = 0;
    if (simplex(w, R, C, n, iters, max_iter, LP_RULE_DANTZIG) != 0 || -w->obj[C] > LP_TOL_FEAS) return 1;
    for (r = 0; r < R && w->basis[r] != q; ++r) {}
    if (r < R) {
        /* q basic at 0: out on the largest pivot of its row */
        leave = -1;
        for (j = 0; j < n; ++j)
            if (absval(T_(r, j)) > big) { big = absval(T_(r, j)); leave = j; }
        if (!(big > LP_TOL_PIVOT)) return 1;
        pivot(w, R, C, r, leave);
    }
    return 0;
}

/* Returns a status, or -100 when the warm start does not apply (then solve cold). */
static int solve_warm(int nr, int m, const feasctrl_real *A, const feasctrl_real *b, const feasctrl_real *scales,
                      int max_iter, feasctrl_lp_work_t *w, feasctrl_real *width, feasctrl_real *mu, int *iters) {
    const int R = m + 1, cap = 3 * (nr + m + 1) < max_iter ? 3 * (nr + m + 1) : max_iter;
    int n, r, j, k, st, it = 0, feasible = 1, rule = 0;
    feasctrl_real lower, ymax = 0;
    n = setup_rows(nr, m, A, b, scales, w, &lower);
    if (n < 0 || !warm_basis_usable(w, n, m)) return -100;
    for (r = 0; r < R; ++r) w->basis[r] = w->warm_basis[r];
    /* The basis' LU (the columns unscaled, as primal_point factors them) and y_B. */
    for (r = 0; r < R; ++r)
        for (j = 0; j < R; ++j) w->B[r + j * R] = dual_col(w, n, m, w->basis[r], j, 0);
    if (!(feasctrl_lu_factor(R, w->B, w->piv) > LP_TOL_RATIO)) return -100;
    for (r = 0; r < R; ++r) w->obj[r] = (r == m) ? 1 : 0;
    feasctrl_lu_solve_t(R, w->B, w->piv, w->obj); /* Bdual y_B = e_m: w->B rows are the basic columns */
    if (!feasctrl_all_finite(R, w->obj)) return -100;
    for (r = 0; r < R; ++r)
        if (absval(warm_y(w, n, r)) > ymax) ymax = absval(warm_y(w, n, r));
    for (r = 0; r < R; ++r) {
        feasctrl_real y = warm_y(w, n, r), tol = LP_TOL_FEAS * (1 + ymax);
        if (w->basis[r] >= n ? absval(y) > tol : y < -tol) feasible = 0;
    }
    if (feasible) {
        st = primal_point(n, m, w, LP_TOL_COST, lower, width, mu, 1);
        if (st == FEASCTRL_LP_OPTIMAL) {
            if (iters) *iters = 0;
            return st;
        }
    }
    /* Not optimal: this basis' tableau, B^-1 [scaled columns | I | e_m]. */
    for (r = 0; r < R; ++r)
        for (j = 0; j < R; ++j) w->B[r + j * R] = dual_col(w, n, m, w->basis[r], j, 1);
    if (!(feasctrl_lu_factor(R, w->B, w->piv) > LP_TOL_RATIO)) return -100;
    /* B^-1 by columns (the artificial columns' tableau; R solves), then the structural columns as
     * B^-1 times each (R x R multiply-adds, not a solve's 2 R x R) and the rhs, B^-1's column m:
     * 6.3 k multiply-adds instead of 10.4 k on biped3d (R = 11, n = 30) */
    for (k = 0; k < R; ++k) {
        for (r = 0; r < R; ++r) w->pi[r] = (r == k) ? 1 : 0;
        feasctrl_lu_solve_t(R, w->B, w->piv, w->pi);
        for (r = 0; r < R; ++r) T_(r, n + k) = w->pi[r];
    }
    for (j = 0; j < n; ++j) {
        const feasctrl_real *a = w->A + j * m;
        for (r = 0; r < R; ++r) {
            const feasctrl_real *x = &T_(r, n);
            feasctrl_real acc = x[m];
            for (k = 0; k < m; ++k) acc += x[k] * a[k];
            T_(r, j) = acc * w->scale[j];
        }
    }
    for (r = 0; r < R; ++r) T_(r, n + R) = T_(r, n + m);
    if (!feasible) {
        /* y_B < 0 somewhere: the dual simplex if every row holds at the basis' point (reduced costs >= 0) */
        int dual_feasible = 1;
        phase2_costs(n, m, w);
        for (j = 0; j < n; ++j)
            if (w->obj[j] < -LP_TOL_COST * (1 + absval(w->obj[n + R]))) dual_feasible = 0;
        /* else (or where the dual simplex stops short) a phase 1 from this basis */
        if (!dual_feasible || dual_simplex(w, R, n + R, n, &it, cap) != 0) {
            if (repair_phase1(w, R, n, &it, cap) != 0) return -100;
            rule = LP_RULE_DANTZIG;
        }
    }
    /* Feasible: phase 2 from here (the primal simplex; none left after the dual simplex, to tolerance). */
    for (r = 0; r < R; ++r)
        if (w->basis[r] >= n || T_(r, n + R) < 0) T_(r, n + R) = 0; /* within the tolerances above */
    st = phase2(n, m, lower, cap, w, width, mu, &it, rule);
    if (st != FEASCTRL_LP_OPTIMAL) return -100;
    if (iters) *iters = it;
    return st;
}

int feasctrl_width_lp_warm(int nr, int m, const feasctrl_real *A, const feasctrl_real *b,
                           const feasctrl_real *scales, int max_iter, feasctrl_lp_work_t *w, feasctrl_real *width,
                           feasctrl_real *mu, int *iters) {
    int r, it = 0, st = solve_warm(nr, m, A, b, scales, max_iter, w, width, mu, &it);
    if (st == -100) st = feasctrl_width_lp(nr, m, A, b, scales, max_iter, w, width, mu, &it);
    if (iters) *iters = it;
    if (st == FEASCTRL_LP_OPTIMAL) {
        for (r = 0; r <= m; ++r) w->warm_basis[r] = w->basis[r];
        w->warm_n = w->n_kept;
        w->warm_m = m;
    } else {
        w->warm_n = 0;
    }
    return st;
}
