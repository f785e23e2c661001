#include "linalg.h"
#include "linalg_sized.h"

#include <math.h>

#ifdef FEASCTRL_USE_FLOAT
#define FEASCTRL_SQRT sqrtf
#else
#define FEASCTRL_SQRT sqrt
#endif

static feasctrl_real absval(feasctrl_real v) { return v < 0 ? -v : v; }

/* The LU and Cholesky routines: linalg_sized.h's bodies at run-time sizes. */
feasctrl_real feasctrl_lu_factor(int n, feasctrl_real *A, int *piv) { return feasctrl_lu_factor_sized(n, A, piv); }

void feasctrl_lu_solve(int n, const feasctrl_real *LU, const int *piv, feasctrl_real *b) {
    feasctrl_lu_solve_sized(n, LU, piv, b);
}

void feasctrl_lu_solve_t_multi(int n, const feasctrl_real *LU, const int *piv, feasctrl_real *B, int nrhs, int ld) {
    feasctrl_lu_solve_t_multi_sized(n, LU, piv, B, nrhs, ld);
}

void feasctrl_lu_solve_t(int n, const feasctrl_real *LU, const int *piv, feasctrl_real *b) {
    feasctrl_lu_solve_t_sized(n, LU, piv, b);
}

int feasctrl_chol_factor(int n, feasctrl_real *A) { return feasctrl_chol_factor_sized(n, A); }

void feasctrl_chol_solve(int n, const feasctrl_real *L, feasctrl_real *b) { feasctrl_chol_solve_sized(n, L, b); }

void feasctrl_chol_solve_multi(int n, const feasctrl_real *L, feasctrl_real *B, int nrhs, int ld) {
    feasctrl_chol_solve_multi_sized(n, L, B, nrhs, ld);
}

feasctrl_real feasctrl_qr_factor(int m, int n, feasctrl_real *A, feasctrl_real *tau) {
    int i, j, k;
    feasctrl_real cmax = 0, rmin = 0;
    for (j = 0; j < n; ++j) {
        feasctrl_real s = 0;
        for (i = 0; i < m; ++i) s += A[i + j * m] * A[i + j * m];
        if (s > cmax) cmax = s;
    }
    cmax = FEASCTRL_SQRT(cmax);
    for (k = 0; k < n; ++k) {
        feasctrl_real norm = 0, alpha, v0;
        for (i = k; i < m; ++i) norm += A[i + k * m] * A[i + k * m];
        norm = FEASCTRL_SQRT(norm);
        if (norm == 0) {
            tau[k] = 0;
            rmin = 0;
            continue;
        }
        /* H = I - tau v v', v = (1, A[k+1:, k] / v0), chosen so H x = alpha e_1. */
        alpha = A[k + k * m] > 0 ? -norm : norm;
        v0 = A[k + k * m] - alpha;
        for (i = k + 1; i < m; ++i) A[i + k * m] /= v0;
        tau[k] = -v0 / alpha;
        A[k + k * m] = alpha;
        for (j = k + 1; j < n; ++j) {
            feasctrl_real s = A[k + j * m];
            for (i = k + 1; i < m; ++i) s += A[i + k * m] * A[i + j * m];
            s *= tau[k];
            A[k + j * m] -= s;
            for (i = k + 1; i < m; ++i) A[i + j * m] -= s * A[i + k * m];
        }
        if (k == 0 || absval(alpha) < rmin) rmin = absval(alpha);
    }
    return cmax > 0 ? rmin / cmax : 0;
}

void feasctrl_qr_apply_qt(int m, int n, const feasctrl_real *QR, const feasctrl_real *tau, feasctrl_real *y) {
    feasctrl_qr_apply_qt_sized(m, n, QR, tau, y);
}

void feasctrl_qr_apply_q(int m, int n, const feasctrl_real *QR, const feasctrl_real *tau, feasctrl_real *y) {
    feasctrl_qr_apply_q_sized(m, n, QR, tau, y);
}

void feasctrl_tri_solve_r(int n, int ld, const feasctrl_real *R, feasctrl_real *b) {
    feasctrl_tri_solve_r_sized(n, ld, R, b);
}

void feasctrl_tri_solve_rt(int n, int ld, const feasctrl_real *R, feasctrl_real *b) {
    feasctrl_tri_solve_rt_sized(n, ld, R, b);
}
