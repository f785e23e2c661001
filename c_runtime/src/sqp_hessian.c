/*
 * The SQP's dense kernels (sqp.c): the choice of a positive definite Hessian and its Cholesky factor, one
 * candidate factorisation per call, so that the anytime reset can spend one phase on each (sqp.h), and the
 * subproblem's unit form. Each kernel does its linalg.c / qp_refine.c counterpart's operations in the same
 * order, so the iterates are the same bits.
 */
#include "sqp.h"

#include <math.h>
#include <string.h>


#define NZ FEASCTRL_SQP_NZ
#define R_(v) ((feasctrl_real)(v))
#define AUX_SHIFTS 12 /* shifts of the auxiliary block tried: up to 1e3 (1 + dmax) */

/* Float only: the curvature the convexified Hessian gives the margin w (z's last variable), at least
 * FEASCTRL_SQP_MARGIN_CURV (1 + dmax). Its own is 0 (w enters the rows linearly and the CLF row's (e, w)
 * cross term is left out), so the shift 1e-8 (1 + dmax) was w's only scale: the unit form's target row
 * omega - w <= 0 had a norm of 5e3 against ~1 for the others, and the float active-set method left w
 * 1.1e-5 short of the target at biped3d's first reset (double: to 1e-16), the SQP's own noise 4e-5 in w
 * (z' - v to float's resolution over L_ww = 1.8e-4). The subproblem's Hessian is any definite one: the
 * SQP's fixed point does not depend on it, only its path. Off (0) in double: its bits are unchanged. */
#ifndef FEASCTRL_SQP_MARGIN_CURV
#ifdef FEASCTRL_USE_FLOAT
#define FEASCTRL_SQP_MARGIN_CURV 1
#else
#define FEASCTRL_SQP_MARGIN_CURV 0
#endif
#endif

#ifdef FEASCTRL_USE_FLOAT
#define SQRT_ sqrtf
#else
#define SQRT_ sqrt
#endif

static feasctrl_real absval(feasctrl_real v) { return v < 0 ? -v : v; }

/* feasctrl_chol_factor (linalg.c) of the NZ x NZ matrix in A, the same operations in the same order (each
 * entry's dot product over k ascending; ISO C: no contraction, no reassociation), so the same bits: four rows
 * of a column side by side share the load of L_jk (the anytime reset's factorisation phase on biped3d, M7:
 * 235 k -> 125 k instructions). Returns 0, or -1 where a pivot is not > 0. */
static int chol_nz(feasctrl_real *A) {
    int i, j, k;
    for (j = 0; j < NZ; ++j) {
        feasctrl_real d = A[j + j * NZ];
        for (k = 0; k < j; ++k) d -= A[j + k * NZ] * A[j + k * NZ];
        if (!(d > 0)) return -1;
        d = SQRT_(d);
        A[j + j * NZ] = d;
        for (i = j + 1; i + 3 < NZ; i += 4) {
            feasctrl_real s0 = A[i + j * NZ], s1 = A[i + 1 + j * NZ], s2 = A[i + 2 + j * NZ], s3 = A[i + 3 + j * NZ];
            for (k = 0; k < j; ++k) {
                const feasctrl_real *a = A + i + k * NZ, l = A[j + k * NZ];
                s0 -= a[0] * l;
                s1 -= a[1] * l;
                s2 -= a[2] * l;
                s3 -= a[3] * l;
            }
            A[i + j * NZ] = s0 / d;
            A[i + 1 + j * NZ] = s1 / d;
            A[i + 2 + j * NZ] = s2 / d;
            A[i + 3 + j * NZ] = s3 / d;
        }
        for (; i < NZ; ++i) {
            feasctrl_real s = A[i + j * NZ];
            for (k = 0; k < j; ++k) s -= A[i + k * NZ] * A[j + k * NZ];
            A[i + j * NZ] = s / d;
        }
    }
    return 0;
}

