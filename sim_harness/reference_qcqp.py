"""The reference's feasible-parameter QCQP (24): the paper's H, k, d, A, b, solved by Ipopt.

Built from the paper's hand-simplified formulas (section III.C), with numpy,
independently of the CasADi derivation the C library uses:

    Q = tau' tau + rho Gamma(t)  (Gamma: the change of yddot^d over the rest of the step),  H = tau' W tau,  k' = -2 (eta + tau alpha)' W tau,
    d = (eta + tau alpha)' W (eta + tau alpha),
    A = A_mu (K tau + kappa_ddot),  b = -A_mu K (eta + tau alpha) - b_mu,

with W = sym(M - 2 P_eps G K) and tau = d(y^d, ydot^d)/d alpha (the sign that
makes e = eta - tau (alpha* - alpha) the new output error; see codegen/qcqp.py),
kappa_ddot = d yddot^d / d alpha. Solved by CasADi's nlpsol with Ipopt, the
stand-in for the paper's fmincon.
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


class ReferenceQcqp:
    """The paper's QCQP for one robot: LQR gain, W, and an Ipopt solve."""

    def __init__(self, m: int, degree: int, T: float, F, G, P_eps, M, lqr_r: float, rho: float,
                 reg_derivative: int = 2, c3_over_eps: float = 0.0):
        self.m, self.degree, self.T, self.rho = m, degree, T, rho
        self.P_eps, self.c3_over_eps = P_eps, c3_over_eps
        self.reg_derivative = reg_derivative  # 2: the library's choice; 0, 1 for the study in width_study.py
        R = lqr_r * np.eye(m)
        S = scipy.linalg.solve_continuous_are(F, G, P_eps, R)
        self.K = np.linalg.solve(R, G.T @ S)
        W0 = M - 2 * P_eps @ G @ self.K
        self.W = 0.5 * (W0 + W0.T)

    def build(self, t: float, alpha: np.ndarray, eta: np.ndarray, A_mu: np.ndarray, b_mu: np.ndarray,
              s: np.ndarray, omega: float, sv: float = 0.0, v_floor: float = 0.0) -> PaperQcqp:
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
        # (c3/eps) e' P_eps e with e = base - tau alpha*, for the normalised width's CLF margin.
        P = self.c3_over_eps * self.P_eps
        Hp = tau.T @ P @ tau
        # ... + sv (c3/eps) ((V(e) + V_f) w - V_f): the floor's constant joins d.
        kf = self.c3_over_eps * v_floor
        return PaperQcqp(Qc=Qc, alpha=alpha.copy(), H=0.5 * (H + H.T), k=k, d=d - sv * kf, A=A, b=b, s=s,
                         omega=omega, sv=sv, Hp=0.5 * (Hp + Hp.T), kp=-2 * base @ P @ tau,
                         dp=float(base @ P @ base) + kf)

    @staticmethod
    def initial_point(q: PaperQcqp) -> np.ndarray:
        """(alpha, w0): the current parameters with the largest w every row but the target allows."""
        g = q.constraints(np.r_[q.alpha, 0.0])[:-1]
        s = np.r_[q.clf_scale(q.alpha), q.s[1:]]
        pos = s > 0
        w0 = float(np.min(-g[pos] / s[pos]))
        return np.r_[q.alpha, w0]

    def solve_ipopt(self, q: PaperQcqp, tol: float = 1e-14) -> dict:
        nz = q.alpha.size + 1
        z = ca.MX.sym("z", nz)
        a, w = z[:-1], z[-1]
        da = a - ca.DM(q.alpha)
        f = ca.mtimes([da.T, ca.DM(q.Qc), da])
        s0 = q.s[0]
        if q.sv:
            s0 = s0 + q.sv * (ca.mtimes([a.T, ca.DM(q.Hp), a]) + ca.dot(ca.DM(q.kp), a) + q.dp)
        g = ca.vertcat(ca.mtimes([a.T, ca.DM(q.H), a]) + ca.dot(ca.DM(q.k), a) + q.d + s0 * w,
                       ca.mtimes(ca.DM(q.A), a) + ca.DM(q.b) + ca.DM(q.s[1:]) * w,
                       q.omega - w)
        solver = ca.nlpsol("qcqp", "ipopt", {"x": z, "f": f, "g": g},
                           {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": tol,
                            "ipopt.constr_viol_tol": 1e-12, "ipopt.max_iter": 3000, "ipopt.sb": "yes"})
        z0 = self.initial_point(q)
        res = solver(x0=z0, lbg=-np.inf, ubg=0.0)
        stats = solver.stats()
        zs = np.array(res["x"]).ravel()
        return {"z": zs, "alpha": zs[:-1], "w": float(zs[-1]), "f": float(res["f"]),
                "success": bool(stats["success"]), "status": stats["return_status"],
                "iterations": int(stats["iter_count"]), "violation": float(max(0.0, np.max(q.constraints(zs)))),
                "lam_g": np.array(res["lam_g"]).ravel()}
