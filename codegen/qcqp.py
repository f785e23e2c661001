"""The feasible-parameter optimisation (24), derived in CasADi from its definition.

Two forms, chosen by [feasibility].reset_input. "lqr" (the default, the
paper's): mu = -K e (22), z = (alpha*, w), the CLF row e'We + s_0 w <= 0 with
W = sym(M - 2 P_eps G K) (see _lqr_expressions). "free": the input is a decision
variable, as in the width LP (11). At a tick (t, x) with parameters alpha, find
new parameters alpha*, a law input v and a margin w:

    min   (alpha* - alpha)' (T'T + rho Gamma(t)) (alpha* - alpha)
    s.t.  e' M e + 2 e' P_eps G mu + s_0 w <= 0          CLF (20)-(21), mu = v - yddot^d(t, alpha*)
          R_i v + r_i + s_i w <= 0                      input rows (18) in v = mu + yddot^d
          V(e) - V(eta) <= 0                            the reset does not raise V
          omega_target - w <= 0                         the width target, (24)

where e = eta(t, x, alpha*) = eta + T (alpha* - alpha) is the output error the
new trajectory gives (exact: y^d is linear in alpha), T = d eta / d alpha.
These are the width LP's rows (11) at alpha*, with mu a decision variable as
the width lets it be: the width at alpha* is at least the QCQP's w, so
w >= omega_target > omega* is the guard's promise. The paper instead fixes
the input, mu = -K e (22), which turns the CLF row into the quadratic e'We <= 0,
W = sym(M - 2 P_eps G K), but makes the QCQP's w a lower bound of the width
that can be far below it: a target between omega* and the input rows' cap
then needed metres of change of y^d on biped3d (docs/mujoco.md, "Why the resets
failed on MuJoCo"). With mu free the CLF row is bilinear in (e, mu), so the
QCQP is nonconvex on every robot where that row is active.

The input rows are (18) written in v = mu + yddot^d: every input constraint
A_u u <= b_u is affine in u, and u is affine in v by (15), u = N (v - Jdot qdot) + h,
so the rows are R v + r <= 0 with R and r computed by the C runtime from the
tick's data (torque bounds: R = +-N, r = +-(h - N Jdot qdot) - u_max; ZMP rows
likewise through the contact wrench). They do not depend on alpha*: the
input rows' own margin (the width LP without the CLF row) caps what any
reset can reach, and the runtime checks it first. The row scales s are 1
for the paper's width (11); for the normalised width the input rows' norms
in normalised torque space (u_max_i on the torque rows) and, on the CLF row,
s_0 = 0 with the margin in V-rate units instead:
e'Me + 2 e'P_eps G mu + sv (c3/eps) ((V(e) + V_f) w - V_f) <= 0 (sv = 1), the
width LP's CLF row a'mu + (c3/eps) (V + V_f) w <= b + (c3/eps) V_f.

The paper's cost (alpha* - alpha)' tau' tau (alpha* - alpha) has rank 2m < nalpha:
only the shift of eta at this instant is priced, and the other nalpha - 2m
directions are free. rho Gamma(t) prices them: Gamma(t) is the Gram matrix of
the basis' second derivatives over the rest of the step, [t, max(T, t + T/4)],
so the regulariser is rho times the integral of |yddot^d(s, alpha*) -
yddot^d(s, alpha)|^2 over the coming part of the step: the least change of the
planned accelerations. A shift of position and velocity made now costs it
nothing, so the new trajectory keeps the offset the reset chose rather than
steering back to the old plan (which re-creates the infeasibility a tick
later). Evidence, on the Fig. 1 scenario (docs/feasibility.md): regularising the change
of y^d itself, or of ydot^d, makes the reference hybrid controller reset on
about 120 of the step's ticks; of yddot^d, once. v does not enter the cost.

Keeping the step end ([feasibility].reset_keep = "step_end"). On a walking robot y^d(T) is the
footfall and the state at touchdown, and the least change above moves it by cm. With "step_end" the
reset keeps y^d, ydot^d and yddot^d at T of every output exactly, as a hard constraint by
parametrisation: alpha* = alpha + Z delta, Z = kron(I_m, Z_b) with Z_b an orthonormal basis of the null
space of the 3 x (deg + 1) end-condition matrix at T (robot/trajectory.py step_end_basis: the
polynomials with a triple root at T). z's trajectory variables are then delta (m (deg - 2): 2m for
degree 4) in place of alpha*; the rows are the same functions of alpha*, the cost is
(Z delta)' (T'T + rho Gamma) (Z delta), and T Z (2 x 2 blocks [p(t); p'(t)] of p = (t - T)^3, (t - T)^4,
determinant (t - T)^6 before orthonormalisation) is invertible for t != T and vanishes at t = T: the
re-plan loses its authority over eta at the step's end, where rho Gamma keeps the cost definite.

Sign note. The paper writes eta* = tau (alpha* - alpha) with tau = d eta / d alpha
and the shifted CLF V* = (eta - eta*)' P_eps (eta - eta*). Its H, k, d, A, b
follow from e = eta - tau (alpha* - alpha), which is the new output error only
if tau = -d eta / d alpha = d(y^d, ydot^d)/d alpha: with tau as (23) states, the
shift would move the trajectory the wrong way. We derive from e = eta(alpha*)
and check against the reference's paper-form rows with tau = d(y^d, ydot^d)/d alpha.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg

from .clf import ResClf
from .records import QcqpLayout, QpProblem, osqp_settings
from robot.trajectory import desired_outputs, step_end_basis_full


@dataclass
class Lqr:
    K: np.ndarray
    S: np.ndarray
    W: np.ndarray       # sym(M - 2 P_eps G K)
    W_plus: np.ndarray  # its positive semidefinite part


def lqr(clf: ResClf, r: float) -> Lqr:
    """K = R^-1 G' S, S from the CARE with state weight P_eps and input weight R = r I, (22)."""
    m = clf.G.shape[1]
    R = r * np.eye(m)
    S = scipy.linalg.solve_continuous_are(clf.F, clf.G, clf.P_eps, R)
    S = 0.5 * (S + S.T)
    K = np.linalg.solve(R, clf.G.T @ S)
    W = clf.M - 2 * clf.P_eps @ clf.G @ K
    W = 0.5 * (W + W.T)
    ev, V = np.linalg.eigh(W)
    W_plus = (V * np.maximum(ev, 0.0)) @ V.T
    return Lqr(K=K, S=S, W=W, W_plus=0.5 * (W_plus + W_plus.T))


