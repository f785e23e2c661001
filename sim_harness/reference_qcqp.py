"""The reference's feasible-parameter QCQP (24) with the input free, solved by Ipopt.

Built with numpy from the width's own definition (11), independently of the
CasADi derivation the C library uses: at the new parameters alpha*, the rows
of (19) with the virtual input a decision variable, and the margin w:

    min  (alpha* - alpha)' Q (alpha* - alpha),   Q = tau' tau + rho Gamma(t)
    s.t. e' M e + 2 e' P_eps G mu + s_0 w (+ sv (c3/eps) ((V(e) + V_f) w - V_f)) <= 0,
         A_mu v - b_mu + s_in w <= 0,   e' P_eps e - eta' P_eps eta <= 0,   omega - w <= 0,

over z = (alpha*, v, w), with e = eta + tau alpha - tau alpha* (tau = d(y^d, ydot^d)/d alpha,
the sign that makes e the new output error; see codegen/qcqp.py), v = mu + yddot^d(alpha*)
and mu = v - kappa_ddot alpha* (kappa_ddot = d yddot^d / d alpha). The paper's
version fixes mu = -K e (22) (its H, k, d, A, b); that makes w a lower bound of the
width at alpha* that can be far below it. Solved by CasADi's nlpsol with Ipopt,
the stand-in for the paper's fmincon.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg


def basis(t: float, degree: int, derivative: int = 0) -> np.ndarray:
    """d^k/dt^k [1, t, ..., t^deg]."""
    out = np.zeros(degree + 1)
    for j in range(derivative, degree + 1):
        c = 1.0
        for r in range(derivative):
            c *= j - r
        out[j] = c * t ** (j - derivative)
    return out


def desired_jacobians(t: float, m: int, degree: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """d y^d/d alpha, d ydot^d/d alpha, d yddot^d/d alpha (m x nalpha each), output-major alpha."""
    k = degree + 1
    out = []
    for der in range(3):
        B = np.zeros((m, m * k))
        for i in range(m):
            B[i, i * k:(i + 1) * k] = basis(t, degree, der)
        out.append(B)
    return tuple(out)


def gram_remaining(t: float, T: float, degree: int, derivative: int = 2) -> np.ndarray:
    """int_t^{t_end} phi^(r)(s) phi^(r)(s)' ds for the basis phi = (1, s, .., s^deg), t_end = max(T, t + T/4)."""
    t_end = max(T, t + 0.25 * T)
    k = degree + 1
    G = np.zeros((k, k))
    for i in range(derivative, k):
        for j in range(derivative, k):
            ci = np.prod([i - r for r in range(derivative)]) if derivative else 1.0
            cj = np.prod([j - r for r in range(derivative)]) if derivative else 1.0
            e = i + j - 2 * derivative + 1
            G[i, j] = ci * cj * (t_end**e - t**e) / e
    return G


@dataclass
class PaperQcqp:
    """The QCQP's data in the paper's form, z = (alpha*, w)."""

    Qc: np.ndarray      # cost: (alpha* - alpha)' Qc (alpha* - alpha)
    alpha: np.ndarray
    H: np.ndarray
    k: np.ndarray
    d: float
    A: np.ndarray
    b: np.ndarray
    s: np.ndarray       # row scales of w: CLF row first, then the input rows
    omega: float
    # The normalised width's CLF margin in V-rate units: + sv (c3/eps) ((V(e) + V_f) w - V_f) on the
    # CLF row, (c3/eps) (V(e) + V_f) = a' Hp a + kp' a + dp (e = eta + tau alpha - tau alpha*).
    sv: float = 0.0
    Hp: np.ndarray | None = None
    kp: np.ndarray | None = None
    dp: float = 0.0
    # reset_keep = "step_end": alpha* = alpha + Z delta (Z = kron(I_m, Z_b), robot/trajectory.py), so that
    # y^d, ydot^d, yddot^d at T stay; Ipopt then solves over (delta, w). None: alpha* free (the paper).
    Z: np.ndarray | None = None

    def clf_scale(self, a):
        """The CLF row's coefficient of w at alpha* = a."""
        if not self.sv:
            return self.s[0]
        return self.s[0] + self.sv * (a @ self.Hp @ a + self.kp @ a + self.dp)

    def constraints(self, z: np.ndarray) -> np.ndarray:
        a, w = z[:-1], z[-1]
        return np.r_[a @ self.H @ a + self.k @ a + self.d + self.clf_scale(a) * w,
                     self.A @ a + self.b + self.s[1:] * w, self.omega - w]

    def cost(self, z: np.ndarray) -> float:
        da = z[:-1] - self.alpha
        return float(da @ self.Qc @ da)


