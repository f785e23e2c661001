#include "qp_refine.h"

#include <math.h>
#include <stddef.h>

#include "linalg.h"
#include "linalg_sized.h"

#ifdef FEASCTRL_USE_FLOAT
#define TOL 1e-6f
#define DEP_TOL 1e-5f   /* independence: sine of the angle between a normal and the others' span */
#define BOUND_INF 1e15f
#define RSQRT sqrtf
#else
#define TOL 1e-12
#define DEP_TOL 1e-10   /* independence: sine of the angle between a normal and the others' span */
#define BOUND_INF 1e20
#define RSQRT sqrt
#endif

/* With one-sided normals n_s = +-C_i, the active ones B = [n_a] (nz x na) are
 * kept as B = Q R: the equality-constrained solution is z = Q_1 R^-T beta_A,
 * lam = -R^-1 R^-T beta_A, and the GI step directions come from Q without
 * forming B'B (whose squared condition number loses the digits that large
 * multipliers need). */

static feasctrl_real absval(feasctrl_real v) { return v < 0 ? -v : v; }

static feasctrl_real sgn(int s) { return (s & 1) ? -1 : 1; }

static feasctrl_real side_bound(int s, const feasctrl_real *l, const feasctrl_real *u) {
    return (s & 1) ? -l[s / 2] : u[s / 2];
}

static int side_exists(int s, const feasctrl_real *l, const feasctrl_real *u) {
    return (s & 1) ? l[s / 2] > -BOUND_INF : u[s / 2] < BOUND_INF;
}

/* n_s' z for the unscaled z */
static feasctrl_real side_value(int nz, const feasctrl_real *C, int s, const feasctrl_real *z) {
    const feasctrl_real *c = C + (s / 2) * nz;
    feasctrl_real d = 0;
    int j;
    for (j = 0; j < nz; ++j) d += c[j] * z[j];
    return sgn(s) * d;
}

/* The independence test of the active normals' QR. In the float build: every normal's own sine
 * against the span of those before it, |R_aa| / |n_a| > DEP_TOL (FEASCTRL_QP_RELATIVE_DEP). The double
 * build keeps min |R_aa| over the largest normal's norm (its results bit for bit), which is not
 * that sine when the normals' norms differ: the tick QP's unit form has the CLF row (~90) and
 * the fixed relaxation rows (1e-4: 1 / sqrt(1e8)) active together, orthogonal, and their ratio
 * 1.1e-6 is below float's DEP_TOL (1e-5): "dependent", the active-set method gave up and OSQP
 * ran, on 74 of biped3d's 499 plain ticks. */
#ifndef FEASCTRL_QP_RELATIVE_DEP
#ifdef FEASCTRL_USE_FLOAT
#define FEASCTRL_QP_RELATIVE_DEP 1
#else
#define FEASCTRL_QP_RELATIVE_DEP 0
#endif
#endif

/* nn2[i]: the squared norm of row i of C, sum_j C_ij C_ij (row_norm sums it once per call), which is a normal's
 * (-C_ij)(-C_ij) summed as well, bit for bit. */
static int independent(const feasctrl_real *nn2, int nz, const feasctrl_refine_work_t *w) {
    feasctrl_real cmax = 0, rmin = 0;
    int a;
    for (a = 0; a < w->na; ++a) {
        feasctrl_real sq = nn2[w->act[a] / 2], r = absval(w->QR[a + a * nz]);
        if (FEASCTRL_QP_RELATIVE_DEP) {
            if (!(r > DEP_TOL * RSQRT(sq))) return 0;
            continue;
        }
        if (sq > cmax) cmax = sq;
        if (a == 0 || r < rmin) rmin = r;
    }
    if (FEASCTRL_QP_RELATIVE_DEP) return 1;
    cmax = RSQRT(cmax);
    return (cmax > 0 ? rmin / cmax : 0) > DEP_TOL;
}

/* Column k of the active normals' QR, the columns before it factored: the normal through their
 * reflectors, then its own reflector, which is the arithmetic feasctrl_qr_factor does on that
 * column (bit for bit the same factor, at O(nz k) instead of re-factorising). ``qtn``: that normal
 * through those reflectors already (directions' Q' n_p, the same arithmetic), else NULL. */
