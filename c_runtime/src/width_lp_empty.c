/* The width LP's rows with other right sides: is their set empty? (width_lp.h, feasctrl_width_lp_empty) */
#include "width_lp_simplex.h"

#ifdef FEASCTRL_USE_FLOAT
#define LP_TOL_RATIO 1e-5f
#define CERT_TOL 1e-4f
#else
#define LP_TOL_RATIO 1e-12
#define CERT_TOL 1e-9
#endif

/* w->B = Bdual^-1 (row-major R x R), Bdual's column r the unscaled dual column of basis[r]: Gauss-Jordan
 * in place with partial pivoting (R^3 multiply-adds, against the LU's R^3 / 3 and 2 R^2 per solve: the
 * pivots below update this inverse in R^2 instead of factorising again). 0, or -1 when singular. */
static int basis_inverse(feasctrl_lp_work_t *w, int n, int m) {
    const int R = m + 1;
    feasctrl_real *M = w->B, big = 0, small = 0;
    int r, j, k, i;
    for (j = 0; j < R; ++j)
        for (r = 0; r < R; ++r) {
            M[j * R + r] = dual_col(w, n, m, w->basis[r], j, 0);
            if (absval(M[j * R + r]) > big) big = absval(M[j * R + r]);
        }
    for (k = 0; k < R; ++k) {
        int p = k;
        feasctrl_real piv;
        for (i = k + 1; i < R; ++i)
            if (absval(M[i * R + k]) > absval(M[p * R + k])) p = i;
        piv = M[p * R + k];
        if (k == 0 || absval(piv) < small) small = absval(piv);
        if (!(small > LP_TOL_RATIO * big)) return -1;
        w->piv[k] = p;
        if (p != k)
            for (j = 0; j < R; ++j) {
                feasctrl_real t = M[k * R + j];
                M[k * R + j] = M[p * R + j];
                M[p * R + j] = t;
            }
        M[k * R + k] = 1;
        for (j = 0; j < R; ++j) M[k * R + j] /= piv;
        for (i = 0; i < R; ++i) {
            feasctrl_real f = M[i * R + k];
            if (i == k || f == 0) continue;
            M[i * R + k] = 0;
            for (j = 0; j < R; ++j) M[i * R + j] -= f * M[k * R + j];
        }
    }
    for (k = R - 1; k >= 0; --k) /* the row swaps, undone as column swaps of the inverse */
        if (w->piv[k] != k)
            for (i = 0; i < R; ++i) {
                feasctrl_real t = M[i * R + k];
                M[i * R + k] = M[i * R + w->piv[k]];
                M[i * R + w->piv[k]] = t;
            }
    return feasctrl_all_finite(R * R, M) ? 0 : -1;
}

/* Basis ``from`` (R distinct structural columns) in w->basis, its inverse in w->B, when it is a
 * feasible basis of the dual (y_B >= 0 to rounding). 0, or -1. */
static int start_basis(feasctrl_lp_work_t *w, int n, int m, const int *from) {
    const int R = m + 1;
    int r, k;
    feasctrl_real ymax = 0;
    for (r = 0; r < R; ++r) {
        w->basis[r] = from[r];
        if (w->basis[r] < 0 || w->basis[r] >= n) return -1; /* an artificial column: not this method's case */
        for (k = 0; k < r; ++k)
            if (w->basis[k] == w->basis[r]) return -1;
    }
    if (basis_inverse(w, n, m) != 0) return -1;
    for (r = 0; r < R; ++r)
        if (absval(w->B[r * R + m]) > ymax) ymax = absval(w->B[r * R + m]);
    for (r = 0; r < R; ++r)
        if (w->B[r * R + m] < -LP_TOL_FEAS * (1 + ymax)) return -1;
    return 0;
}

/* The certificate at the basis' y (>= 0, clipped): y_k per row (the rows as solved, divided by their
 * scales: sum y_k = 1). It proves the set empty when b'y < 0 beyond rounding, i.e. below
 * -CERT_TOL (1 + sum y_k (|b_k| + |a_k|_1 max(1, |x_B|_inf))), x_B the basis' primal point, and
 * |A'y| within CERT_TOL of sum y_k |a_k|: for any x with A x <= b, 0 = (A'y)'x <= b'y < 0 (to
 * that rounding). Returns 1 proven, 0 not. */
static int certificate(const feasctrl_lp_work_t *w, int nr, int m, const feasctrl_real *yb, feasctrl_real xmax,
                       feasctrl_real *y) {
    const int R = m + 1;
    int r, j;
    feasctrl_real by = 0, mag = 1, res_max = 0, amag = 0;
    for (j = 0; j < nr; ++j) y[j] = 0;
    for (r = 0; r < R; ++r) y[w->basis[r]] = yb[r] > 0 ? yb[r] : 0;
    if (xmax < 1) xmax = 1;
    for (j = 0; j < nr; ++j) {
        feasctrl_real a1 = 0;
        int k;
        if (!(y[j] > 0)) continue;
        for (k = 0; k < m; ++k) a1 += absval(w->A[j * m + k]);
        by += y[j] * w->b[j];
        mag += y[j] * (absval(w->b[j]) + a1 * xmax);
        amag += y[j] * a1;
    }
    if (!(by < -CERT_TOL * mag)) return 0;
    for (j = 0; j < m; ++j) {
        feasctrl_real s = 0;
        int k;
        for (k = 0; k < nr; ++k)
            if (y[k] > 0) s += y[k] * w->A[k * m + j];
        if (absval(s) > res_max) res_max = absval(s);
    }
    return res_max <= CERT_TOL * amag ? 1 : 0;
}

