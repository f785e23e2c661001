/*
 * The bodies of linalg.c's LU, Cholesky and QR routines, static inline, for the tick's call sites
 * whose sizes are compile-time constants (NQ, NY + 1, NU, NZMP, the tick QP's NZ): there the
 * compiler specialises them (loops unrolled, vectorised without remainder loops or overlap
 * checks), which linalg.c's functions, whose sizes arrive at run time, cannot be. Each is
 * linalg.h's function of the same name without "_sized", operation for operation in the same
 * order (linalg.c's functions are these bodies), so the results are bit for bit the same: ISO C's
 * floating point, no contraction and no reassociation (a reduction is never vectorised); only
 * the independent entries of a multi-right-side update run side by side. On biped3d's bench
 * states the LU and Cholesky calls alone took 10 k x86 instructions off a median tick of 111 k
 * (Cortex-M7, -O2, no vector unit: all of the tick's specialisations together -5 %).
 */
#ifndef FEASCTRL_LINALG_SIZED_H
#define FEASCTRL_LINALG_SIZED_H

#include "linalg.h"

#ifdef FEASCTRL_USE_FLOAT
#define FEASCTRL_SIZED_SQRT sqrtf
#else
#define FEASCTRL_SIZED_SQRT sqrt
#endif

#include <math.h>

/* FEASCTRL_SIZED_UNROLL before a loop of these bodies: fully unrolled where its trip count is a
 * compile-time constant. GCC does not unroll the triangular loops by itself (the outer loop's body is
 * too large for its complete peeling, so the inner trip counts stay variables), and at n = 6-7 the
 * loop overhead is most of an LU's instructions. Only in a translation unit that defines
 * FEASCTRL_SIZED_FIXED before including this header (one that calls these bodies at constant sizes
 * only): linalg.c's run-time-size bodies stay as they were. Unrolling changes no floating-point
 * operation and no order. GCC >= 8 and clang read "GCC unroll"; other compilers get nothing. */
#if defined(FEASCTRL_SIZED_FIXED) && defined(__GNUC__) && (__GNUC__ >= 8 || defined(__clang__))
#define FEASCTRL_SIZED_UNROLL _Pragma("GCC unroll 16")
#else
#define FEASCTRL_SIZED_UNROLL
#endif

static inline feasctrl_real feasctrl_sized_abs(feasctrl_real v) { return v < 0 ? -v : v; }

/* y_i -= x_i a over len entries, y and x never overlapping (restrict: no run-time overlap test and no
 * scalar fall-back loop; the same operations in the same order): a column of the LU's update, a
 * substitution's step, a reflector's update, a row of a multi-right-side solve. */
static inline void feasctrl_lu_col_update_sized(int len, feasctrl_real *restrict y, const feasctrl_real *restrict x,
                                                feasctrl_real a) {
    int i;
    FEASCTRL_SIZED_UNROLL
    for (i = 0; i < len; ++i) y[i] -= x[i] * a;
}

static inline feasctrl_real feasctrl_lu_factor_sized(int n, feasctrl_real *A, int *piv) {
    feasctrl_real pmin = 0, pmax = 0;
    int i, j, k;
    FEASCTRL_SIZED_UNROLL
    for (k = 0; k < n; ++k) {
        int p = k;
        feasctrl_real *ck = A + k * n, best = feasctrl_sized_abs(ck[k]), d;
        FEASCTRL_SIZED_UNROLL
        for (i = k + 1; i < n; ++i) {
            feasctrl_real v = feasctrl_sized_abs(ck[i]);
            if (v > best) { best = v; p = i; }
        }
        piv[k] = p;
        if (p != k) {
            FEASCTRL_SIZED_UNROLL
            for (j = 0; j < n; ++j) {
                feasctrl_real t = A[k + j * n];
                A[k + j * n] = A[p + j * n];
                A[p + j * n] = t;
            }
        }
        if (k == 0 || best < pmin) pmin = best;
        if (best > pmax) pmax = best;
        if (best == 0) continue;  /* singular: reported through the ratio */
        d = ck[k];
        FEASCTRL_SIZED_UNROLL
        for (i = k + 1; i < n; ++i) ck[i] /= d;
        FEASCTRL_SIZED_UNROLL
        for (j = k + 1; j < n; ++j) {
            feasctrl_real *cj = A + j * n, akj = cj[k];
            if (akj == 0) continue;
            feasctrl_lu_col_update_sized(n - k - 1, cj + k + 1, ck + k + 1, akj);
        }
    }
    return pmax > 0 ? pmin / pmax : 0;
}