def qcqp_layout(spec, n: int) -> QcqpLayout:
    """The QCQP's sizes and p's layout for a robot spec with n joints (the one source of
    feasctrl_robot_layout.h's FEASCTRL_QCQP_P_* and of the generated qcqp functions' p)."""
    return QcqpLayout(n=n, m=spec.n_outputs, nalpha=spec.n_outputs * (spec.degree + 1), nzmp=spec.nzmp,
                      free_input=spec.reset_input == "free", keep_step_end=spec.reset_keep == "step_end")


def gram_remaining(t, T: float, degree: int):
    """Gamma(t)_jk = int_t^{t_end} phi_j''(s) phi_k''(s) ds, phi_j = s^j, t_end = max(T, t + T/4)."""
    t_end = ca.fmax(T, t + 0.25 * T)
    k = degree + 1
    G = ca.SX.zeros(k, k)
    for i in range(2, k):
        for j in range(2, k):
            e = i + j - 3
            G[i, j] = i * (i - 1) * j * (j - 1) * (t_end**e - t**e) / e
    return G


def clf_curvature(clf: ResClf) -> tuple[np.ndarray, np.ndarray]:
    """The CLF row's Hessian in (e, mu) at w = 0, C0 = [[2M, 2 P_eps G], [2 G' P_eps, 0]] (indefinite:
    the row is bilinear in e and mu), and its positive semidefinite part C0+ for the convexified Hessian."""
    m2, m = clf.G.shape
    C0 = np.zeros((m2 + m, m2 + m))
    C0[:m2, :m2] = 2 * clf.M
    C0[:m2, m2:] = 2 * clf.P_eps @ clf.G
    C0[m2:, :m2] = C0[:m2, m2:].T
    C0 = 0.5 * (C0 + C0.T)
    ev, V = np.linalg.eigh(C0)
    Cp = (V * np.maximum(ev, 0.0)) @ V.T
    return C0, 0.5 * (Cp + Cp.T)