/* The primal simplex on the dual (min b'y, [A 1]'y = e_m, y >= 0) from the width LP's last optimal
 * basis, in revised form with the basis' inverse: y_B its column m, the point pi = B^-T b_B, Dantzig's
 * column (the scaled reduced cost most negative), the least ratio (ties to the larger pivot), the
 * inverse updated (R = m + 1 is small, and a few pivots are the point: no tableau). A new right side
 * leaves that basis feasible (y_B does not depend on b), so its objective b'y is the set's certificate
 * candidate at once, and every pivot lowers it towards the LP's optimum max w. It stops when the
 * certificate holds (1), when the basis' point x_B satisfies every row with w = 0 or is optimal with
 * w > 0 (0), or at the cap, a singular basis or an optimum within rounding of 0 (-1: undecided).
 * Only at the tick's width LP's size, NROWS rows in NY unknowns (its caller's; any other: -1), which
 * its loops are then compiled for. */
int feasctrl_width_lp_empty(int nr_in, int m_in, const feasctrl_real *A, const feasctrl_real *b2,
                            const feasctrl_real *scales, int max_iter, feasctrl_lp_work_t *w, feasctrl_real *y,
                            int *iters) {
    const int nr = FEASCTRL_NROWS, m = FEASCTRL_NY, R = m + 1;
    int n, r, j, k, it = 0;
    /* the entering column's direction and the rows' |a_k|_1, in the tableau (scratch here) */
    feasctrl_real lower, *d = w->T, *a1 = w->T + R;
    *iters = 0;
    if (nr_in != nr || m_in != m || w->warm_n != nr || w->warm_m != m) return -1;
    n = setup_rows(nr, m, A, b2, scales, w, &lower);
    if (n != nr) return -1; /* a row dropped: not the width LP's rows */
    column_scales(w, n, m);
    for (k = 0; k < n; ++k) {
        feasctrl_real s = 0;
        for (j = 0; j < m; ++j) s += absval(w->A[k * m + j]);
        a1[k] = s;
    }
    if (start_basis(w, n, m, w->warm_basis) != 0) return -1;
    for (;;) {
        int enter = -1, leave = -1, holds = 1;
        feasctrl_real ymax = 0, xmax = 0, dmin, theta = 0, big = 0, obj = 0;
        const feasctrl_real *Bi = w->B;
        for (r = 0; r < R; ++r) {
            w->obj[r] = Bi[r * R + m]; /* y_B = B^-1 e_m */
            if (absval(w->obj[r]) > ymax) ymax = absval(w->obj[r]);
        }
        for (r = 0; r < R; ++r) {
            if (w->obj[r] < -LP_TOL_FEAS * (1 + ymax)) return -1; /* not a feasible basis of the dual */
            obj += (w->obj[r] > 0 ? w->obj[r] : 0) * w->b[w->basis[r]];
        }
        /* the basis' primal point (x_B, w_B) = B^-T b_B */
        for (j = 0; j < R; ++j) {
            feasctrl_real s = 0;
            for (r = 0; r < R; ++r) s += Bi[r * R + j] * w->b[w->basis[r]];
            w->pi[j] = s;
        }
        if (!feasctrl_all_finite(R, w->pi)) return -1;
        for (j = 0; j < m; ++j)
            if (absval(w->pi[j]) > xmax) xmax = absval(w->pi[j]);
        if (obj < 0 && certificate(w, nr, m, w->obj, xmax, y)) {
            *iters = it;
            return 1;
        }
        /* the scaled reduced costs scale_k (b_k - a_k x_B - w_B); a row that holds at (x_B, 0) */
        dmin = -LP_TOL_COST * (1 + absval(obj));
        for (k = 0; k < n; ++k) {
            feasctrl_real s = w->b[k];
            for (j = 0; j < m; ++j) s -= w->A[k * m + j] * w->pi[j];
            if (s < -LP_TOL_CHECK * (1 + absval(w->b[k]) + a1[k] * xmax)) holds = 0;
            s = (s - w->pi[m]) * w->scale[k];
            if (s < dmin) { dmin = s; enter = k; }
        }
        *iters = it;
        if (holds) return 0; /* x_B is in the set */
        if (enter < 0) return w->pi[m] > CERT_TOL * (1 + absval(w->pi[m])) ? 0 : -1; /* optimal */
        if (it >= max_iter) return -1;
        /* d = B^-1 [a_enter; 1], then the ratio test on y_B */
        for (r = 0; r < R; ++r) {
            feasctrl_real s = Bi[r * R + m];
            for (j = 0; j < m; ++j) s += Bi[r * R + j] * w->A[enter * m + j];
            d[r] = s;
        }
        for (r = 0; r < R; ++r) {
            if (d[r] > LP_TOL_PIVOT) {
                feasctrl_real yr = w->obj[r] > 0 ? w->obj[r] : 0, ratio = yr / d[r];
                if (leave < 0 || ratio < theta - LP_TOL_FEAS || (ratio <= theta + LP_TOL_FEAS && d[r] > big)) {
                    if (leave < 0 || ratio < theta) theta = ratio;
                    big = d[r];
                    leave = r;
                }
            }
        }
        if (leave < 0) return -1; /* an unbounded dual: cannot happen (w -> -inf is always feasible) */
        /* the inverse's update: row leave over d_leave, d_r times it off the others */
        {
            feasctrl_real *Bw = w->B, p = d[leave];
            for (j = 0; j < R; ++j) Bw[leave * R + j] /= p;
            for (r = 0; r < R; ++r) {
                feasctrl_real f = d[r];
                if (r == leave || f == 0) continue;
                for (j = 0; j < R; ++j) Bw[r * R + j] -= f * Bw[leave * R + j];
            }
        }
        w->basis[leave] = enter;
        ++it;
    }
}