static void factor_column(int nz, const feasctrl_real *C, feasctrl_refine_work_t *w, int k, const feasctrl_real *qtn) {
    feasctrl_real *col = w->QR + k * nz, norm = 0;
    int i, j;
    if (qtn) {
        for (j = 0; j < nz; ++j) col[j] = qtn[j];
    } else {
        const feasctrl_real *c = C + (w->act[k] / 2) * nz;
        for (j = 0; j < nz; ++j) col[j] = sgn(w->act[k]) * c[j];
        feasctrl_qr_apply_qt_sized(nz, k, w->QR, w->tau, col);
    }
    for (i = k; i < nz; ++i) norm += col[i] * col[i];
    norm = RSQRT(norm);
    if (norm == 0) {
        w->tau[k] = 0;
    } else {
        feasctrl_real alpha = col[k] > 0 ? -norm : norm, v0 = col[k] - alpha;
        for (i = k + 1; i < nz; ++i) col[i] /= v0;
        w->tau[k] = -v0 / alpha;
        col[k] = alpha;
    }
}

/* The QR of the active normals after one was appended (the last, act[na - 1]), the others'
 * factor kept (factor_column: O(nz na) instead of O(nz na^2)); the same independence test.
 * Returns 0, or -1 when dependent. */
static int append_active(int nz, const feasctrl_real *C, const feasctrl_real *nn2, feasctrl_refine_work_t *w,
                         const feasctrl_real *qtn) {
    int k = w->na - 1;
    if (w->na > nz) return -1;
    if (k < 0) return 0;
    factor_column(nz, C, w, k, qtn);
    /* feasctrl_qr_factor's ratio: min |R_kk| over the largest column norm, against DEP_TOL */
    return independent(nn2, nz, w) ? 0 : -1;
}

/* The QR of the active normals after the one at index k was dropped (drop() shifted the later
 * ones down): Householder QR factors column by column, and the columns before k are those it
 * factored before the drop, so their reflectors are kept and only columns k.. are factored
 * again (factor_column, in order): the factor feasctrl_qr_factor gives on all of them, bit for
 * bit, and the independence test of its ratio (independent()). Returns 0, or -1 when dependent. */
static int refactor_from(int nz, const feasctrl_real *C, const feasctrl_real *nn2, feasctrl_refine_work_t *w,
                         int k) {
    int a;
    if (w->na > nz) return -1;
    if (w->na == 0) return 0;
    for (a = k; a < w->na; ++a) factor_column(nz, C, w, a, NULL);
    return independent(nn2, nz, w) ? 0 : -1;
}

/* The solution of the equality-constrained QP on the active set: z, lam. */
static void solve_active(int nz, const feasctrl_real *l, const feasctrl_real *u, feasctrl_refine_work_t *w) {
    int a, j;
    for (a = 0; a < w->na; ++a) w->r[a] = side_bound(w->act[a], l, u);
    feasctrl_tri_solve_rt_sized(w->na, nz, w->QR, w->r);          /* R^-T beta */
    for (j = 0; j < nz; ++j) w->d[j] = j < w->na ? w->r[j] : 0;
    feasctrl_qr_apply_q_sized(nz, w->na, w->QR, w->tau, w->d);    /* z = Q [R^-T beta; 0] */
    for (j = 0; j < nz; ++j) w->z[j] = w->d[j];
    feasctrl_tri_solve_r_sized(w->na, nz, w->QR, w->r);           /* R^-1 R^-T beta */
    for (a = 0; a < w->na; ++a) w->lam[a] = -w->r[a];
}

/* For a side p to add: r = R^-1 Q_1' n_p (how the active multipliers move),
 * d = Q_2 Q_2' n_p (how z moves); returns n_p' d = |Q_2' n_p|^2. Q' n_p into qtn (nz): the new
 * column's start where p enters the set with the factor unchanged (append_active). */