def _parameters(layout: QcqpLayout, z, degree: int, T: float):
    """p (QcqpLayout.p_parts) unpacked, and the shifted error e = eta(alpha*) with yddot^d(alpha*).

    Both QCQP forms share it. alpha* = z[:nalpha] (reset_keep "none"), or alpha* = alpha + Z delta with
    delta = z[:ntraj] and Z = kron(I_m, Z_b) the step-end basis (reset_keep "step_end": y^d, ydot^d,
    yddot^d at T unchanged). The measured part of eta does not move, the desired part does. Returns
    (p, parts, R, e, yddot^d(alpha*), x, da): x = z's trajectory variables, da = alpha* - alpha."""
    m, na = layout.m, layout.nalpha
    p = ca.SX.sym("p", layout.np)
    parts = {name: p[k:k + size] for name, (k, size) in layout.p_offsets().items()}
    t, alpha, eta = parts["t"], parts["alpha"], parts["eta"]
    R = ca.reshape(parts["R"], layout.nin, m)
    if layout.keep_step_end:
        x = z[:layout.ntraj]
        da = ca.mtimes(ca.DM(step_end_basis_full(m, T, degree)), x)
        a_star = alpha + da
    else:
        x = a_star = z[:na]
        da = None
    yd, ydd, yddd = desired_outputs(t, a_star, m, degree)
    yd0, ydd0, _ = desired_outputs(t, alpha, m, degree)
    e = eta - ca.vertcat(yd - yd0, ydd - ydd0)
    if da is None:
        da = a_star - alpha
    return p, parts, R, e, yddd, x, da


def _lqr_expressions(layout: QcqpLayout, clf: ResClf, lq: Lqr, T: float, degree: int, rho: float,
                     v_floor: float = 0.0):
    """reset_input = "lqr": the QCQP under mu = -K e (22) as SX expressions in z = (alpha*, w) and p."""
    m, nt = layout.m, layout.ntraj
    z = ca.SX.sym("z", layout.nz)
    p, parts, R, e, yddd, a_star, da = _parameters(layout, z, degree, T)
    t = parts["t"]
    r, s, sv, omega = parts["r"], parts["s"], parts["sv"], parts["omega"]
    w = z[nt]
    Tm = ca.jacobian(e, a_star)                       # T = d eta / d alpha (or T Z: d eta / d delta)
    mu = -ca.mtimes(ca.DM(lq.K), e)                   # (22)
    W = ca.DM(lq.W)
    # The CLF row's margin: s_0 w (the paper's width), plus, for the normalised
    # width, w in V-rate units above the floor V_f: the width LP's CLF row
    # a'mu + kappa (V + V_f) w <= b + kappa V_f, kappa = c3/eps, at mu = -K e
    # (bilinear in (e, w); c_runtime/src/width_scale.h).
    kappa = clf.c3 / clf.epsilon
    kappa_v = kappa * (ca.mtimes([e.T, ca.DM(clf.P_eps), e]) + v_floor)
    g_clf = ca.mtimes([e.T, W, e]) + (s[0] + sv * kappa_v) * w - sv * kappa * v_floor
    g_in = ca.mtimes(R, mu + yddd) + r + s[1:] * w    # (18) at alpha*, through (15)
    g = ca.vertcat(g_clf, g_in, omega - w)
    Gam = gram_remaining(t, T, degree)
    reg = ca.SX(0)
    kk = degree + 1
    for i in range(m):
        di = da[i * kk:(i + 1) * kk]
        reg += ca.mtimes([di.T, Gam, di])
    Td = ca.mtimes(Tm, a_star if layout.keep_step_end else da)   # T (alpha* - alpha) = (T Z) delta
    f = ca.dot(Td, Td) + rho * reg
    return z, p, f, g, e, Tm, mu


