/* The width LP (width_lp.h): the cold two-phase solve. */
#include "width_lp_simplex.h"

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
    column_scales(w, n, m);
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