static feasctrl_real directions(int nz, const feasctrl_real *C, int p, feasctrl_refine_work_t *w, feasctrl_real *qtn) {
    int a, j;
    feasctrl_real nd = 0;
    const feasctrl_real *c = C + (p / 2) * nz;
    for (j = 0; j < nz; ++j) w->d[j] = sgn(p) * c[j];
    feasctrl_qr_apply_qt_sized(nz, w->na, w->QR, w->tau, w->d);
    for (j = 0; j < nz; ++j) qtn[j] = w->d[j];
    for (a = 0; a < w->na; ++a) {
        w->r[a] = w->d[a];
        w->d[a] = 0;
    }
    for (j = w->na; j < nz; ++j) nd += w->d[j] * w->d[j];
    feasctrl_tri_solve_r_sized(w->na, nz, w->QR, w->r);
    feasctrl_qr_apply_q_sized(nz, w->na, w->QR, w->tau, w->d);
    return nd;
}

static void drop(feasctrl_refine_work_t *w, int k) {
    int a;
    for (a = k; a + 1 < w->na; ++a) {
        w->act[a] = w->act[a + 1];
        w->lam[a] = w->lam[a + 1];
    }
    --w->na;
}

/* nn2[i]: the squared norm of row i of C (independent()), summed the first time a side of row i is about
 * to enter the active set (nn2[i] < 0: not yet; a norm is >= 0 or NaN): only the rows that enter are summed,
 * to the same value. */
static void row_norm(int nz, const feasctrl_real *C, feasctrl_real *nn2, int i) {
    int j;
    feasctrl_real sq = 0;
    if (!(nn2[i] < 0)) return;
    for (j = 0; j < nz; ++j) sq += C[i * nz + j] * C[i * nz + j];
    nn2[i] = sq;
}

/* OSQP's active sides, kept independent, pruned until their multipliers are >= 0. */
static int warm_start(int nz, int nc, const feasctrl_real *C, feasctrl_real *nn2, const feasctrl_real *l,
                      const feasctrl_real *u, const feasctrl_real *z0, const feasctrl_real *y0,
                      feasctrl_refine_work_t *w) {
    int i, a, guard;
    w->na = 0;
    for (i = 0; i < nc; ++i) {
        feasctrl_real cz = side_value(nz, C, 2 * i, z0);
        int s = -1;
        if (l[i] == u[i]) s = y0[i] < 0 ? 2 * i + 1 : 2 * i;
        else if (cz - l[i] < -y0[i]) s = 2 * i + 1;
        else if (u[i] - cz < y0[i]) s = 2 * i;
        if (s >= 0 && side_exists(s, l, u) && w->na < nz) {
            w->act[w->na++] = s;
            row_norm(nz, C, nn2, i);
            if (append_active(nz, C, nn2, w, NULL) != 0) --w->na; /* the others' factor is untouched */
        }
    }
    for (guard = 0; guard <= nc; ++guard) {
        int worst = -1;
        feasctrl_real most = 0;
        solve_active(nz, l, u, w);
        for (a = 0; a < w->na; ++a)
            if (w->lam[a] < most) { most = w->lam[a]; worst = a; }
        if (worst < 0) return 0;
        drop(w, worst);
        if (guard < nc && refactor_from(nz, C, nn2, w, worst) != 0) return -1; /* the factor after the drop */
    }
    return -1;
}

/* The method's steps from the active set in w (its QR, multipliers and point current), at most
 * max_iter; FEASCTRL_REFINE_PAUSED (*iters: the steps taken) where a new step would start, at least
 * ``pause`` steps taken (pause >= max_iter: never), so that the same steps can go on from there. */