def _lqr_functions(prefix: str, layout: QcqpLayout, clf: ResClf, lq: Lqr, T: float, degree: int,
                   rho: float, v_floor: float = 0.0) -> list[ca.Function]:
    """reset_input = "lqr": the functions the C SQP evaluates (see qcqp_functions).

    ``qcqp_eval(z, p) -> (f, grad_f, g, jac_g)``;
    ``qcqp_hess(z, lam, p) -> (H, H_convex)``: the exact Hessian of the Lagrangian
    f + lam' g (upper triangle used), and the same with the CLF row's
    curvature replaced by its positive semidefinite part W+ (positive definite,
    used where the exact one is not).
    """
    z, p, f, g, e, Tm, _ = _lqr_expressions(layout, clf, lq, T, degree, rho, v_floor)
    lam = ca.SX.sym("lam", layout.ng)
    grad_f = ca.gradient(f, z)
    jac_g = ca.jacobian(g, z)
    L = f + ca.dot(lam, g)
    H = ca.hessian(L, z)[0]
    # Convexified: the CLF row's Hessian 2 T' W T with W+ in place of W.
    H_f = ca.hessian(f, z)[0]
    Tz = ca.horzcat(Tm, ca.SX.zeros(Tm.shape[0], 1))
    # W + sv w (c3/eps) P_eps is the CLF row's curvature in e; W+ + max(sv w, 0) (c3/eps) P_eps
    # bounds its positive part from above (P_eps is positive definite); the (e, w) cross term is left out.
    sv = p[layout.p_offset("sv")]
    curv = ca.DM(lq.W_plus) + ca.fmax(sv * z[layout.ntraj], 0) * (clf.c3 / clf.epsilon) * ca.DM(clf.P_eps)
    H_cvx = H_f + 2 * ca.fmax(lam[0], 0) * ca.mtimes([Tz.T, curv, Tz])
    opts = {"cse": True}
    ev = ca.Function(f"{prefix}_qcqp_eval", [z, p], [f, grad_f, g, ca.densify(jac_g)],
                     ["z", "p"], ["f", "grad_f", "g", "jac_g"], opts)
    hs = ca.Function(f"{prefix}_qcqp_hess", [z, lam, p], [ca.densify(H), ca.densify(H_cvx)],
                     ["z", "lam", "p"], ["H", "H_convex"], opts)
    return [ev, hs]


