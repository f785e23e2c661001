"""The reference controller: the paper's control law, written plainly in Python.

It is the yardstick the C controller is verified against, so it shares none of
the C path: model quantities come from Pinocchio's numeric algorithms
(:mod:`sim_harness.pin_numerics`), the RES-CLF from its own CARE solve, the QP
(19) from osqp's Python interface (polished, tight tolerances) and the width
(11) from HiGHS (``scipy.optimize.linprog``). It follows the equations in the
paper's form: A_io = J D^-1 and its inverse, the rows (18) with A_u = [I; -I].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import osqp
import quadprog
import scipy.linalg
import scipy.optimize
import scipy.sparse as sp

from feasctrl_tools.capi import public_header
from robot.robot_model import RobotModel
from robot.trajectory import nominal_alpha, placement_end_shift, refit_alpha

from .pin_numerics import PinNumerics
from .reference_qcqp import ReferenceQcqp
from robot.contact import contact_rows

# Status values: the C library's own (enum feasctrl_status, read from feasctrl.h; no robot built).
_STATUS = public_header().status
OK = _STATUS["OK"]
WARN_QP_INFEASIBLE = _STATUS["WARN_QP_INFEASIBLE"]
WARN_RESET_FAILED = _STATUS["WARN_RESET_FAILED"]
WARN_CONTACT_RELAXED = _STATUS["WARN_CONTACT_RELAXED"]
WARN_CLF_SOFTENED = _STATUS["WARN_CLF_SOFTENED"]


@dataclass
class ReferenceInfo:
    status: int
    width: float
    V: float
    mu: np.ndarray
    delta: float
    zeta: float = 0.0
    reset: int = 0
    reset_result: dict | None = None
    reset_pending: int = 0   # an anytime reset's answer held back on this tick (the C's sqp_status PENDING)
    rows_A: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    rows_b: np.ndarray = field(default_factory=lambda: np.zeros(0))


def width_of(A: np.ndarray, b: np.ndarray, scales: np.ndarray | None = None, normalized: bool = False) -> float:
    """The signed width (11) of {mu : A mu <= b} by HiGHS (+inf if unbounded).

    max w  s.t.  A mu + w s <= b   (the row w >= 0 of (11) left out, so the
    width is negative by how much the set is empty). ``scales`` s are 1 for
    the paper's width; ``ReferenceController.width_scales`` gives the normalised ones.
    ``normalized`` instead divides every row by the norm of its normal (the
    Chebyshev radius in the rows' own space), for checking the C LP's option.
    """
    A, b = np.asarray(A, float), np.asarray(b, float)
    if normalized:
        scales = np.linalg.norm(A, axis=1)
    if scales is not None:
        s = np.asarray(scales, float)
        keep = s > 1e-12 * max(1.0, float(np.max(s)))
        if np.any((~keep) & (b < -1e-12 * max(1.0, float(np.max(np.abs(b)))))):
            return -np.inf
        A, b = A[keep] / s[keep, None], b[keep] / s[keep]
    N, m = A.shape
    c = np.zeros(m + 1)
    c[-1] = -1.0
    opts = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
    args = dict(A_ub=np.hstack([A, np.ones((N, 1))]), b_ub=b, bounds=[(None, None)] * (m + 1))
    res = scipy.optimize.linprog(c, method="highs", options=opts, **args)
    if res.status == 4:
        # HiGHS's simplex reports numerical difficulties on badly scaled rows
        # (e.g. a CLF row of norm 1e-3 beside torque rows of norm 1e1); its
        # interior-point method solves them.
        res = scipy.optimize.linprog(c, method="highs-ipm", options=opts, **args)
    if res.status == 3:
        return np.inf
    if res.status != 0:
        raise RuntimeError(f"HiGHS failed on the width LP: {res.message}")
    return float(-res.fun)


def solve_clf_qp(A: np.ndarray, b: np.ndarray, stage: int, relax_weight: float, contact_weight: float = 0.0,
                 ncontact: int = 0, H_mu: np.ndarray | None = None,
                 q_mu: np.ndarray | None = None) -> tuple[np.ndarray, float, float, str]:
    """min 1/2 mu' H_mu mu + q_mu' mu (+ p delta^2 + p_c zeta^2) s.t. A mu <= b, the C tick's three stages
    (H_mu = I, q_mu = 0 without the torque-rate term: min mu'mu):

    stage 0: the QP (19) itself; 1: its first (CLF) row relaxed by delta >= 0
    (Galloway et al.); 2: the last ``ncontact`` rows (ZMP, friction) relaxed by
    zeta >= 0 as well. osqp first (tight tolerances, polished); where its
    ADMM stalls or its polish fails (vertex solutions, OSQP issues 243 and
    270), quadprog's Goldfarb-Idnani method solves the same QP exactly.
    Returns (mu, delta, zeta, which solver answered); ValueError if infeasible.
    """
    N, m = A.shape
    nz = m + 1 + (1 if ncontact else 0)
    Az = np.zeros((N, nz))
    Az[:, :m] = A
    Az[0, m] = -1.0
    if ncontact:
        Az[N - ncontact:, m + 1] = -1.0
    # Unit rows: the same feasible set, but quadprog declares well-posed QPs
    # inconsistent when row norms spread over decades (the CLF row beside ZMP rows).
    scale = np.linalg.norm(Az, axis=1)
    scale[scale == 0] = 1.0
    Az, b = Az / scale[:, None], b / scale
    bounds = np.zeros((nz - m, nz))
    bounds[0, m] = 1.0
    if ncontact:
        bounds[1, m + 1] = 1.0
    open_ = [stage >= 1] + ([stage >= 2] if ncontact else [])
    Afull = sp.csc_matrix(np.vstack([Az, bounds]))
    l = np.r_[np.full(N, -np.inf), np.zeros(nz - m)]
    u = np.r_[b, [np.inf if o else 0.0 for o in open_]]
    p = np.r_[np.ones(m), relax_weight, [contact_weight] if ncontact else []]
    P = np.diag(p)
    q = np.zeros(nz)
    if H_mu is not None:
        P[:m, :m] = H_mu
        q[:m] = q_mu
    solver = osqp.OSQP()
    solver.setup(sp.csc_matrix(np.triu(P)), q, Afull, l, u, verbose=False, eps_abs=1e-10, eps_rel=1e-10,
                 max_iter=20000, polishing=True, polish_refine_iter=10)
    res = solver.solve(raise_error=False)
    if res.info.status == "solved" and res.info.status_polish == 1:
        z = res.x
        return z[:m], float(z[m]), float(z[m + 1]) if ncontact else 0.0, "osqp"
    # quadprog: min 1/2 z'Gz - a'z s.t. C'z >= b. Only the open relaxations are
    # variables: a closed one is 0, and its weight (1e4, 1e8) in G would only
    # spoil the conditioning (quadprog then calls feasible QPs inconsistent).
    cols = list(range(m)) + [m + k for k, o in enumerate(open_) if o]
    Ao = Az[:, cols]
    rows = [-Ao] + [np.eye(len(cols))[m + j:m + j + 1] for j in range(len(cols) - m)]
    rhs = [-b] + [[0.0]] * (len(cols) - m)
    zo = quadprog.solve_qp(P[np.ix_(cols, cols)], -q[cols], np.vstack(rows).T, np.concatenate(rhs), 0)[0]
    z = np.zeros(nz)
    z[cols] = zo
    return z[:m], float(z[m]), float(z[m + 1]) if ncontact else 0.0, "quadprog"


class ReferenceController:
    """CLF-QP (19) with the width (11) every tick, from the paper's equations."""

    def __init__(self, robot: RobotModel, alpha0: np.ndarray | None = None,
                 omega_star: float | None = None, enable_reset: bool = False, u_max: np.ndarray | None = None,
                 reset_delays=None):
        """reset_delays: the anytime reset ([solver].reset_budget > 0 in C), one entry per reset that runs an SQP,
        in order: the number of ticks after its guard tick on which its answer lands. The QCQP is the guard
        tick's (its parameters frozen there, as the C's set-up phase freezes them); the answer is applied on the
        landing tick with that tick's acceptance tests and rows, and no new guard acts while one is held. None:
        every reset immediate (the paper's reset map, the C with budget 0). How many ticks an SQP takes is the
        device's (its phases per tick and its iterates), not the mathematics': a test takes them from the C run.
        """
        spec = robot.spec
        self.robot, self.spec = robot, spec
        # One model per stance leg ([walking].stance_models = "per_leg": leg 1's is the robot's mirror image),
        # the leg swapped by begin_step as feasctrl_begin_step does.
        self.pins = [PinNumerics(robot.stance(0)), PinNumerics(robot.stance(1))]
        self.leg = 0
        self.pin = self.pins[0]
        self.m = m = spec.n_outputs
        self.n = robot.n
        self.u_max = (robot.u_max if u_max is None else np.asarray(u_max, float)).copy()
        self.alpha = (nominal_alpha(spec) if alpha0 is None else np.asarray(alpha0, float)).copy()
        self.alpha_gait = self.alpha.copy()
        self.omega_star = spec.omega_star if omega_star is None else omega_star
        self.enable_reset = enable_reset
        # RES-CLF of Ames et al. 2014 on m double integrators.
        Z, I = np.zeros((m, m)), np.eye(m)
        self.F = np.block([[Z, I], [Z, Z]])
        self.G = np.vstack([Z, I])
        Q = np.diag(spec.q_weights)
        P = scipy.linalg.solve_continuous_are(self.F, self.G, Q, I)
        eps = spec.epsilon
        Ie = np.diag(np.r_[np.full(m, 1 / eps), np.ones(m)])
        self.P_eps = Ie @ P @ Ie
        self.c3 = np.linalg.eigvalsh(Q).min() / np.linalg.eigvalsh(P).max()
        self.M = self.F.T @ self.P_eps + self.P_eps @ self.F + self.c3 / eps * self.P_eps
        self.qcqp = ReferenceQcqp(m, spec.degree, spec.duration, self.F, self.G, self.P_eps, self.M, spec.lqr_r,
                                  spec.reset_regularization, c3_over_eps=self.c3 / eps)
        self.normalized = spec.width_mode == "normalized"
        if spec.contact is not None:
            self.C_zmp, self.d_zmp = contact_rows(spec.contact)
        self.omega_target = omega_target(spec, self.omega_star)
        self.u_last: np.ndarray | None = None   # the last tick's torque (the torque-rate term)
        self.first_tick = False  # a step's first tick (after begin_step): no torque-rate cost
        self.rate_relaxed = 0   # 1: the last tick's slew-rate rows gave way (info.rate_relaxed)
        self.reset_delays = None if reset_delays is None else [int(k) for k in reset_delays]
        self._pending: dict | None = None       # an anytime reset in flight: its answer and the ticks left

    def torque_rate_cost(self, d: dict, width: float) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The torque-rate term lambda s(width) |(u - u_prev)/u_max|^2 of the tick QP (codegen/tick_qp.py),
        u = N mu + u0, s rising linearly from 0 at the width torque_rate_onset to 1 at torque_rate_full,
        as (H_mu, q_mu) of 1/2 mu'H mu + q'mu; None before a step's first torque or where the weight is 0."""
        sol = self.spec.solver
        lam = sol.torque_rate_weight
        if not width < sol.torque_rate_onset:
            lam = 0.0
        elif width > sol.torque_rate_full:
            lam *= (sol.torque_rate_onset - width) / (sol.torque_rate_onset - sol.torque_rate_full)
        if lam <= 0 or self.u_last is None or self.first_tick:
            return None, None
        N = d["A_io_inv"]
        u0 = N @ (-d["b_io"] + d["yddd"])
        S2 = lam / self.u_max**2
        return np.eye(self.m) + N.T @ (S2[:, None] * N), N.T @ (S2 * (u0 - self.u_last))

    def set_stance(self, leg: int) -> int:
        """As feasctrl_set_stance: the stance leg (0 or 1) of the step in progress; it drops an anytime reset in
        flight, as the C cancels its SQP."""
        if leg not in (0, 1) or (leg == 1 and self.spec.walking is None):
            raise ValueError(f"no stance leg {leg}")
        self.leg, self.pin = leg, self.pins[leg]
        self._pending = None
        return OK

    def begin_step(self, x: np.ndarray) -> int:
        """A new step from the (relabelled) post-impact state: the stance leg swapped (with [walking]), alpha
        re-fitted on its model (robot/trajectory.refit_alpha), its end conditions moved by [walking.placement]
        (robot/trajectory.placement_end_shift) if the spec has it."""
        if self.spec.walking is not None:
            self.set_stance(self.leg ^ 1)
        o = self.pin.outputs(x[: self.n], x[self.n:])
        yd = o.J @ x[self.n:]
        self.alpha = refit_alpha(self.alpha_gait, o.y, yd, self.spec.duration, self.spec.degree,
                                 placement_end_shift(self.spec, self.alpha_gait, o.y, yd))
        # The last torque in the new labels, R u_last (a signed permutation: R^-T = R), for the slew-rate
        # rows across the leg swap; no torque-rate cost on the step's first tick (the C library's have_u_last 1).
        w = self.spec.walking
        self.u_last = (None if self.u_last is None or w is None
                       else np.clip(np.asarray(w.relabel, float) @ self.u_last, -self.u_max, self.u_max))
        self.first_tick = True
        self._pending = None    # feasctrl_begin_step cancels an SQP in flight
        return OK

    def forget_torque(self) -> int:
        """As feasctrl_forget_torque: no slew-rate rows or torque-rate cost on the next tick."""
        self.u_last = None
        return OK

    def desired(self, t: float, alpha: np.ndarray | None = None):
        """(y^d, ydot^d, yddot^d) of (35) at t."""
        a = (self.alpha if alpha is None else alpha).reshape(self.m, -1)
        k = a.shape[1]
        j = np.arange(k)
        p = np.array([t**jj for jj in j])
        dp = np.array([jj * t ** (jj - 1) if jj >= 1 else 0.0 for jj in j])
        ddp = np.array([jj * (jj - 1) * t ** (jj - 2) if jj >= 2 else 0.0 for jj in j])
        return a @ p, a @ dp, a @ ddp

    def step_end_change(self, t: float, alpha_star: np.ndarray) -> float:
        """max_i |y^d_i(T_e; alpha*) - y^d_i(T_e; alpha)|, T_e the step's end (t itself past it): the reset's
        acceptance test ([feasibility].reset_step_end_max)."""
        te = max(t, self.spec.duration)
        return float(np.max(np.abs(self.desired(te, alpha_star)[0] - self.desired(te)[0])))

    def constraint_rows(self, t: float, x: np.ndarray):
        """The rows A mu <= b of (19): the CLF row (17) and the mapped input rows (18)."""
        n, m = self.n, self.m
        q, qd = x[:n], x[n:]
        D = self.pin.mass_matrix(q)
        h = self.pin.nonlinear_effects(q, qd)
        o = self.pin.outputs(q, qd)
        A_io = np.linalg.solve(D.T, o.J.T).T      # J D^-1
        b_io = o.Jdqd - A_io @ h
        yd, ydd, yddd = self.desired(t)
        eta = np.r_[o.y - yd, o.J @ qd - ydd]
        V = eta @ self.P_eps @ eta
        A_clf = 2 * eta @ self.P_eps @ self.G
        b_clf = -eta @ self.M @ eta
        A_io_inv = np.linalg.inv(A_io)
        A_u = np.vstack([np.eye(n), -np.eye(n)])
        b_u = np.r_[self.u_max, self.u_max]
        if self.spec.contact is not None:
            # The contact rows on the wrench w = W qddot + w0, qddot = D^-1 (u - h): A_ZMP u <= b_ZMP.
            W, w0 = self.pin.contact_wrench_affine(q, qd)
            WDi = np.linalg.solve(D, W.T).T
            A_u = np.vstack([A_u, self.C_zmp @ WDi])
            b_u = np.r_[b_u, self.d_zmp - self.C_zmp @ (w0 - WDi @ h)]
        A_mu = A_u @ A_io_inv
        b_mu = A_u @ A_io_inv @ b_io + b_u
        A = np.vstack([A_clf, A_mu])
        b = np.r_[b_clf, b_mu - A_mu @ yddd]
        return A, b, dict(A_io=A_io, A_io_inv=A_io_inv, b_io=b_io, yddd=yddd, eta=eta, V=V, A_mu=A_mu, b_mu=b_mu,
                          A_u=A_u, outputs=o, yd=yd, ydd=ydd)

    def width_rows(self, A: np.ndarray, b: np.ndarray, d: dict) -> tuple[np.ndarray, np.ndarray]:
        """The rows the width LP solves. The paper's (11): as they stand. The normalised width
        (c_runtime/src/width_scale.h, same definitions): every row divided by its scale, so that w is a
        fraction of each joint's torque range on the torque rows (scale u_max_i), a distance in
        normalised torque u/u_max on the contact rows (|u_max * A_u,i|), and on the CLF row a margin in
        V-rate units above the floor V_f: a'mu + kappa (V + V_f) w <= b + kappa V_f, kappa = c3/eps."""
        if not self.normalized:
            return A, b
        kappa = self.c3 / self.spec.epsilon
        vf = self.spec.v_floor
        s = np.r_[kappa * (d["V"] + vf), np.linalg.norm(d["A_u"] * self.u_max[None, :], axis=1)]
        s[s <= 0] = 1.0
        shifted = b.copy()
        shifted[0] += kappa * vf
        with np.errstate(over="ignore", invalid="ignore"):
            As, bs = A / s[:, None], shifted / s
        bad = ~(np.all(np.isfinite(As), axis=1) & np.isfinite(bs))   # an absurd scale: the row kept unscaled
        As[bad], bs[bad] = A[bad], b[bad]
        return As, bs

    def width(self, A: np.ndarray, b: np.ndarray, d: dict) -> float:
        return width_of(*self.width_rows(A, b, d))

    def qcqp_scales(self, A: np.ndarray, A_u: np.ndarray) -> np.ndarray:
        """The scales s of w in the QCQP (24): all 1 for the paper's width; for the normalised one the
        width LP's on the input rows and 0 on the CLF row, whose margin is in V-rate units there
        (sv = 1: + (c3/eps) ((V(e) + V_f) w - V_f), see codegen/qcqp.py)."""
        if not self.normalized:
            return np.ones(A.shape[0])
        return np.r_[0.0, np.linalg.norm(A_u * self.u_max[None, :], axis=1)]

    def reset_qcqp(self, t: float, x: np.ndarray, target: float | None = None):
        """The QCQP (24) at (t, x) and the current alpha, in the paper's form (target: omega_target)."""
        A, b, d = self.constraint_rows(t, x)
        return self.qcqp.build(t, self.alpha, d["eta"], d["A_mu"], d["b_mu"], self.qcqp_scales(A, d["A_u"]),
                               self.omega_target if target is None else target,
                               sv=1.0 if self.normalized else 0.0, v_floor=self.spec.v_floor,
                               free=self.spec.reset_input == "free", keep=self.spec.reset_keep)

    def step(self, t: float, x: np.ndarray) -> tuple[np.ndarray, ReferenceInfo]:
        A, b, d = self.constraint_rows(t, x)
        width = width_before = self.width(A, b, d)
        reset, result, status, pending = 0, None, OK, 0
        if self.enable_reset and self._pending is not None:
            # An anytime reset in flight: its answer lands when its ticks are up (a new guard waits for it).
            self._pending["left"] -= 1
            if self._pending["left"] > 0:
                pending = 1
            else:
                result, self._pending = self._pending["result"], None
        elif self.enable_reset and width <= self.omega_star:
            # The guard (29)-(30) is met: the reset map (31) re-solves alpha by the QCQP (24), unless the
            # input rows alone (their margin is the state's: alpha moves only the CLF row) cap the width
            # at or below omega*; the target is lowered below that cap where needed (the C reset_target).
            As, bs = self.width_rows(A, b, d)
            w_in = width_of(As[1:], bs[1:])
            target = reset_target(self.omega_star, self.omega_target, w_in, self.spec.reset_input == "free")
            if target is not None:
                result = self.qcqp.solve_ipopt(self.reset_qcqp(t, x, target))
                result["target"] = target
                delay = self._next_delay()
                if delay > 0:
                    self._pending, result, pending = {"result": result, "left": delay}, None, 1
            else:
                result = {"success": False, "violation": np.inf, "input_margin": w_in}
        if result is not None:
            if result["success"] and result["violation"] <= 1e-8:
                # The acceptance test on the step end (the C step_end_change): alpha* refused where it moves
                # some y^d_i(T) by more than [feasibility].reset_step_end_max (0: no test).
                result["step_end_change"] = self.step_end_change(t, result["alpha"])
                bound = self.spec.reset_step_end_max
                result["refused"] = bool(bound > 0 and not result["step_end_change"] <= bound)
            if result["success"] and result["violation"] <= 1e-8 and not result.get("refused"):
                alpha_old = self.alpha
                self.alpha = result["alpha"].copy()
                reset = 1
                A, b, d = self.constraint_rows(t, x)
                width = self.width(A, b, d)
                if not width > self.omega_star:
                    # Short of the promise: a warning; alpha* kept only if it widened the set (as the C library).
                    status = WARN_RESET_FAILED
                    if not width > width_before:
                        self.alpha, reset = alpha_old, 0
                        A, b, d = self.constraint_rows(t, x)
                        width = self.width(A, b, d)
            else:
                status = WARN_RESET_FAILED
        # Stages as the C tick's: 0 the QP (19) within the rate rows; 1 the CLF row relaxed; 2 the rate rows
        # dropped (only if they were on); 3 the contact rows relaxed (only with contact rows).
        # [solver].clf_soft_gain > 0: the CLF row soft on every tick, p = gain / |a|^2 (the C tick_qp.c's)
        empty19 = not width >= -width_tolerance(b)
        gain = self.spec.solver.clf_soft_gain
        stage = 1 if (empty19 or gain > 0) else 0
        p = gain / max(float(A[0] @ A[0]), 1e-12) if gain > 0 else self.spec.solver.relax_weight
        H_mu, q_mu = self.torque_rate_cost(d, width)
        fb = self.spec.solver.clf_feedback_gain
        if fb > 0:
            # [solver].clf_feedback_gain: |mu - K mu_nom|^2, mu_nom = -a / (2 eps) (the C tick_qp.c's q = K a / (2 eps))
            q_fb = fb / (2.0 * self.spec.epsilon) * A[0]
            H_mu, q_mu = (np.eye(self.m), q_fb) if H_mu is None else (H_mu, q_mu + q_fb)
        b_rate = self.rate_rows_b(b, d)
        mu, delta, zeta, stage = self.staged_qp(A, b, b_rate, stage, p, H_mu, q_mu)
        u = d["A_io_inv"] @ (-d["b_io"] + mu + d["yddd"])     # (15)
        self.u_last = np.clip(u, -self.u_max, self.u_max)
        self.first_tick = False
        self.rate_relaxed = int(stage >= 2 and b_rate is not None)
        relaxed = (empty19 or stage >= 2) if gain > 0 else stage > 0   # the C's info.qp_relaxed
        # the soft row gave way on a tick whose set is not empty (the C's CLF_SOFTENED_TOL, bmax = max(1, |b|_inf))
        if gain > 0 and not relaxed and status != WARN_RESET_FAILED and delta > 1e-4 * (1 + max(1.0, np.max(np.abs(b)))):
            status = WARN_CLF_SOFTENED
        if relaxed:
            status = WARN_QP_INFEASIBLE
        if stage == 3 and zeta > 1e-6 * (1 + np.max(np.abs(b))):
            status = WARN_CONTACT_RELAXED
        return u, ReferenceInfo(status=status, width=width, V=float(d["V"]), mu=mu, delta=delta, zeta=zeta,
                                reset=reset, reset_result=result, reset_pending=pending, rows_A=A, rows_b=b)

    def staged_qp(self, A, b, b_rate, stage: int, p: float, H_mu=None, q_mu=None):
        """The tick QP from ``stage`` on, relaxing one stage more while it is empty (the C tick's loop): 0 the
        QP (19) within the rate rows (``b_rate``, or b without them), 1 the CLF row relaxed with weight p, 2 the
        rate rows dropped (only if they were on), 3 the contact rows relaxed (only with contact rows). Returns
        (mu, delta, zeta, the stage that answered)."""
        nc = self.spec.nzmp
        while True:
            try:
                mu, delta, zeta, self.last_qp_solver = solve_clf_qp(
                    A, b if stage >= 2 or b_rate is None else b_rate, {0: 0, 1: 1, 2: 1, 3: 2}[stage],
                    p, self.spec.solver.contact_relax_weight, nc, H_mu, q_mu)
                return mu, delta, zeta, stage
            except ValueError:
                # Feasible to rounding only, the rate rows, or torque bounds against contact rows: relax one more.
                nxt = stage + 1 + (1 if stage == 1 and b_rate is None else 0)
                if nxt > (3 if nc else 2):
                    raise
                stage = nxt

    def _next_delay(self) -> int:
        """The landing delay of the reset starting now (0: immediate)."""
        if self.reset_delays is None:
            return 0
        if not self.reset_delays:
            raise ValueError("reset_delays: more resets than delays given")
        return self.reset_delays.pop(0)

    def rate_rows_b(self, b: np.ndarray, d: dict) -> np.ndarray | None:
        """The slew-rate rows |u_i - u_prev,i| <= r u_max,i ([solver].torque_rate_max = r) as the torque rows
        tightened to the box intersected with u_prev +- r u_max (the C tick's build_qp); None when off (r = 0,
        or no last torque of this step)."""
        r = self.spec.solver.torque_rate_max
        if not r > 0 or self.u_last is None:
            return None
        n = self.n
        lo = np.maximum(-self.u_max, self.u_last - r * self.u_max)
        hi = np.minimum(self.u_max, self.u_last + r * self.u_max)
        out = b.copy()
        out[1:1 + n] -= self.u_max - hi          # u <= hi
        out[1 + n:1 + 2 * n] -= self.u_max + lo  # -u <= -lo
        return out


def omega_target(spec, omega_star: float) -> float:
    """The QCQP's target w >= omega_target: the spec's reset_target, scaled with omega* when omega* is overridden."""
    if spec.omega_star > 0:
        return omega_star * spec.reset_target / spec.omega_star
    return spec.reset_target


def reset_target(omega_star: float, omega_target: float, w_in: float, free: bool) -> float | None:
    """The reset's target (the C library's reset_target): omega_target; None (no reset) where w_in is not
    above it. With the input free ([feasibility].reset_input = "free"): lowered to halfway between omega*
    and the input rows' margin w_in where omega_target is not below w_in; None where w_in <= omega* (no
    reset can lift the width above omega*)."""
    if not free:
        return omega_target if w_in > omega_target else None
    if not w_in > omega_star:
        return None
    if not omega_target < w_in:
        return omega_star + 0.5 * (w_in - omega_star)
    return omega_target


def width_tolerance(b: np.ndarray) -> float:
    """Widths above -tol count as feasible: rounding in the LP is ~1e-12 relative to |b|."""
    return 1e-9 * max(1.0, float(np.max(np.abs(b))))