static int iterate(int nz, int nc, const feasctrl_real *C, feasctrl_real *nn2, const feasctrl_real *l,
                   const feasctrl_real *u, feasctrl_real *z, feasctrl_real *y, int max_iter, int pause, int *iters,
                   feasctrl_refine_work_t *w) {
    int it = 0, i, j, a, pending = -1;
    feasctrl_real lam_p = 0, qtn[FEASCTRL_REFINE_NZ];

    for (;;) {
        int k_drop = -1, full;
        feasctrl_real t1, t2, t, nd;
        if (pending < 0) {
            /* The most violated side, relative to its scale 1 + |bound| + sum_j |C_ij z_j|. A row's
             * two sides share C_i z (side_value's sum, negated for the lower side), and a side with
             * v <= 0 cannot be chosen (TOL * mag > 0), so its scale is not summed: the same choice
             * as summing every side's, at one dot product per row. */
            int s, best = -1;
            feasctrl_real vbest = 0;
            unsigned char in[2 * FEASCTRL_REFINE_NC];
            for (s = 0; s < 2 * nc; ++s) in[s] = 0;
            for (a = 0; a < w->na; ++a) in[w->act[a]] = 1;
            for (i = 0; i < nc; ++i) {
                const feasctrl_real *ci = C + i * nz;
                feasctrl_real cz = 0;
                int side, k;
                if (!(side_exists(2 * i, l, u) && !in[2 * i]) && !(side_exists(2 * i + 1, l, u) && !in[2 * i + 1]))
                    continue;
                for (j = 0; j < nz; ++j) cz += ci[j] * w->z[j];
                for (k = 0; k < 2; ++k) {
                    feasctrl_real v, mag;
                    side = 2 * i + k;
                    if (!side_exists(side, l, u) || in[side]) continue;
                    v = sgn(side) * cz - side_bound(side, l, u);
                    if (!(v > 0)) continue;
                    mag = 1 + absval(side_bound(side, l, u));
                    for (j = 0; j < nz; ++j) mag += absval(ci[j] * w->z[j]);
                    if (v > TOL * mag && v / mag > vbest) { vbest = v / mag; best = side; }
                }
            }
            if (best < 0) break; /* primal and dual feasible: the optimum */
            if (it >= pause && it < max_iter) {
                *iters = it;
                return FEASCTRL_REFINE_PAUSED; /* w as a step's start: resumable (the same choice again) */
            }
            pending = best;
            lam_p = 0;
            row_norm(nz, C, nn2, pending / 2);
        }
        if (it >= max_iter) return FEASCTRL_REFINE_CAP;
        ++it;
        nd = directions(nz, C, pending, w, qtn);
        t1 = nd > DEP_TOL * DEP_TOL * nn2[pending / 2]
                 ? (side_value(nz, C, pending, w->z) - side_bound(pending, l, u)) / nd
                 : -1;
        t2 = -1;
        for (a = 0; a < w->na; ++a) {
            if (w->r[a] > 0) {
                feasctrl_real ratio = w->lam[a] / w->r[a];
                if (t2 < 0 || ratio < t2) { t2 = ratio; k_drop = a; }
            }
        }
        if (t1 < 0 && t2 < 0) return FEASCTRL_REFINE_INFEASIBLE;
        full = t1 >= 0 && (t2 < 0 || t1 <= t2);
        t = full ? t1 : t2;
        if (t1 >= 0)
            for (j = 0; j < nz; ++j) w->z[j] -= t * w->d[j];
        for (a = 0; a < w->na; ++a) w->lam[a] -= t * w->r[a];
        lam_p += t;
        if (full) {
            w->act[w->na++] = pending;
            pending = -1;
            /* the factor is the one directions() saw: its Q' n_p starts the new column */
            if (append_active(nz, C, nn2, w, qtn) != 0) return FEASCTRL_REFINE_NUMERICAL;
            /* Recompute the point from the new set: no drift from the steps. */
            solve_active(nz, l, u, w);
            for (a = 0; a < w->na; ++a)
                if (w->lam[a] < 0) w->lam[a] = 0;
        } else {
            drop(w, k_drop);
            if (refactor_from(nz, C, nn2, w, k_drop) != 0) return FEASCTRL_REFINE_NUMERICAL;
        }
        (void)lam_p;
    }
    if (!feasctrl_all_finite(nz, w->z) || !feasctrl_all_finite(w->na, w->lam)) return FEASCTRL_REFINE_NUMERICAL;
    for (j = 0; j < nz; ++j) z[j] = w->z[j];
    for (i = 0; i < nc; ++i) y[i] = 0;
    for (a = 0; a < w->na; ++a) y[w->act[a] / 2] += sgn(w->act[a]) * w->lam[a];
    *iters = it;
    return FEASCTRL_REFINE_OK;
}