@dataclass
class PaperQcqpFree:
    """The QCQP's data with the input free (reset_input = "free"), z = (alpha*, v, w)."""

    Qc: np.ndarray      # cost: (alpha* - alpha)' Qc (alpha* - alpha)
    alpha: np.ndarray
    base: np.ndarray    # eta + tau alpha: e = base - tau alpha*
    tau: np.ndarray
    kappa_dd: np.ndarray
    M: np.ndarray
    PG: np.ndarray      # P_eps G
    A_mu: np.ndarray
    b_mu: np.ndarray
    s: np.ndarray       # row scales of w: CLF row first, then the input rows
    omega: float
    # The normalised width's CLF margin in V-rate units: + sv (c3/eps) ((V(e) + V_f) w - V_f).
    sv: float = 0.0
    kP: np.ndarray | None = None   # (c3/eps) P_eps
    kf: float = 0.0                # (c3/eps) V_f
    P: np.ndarray | None = None    # P_eps: the row V(e) <= V0 (the reset does not raise V)
    V0: float = 0.0
    Z: np.ndarray | None = None    # reset_keep = "step_end": alpha* = alpha + Z delta (see PaperQcqp)

    @property
    def m(self) -> int:
        return self.A_mu.shape[1]

    def split(self, z):
        na = self.alpha.size
        return z[:na], z[na:na + self.m], z[na + self.m]

    def clf_parts(self, a, v):
        """e, mu and the CLF row's scale of w at alpha* = a (numpy or CasADi)."""
        e = self.base - self.tau @ a
        mu = v - self.kappa_dd @ a
        return e, mu

    def constraints(self, z: np.ndarray) -> np.ndarray:
        a, v, w = self.split(np.asarray(z, float))
        e, mu = self.clf_parts(a, v)
        s0 = self.s[0] + (self.sv * (e @ self.kP @ e + self.kf) if self.sv else 0.0)
        g0 = e @ self.M @ e + 2 * e @ self.PG @ mu + s0 * w - self.sv * self.kf
        return np.r_[g0, self.A_mu @ v - self.b_mu + self.s[1:] * w, e @ self.P @ e - self.V0, self.omega - w]

    def cost(self, z: np.ndarray) -> float:
        da = z[:self.alpha.size] - self.alpha
        return float(da @ self.Qc @ da)

    def width_at(self, a: np.ndarray) -> tuple[float, np.ndarray]:
        """max w over v of the QCQP's rows at alpha* = a (the target row left out): the width LP (11)
        at a, by HiGHS. Returns (w, v)."""
        import scipy.optimize
        m = self.m
        e = self.base - self.tau @ a
        s0 = self.s[0] + (self.sv * (e @ self.kP @ e + self.kf) if self.sv else 0.0)
        # the CLF row in v: 2 e'PG (v - kdd a) + e'Me + s0 w - sv kf <= 0
        c_row = 2 * self.PG.T @ e
        rhs0 = -(e @ self.M @ e) + c_row @ (self.kappa_dd @ a) + self.sv * self.kf
        Aub = np.vstack([np.r_[c_row, s0], np.hstack([self.A_mu, self.s[1:, None]])])
        bub = np.r_[rhs0, self.b_mu]
        keep = np.any(Aub != 0, axis=1)
        c = np.zeros(m + 1)
        c[-1] = -1.0
        res = scipy.optimize.linprog(c, A_ub=Aub[keep], b_ub=bub[keep], bounds=[(None, None)] * (m + 1),
                                     method="highs")
        if res.status != 0:
            return -np.inf, np.zeros(m)
        return float(-res.fun), res.x[:m]

def _ipopt(z, f, g, z0, tol: float):
    """min f s.t. g <= 0 by Ipopt from z0 (the options both QCQP forms are checked with)."""
    solver = ca.nlpsol("qcqp", "ipopt", {"x": z, "f": f, "g": g},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": tol,
                        "ipopt.constr_viol_tol": 1e-12, "ipopt.max_iter": 3000, "ipopt.sb": "yes"})
    res = solver(x0=z0, lbg=-np.inf, ubg=0.0)
    return res, solver.stats(), np.array(res["x"]).ravel()


def _trajectory(q, x):
    """(alpha*, None, alpha* - alpha) from the trajectory variables x: alpha* itself, or delta with
    alpha* = alpha + Z delta (reset_keep "step_end")."""
    if q.Z is None:
        return x, None, x - ca.DM(q.alpha)
    da = ca.mtimes(ca.DM(q.Z), x)
    return ca.DM(q.alpha) + da, None, da


def _alpha_space(q, zs: np.ndarray, nt: int) -> np.ndarray:
    """Ipopt's answer with its trajectory variables mapped to alpha* (the z the constraints() take)."""
    if q.Z is None:
        return zs
    return np.r_[q.alpha + q.Z @ zs[:nt], zs[nt:]]