/* A candidate's diagonal, shifted, all > 0: try_factor's test, also before a candidate is copied (two
 * NZ x NZ copies: ~40 k x86 instructions) */
static int diagonal_positive(const feasctrl_real *M, feasctrl_real shift) {
    int i;
    for (i = 0; i < NZ; ++i)
        if (!(M[i + i * NZ] + shift > 0)) return 0;
    return 1;
}

/* The Cholesky factorisation of a candidate in w->H, unless a diagonal entry <= 0 (or NaN) already
 * fails it for certain (*tried stays 0; the next candidate overwrites w->H, so the iterates are the
 * same; biped3d's exact Hessian has a zero v block). Returns 1 when w->H holds the factor. */
static int try_factor(feasctrl_real *H, int *tried) {
    if (!diagonal_positive(H, 0)) return 0;
    *tried = 1;
    return chol_nz(H) == 0;
}

/* The Hessian the subproblem uses, factorised in w->H: the exact one when it is positive definite;
 * else (reset_input "free" only) the exact one shifted on the auxiliary variables only (z from
 * FEASCTRL_SQP_NTRAJ on: the law's input v and the margin w, which the cost does not price and the
 * CLF row couples to alpha* bilinearly, so the exact v block is 0), by the least 1e-8 (1 + dmax) 10^k
 * that makes it definite; else the convexified one, shifted until it is. One candidate per call, at
 * most one Cholesky factorisation (choose_hessian_step calls again for the ones ruled out without):
 * returns 0 when w->H holds the factor, 1 when the next call must try the next candidate, -1 when
 * none is definite. w->run: hstage 0 the exact one, 1 shifted on the auxiliary block, 2 the
 * convexified one; hk the shift's index. */
static int hessian_candidate(feasctrl_sqp_work_t *w, feasctrl_real *Huse, int *tried) {
    feasctrl_sqp_run_t *r = &w->run;
    int i;
    if (r->hstage == 0) {
        feasctrl_real dmax = 0;
        /* Huse keeps the exact Hessian: the model's when it is definite, the shifted candidates' base */
        int keep = diagonal_positive(w->H, 0) || (FEASCTRL_QCQP_FREE_INPUT && AUX_SHIFTS > 0);
        if (keep) memcpy(Huse, w->H, sizeof(w->H));
        for (i = 0; i < NZ; ++i)
            if (absval(w->H[i + i * NZ]) > dmax) dmax = absval(w->H[i + i * NZ]);
        if (try_factor(w->H, tried)) return 0;
        r->hk = 0;
        r->hshift = R_(1e-8) * (1 + dmax);
        r->hstage = FEASCTRL_QCQP_FREE_INPUT && AUX_SHIFTS > 0 ? 1 : 2;
        r->hdmax = -1; /* stage 2 not entered yet */
        return 1;
    }
    if (r->hstage == 1 && r->hk >= 0 && r->hk < AUX_SHIFTS) {
        feasctrl_real shift = r->hshift;
        for (i = FEASCTRL_SQP_NTRAJ; i < NZ; ++i) Huse[i + i * NZ] += r->hk == 0 ? shift : shift - shift / 10;
        memcpy(w->H, Huse, sizeof(w->H));
        if (try_factor(w->H, tried)) return 0;
        ++r->hk;
        r->hshift = shift * 10;
        if (r->hk >= AUX_SHIFTS) r->hstage = 2;
        return 1;
    }
    if (r->hstage == 2) {
        feasctrl_real shift;
        if (r->hdmax < 0) {
            feasctrl_real dmax = 0;
            for (i = 0; i < NZ; ++i)
                if (absval(w->Hc[i + i * NZ]) > dmax) dmax = absval(w->Hc[i + i * NZ]);
            r->hdmax = dmax;
            r->hshift = 0;
            if (FEASCTRL_SQP_MARGIN_CURV > 0 && w->Hc[NZ * NZ - 1] < R_(FEASCTRL_SQP_MARGIN_CURV) * (1 + dmax))
                w->Hc[NZ * NZ - 1] = R_(FEASCTRL_SQP_MARGIN_CURV) * (1 + dmax);
            r->hk = 0;
        }
        if (r->hk < 0 || r->hk >= 20) return -1;
        shift = r->hshift;
        if (diagonal_positive(w->Hc, shift)) {
            memcpy(Huse, w->Hc, sizeof(w->Hc));
            for (i = 0; i < NZ; ++i) Huse[i + i * NZ] += shift;
            memcpy(w->H, Huse, sizeof(w->H));
            if (try_factor(w->H, tried)) return 0;
        }
        r->hshift = shift == 0 ? R_(1e-8) * (1 + r->hdmax) : 10 * shift;
        return ++r->hk >= 20 ? -1 : 1;
    }
    return -1; /* out of range: the state was overwritten */
}