static inline int refine(int nz, int nc, const feasctrl_real *C, const feasctrl_real *l, const feasctrl_real *u,
                         feasctrl_real *z, feasctrl_real *y, int max_iter, int pause, int resume, int *iters,
                         feasctrl_refine_work_t *w) {
    feasctrl_real nn2[FEASCTRL_REFINE_NC]; /* the rows' squared norms (independent()), as they are needed */
    int i;
    *iters = 0;
    for (i = 0; i < nc; ++i) nn2[i] = -1;
    if (resume)   /* the paused call's active rows, whose norms its independence tests read */
        for (i = 0; i < w->na; ++i) row_norm(nz, C, nn2, w->act[i] / 2);
    if (!resume && warm_start(nz, nc, C, nn2, l, u, z, y, w) != 0) return FEASCTRL_REFINE_NUMERICAL;
    return iterate(nz, nc, C, nn2, l, u, z, y, max_iter, pause, iters, w);
}

/* The tick QP's sizes as the compiler's constants: the method's loops over nz (the reflectors, the
 * triangle, the rows' products) compiled for them; any other size (the SQP's) at run time. */
static int refine_sized(int nz, int nc, const feasctrl_real *C, const feasctrl_real *l, const feasctrl_real *u,
                        feasctrl_real *z, feasctrl_real *y, int max_iter, int pause, int resume, int *iters,
                        feasctrl_refine_work_t *w) {
    if (nz == FEASCTRL_QP_TICK_NZ && nc == FEASCTRL_QP_TICK_NC)
        return refine(FEASCTRL_QP_TICK_NZ, FEASCTRL_QP_TICK_NC, C, l, u, z, y, max_iter, pause, resume, iters, w);
    return refine(nz, nc, C, l, u, z, y, max_iter, pause, resume, iters, w);
}

int feasctrl_qp_refine(int nz, int nc, const feasctrl_real *C, const feasctrl_real *l, const feasctrl_real *u,
                       feasctrl_real *z, feasctrl_real *y, int max_iter, int *iters, feasctrl_refine_work_t *w) {
    return refine_sized(nz, nc, C, l, u, z, y, max_iter, max_iter, 0, iters, w);
}

int feasctrl_qp_refine_paused(int nz, int nc, const feasctrl_real *C, const feasctrl_real *l, const feasctrl_real *u,
                              feasctrl_real *z, feasctrl_real *y, int max_iter, int pause, int resume, int *iters,
                              feasctrl_refine_work_t *w) {
    return refine_sized(nz, nc, C, l, u, z, y, max_iter, pause, resume, iters, w);
}

void feasctrl_qp_unit_diag(int nz, int nc, const feasctrl_real *p, const feasctrl_real *A, feasctrl_real *C) {
    int i, j;
    for (j = 0; j < nz; ++j) {
        feasctrl_real r = 1 / RSQRT(p[j]);
        for (i = 0; i < nc; ++i) C[i * nz + j] = A[i * nz + j] * r;
    }
}

void feasctrl_qp_unit_shift(int nz, const feasctrl_real *L, const feasctrl_real *q, feasctrl_real *v) {
    int j, k;
    /* v = L^-1 q (forward substitution) */
    for (k = 0; k < nz; ++k) {
        feasctrl_real s = q[k];
        for (j = 0; j < k; ++j) s -= L[k + j * nz] * v[j];
        v[k] = s / L[k + k * nz];
    }
}