class ReferenceQcqp:
    """The QCQP for one robot (the CLF's P_eps, G, M) and an Ipopt solve. K and W of the paper's mu = -K e
    (22) are kept for comparison (width_study), not used by the QCQP."""

    def __init__(self, m: int, degree: int, T: float, F, G, P_eps, M, lqr_r: float, rho: float,
                 reg_derivative: int = 2, c3_over_eps: float = 0.0):
        self.m, self.degree, self.T, self.rho = m, degree, T, rho
        self.P_eps, self.c3_over_eps = P_eps, c3_over_eps
        self.G, self.M = G, 0.5 * (M + M.T)
        self.reg_derivative = reg_derivative  # 2: the library's choice; 0, 1 for the study in width_study.py
        # A term added to the cost's Q for studies of the least-change cost (reset_cost_study.py): f(t, tau) -> Q_extra.
        self.cost_extra = None
        R = lqr_r * np.eye(m)
        S = scipy.linalg.solve_continuous_are(F, G, P_eps, R)
        self.K = np.linalg.solve(R, G.T @ S)
        W0 = M - 2 * P_eps @ G @ self.K
        self.W = 0.5 * (W0 + W0.T)

    def build(self, t: float, alpha: np.ndarray, eta: np.ndarray, A_mu: np.ndarray, b_mu: np.ndarray,
              s: np.ndarray, omega: float, sv: float = 0.0, v_floor: float = 0.0, free: bool = False,
              keep: str = "none"):
        if free:
            return self.build_free(t, alpha, eta, A_mu, b_mu, s, omega, sv, v_floor, keep)
        B, Bd, Bdd = desired_jacobians(t, self.m, self.degree)
        tau = np.vstack([B, Bd])
        kappa_dd = Bdd
        W, K = self.W, self.K
        base = eta + tau @ alpha
        H = tau.T @ W @ tau
        k = -2 * base @ W @ tau
        d = float(base @ W @ base)
        A = A_mu @ (K @ tau + kappa_dd)
        b = -A_mu @ K @ base - b_mu
        Gam = np.kron(np.eye(self.m), gram_remaining(t, self.T, self.degree, self.reg_derivative))
        Qc = tau.T @ tau + self.rho * Gam
        if self.cost_extra is not None:
            Qc = Qc + self.cost_extra(t, tau)
        # (c3/eps) e' P_eps e with e = base - tau alpha*, for the normalised width's CLF margin.
        P = self.c3_over_eps * self.P_eps
        Hp = tau.T @ P @ tau
        # ... + sv (c3/eps) ((V(e) + V_f) w - V_f): the floor's constant joins d.
        kf = self.c3_over_eps * v_floor
        return PaperQcqp(Qc=Qc, alpha=alpha.copy(), H=0.5 * (H + H.T), k=k, d=d - sv * kf, A=A, b=b, s=s,
                         omega=omega, sv=sv, Hp=0.5 * (Hp + Hp.T), kp=-2 * base @ P @ tau,
                         dp=float(base @ P @ base) + kf, Z=self.keep_basis(keep))

    def keep_basis(self, keep: str) -> np.ndarray | None:
        """Z of reset_keep = "step_end" (alpha* = alpha + Z delta), None for "none"."""
        if keep == "none":
            return None
        if keep != "step_end":
            raise ValueError(f"unknown reset_keep {keep!r}")
        from robot.trajectory import step_end_basis_full
        return step_end_basis_full(self.m, self.T, self.degree)

    @staticmethod
    def initial_point(q) -> np.ndarray:
        """(alpha, w0): the current parameters with the largest w every row but the target allows
        (with the input free: initial_point_free)."""
        if isinstance(q, PaperQcqpFree):
            return ReferenceQcqp.initial_point_free(q)
        g = q.constraints(np.r_[q.alpha, 0.0])[:-1]
        s = np.r_[q.clf_scale(q.alpha), q.s[1:]]
        pos = s > 0
        w0 = float(np.min(-g[pos] / s[pos]))
        return np.r_[q.alpha, w0]

    def solve_ipopt(self, q, tol: float = 1e-14) -> dict:
        if isinstance(q, PaperQcqpFree):
            return self.solve_ipopt_free(q, tol)
        nt = q.alpha.size if q.Z is None else q.Z.shape[1]
        z = ca.MX.sym("z", nt + 1)
        a, _, da = _trajectory(q, z[:-1])
        w = z[-1]
        f = ca.mtimes([da.T, ca.DM(q.Qc), da])
        s0 = q.s[0]
        if q.sv:
            s0 = s0 + q.sv * (ca.mtimes([a.T, ca.DM(q.Hp), a]) + ca.dot(ca.DM(q.kp), a) + q.dp)
        g = ca.vertcat(ca.mtimes([a.T, ca.DM(q.H), a]) + ca.dot(ca.DM(q.k), a) + q.d + s0 * w,
                       ca.mtimes(ca.DM(q.A), a) + ca.DM(q.b) + ca.DM(q.s[1:]) * w,
                       q.omega - w)
        z0 = self.initial_point(q)
        res, stats, zs = _ipopt(z, f, g, z0 if q.Z is None else np.r_[np.zeros(nt), z0[-1]], tol)
        zs = _alpha_space(q, zs, nt)
        return {"z": zs, "alpha": zs[:-1], "w": float(zs[-1]), "f": float(res["f"]),
                "success": bool(stats["success"]), "status": stats["return_status"],
                "iterations": int(stats["iter_count"]), "violation": float(max(0.0, np.max(q.constraints(zs)))),
                "lam_g": np.array(res["lam_g"]).ravel()}

    def build_free(self, t: float, alpha: np.ndarray, eta: np.ndarray, A_mu: np.ndarray, b_mu: np.ndarray,
              s: np.ndarray, omega: float, sv: float = 0.0, v_floor: float = 0.0,
              keep: str = "none") -> PaperQcqpFree:
        B, Bd, Bdd = desired_jacobians(t, self.m, self.degree)
        tau = np.vstack([B, Bd])
        Gam = np.kron(np.eye(self.m), gram_remaining(t, self.T, self.degree, self.reg_derivative))
        Qc = tau.T @ tau + self.rho * Gam
        if self.cost_extra is not None:
            Qc = Qc + self.cost_extra(t, tau)
        return PaperQcqpFree(Qc=Qc, alpha=alpha.copy(), base=eta + tau @ alpha, tau=tau, kappa_dd=Bdd, M=self.M,
                         PG=self.P_eps @ self.G, A_mu=A_mu, b_mu=b_mu, s=s, omega=omega, sv=sv,
                         kP=self.c3_over_eps * self.P_eps, kf=self.c3_over_eps * v_floor, P=self.P_eps,
                         V0=float(eta @ self.P_eps @ eta), Z=self.keep_basis(keep))

    @staticmethod
    def initial_point_free(q: PaperQcqpFree) -> np.ndarray:
        """(alpha, v0, w0): the current parameters, the width LP's centre and its width there."""
        w0, v0 = q.width_at(q.alpha)
        if not np.isfinite(w0):
            v0 = q.kappa_dd @ q.alpha
            w0 = float(np.min(-q.constraints(np.r_[q.alpha, v0, 0.0])[1:-2] / np.where(q.s[1:] > 0, q.s[1:], 1)))
        return np.r_[q.alpha, v0, w0]

    def solve_ipopt_free(self, q: PaperQcqpFree, tol: float = 1e-14) -> dict:
        na, m = q.alpha.size, q.m
        nt = na if q.Z is None else q.Z.shape[1]
        z = ca.MX.sym("z", nt + m + 1)
        a, _, da = _trajectory(q, z[:nt])
        v, w = z[nt:nt + m], z[nt + m]
        f = ca.mtimes([da.T, ca.DM(q.Qc), da])
        e = ca.DM(q.base) - ca.mtimes(ca.DM(q.tau), a)
        mu = v - ca.mtimes(ca.DM(q.kappa_dd), a)
        s0 = q.s[0]
        if q.sv:
            s0 = s0 + q.sv * (ca.mtimes([e.T, ca.DM(q.kP), e]) + q.kf)
        g = ca.vertcat(ca.mtimes([e.T, ca.DM(q.M), e]) + 2 * ca.mtimes([e.T, ca.DM(q.PG), mu]) + s0 * w
                       - q.sv * q.kf,
                       ca.mtimes(ca.DM(q.A_mu), v) - ca.DM(q.b_mu) + ca.DM(q.s[1:]) * w,
                       ca.mtimes([e.T, ca.DM(q.P), e]) - q.V0,
                       q.omega - w)
        z0 = self.initial_point(q)
        res, stats, zs = _ipopt(z, f, g, z0 if q.Z is None else np.r_[np.zeros(nt), z0[na:]], tol)
        zs = _alpha_space(q, zs, nt)
        return {"z": zs, "alpha": zs[:na], "v": zs[na:na + m], "w": float(zs[-1]), "f": float(res["f"]),
                "success": bool(stats["success"]), "status": stats["return_status"],
                "iterations": int(stats["iter_count"]), "violation": float(max(0.0, np.max(q.constraints(zs)))),
                "lam_g": np.array(res["lam_g"]).ravel()}