/* The candidates in order until one is factorised (a phase) or none is left; those whose diagonal
 * rules them out cost no phase. */
int feasctrl_i_sqp_hessian_step(feasctrl_sqp_work_t *w, feasctrl_real *Huse) {
    for (;;) {
        int tried = 0, h = hessian_candidate(w, Huse, &tried);
        if (h != 1 || tried) return h;
    }
}

#ifdef FEASCTRL_USE_FLOAT
#define BOUND_INF_ 1e15f
#else
#define BOUND_INF_ 1e20
#endif

/* feasctrl_qp_unit_rows (qp_refine.c) for the SQP's NZ, in place (C = A), the same operations in the same
 * order per row: four rows side by side share the loads of L (the form's first share was 166 k of the M7's
 * instructions on biped3d). */
void feasctrl_i_sqp_unit_rows(int i0, int i1, const feasctrl_real *L, const feasctrl_real *v, feasctrl_real *A,
                              const feasctrl_real *l, const feasctrl_real *u, feasctrl_real *lt, feasctrl_real *ut) {
    int i, j, k, r;
    for (i = i0; i < i1; i += 4) {
        feasctrl_real *c0, *c1, *c2, *c3, cv[4] = {0, 0, 0, 0};
        if (i + 4 > i1) {
            /* the last rows one at a time */
            for (; i < i1; ++i) {
                feasctrl_real *c = A + i * NZ, s0 = 0;
                for (k = 0; k < NZ; ++k) {
                    feasctrl_real s = c[k];
                    for (j = 0; j < k; ++j) s -= L[k + j * NZ] * c[j];
                    c[k] = s / L[k + k * NZ];
                    s0 += c[k] * v[k];
                }
                lt[i] = l[i] > -BOUND_INF_ ? l[i] + s0 : l[i];
                ut[i] = u[i] < BOUND_INF_ ? u[i] + s0 : u[i];
            }
            break;
        }
        c0 = A + i * NZ;
        c1 = c0 + NZ;
        c2 = c1 + NZ;
        c3 = c2 + NZ;
        for (k = 0; k < NZ; ++k) {
            feasctrl_real s0 = c0[k], s1 = c1[k], s2 = c2[k], s3 = c3[k], dk = L[k + k * NZ];
            for (j = 0; j < k; ++j) {
                const feasctrl_real lk = L[k + j * NZ];
                s0 -= lk * c0[j];
                s1 -= lk * c1[j];
                s2 -= lk * c2[j];
                s3 -= lk * c3[j];
            }
            c0[k] = s0 / dk;
            c1[k] = s1 / dk;
            c2[k] = s2 / dk;
            c3[k] = s3 / dk;
            cv[0] += c0[k] * v[k];
            cv[1] += c1[k] * v[k];
            cv[2] += c2[k] * v[k];
            cv[3] += c3[k] * v[k];
        }
        for (r = 0; r < 4; ++r) {
            lt[i + r] = l[i + r] > -BOUND_INF_ ? l[i + r] + cv[r] : l[i + r];
            ut[i + r] = u[i + r] < BOUND_INF_ ? u[i + r] + cv[r] : u[i + r];
        }
    }
}
