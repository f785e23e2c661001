/*
 * The width of the feasible set (11) of a system of linear inequalities
 * A mu <= b (nr rows, m columns, row-major), signed:
 *
 *     width = max_{mu, w} w   s.t.   A mu + w 1 <= b
 *
 * (the paper's row w >= 0 left out, so width < 0 says by how much the set is
 * empty). With row scales s (NULL: all 1) every row is first divided by s_i:
 * s_i = |a_i| makes the width the Chebyshev radius of the set; the
 * controller's normalised width uses the rows' norms in torque space. Rows
 * with s_i = 0 are dropped when b_i >= 0 and make the set empty when b_i < 0.
 *
 * Solved through the dual  min b'y  s.t.  A'y = 0, 1'y = 1, y >= 0  by a
 * two-phase dense simplex with Bland's rule, which terminates on this
 * highly degenerate dual (its right-hand side is mostly zeros); the primal
 * point (mu, w) is then re-solved from the optimal basis with partial
 * pivoting and checked against every row.
 */
#ifndef FEASCTRL_WIDTH_LP_H
#define FEASCTRL_WIDTH_LP_H

#include "feasctrl_work.h"

enum feasctrl_lp_status {
    FEASCTRL_LP_OPTIMAL = 0,
    FEASCTRL_LP_UNBOUNDED = 1,   /* width = +INFINITY: the rows do not bound w */
    FEASCTRL_LP_EMPTY = 2,       /* a row with s_i = 0 and b_i < 0; width = -INFINITY */
    FEASCTRL_LP_ITER_LIMIT = -1, /* pivot cap reached; width is a bound, not the optimum */
    FEASCTRL_LP_NUMERICAL = -2   /* the final check failed; width from the last basis */
};

/* Returns an enum feasctrl_lp_status. ``mu`` (m values) may be NULL; it
 * receives the centre mu of the optimal w. ``iters`` counts simplex pivots. */
int feasctrl_width_lp(int nr, int m, const feasctrl_real *A, const feasctrl_real *b, const feasctrl_real *scales,
                      int max_iter, feasctrl_lp_work_t *w, feasctrl_real *width, feasctrl_real *mu, int *iters);

/* The same LP warm-started from the last optimal basis this function left in w (warm_basis):
 * checked first, phase 2 from it when it is feasible but not optimal, the dual simplex when only
 * its point is, else a phase 1 from it (one artificial column), then phase 2; a cold solve
 * (feasctrl_width_lp) where none of these finishes within its cap; its optimal basis is kept for the next call. For the tick's
 * width LP, whose rows change little between ticks; ``iters`` is 0 when the basis was optimal. The warm
 * start only at the tick's size, nr = NROWS and m = NY with every row kept (compiled for it): any
 * other solves cold. */
int feasctrl_width_lp_warm(int nr, int m, const feasctrl_real *A, const feasctrl_real *b,
                           const feasctrl_real *scales, int max_iter, feasctrl_lp_work_t *w, feasctrl_real *width,
                           feasctrl_real *mu, int *iters);

/* Whether the rows A x <= b2 have no point, where A (nr x m, with the row scales ``scales``) are the
 * rows the last feasctrl_width_lp_warm solved to optimality (its basis in w->warm_basis; A may be
 * those rows before their scales, any positive scales give the basis the same sign pattern) and b2
 * other right sides. From that basis, a phase 2 of at most max_iter pivots. Returns 1 when a Farkas
 * certificate proves the set empty (y: its weights per row, y >= 0, A'y = 0 and b2'y < 0 beyond
 * rounding), 0 when the set is not empty (a point found, or the LP's optimum above rounding), -1
 * undecided (the cap, another basis size, a size other than NROWS x NY, a singular basis, an optimum
 * within rounding of 0).
 * ``iters`` counts pivots. w's tableau, rows and basis are overwritten, its warm_basis is not. */
int feasctrl_width_lp_empty(int nr, int m, const feasctrl_real *A, const feasctrl_real *b2,
                            const feasctrl_real *scales, int max_iter, feasctrl_lp_work_t *w, feasctrl_real *y,
                            int *iters);

#endif /* FEASCTRL_WIDTH_LP_H */
