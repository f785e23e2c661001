/*
 * Small dense linear algebra, column-major (A[i + j*n] is row i, column j),
 * as CasADi emits matrices. No allocation; every routine works in place.
 */
#ifndef FEASCTRL_LINALG_H
#define FEASCTRL_LINALG_H

#include "feasctrl_real.h"

/* P A = L U with partial (row) pivoting, in place; piv[k] is the row swapped
 * with row k at step k. Returns min|U_kk| / max|U_kk| (0 when a pivot is
 * exactly zero, and then the factors must not be used). */
feasctrl_real feasctrl_lu_factor(int n, feasctrl_real *A, int *piv);

/* Solve A x = b with the factors of feasctrl_lu_factor; b is overwritten by x. */
void feasctrl_lu_solve(int n, const feasctrl_real *LU, const int *piv, feasctrl_real *b);

/* Solve A' x = b with the factors of A; b is overwritten by x. */
void feasctrl_lu_solve_t(int n, const feasctrl_real *LU, const int *piv, feasctrl_real *b);
/* The same for nrhs right sides at once: B row-major n x nrhs with row stride ld >= nrhs (B[k * ld + r]
 * is entry k of the r-th), overwritten by the solutions; every column's result is feasctrl_lu_solve_t's
 * bit for bit. */
void feasctrl_lu_solve_t_multi(int n, const feasctrl_real *LU, const int *piv, feasctrl_real *B, int nrhs, int ld);

/* A = L L' for symmetric positive definite A, L written over the lower
 * triangle. Returns 0, or -1 when a pivot is not positive. */
int feasctrl_chol_factor(int n, feasctrl_real *A);

/* Solve A x = b with the Cholesky factor L; b is overwritten by x. */
void feasctrl_chol_solve(int n, const feasctrl_real *L, feasctrl_real *b);
/* The same for nrhs right sides at once, laid out as feasctrl_lu_solve_t_multi's B; every column's
 * result is feasctrl_chol_solve's bit for bit. */
void feasctrl_chol_solve_multi(int n, const feasctrl_real *L, feasctrl_real *B, int nrhs, int ld);

/* Householder QR of the m x n (m >= n) column-major A in place: R in the
 * upper triangle, the reflectors' vectors below it, their scalars in tau (n).
 * Returns min |R_kk| / max column norm of A (0 for a rank-deficient A). */
feasctrl_real feasctrl_qr_factor(int m, int n, feasctrl_real *A, feasctrl_real *tau);

/* y = Q' y or y = Q y (y has m entries) with the factors of feasctrl_qr_factor. */
void feasctrl_qr_apply_qt(int m, int n, const feasctrl_real *QR, const feasctrl_real *tau, feasctrl_real *y);
void feasctrl_qr_apply_q(int m, int n, const feasctrl_real *QR, const feasctrl_real *tau, feasctrl_real *y);

/* Solve R x = b or R' x = b with the n x n upper triangle R of a QR stored
 * with leading dimension ld; b is overwritten by x. */
void feasctrl_tri_solve_r(int n, int ld, const feasctrl_real *R, feasctrl_real *b);
void feasctrl_tri_solve_rt(int n, int ld, const feasctrl_real *R, feasctrl_real *b);

/* True when every one of the n values is finite. Inline: most of a tick's ~130 calls check a
 * single row or value, where a call cost as much as the test. */
static inline int feasctrl_all_finite(int n, const feasctrl_real *v) {
    /* v - v is 0 for finite v and NaN for NaN or Inf, without libm. Summed, not tested entry by
     * entry: nearly every call finds every entry finite, and two sums without a branch are a few
     * instructions per entry where a test and branch per entry were seven (-O3 packs them). */
    feasctrl_real s0 = 0, s1 = 0;
    int i;
    for (i = 0; i + 1 < n; i += 2) {
        s0 += v[i] - v[i];
        s1 += v[i + 1] - v[i + 1];
    }
    if (i < n) s0 += v[i] - v[i];
    s0 += s1;
    return s0 == s0;
}

#endif /* FEASCTRL_LINALG_H */