def _free_expressions(layout: QcqpLayout, clf: ResClf, lq: Lqr | None, T: float, degree: int, rho: float,
                     v_floor: float = 0.0):
    """The QCQP as SX expressions in z = (alpha*, v, w) and p (see QcqpLayout.p_parts).

    Returns (z, p, f, g, e, Tm, mu): e and mu = v - yddot^d(alpha*) the CLF row's arguments, Tm = d e / d alpha*.
    lq is unused (the QCQP leaves mu free; kept for the pipeline's signature)."""
    m, nt = layout.m, layout.ntraj
    z = ca.SX.sym("z", layout.nz)
    p, parts, R, e, yddd, a_star, da = _parameters(layout, z, degree, T)
    t, eta = parts["t"], parts["eta"]
    r, s, sv, omega = parts["r"], parts["s"], parts["sv"], parts["omega"]
    v, w = z[nt:nt + m], z[nt + m]
    Tm = ca.jacobian(e, a_star)                       # T = d eta / d alpha (or T Z: d eta / d delta)
    mu = v - yddd                                     # (15): v = mu + yddot^d(alpha*)
    P, M, G = ca.DM(clf.P_eps), ca.DM(clf.M), ca.DM(clf.G)
    # The CLF row (21) with mu free: e'Me + 2 e'P G mu (A_CLF mu - b_CLF at alpha*), plus its margin:
    # s_0 w (the paper's width) and, for the normalised width, w in V-rate units above the floor V_f:
    # the width LP's CLF row a'mu + kappa (V + V_f) w <= b + kappa V_f, kappa = c3/eps
    # (c_runtime/src/width_scale.h).
    kappa = clf.c3 / clf.epsilon
    kappa_v = kappa * (ca.mtimes([e.T, P, e]) + v_floor)
    g_clf = (ca.mtimes([e.T, M, e]) + 2 * ca.mtimes([e.T, P, G, mu]) + (s[0] + sv * kappa_v) * w
             - sv * kappa * v_floor)
    g_in = ca.mtimes(R, v) + r + s[1:] * w            # (18) through (15): independent of alpha*
    # The reset does not raise V: V(e(alpha*)) <= V(eta). Without it the least change trades V for the
    # CLF row's margin (Fig. 1: V rose at every one of 54 resets and grew on average after 44 of them).
    g_v = ca.mtimes([e.T, P, e]) - ca.mtimes([eta.T, P, eta])
    g = ca.vertcat(g_clf, g_in, g_v, omega - w)
    Gam = gram_remaining(t, T, degree)
    reg = ca.SX(0)
    kk = degree + 1
    for i in range(m):
        di = da[i * kk:(i + 1) * kk]
        reg += ca.mtimes([di.T, Gam, di])
    Td = ca.mtimes(Tm, a_star if layout.keep_step_end else da)   # T (alpha* - alpha) = (T Z) delta
    f = ca.dot(Td, Td) + rho * reg
    return z, p, f, g, e, Tm, mu


def _free_functions(prefix: str, layout: QcqpLayout, clf: ResClf, lq: Lqr | None, T: float, degree: int,
                   rho: float, v_floor: float = 0.0) -> list[ca.Function]:
    """The functions the C SQP evaluates: f, g and their derivatives, and the Lagrangian's Hessian.

    ``qcqp_eval(z, p) -> (f, grad_f, g, jac_g)``;
    ``qcqp_hess(z, lam, p) -> (H, H_convex)``: the exact Hessian of the Lagrangian
    f + lam' g (upper triangle used; never positive definite, its v block is 0), and a
    positive semidefinite one with the CLF row's curvature in (e, mu) replaced by an upper
    bound, C0+ + 2 max(sv w kappa, 0) blkdiag(P_eps, 0) (C0+ the positive part of its w = 0
    curvature; the (e, w) cross term left out). The SQP shifts it until it is definite.
    """
    z, p, f, g, e, Tm, mu = _free_expressions(layout, clf, lq, T, degree, rho, v_floor)
    lam = ca.SX.sym("lam", layout.ng)
    grad_f = ca.gradient(f, z)
    jac_g = ca.jacobian(g, z)
    L = f + ca.dot(lam, g)
    H = ca.hessian(L, z)[0]
    H_f = ca.hessian(f, z)[0]
    Jy = ca.jacobian(ca.vertcat(e, mu), z)            # (e, mu) is affine in z
    _, Cp = clf_curvature(clf)
    m2 = 2 * layout.m
    Pblk = np.zeros_like(Cp)
    Pblk[:m2, :m2] = clf.P_eps
    kappa = clf.c3 / clf.epsilon
    sv, w = p[layout.p_offset("sv")], z[layout.nz - 1]
    curv = ca.DM(Cp) + 2 * ca.fmax(sv * w * kappa, 0) * ca.DM(Pblk)
    H_cvx = H_f + ca.fmax(lam[0], 0) * ca.mtimes([Jy.T, curv, Jy])
    H_cvx += ca.fmax(lam[layout.ng - 2], 0) * ca.hessian(g[layout.ng - 2], z)[0]   # V row: 2 T'P T, convex
    opts = {"cse": True}
    ev = ca.Function(f"{prefix}_qcqp_eval", [z, p], [f, grad_f, g, ca.densify(jac_g)],
                     ["z", "p"], ["f", "grad_f", "g", "jac_g"], opts)
    hs = ca.Function(f"{prefix}_qcqp_hess", [z, lam, p], [ca.densify(H), ca.densify(H_cvx)],
                     ["z", "lam", "p"], ["H", "H_convex"], opts)
    return [ev, hs]


