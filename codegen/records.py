"""The plain records that pass from the derivation to the emitters.

The derivation modules (qcqp.py, tick_qp.py, constants.py) compute these;
the emitters (emit_osqp.py, emit_robot.py) only render them; pipeline.py
joins the two. This module imports neither side: numbers, arrays and names
only, no CasADi and no text. A layout that Python and C share (the QCQP's
parameter vector, the tick QP's rows and sparse columns, both QPs' P and the
SQP subproblem's A) is defined here once: the derivation builds its
functions and patterns from it, and the emitter writes the same object's
offsets into feasctrl_robot_layout.h, which the C runtime's fills use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

# The settings both embedded OSQP solvers share (the tick QP and the SQP's
# subproblem); each adds its own tolerances, cap, rho and termination check.
OSQP_COMMON_SETTINGS = dict(polishing=False, warm_starting=True, adaptive_rho=1, adaptive_rho_interval=25,
                            scaling=10, sigma=1e-6, alpha=1.6, eps_prim_inf=1e-6, eps_dual_inf=1e-6)


def osqp_settings(*, eps_abs: float, eps_rel: float, max_iter: int, rho: float, check_termination: int) -> dict:
    """The one place an embedded OSQP solver's settings are written (OSQP's own key names)."""
    return dict(eps_abs=eps_abs, eps_rel=eps_rel, max_iter=max_iter, rho=rho, check_termination=check_termination,
                **OSQP_COMMON_SETTINGS)


@dataclass
class QpProblem:
    """A QP  min 1/2 z'Pz + q'z  s.t.  l <= A z <= u  with a fixed sparsity pattern.

    P (upper triangle) and A are given with their full patterns; the values
    are representative only (the runtime overwrites them every solve), but
    must be non-zero so that no entry of the pattern is dropped.
    """

    name: str
    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    l: np.ndarray
    u: np.ndarray
    settings: dict


# The C names (FEASCTRL_QCQP_P_<name>) of QcqpLayout.p_parts: C macros are
# upper case, and "R" and "r" would collide there.
QCQP_P_C_NAMES = {"t": "T", "alpha": "ALPHA", "eta": "ETA", "R": "RIN", "r": "RIN0", "s": "S", "sv": "SV",
                  "omega": "OMEGA"}


@dataclass
class QcqpLayout:
    """Sizes of the QCQP and of its parameter vector p."""

    n: int
    m: int
    nalpha: int
    nzmp: int
    free_input: bool = False     # [feasibility].reset_input = "free": v in z
    keep_step_end: bool = False  # [feasibility].reset_keep = "step_end": delta in z, alpha* = alpha + Z delta

    @property
    def ntraj(self) -> int:      # z's trajectory variables: alpha* (nalpha), or delta (m (deg - 2)) keeping the step end
        return self.m * (self.nalpha // self.m - 3) if self.keep_step_end else self.nalpha

    @property
    def nz(self) -> int:         # (alpha* | delta, w), or (alpha* | delta, v, w) with the input free
        return self.ntraj + (self.m if self.free_input else 0) + 1

    @property
    def ng(self) -> int:         # CLF, 2n torque rows, ZMP rows, (input free: V(e*) <= V(e)), the w target
        return 1 + 2 * self.n + self.nzmp + (1 if self.free_input else 0) + 1

    @property
    def nrows(self) -> int:      # rows with a scale s_i: CLF, torque, ZMP
        return 1 + 2 * self.n + self.nzmp

    @property
    def nin(self) -> int:        # input rows: torque bounds and ZMP
        return 2 * self.n + self.nzmp

    def p_parts(self) -> list[tuple[str, int]]:
        """p's parts in order: the step time t, alpha, eta, the input rows R v + r <= 0 (R column-major,
        nin x m), the rows' margin scales s, the CLF row's V-rate switch sv, the target omega."""
        m = self.m
        return [("t", 1), ("alpha", self.nalpha), ("eta", 2 * m), ("R", self.nin * m), ("r", self.nin),
                ("s", self.nrows), ("sv", 1), ("omega", 1)]

    def p_offsets(self) -> dict[str, tuple[int, int]]:
        """name -> (offset, size) in p."""
        out, k = {}, 0
        for name, size in self.p_parts():
            out[name] = (k, size)
            k += size
        return out

    def p_offset(self, name: str) -> int:
        return self.p_offsets()[name][0]

    @property
    def np(self) -> int:
        return sum(k for _, k in self.p_parts())

    def sqp_qp(self) -> "SqpQpLayout":
        """The SQP's QP subproblem's pattern over the step d (z's entries), rows g's."""
        return SqpQpLayout(nz=self.nz, ng=self.ng)


def csc_pattern(column_rows: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    """(indptr, indices) of a CSC pattern given each column's rows in storage order."""
    indptr, indices = [0], []
    for rows in column_rows:
        indices += rows
        indptr.append(len(indices))
    return np.array(indptr), np.array(indices)


def upper_dense_columns(column_rows: list[list[int]]) -> int:
    """k for a P pattern whose first k columns hold the dense upper triangle (column j: rows 0..j) and
    whose other columns only their diagonal: the one shape the C runtime's P fills know; else an error."""
    k = 0
    while k < len(column_rows) and column_rows[k] == list(range(k + 1)):
        k += 1
    if any(column_rows[j] != [j] for j in range(k, len(column_rows))):
        raise ValueError(f"P's pattern is not a dense upper block then a diagonal: {column_rows}")
    return k


@dataclass
class SqpQpLayout:
    """The SQP's QP subproblem  min 1/2 d'H d + grad' d  s.t.  g + Jg d <= 0  (codegen/qcqp.py
    sqp_qp_problem), as the embedded OSQP holds it. P: H's dense upper triangle (column j holds rows
    0..j). A: Jg, every column holding the rows 0..ng-2 (dense; the input rows' alpha* entries are
    zeros, kept for one pattern), and w's column (z's last) also the w target's row (omega_target - w
    <= 0, g's last), which is in w only."""

    nz: int
    ng: int

    @property
    def row_target(self) -> int:
        return self.ng - 1

    @property
    def col_target(self) -> int:   # w, z's last entry
        return self.nz - 1

    @property
    def a_dense_rows(self) -> int:  # every column holds rows 0 .. a_dense_rows - 1
        return self.ng - 1

    def P_column_rows(self) -> list[list[int]]:
        return [list(range(j + 1)) for j in range(self.nz)]

    def A_column_rows(self) -> list[list[int]]:
        dense = list(range(self.a_dense_rows))
        return [dense + ([self.row_target] if j == self.col_target else []) for j in range(self.nz)]

    def P_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        return csc_pattern(self.P_column_rows())

    def A_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        return csc_pattern(self.A_column_rows())

    def A_col_start(self, j: int) -> int:
        return sum(len(c) for c in self.A_column_rows()[:j])

    @property
    def nnz_P(self) -> int:
        return sum(len(c) for c in self.P_column_rows())

    @property
    def nnz_A(self) -> int:
        return sum(len(c) for c in self.A_column_rows())


@dataclass
class TickQpLayout:
    """The tick QP's rows and sparse columns over z = (mu, delta[, zeta]) (see tick_qp.py).

    Rows: the CLF row, the n torque rows, the nc contact rows, delta's bound, zeta's bound (if nc).
    CSC columns of A: column j < m (mu_j) holds rows (CLF, torque 0..n-1, contact 0..nc-1); column m
    (delta) holds (CLF, delta's row); column m+1 (zeta, if nc) holds (contact 0..nc-1, zeta's row).
    """

    m: int
    n: int
    nc: int = 0

    @property
    def has_zeta(self) -> bool:
        return self.nc > 0

    @property
    def row_clf(self) -> int:
        return 0

    @property
    def row_torque(self) -> int:
        return 1

    @property
    def row_zmp(self) -> int:
        return 1 + self.n

    @property
    def row_delta(self) -> int:
        return 1 + self.n + self.nc

    @property
    def row_zeta(self) -> int:
        if not self.has_zeta:
            raise ValueError("no contact rows: the tick QP has no zeta")
        return 2 + self.n + self.nc

    @property
    def nrows(self) -> int:      # OSQP's m
        return self.row_delta + 1 + (1 if self.has_zeta else 0)

    @property
    def col_delta(self) -> int:
        return self.m

    @property
    def col_zeta(self) -> int:
        if not self.has_zeta:
            raise ValueError("no contact rows: the tick QP has no zeta")
        return self.m + 1

    @property
    def nz(self) -> int:         # OSQP's n
        return self.m + 1 + (1 if self.has_zeta else 0)

    def column_rows(self) -> list[list[int]]:
        """The rows of each CSC column of A, in storage order."""
        mu = list(range(self.row_clf, self.row_delta))          # CLF, torque, contact
        cols = [mu for _ in range(self.m)]
        cols.append([self.row_clf, self.row_delta])
        if self.has_zeta:
            cols.append(list(range(self.row_zmp, self.row_zmp + self.nc)) + [self.row_zeta])
        return cols

    @property
    def nnz_mu_col(self) -> int:
        return self.row_delta - self.row_clf

    def col_start(self, j: int) -> int:
        """Where column j's values begin in A's value array."""
        return sum(len(c) for c in self.column_rows()[:j])

    def pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """(indptr, indices) of A."""
        return csc_pattern(self.column_rows())

    @property
    def nnz_A(self) -> int:
        return sum(len(c) for c in self.column_rows())

    def P_column_rows(self) -> list[list[int]]:
        """The rows of each CSC column of P (upper triangle): the dense upper triangle of the mu block
        (the torque-rate term couples every mu), then the relaxations' diagonal."""
        return [list(range(j + 1)) if j < self.m else [j] for j in range(self.nz)]

    def P_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        return csc_pattern(self.P_column_rows())

    def P_col_start(self, j: int) -> int:
        """Where column j's values begin in P's value array."""
        return sum(len(c) for c in self.P_column_rows()[:j])

    @property
    def nnz_P(self) -> int:
        return sum(len(c) for c in self.P_column_rows())


@dataclass
class RobotConstants:
    """Every number of the robot's configuration files (feasctrl_robot*.h, feasctrl_<robot>_data.c)."""

    name: str
    n: int
    m: int
    degree: int
    nalpha: int
    nzmp: int
    u_max: np.ndarray
    alpha_nominal: np.ndarray
    x_nominal: np.ndarray
    x_abs_max: np.ndarray
    contact_C: np.ndarray | None      # the contact rows C w <= d on the sole wrench, or None
    contact_d: np.ndarray | None
    relabel: np.ndarray | None        # the leg swap's R of [walking], or None
    c3_over_eps: float
    omega_star: float
    duration: float
    t_max: float
    width_normalized: bool
    v_floor: float
    relax_weight: float
    contact_relax_weight: float
    torque_rate_weight: float
    torque_rate_onset: float
    torque_rate_full: float
    torque_rate_max: float
    qp_warm_active_set: bool
    lp_max_iter: int
    reset_target_ratio: float         # omega_target / omega*
    sqp_iter_cap: int
    reset_budget: int               # [solver].reset_budget: SQP phases per tick, 0 = the whole SQP at once
    free_input: bool
    sqp_tol: float
    reset_step_end_max: float
    reset_keep_basis: np.ndarray | None = None   # Z_b of [feasibility].reset_keep = "step_end", or None
    stance_models: int = 1            # 2: [walking].stance_models = "per_leg", the generated model_1 for the other leg
    placement: dict | None = None     # [walking.placement] as numbers (robot/trajectory.placement_constants), or None
    rate_guard_until: float = 0.0     # [feasibility].rate_guard_until (0: no rate guard, nothing emitted)
    clf_soft_gain: float = 0.0        # [solver].clf_soft_gain (0: the hard CLF row, nothing emitted)
    clf_feedback: float = 0.0         # [solver].clf_feedback_gain / (2 epsilon): q = this a (0: min mu'mu, nothing emitted)
    rate_guard_omega: float = 0.0     # [feasibility].rate_guard_omega
