/* The width LP (width_lp.h) warm-started from the last optimal basis. */
#include <math.h>

/* linalg_sized.h's loops unrolled here (the basis' LU at constant size), not in width_lp.c's cold solve or
 * width_lp_empty.c's certificate: off the usual tick, they stay compact (M7 .text) */
#define FEASCTRL_SIZED_FIXED 1
#include "width_lp_simplex.h"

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

/* Returns a status, or -100 when the warm start does not apply (then solve cold). Only for the
 * library's width LP, NROWS rows in NY unknowns, every row kept (every caller's; any other solves
 * cold): its sizes are then the compiler's constants, and the inlined loops over the rows, m, R
 * and the tableau's n + R + 1 columns (the pivots) are compiled for them. */
static int solve_warm(int nr_in, int m_in, const feasctrl_real *A, const feasctrl_real *b, const feasctrl_real *scales,
                      int max_iter, feasctrl_lp_work_t *w, feasctrl_real *width, feasctrl_real *mu, int *iters) {
    const int nr = FEASCTRL_NROWS, n = nr, m = FEASCTRL_NY, R = m + 1;
    const int cap = 3 * (nr + m + 1) < max_iter ? 3 * (nr + m + 1) : max_iter;
    int r, j, k, st, it = 0, feasible = 1, rule = 0;
    feasctrl_real lower, ymax = 0;
    if (m_in != m || nr_in != nr) return -100;
    if (setup_rows(nr, m, A, b, scales, w, &lower) != n || !warm_basis_usable(w, n, m)) return -100;
    if (FEASCTRL_LP_WARM_SCALED_Y) column_scales(w, n, m); /* warm_y's */
    for (r = 0; r < R; ++r) w->basis[r] = w->warm_basis[r];
    /* The basis' LU (the columns unscaled, as primal_point factors them) and y_B. */
    for (r = 0; r < R; ++r)
        for (j = 0; j < R; ++j) w->B[r + j * R] = dual_col(w, n, m, w->basis[r], j, 0);
    if (!(lp_lu_factor(R, w->B, w->piv) > LP_TOL_RATIO)) return -100;
    for (r = 0; r < R; ++r) w->obj[r] = (r == m) ? 1 : 0;
    lp_lu_solve_t(R, w->B, w->piv, w->obj); /* Bdual y_B = e_m: w->B rows are the basic columns */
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
    if (!FEASCTRL_LP_WARM_SCALED_Y) column_scales(w, n, m);
    for (r = 0; r < R; ++r)
        for (j = 0; j < R; ++j) w->B[r + j * R] = dual_col(w, n, m, w->basis[r], j, 1);
    if (!(lp_lu_factor(R, w->B, w->piv) > LP_TOL_RATIO)) return -100;
    /* B^-1 by columns (the artificial columns' tableau: R solves, in place, at once), then the structural
     * columns as B^-1 times each (R x R multiply-adds, not a solve's 2 R x R) and the rhs, B^-1's column m:
     * 6.3 k multiply-adds instead of 10.4 k on biped3d (R = 11, n = 30) */
    for (r = 0; r < R; ++r)
        for (k = 0; k < R; ++k) T_(r, n + k) = (r == k) ? 1 : 0;
    feasctrl_lu_solve_t_multi_sized(R, w->B, w->piv, &T_(0, n), R, LP_STRIDE);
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