void feasctrl_qp_unit_rows(int nz, int i0, int i1, const feasctrl_real *L, const feasctrl_real *v,
                           const feasctrl_real *A, const feasctrl_real *l, const feasctrl_real *u, feasctrl_real *C,
                           feasctrl_real *lt, feasctrl_real *ut) {
    int i, j, k;
    /* row i of C solves L c = A_i' (forward substitution; A_ik is read before c_k is written, so
     * C may be A) */
    for (i = i0; i < i1; ++i) {
        feasctrl_real *c = C + i * nz, cv = 0;
        for (k = 0; k < nz; ++k) {
            feasctrl_real s = A[i * nz + k];
            for (j = 0; j < k; ++j) s -= L[k + j * nz] * c[j];
            c[k] = s / L[k + k * nz];
            cv += c[k] * v[k];
        }
        lt[i] = l[i] > -BOUND_INF ? l[i] + cv : l[i];
        ut[i] = u[i] < BOUND_INF ? u[i] + cv : u[i];
    }
}

void feasctrl_qp_unit_bounds(int nz, int i0, int i1, const feasctrl_real *C, const feasctrl_real *v,
                             const feasctrl_real *l, const feasctrl_real *u, feasctrl_real *lt, feasctrl_real *ut) {
    int i, k;
    for (i = i0; i < i1; ++i) {
        const feasctrl_real *c = C + i * nz;
        feasctrl_real cv = 0;
        for (k = 0; k < nz; ++k) cv += c[k] * v[k]; /* feasctrl_qp_unit_rows' sum, in its order */
        lt[i] = l[i] > -BOUND_INF ? l[i] + cv : l[i];
        ut[i] = u[i] < BOUND_INF ? u[i] + cv : u[i];
    }
}

/* feasctrl_qp_unit_dense at the tick QP's sizes: feasctrl_qp_unit_rows on all its rows at once, column by
 * column in T (column-major, the rows innermost, so the rows' independent updates run side by side), then C
 * row-major from T. Each row's operations are unit_rows' in its order: the same bits. On biped3d the unit
 * form was 16 k of a median tick's 92 k x86 instructions. */
void feasctrl_qp_unit_dense_tick(const feasctrl_real *L, const feasctrl_real *q, const feasctrl_real *A,
                                 const feasctrl_real *l, const feasctrl_real *u, feasctrl_real *C, feasctrl_real *T,
                                 feasctrl_real *v, feasctrl_real *lt, feasctrl_real *ut) {
    enum { UZ = FEASCTRL_QP_TICK_NZ, UC = FEASCTRL_QP_TICK_NC };
    feasctrl_real cv[UC];
    int i, j, k;
    feasctrl_qp_unit_shift(UZ, L, q, v);
    for (i = 0; i < UC; ++i) cv[i] = 0;
    for (k = 0; k < UZ; ++k) {
        feasctrl_real d = L[k + k * UZ], vk = v[k], *tk = T + k * UC;
        for (i = 0; i < UC; ++i) tk[i] = A[i * UZ + k];
        /* The relaxations' columns k >= NY (delta, zeta: build_qp's 0, 1 or -1 in every row) have L_kj = +0
         * for j < k (their cost is diagonal): the update would subtract +-0 from entries that are +0 or +-1,
         * leaving them as they are (C finite), so it is skipped. Not in the mu columns, where an entry -0
         * would become +0. */
        for (j = 0; j < k; ++j)
            if (k < FEASCTRL_NY || L[k + j * UZ] != 0) feasctrl_lu_col_update_sized(UC, tk, T + j * UC, L[k + j * UZ]);
        for (i = 0; i < UC; ++i) {
            tk[i] /= d;
            cv[i] += tk[i] * vk;
        }
    }
    for (i = 0; i < UC; ++i) {
        for (k = 0; k < UZ; ++k) C[i * UZ + k] = T[k * UC + i];
        lt[i] = l[i] > -BOUND_INF ? l[i] + cv[i] : l[i];
        ut[i] = u[i] < BOUND_INF ? u[i] + cv[i] : u[i];
    }
}

void feasctrl_qp_unit_dense(int nz, int nc, const feasctrl_real *L, const feasctrl_real *q, const feasctrl_real *A,
                            const feasctrl_real *l, const feasctrl_real *u, feasctrl_real *C, feasctrl_real *v,
                            feasctrl_real *lt, feasctrl_real *ut) {
    feasctrl_qp_unit_shift(nz, L, q, v);
    feasctrl_qp_unit_rows(nz, 0, nc, L, v, A, l, u, C, lt, ut);
}
