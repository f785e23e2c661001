"""The tick's QP (19) as the embedded OSQP solves it, over z = (mu, delta[, zeta]).

    min  1/2 mu'mu + 1/2 lambda_w |S (N mu + u0 - u_prev)|^2 + 1/2 p delta^2 (+ 1/2 p_c zeta^2)
    s.t. -inf        <= a_clf' mu - delta      <= b_clf        the CLF row (17), relaxed by delta
         lo - u0     <= N mu                   <= hi - u0      the torque rows (18): u = N mu + u0
         -inf        <= R_c mu - zeta          <= b_c          the contact rows (ZMP, friction), if any
         0           <= delta                  <= 0 or +inf    0: the QP (19) itself; +inf: CLF-relaxed
         0           <= zeta                   <= 0 or +inf    +inf: contact-relaxed as well

with N = A_io^-1 = D J^-1 and u0 = N (yddot^d - Jdot qdot) + h, so that (15) reads u = N mu + u0,
S = diag(u_max)^-1 and u_prev the last tick's torque: the torque-rate term, weighted by the width
(lambda_w = [solver].torque_rate_weight times a ramp from 0 at the width torque_rate_onset to 1 at
torque_rate_full; none on a context's or a step's first tick). P's mu block I + lambda N' S^2 N is dense: its pattern is
the upper triangle of that block (column j < m holds rows 0..j), then the diagonal of delta (and zeta).
The torque rows' bounds are the box, lo = -u_max and hi = u_max, tightened within a step by the
slew-rate rows |u - u_prev| <= r u_max (r = [solver].torque_rate_max): lo = max(-u_max, u_prev - r u_max),
hi = min(u_max, u_prev + r u_max). Only l and u change, never the pattern. If (19) is empty within them the
CLF row gives way first (delta); if that is still empty, the rate rows give way (the box alone), and only
then the contact rows (zeta). The torque rows are two-sided (one row per joint), which is A_u = [I; -I] of
(18) folded into OSQP's l <= Az <= u. When the width says (19) is empty the
runtime opens delta's upper bound: the CLF-relaxed QP of Galloway et al.,
always feasible while A_io is invertible and there are no contact rows. With
contact rows the torque bounds and the ZMP can contradict each other; then
zeta's bound opens too and the contact rows give way by the least uniform
amount (the foot would tip: a warning, never an infeasible QP). The torque
box never relaxes.

The sparsity pattern is the contract with the C runtime, and it has one
source, records.TickQpLayout (tick_qp_layout below): the patterns of A and P
OSQP is set up with and the FEASCTRL_QP_TICK_* macros of feasctrl_robot_layout.h,
which the C runtime's fills of A's and P's values use, are all made from it.
CSC column j < m holds rows (0: a_clf[j], 1..n: N[:, j], n+1..n+nc: R_c[:, j]);
column m holds rows (0: -1, n+nc+1: +1); with contact rows column m+1 holds
rows (n+1..n+nc: -1, n+nc+2: +1).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .records import QpProblem, TickQpLayout, osqp_settings as _osqp_settings
from robot.robot_model import RobotModel

OSQP_INF = 1e30


def tick_qp_layout(robot: RobotModel) -> TickQpLayout:
    """The tick QP's rows and columns for this robot (the source of feasctrl_robot_layout.h's FEASCTRL_QP_TICK_*)."""
    return TickQpLayout(m=robot.spec.n_outputs, n=robot.n, nc=robot.spec.nzmp)


def tick_qp_pattern(m: int, n: int, nc: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(indptr, indices) of A, rows ordered as in the module docstring (records.TickQpLayout)."""
    return TickQpLayout(m=m, n=n, nc=nc).pattern()


def osqp_settings(robot: RobotModel) -> dict:
    s = robot.spec.solver
    return _osqp_settings(eps_abs=s.qp_eps_abs, eps_rel=s.qp_eps_rel, max_iter=s.qp_max_iter, rho=s.qp_rho,
                          check_termination=s.qp_check_termination)


def tick_qp_problem(robot: RobotModel) -> QpProblem:
    lay = tick_qp_layout(robot)
    m, n, nc = lay.m, lay.n, lay.nc
    rng = np.random.default_rng(1)
    # Representative, non-zero values: the runtime replaces them every tick.
    N = 1.0 + rng.uniform(0.1, 1.0, (n + nc, m))
    indptr, indices = lay.pattern()
    data = []
    for j in range(m):
        data += [1.0] + list(N[:, j])
    data += [-1.0, 1.0]
    if nc:
        data += [-1.0] * nc + [1.0]
    nz = lay.nz
    A = sp.csc_matrix((np.array(data), indices, indptr), shape=(lay.nrows, nz))
    pw = [robot.spec.solver.relax_weight] + ([robot.spec.solver.contact_relax_weight] if nc else [])
    # P: the dense upper triangle of the mu block (the torque-rate term), then the relaxations' diagonal.
    Pd = np.eye(nz)
    Pd[:m, :m] += 0.01 * (np.ones((m, m)) - np.eye(m))
    Pd[m:, m:] = np.diag(pw)
    # In the layout's pattern (records.TickQpLayout.P_column_rows), which the C fill reads too.
    Pp, Pi = lay.P_pattern()
    Px = np.array([Pd[i, j] for j, rows in enumerate(lay.P_column_rows()) for i in rows])
    P = sp.csc_matrix((Px, Pi, Pp), shape=(nz, nz))
    l = np.r_[-OSQP_INF, -robot.u_max, np.full(nc, -OSQP_INF), 0.0, np.zeros(1 if nc else 0)]
    u = np.r_[1.0, robot.u_max, np.ones(nc), 0.0, np.zeros(1 if nc else 0)]
    return QpProblem(name="the tick QP (19)", P=P, q=np.zeros(nz), A=A, l=l, u=u, settings=osqp_settings(robot))