static inline void feasctrl_lu_solve_sized(int n, const feasctrl_real *LU, const int *piv, feasctrl_real *b) {
    int k;
    FEASCTRL_SIZED_UNROLL
    for (k = 0; k < n; ++k) {
        if (piv[k] != k) { feasctrl_real t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }
    }
    FEASCTRL_SIZED_UNROLL
    for (k = 0; k < n; ++k) feasctrl_lu_col_update_sized(n - k - 1, b + k + 1, LU + k + 1 + k * n, b[k]);
    FEASCTRL_SIZED_UNROLL
    for (k = n - 1; k >= 0; --k) {
        b[k] /= LU[k + k * n];
        feasctrl_lu_col_update_sized(k, b, LU + k * n, b[k]);
    }
}

static inline void feasctrl_lu_solve_t_multi_sized(int n, const feasctrl_real *LU, const int *piv, feasctrl_real *B,
                                                   int nrhs, int ld) {
    int i, k, r;
    /* feasctrl_lu_solve_t's operations on every column of B in the same order, the columns innermost
     * (independent, so a compiler can do several at once; the results are the single solves' bit for bit).
     * Not the single solve's body: with nrhs = 1 it costs 2-3 % more per tick than the single solve's
     * running sum in a register (measured on both robots' bench samples). */
    FEASCTRL_SIZED_UNROLL
    for (k = 0; k < n; ++k) {
        feasctrl_real *bk = B + k * ld;
        FEASCTRL_SIZED_UNROLL
        for (i = 0; i < k; ++i) {
            const feasctrl_real l = LU[i + k * n], *bi = B + i * ld;
            feasctrl_lu_col_update_sized(nrhs, bk, bi, l); /* rows k != i of B */
        }
        FEASCTRL_SIZED_UNROLL
        for (r = 0; r < nrhs; ++r) bk[r] /= LU[k + k * n];
    }
    FEASCTRL_SIZED_UNROLL
    for (k = n - 1; k >= 0; --k) {
        feasctrl_real *bk = B + k * ld;
        FEASCTRL_SIZED_UNROLL
        for (i = k + 1; i < n; ++i) {
            const feasctrl_real l = LU[i + k * n], *bi = B + i * ld;
            feasctrl_lu_col_update_sized(nrhs, bk, bi, l); /* rows k != i of B */
        }
    }
    FEASCTRL_SIZED_UNROLL
    for (k = n - 1; k >= 0; --k) {
        if (piv[k] != k) {
            feasctrl_real *bk = B + k * ld, *bp = B + piv[k] * ld;
            FEASCTRL_SIZED_UNROLL
            for (r = 0; r < nrhs; ++r) {
                feasctrl_real t = bk[r];
                bk[r] = bp[r];
                bp[r] = t;
            }
        }
    }
}

static inline void feasctrl_lu_solve_t_sized(int n, const feasctrl_real *LU, const int *piv, feasctrl_real *b) {
    int i, k;
    /* A' = U' L' P: solve U' z = b, then L' w = z, then x = P' w. */
    FEASCTRL_SIZED_UNROLL
    for (k = 0; k < n; ++k) {
        feasctrl_real s = b[k];
        FEASCTRL_SIZED_UNROLL
        for (i = 0; i < k; ++i) s -= LU[i + k * n] * b[i];
        b[k] = s / LU[k + k * n];
    }
    FEASCTRL_SIZED_UNROLL
    for (k = n - 1; k >= 0; --k) {
        feasctrl_real s = b[k];
        FEASCTRL_SIZED_UNROLL
        for (i = k + 1; i < n; ++i) s -= LU[i + k * n] * b[i];
        b[k] = s;
    }
    FEASCTRL_SIZED_UNROLL
    for (k = n - 1; k >= 0; --k) {
        if (piv[k] != k) { feasctrl_real t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }
    }
}

static inline int feasctrl_chol_factor_sized(int n, feasctrl_real *A) {
    int i, j, k;
    FEASCTRL_SIZED_UNROLL
    for (j = 0; j < n; ++j) {
        feasctrl_real d = A[j + j * n];
        FEASCTRL_SIZED_UNROLL
        for (k = 0; k < j; ++k) d -= A[j + k * n] * A[j + k * n];
        if (!(d > 0)) return -1;
        d = FEASCTRL_SIZED_SQRT(d);
        A[j + j * n] = d;
        FEASCTRL_SIZED_UNROLL
        for (i = j + 1; i < n; ++i) {
            feasctrl_real s = A[i + j * n];
            FEASCTRL_SIZED_UNROLL
            for (k = 0; k < j; ++k) s -= A[i + k * n] * A[j + k * n];
            A[i + j * n] = s / d;
        }
    }
    return 0;
}