def qcqp_expressions(layout: QcqpLayout, clf: ResClf, lq: Lqr, T: float, degree: int, rho: float,
                     v_floor: float = 0.0):
    """The QCQP as SX expressions in z and p (see QcqpLayout): (z, p, f, g, e, Tm, mu), z = (alpha*, w) for
    reset_input "lqr" (mu = -K e), (alpha*, v, w) for "free" (mu = v - yddot^d(alpha*))."""
    fn = _free_expressions if layout.free_input else _lqr_expressions
    return fn(layout, clf, lq, T, degree, rho, v_floor)


def qcqp_functions(prefix: str, layout: QcqpLayout, clf: ResClf, lq: Lqr, T: float, degree: int,
                   rho: float, v_floor: float = 0.0) -> list[ca.Function]:
    """The functions the C SQP evaluates: ``qcqp_eval(z, p) -> (f, grad_f, g, jac_g)`` and
    ``qcqp_hess(z, lam, p) -> (H, H_convex)`` (the exact Hessian of the Lagrangian, upper triangle used,
    and a positive semidefinite replacement where the CLF row's curvature is indefinite)."""
    fn = _free_functions if layout.free_input else _lqr_functions
    return fn(prefix, layout, clf, lq, T, degree, rho, v_floor)


def sqp_qp_pattern(layout: QcqpLayout) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sparsity (Pp, Pi, Ap, Ai) of the SQP's QP subproblem over the step d = (d alpha*, d v, d w):
    records.SqpQpLayout (layout.sqp_qp()), the one source of this pattern and of the
    FEASCTRL_QP_SQP_* macros the C runtime (c_runtime/src/sqp.c) fills the values by.

    P: the Lagrangian's Hessian, dense upper triangle (column j holds rows 0..j).
    A: the constraints' Jacobian; every row but the last (omega_target - w <= 0)
    dense (the input rows' alpha* columns are zeros, kept for one pattern), the last only in w.
    """
    sq = layout.sqp_qp()
    Pp, Pi = sq.P_pattern()
    Ap, Ai = sq.A_pattern()
    return Pp, Pi, Ap, Ai


def sqp_qp_problem(layout: QcqpLayout, max_iter: int) -> QpProblem:
    """The SQP subproblem as an OSQP problem with its fixed pattern and representative values."""
    import scipy.sparse as sp

    nz, ng = layout.nz, layout.ng
    Pp, Pi, Ap, Ai = sqp_qp_pattern(layout)
    rng = np.random.default_rng(2)
    # Representative, non-zero values (a diagonally dominant P, a random A): replaced every iteration.
    Px = np.array([1.0 + nz if i == j else 0.01 for j, rows in enumerate(layout.sqp_qp().P_column_rows())
                   for i in rows])
    Ax = rng.uniform(0.5, 1.5, len(Ai))
    P = sp.csc_matrix((Px, Pi, Pp), shape=(nz, nz))
    A = sp.csc_matrix((Ax, Ai, Ap), shape=(ng, nz))
    settings = osqp_settings(eps_abs=1e-6, eps_rel=1e-6, max_iter=max_iter, rho=0.1, check_termination=5)
    return QpProblem(name="the SQP subproblem of the QCQP (24)", P=P, q=np.ones(nz), A=A, l=np.full(ng, -1e30),
                     u=np.ones(ng), settings=settings)
