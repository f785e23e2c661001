/*
 * The rows of the normalised width (README: "The width near eta = 0"):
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
 * The CLF row's scale is floored at FEASCTRL_CLF_STEEP_MAX^-1 times its
 * normal in normalised torque space (a margin that changes by more than 1e6
 * per unit of normalised torque is a half-space to the LP's pivot
 * tolerance), and the row is left out of the width when eta is zero to
 * rounding: every |eta_i| <= FEASCTRL_ETA_ROUND (1 + |y_i| + |y_i^d|) (the
 * velocities likewise), where (17) reads 0 <= 0 for every mu.
 */
#ifndef FEASCTRL_WIDTH_SCALE_H
#define FEASCTRL_WIDTH_SCALE_H

#include "feasctrl_work.h"

#ifdef FEASCTRL_USE_FLOAT
#define FEASCTRL_ETA_ROUND 1e-5f
#else
#define FEASCTRL_ETA_ROUND 1e-12
#endif
#define FEASCTRL_CLF_STEEP_MAX 1e6

/* The scales of the normalised width in w->width_scale (NROWS) and whether
 * the CLF row is zero to rounding (w->clf_negligible); the model, N, the CLF
 * row and eta must be current. Returns 0, or -1 when D is not positive
 * definite (the scales are then those of the paper's width, all 1). */
int feasctrl_width_scales(feasctrl_work_t *w, const feasctrl_real *qd, const feasctrl_real *u_max);

/* The rows as the width LP solves them: w->width_A, w->width_b, divided by
 * the scales, the CLF row left out when negligible. Returns their number. */
int feasctrl_width_rows(feasctrl_work_t *w);

#endif /* FEASCTRL_WIDTH_SCALE_H */