static inline void feasctrl_chol_solve_sized(int n, const feasctrl_real *L, feasctrl_real *b) {
    int i, k;
    FEASCTRL_SIZED_UNROLL
    for (k = 0; k < n; ++k) {
        feasctrl_real s = b[k];
        FEASCTRL_SIZED_UNROLL
        for (i = 0; i < k; ++i) s -= L[k + i * n] * b[i];
        b[k] = s / L[k + k * n];
    }
    FEASCTRL_SIZED_UNROLL
    for (k = n - 1; k >= 0; --k) {
        feasctrl_real s = b[k];
        FEASCTRL_SIZED_UNROLL
        for (i = k + 1; i < n; ++i) s -= L[i + k * n] * b[i];
        b[k] = s / L[k + k * n];
    }
}

static inline void feasctrl_chol_solve_multi_sized(int n, const feasctrl_real *L, feasctrl_real *B, int nrhs, int ld) {
    int i, k, r;
    /* feasctrl_chol_solve's operations on every column in the same order, the columns innermost (as in
     * feasctrl_lu_solve_t_multi). */
    FEASCTRL_SIZED_UNROLL
    for (k = 0; k < n; ++k) {
        feasctrl_real *bk = B + k * ld;
        FEASCTRL_SIZED_UNROLL
        for (i = 0; i < k; ++i) {
            const feasctrl_real l = L[k + i * n], *bi = B + i * ld;
            feasctrl_lu_col_update_sized(nrhs, bk, bi, l); /* rows k != i of B */
        }
        FEASCTRL_SIZED_UNROLL
        for (r = 0; r < nrhs; ++r) bk[r] /= L[k + k * n];
    }
    FEASCTRL_SIZED_UNROLL
    for (k = n - 1; k >= 0; --k) {
        feasctrl_real *bk = B + k * ld;
        FEASCTRL_SIZED_UNROLL
        for (i = k + 1; i < n; ++i) {
            const feasctrl_real l = L[i + k * n], *bi = B + i * ld;
            feasctrl_lu_col_update_sized(nrhs, bk, bi, l); /* rows k != i of B */
        }
        FEASCTRL_SIZED_UNROLL
        for (r = 0; r < nrhs; ++r) bk[r] /= L[k + k * n];
    }
}

/* The QR's reflectors and triangle (feasctrl_qr_factor's factors), for the active-set method at the
 * tick QP's size. */
static inline void feasctrl_qr_reflect_sized(int m, int k, const feasctrl_real *QR, feasctrl_real tau,
                                             feasctrl_real *y) {
    int i;
    feasctrl_real s = y[k];
    for (i = k + 1; i < m; ++i) s += QR[i + k * m] * y[i];
    s *= tau;
    y[k] -= s;
    /* y[i] -= s QR_ik (x a and a x are the same product); y is never the reflector's column */
    feasctrl_lu_col_update_sized(m - k - 1, y + k + 1, QR + k + 1 + k * m, s);
}

static inline void feasctrl_qr_apply_qt_sized(int m, int n, const feasctrl_real *QR, const feasctrl_real *tau,
                                              feasctrl_real *y) {
    int k;
    for (k = 0; k < n; ++k) feasctrl_qr_reflect_sized(m, k, QR, tau[k], y);
}

static inline void feasctrl_qr_apply_q_sized(int m, int n, const feasctrl_real *QR, const feasctrl_real *tau,
                                             feasctrl_real *y) {
    int k;
    for (k = n - 1; k >= 0; --k) feasctrl_qr_reflect_sized(m, k, QR, tau[k], y);
}

static inline void feasctrl_tri_solve_r_sized(int n, int ld, const feasctrl_real *R, feasctrl_real *b) {
    int i, k;
    for (k = n - 1; k >= 0; --k) {
        feasctrl_real s = b[k];
        for (i = k + 1; i < n; ++i) s -= R[k + i * ld] * b[i];
        b[k] = s / R[k + k * ld];
    }
}

static inline void feasctrl_tri_solve_rt_sized(int n, int ld, const feasctrl_real *R, feasctrl_real *b) {
    int i, k;
    for (k = 0; k < n; ++k) {
        feasctrl_real s = b[k];
        for (i = 0; i < k; ++i) s -= R[i + k * ld] * b[i];
        b[k] = s / R[k + k * ld];
    }
}

#endif /* FEASCTRL_LINALG_SIZED_H */
