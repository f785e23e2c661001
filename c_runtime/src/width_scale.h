/*
 * The rows of the normalised width (docs/feasibility.md: "The width near eta = 0"):
 * every row of A mu <= b divided by its scale, so that the width LP's w is
 *
 *   on the torque rows    a fraction of each joint's range: the rows in
 *                         normalised torque u~ = diag(u_max)^-1 u, scale u_max_i;
 *   on the contact rows   a distance in that normalised torque space: scale
 *                         |diag(u_max) n_k|, n_k the row's normal in torque space;
 *   on the CLF row (17)   a margin in V-rate units relative to the required
 *                         decay: scale kappa = (c3/eps) V, so w = 0.3 says that
 *                         V can decay 30 % faster than (17) requires.
 *
 * The CLF row's margin counts decays of V above a floor V_f ([feasibility].v_floor):
 *
 *     a' mu + kappa (V + V_f) w <= b + kappa V_f,     kappa = c3/eps,
 *
 * i.e. V decays (1 + w) times as fast as (17) asks of V - V_f. For V >> V_f
 * it is the V-rate margin; as eta -> 0 (a, b -> 0) it tends to w <= 1, which
 * the torque rows already imply: the CLF row fades out continuously instead
 * of turning into a half-space whose direction rounding decides (eta = 0 to
 * rounding after feasctrl_begin_step: a ~ 1e-14, b ~ -1e-28).
 */
#ifndef FEASCTRL_WIDTH_SCALE_H
#define FEASCTRL_WIDTH_SCALE_H

#include "feasctrl_work.h"
#include "linalg.h"

/* The tick's width LP on the rows in normalised torque (feasctrl_width_rows_torque): on in the
 * float build, where the rows in mu are too ill-conditioned; off in the double build, which keeps
 * its results of the rows in mu bit for bit (the width is the same to rounding either way). */
#ifndef FEASCTRL_WIDTH_TORQUE_SPACE
#ifdef FEASCTRL_USE_FLOAT
#define FEASCTRL_WIDTH_TORQUE_SPACE 1
#else
#define FEASCTRL_WIDTH_TORQUE_SPACE 0
#endif
#endif

/* The scales of the normalised width in w->width_scale (NROWS); the model,
 * N and the CLF row must be current. Returns 0, or -1 when D is not positive
 * definite (the input rows' scales are then 1). */
int feasctrl_width_scales(feasctrl_work_t *w, const feasctrl_real *u_max);

/* One row a' mu <= beta as the width LP solves it: a / s, beta / s into a_out, b_out; a scale that is
 * not positive (a zero normal: a contact row the torques cannot move) counts as 1, and a row the
 * division overflows (an absurd scale, a bound of 1e-300 N m) is kept unscaled, with beta_kept. The
 * output is never the input (restrict: without it the compiler checks the overlap on every row). */
static inline void feasctrl_width_row(const feasctrl_real *restrict a, feasctrl_real beta, feasctrl_real beta_kept,
                                      feasctrl_real s, feasctrl_real *restrict a_out, feasctrl_real *restrict b_out) {
    int j;
    for (j = 0; j < FEASCTRL_NY; ++j) a_out[j] = a[j] / s;
    *b_out = beta / s;
    if (!feasctrl_all_finite(FEASCTRL_NY, a_out) || !feasctrl_all_finite(1, b_out)) {
        for (j = 0; j < FEASCTRL_NY; ++j) a_out[j] = a[j];
        *b_out = beta_kept;
    }
}

/* The rows as the width LP solves them: w->width_A, w->width_b, divided by
 * the scales (the CLF row's right side shifted by kappa V_f). Returns their number. */
int feasctrl_width_rows(feasctrl_work_t *w);

/* The same rows in normalised torque u~ = diag(u_max)^-1 u instead of mu (the width is the
 * same: mu -> u~ is affine and one to one, and every row keeps its scale): the torque rows are
 * +-e_i' u~ <= 1 exactly, the contact rows C_k (W D^-1 (u - h) + w0) <= d_k and the CLF row
 * a' (J D^-1 (u - h) + Jdot qdot - yddot^d) <= b through D's Cholesky factor (w->Dchol, from
 * feasctrl_width_scales), never through N = A_io^-1. In mu the rows inherit cond(A_io) (~1e4 on
 * biped3d) and the width LP's basis with them (~5e4): in float the signs of its multipliers are
 * rounding, and the warm start keeps a suboptimal basis (firmware/README.md, "Float on
 * biped3d"); in u~ the optimal basis' condition is ~10. For feasctrl_i_width_now and the input
 * margin only: the LP's centre is then a u~, not a mu. Returns the number of rows, or -1 when
 * D is not positive definite (then use feasctrl_width_rows). Only after feasctrl_width_scales
 * returned 0 (its factor of D is used). */
int feasctrl_width_rows_torque(feasctrl_work_t *w, const feasctrl_real *u_max);

#endif /* FEASCTRL_WIDTH_SCALE_H */
