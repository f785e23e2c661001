"""Peer solvers on the controller's own problems: the tick QP (19), the width LP (11), the QCQP (24).

Every peer is timed by the time it reports for its solve (setup excluded)
where it reports one; where it does not (quadprog), by time.perf_counter
around the call alone, and the result says which ("timer"). Accuracy is
against a high-accuracy solution, checked by its KKT residuals.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import osqp
import quadprog
import scipy.optimize
import scipy.sparse as sp

INF = 1e30


# ---- the tick QP: min mu'mu s.t. A mu <= b -------------------------------------------

def kkt(A: np.ndarray, b: np.ndarray, mu: np.ndarray, lam: np.ndarray | None) -> dict:
    """KKT residuals of min 1/2 mu'mu s.t. A mu <= b at (mu, lam): stationarity mu + A'lam,
    primal violation, dual sign, complementarity (absolute; scale: max(1, |b|_inf))."""
    r = A @ mu - b
    out = dict(primal=float(max(0.0, r.max())))
    if lam is not None:
        out.update(stationarity=float(np.abs(mu + A.T @ lam).max()), dual=float(max(0.0, -lam.min())),
                   complementarity=float(np.abs(lam * r).max()))
    return out


def qp_reference(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
    """The high-accuracy answer: quadprog's Goldfarb-Idnani (exact active set, double), with its KKT residuals."""
    m = A.shape[1]
    x, _, _, _, lam, _ = quadprog.solve_qp(np.eye(m), np.zeros(m), -A.T, -b, 0)
    return x, lam, kkt(A, b, x, lam)


def accuracy(A, b, mu, mu_ref) -> dict:
    scale = max(1.0, float(np.abs(mu_ref).max()))
    bs = max(1.0, float(np.abs(b).max()))
    return dict(err=float(np.abs(mu - mu_ref).max() / scale), viol=float(max(0.0, (A @ mu - b).max()) / bs))


def _dense_csc(A: np.ndarray) -> sp.csc_matrix:
    """A as CSC with every entry stored (zeros too), so that later updates keep the pattern."""
    nr, m = A.shape
    indptr = np.arange(0, nr * m + 1, nr)
    indices = np.tile(np.arange(nr), m)
    return sp.csc_matrix((A.ravel(order="F"), indices, indptr), shape=(nr, m))


@dataclass
class PeerResult:
    mu: np.ndarray | None
    time: float          # seconds, as reported (or perf_counter where "timer" says so)
    ok: bool
    iters: int = -1


class OsqpLikeOurs:
    """OSQP's Python interface with the embedded solver's settings (codegen/tick_qp.py osqp_settings):
    one solver for the run, its data updated tick by tick, warm-started from the previous tick as
    ours is. Time: info.solve_time (+ polish_time, 0 here: polishing off), update excluded."""

    name = "osqp (our settings, warm)"
    timer = "info.solve_time"

    def __init__(self, settings: dict):
        self.settings = dict(settings)
        self.solver = None

    def solve(self, A, b) -> PeerResult:
        m = A.shape[1]
        if self.solver is None:
            self.solver = osqp.OSQP()
            self.solver.setup(sp.eye(m, format="csc"), np.zeros(m), _dense_csc(A), np.full(len(b), -INF), b,
                              verbose=False, **self.settings)
        else:
            self.solver.update(Ax=A.ravel(order="F"), u=b)
        r = self.solver.solve(raise_error=False)
        ok = r.info.status in ("solved", "solved inaccurate")
        return PeerResult(mu=np.array(r.x), time=r.info.solve_time + r.info.polish_time, ok=ok, iters=r.info.iter)


class OsqpTight:
    """OSQP cold, per QP, at the reference controller's tolerances: eps 1e-10, polished.
    Time: info.solve_time + info.polish_time (setup excluded)."""

    name = "osqp (tight, cold)"
    timer = "info.solve_time + info.polish_time"

    def solve(self, A, b) -> PeerResult:
        m = A.shape[1]
        s = osqp.OSQP()
        s.setup(sp.eye(m, format="csc"), np.zeros(m), _dense_csc(A), np.full(len(b), -INF), b, verbose=False,
                eps_abs=1e-10, eps_rel=1e-10, max_iter=20000, polishing=True, polish_refine_iter=10)
        r = s.solve(raise_error=False)
        ok = r.info.status == "solved"
        return PeerResult(mu=np.array(r.x), time=r.info.solve_time + r.info.polish_time, ok=ok, iters=r.info.iter)


class Daqp:
    """DAQP (dual active set), default settings. Time: its info['solve_time']."""

    name = "daqp"
    timer = "info['solve_time']"

    def __init__(self):
        import daqp
        self.daqp = daqp

    def solve(self, A, b) -> PeerResult:
        m = A.shape[1]
        x, _, flag, info = self.daqp.solve(np.eye(m), np.zeros(m), np.ascontiguousarray(A), b, np.full(len(b), -INF),
                                           np.zeros(len(b), dtype=np.int32))
        return PeerResult(mu=np.array(x), time=info["solve_time"], ok=flag == 1, iters=int(info["iterations"]))


class ProxQp:
    """ProxQP (proxsuite), dense backend, eps_abs 1e-9. Time: results.info.solve_time (microseconds)."""

    name = "proxqp (dense, eps 1e-9)"
    timer = "results.info.solve_time"

    def __init__(self):
        import proxsuite
        self.px = proxsuite

    def solve(self, A, b) -> PeerResult:
        m = A.shape[1]
        qp = self.px.proxqp.dense.QP(m, 0, len(b))
        qp.settings.eps_abs = 1e-9
        qp.settings.eps_rel = 0.0
        qp.settings.compute_timings = True
        qp.init(np.eye(m), np.zeros(m), None, None, A, np.full(len(b), -INF), b)
        qp.solve()
        ok = qp.results.info.status == self.px.proxqp.QPSolverOutput.PROXQP_SOLVED
        return PeerResult(mu=np.array(qp.results.x), time=qp.results.info.solve_time * 1e-6, ok=ok,
                          iters=int(qp.results.info.iter))


class Piqp:
    """PIQP, dense backend, eps_abs 1e-9. Time: result.info.solve_time (seconds)."""

    name = "piqp (dense, eps 1e-9)"
    timer = "result.info.solve_time"

    def __init__(self):
        import piqp
        self.piqp = piqp

    def solve(self, A, b) -> PeerResult:
        m = A.shape[1]
        s = self.piqp.DenseSolver()
        s.settings.eps_abs = 1e-9
        s.settings.eps_rel = 0.0
        s.settings.compute_timings = True
        s.setup(np.eye(m), np.zeros(m), None, None, A, np.full(len(b), -np.inf), b)
        st = s.solve()
        return PeerResult(mu=np.array(s.result.x), time=s.result.info.solve_time,
                          ok=st == self.piqp.PIQP_SOLVED, iters=int(s.result.info.iter))


class Quadprog:
    """quadprog (Goldfarb-Idnani): it reports no time, so time.perf_counter around solve_qp alone."""

    name = "quadprog"
    timer = "time.perf_counter around solve_qp"

    def solve(self, A, b) -> PeerResult:
        m = A.shape[1]
        G, a, C = np.eye(m), np.zeros(m), np.ascontiguousarray(-A.T)
        nb = -b
        t0 = time.perf_counter()
        try:
            x = quadprog.solve_qp(G, a, C, nb, 0)[0]
            ok = True
        except ValueError:
            x, ok = None, False
        t = time.perf_counter() - t0
        return PeerResult(mu=x, time=t, ok=ok)


class QpOases:
    """qpOASES through CasADi's conic (dense, built once). Time: CasADi's stats t_wall_solver
    (qpOASES's init and solve of that call)."""

    name = "qpoases (casadi conic)"
    timer = "stats()['t_wall_solver']"

    def __init__(self, nrows: int, m: int):
        self.s = ca.conic("tick", "qpoases", {"h": ca.Sparsity.dense(m, m), "a": ca.Sparsity.dense(nrows, m)},
                          {"printLevel": "none", "error_on_fail": False})
        self.H = np.eye(m)

    def solve(self, A, b) -> PeerResult:
        r = self.s(h=self.H, g=np.zeros(A.shape[1]), a=A, lba=-np.inf, uba=b)
        st = self.s.stats()
        return PeerResult(mu=np.array(r["x"]).ravel(), time=st["t_wall_solver"], ok=bool(st["success"]),
                          iters=int(st.get("iter_count", -1)))


def qp_peers(robot, nrows: int, m: int) -> list:
    from codegen.tick_qp import osqp_settings
    return [OsqpLikeOurs(osqp_settings(robot)), OsqpTight(), Daqp(), ProxQp(), Piqp(), Quadprog(), QpOases(nrows, m)]


# ---- the width LP: max w s.t. A mu + w s <= b -------------------------------------------

def width_lp_data(A, b, scales):
    """The LP as the reference states it (sim_harness/reference.py width_of): rows divided by their scales."""
    s = np.ones(len(b)) if scales is None else np.asarray(scales, float)
    keep = s > 1e-12 * max(1.0, float(np.max(s)))
    A2, b2 = A[keep] / s[keep, None], b[keep] / s[keep]
    N, m = A2.shape
    c = np.zeros(m + 1)
    c[-1] = -1.0
    return c, np.hstack([A2, np.ones((N, 1))]), b2


def highs_scipy(A, b, scales) -> tuple[float, float, bool]:
    """scipy.optimize.linprog(method='highs'), the reference's tolerances (1e-10); scipy reports no
    solve time, so time.perf_counter around linprog (its Python wrapping included)."""
    c, Aub, bub = width_lp_data(A, b, scales)
    opts = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
    t0 = time.perf_counter()
    res = scipy.optimize.linprog(c, A_ub=Aub, b_ub=bub, bounds=[(None, None)] * len(c), method="highs",
                                 options=opts)
    t = time.perf_counter() - t0
    if res.status == 3:
        return np.inf, t, True
    return (float(-res.fun) if res.status == 0 else np.nan), t, res.status == 0


class HighsPy:
    """HiGHS through highspy, one Highs object per LP, the reference's tolerances. Time: Highs's own
    run clock (getRunTime() after run(): a fresh object's run only; model passing excluded)."""

    name = "highs (highspy)"
    timer = "Highs.getRunTime()"

    def __init__(self):
        import highspy
        self.h = highspy

    def solve(self, A, b, scales) -> tuple[float, float, bool]:
        c, Aub, bub = width_lp_data(A, b, scales)
        hs = self.h
        h = hs.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("primal_feasibility_tolerance", 1e-10)
        h.setOptionValue("dual_feasibility_tolerance", 1e-10)
        lp = hs.HighsLp()
        nv = len(c)
        lp.num_col_ = nv
        lp.num_row_ = Aub.shape[0]
        lp.col_cost_ = c
        lp.col_lower_ = np.full(nv, -hs.kHighsInf)
        lp.col_upper_ = np.full(nv, hs.kHighsInf)
        lp.row_lower_ = np.full(Aub.shape[0], -hs.kHighsInf)
        lp.row_upper_ = bub
        csc = sp.csc_matrix(Aub)
        lp.a_matrix_.format_ = hs.MatrixFormat.kColwise
        lp.a_matrix_.start_ = csc.indptr
        lp.a_matrix_.index_ = csc.indices
        lp.a_matrix_.value_ = csc.data
        h.passModel(lp)
        h.run()
        t = h.getRunTime()
        st = h.getModelStatus()
        if st == hs.HighsModelStatus.kUnbounded:
            return np.inf, t, True
        ok = st == hs.HighsModelStatus.kOptimal
        return (-h.getInfo().objective_function_value if ok else np.nan), t, ok


# ---- the QCQP (24), paper form, as CasADi NLPs ------------------------------------------------

class QcqpNlp:
    """The reference's QCQP (sim_harness/reference_qcqp.py PaperQcqp) as ONE parametric CasADi NLP
    (SX, built once per robot: only the solves are timed), z = (alpha*, w):

        min (alpha* - alpha)' Qc (alpha* - alpha)
        s.t. alpha*'H alpha* + k'alpha* + d + (s0 + sv (alpha*'Hp alpha* + kp'alpha* + dp)) w <= 0,
             A alpha* + b + s_rest w <= 0,  omega - w <= 0

    solved from ReferenceQcqp.initial_point by Ipopt (the reference's options) and by sqpmethod with
    qpOASES and with OSQP as its QP solver. Time: CasADi's stats()['t_wall_total'] of the nlpsol call
    (record_time on)."""

    def __init__(self, nalpha: int, nrows: int):
        na, ni = nalpha, nrows - 1
        self.na, self.ni = na, ni
        z = ca.SX.sym("z", na + 1)
        a, w = z[:na], z[na]
        alpha = ca.SX.sym("alpha", na)
        Qc = ca.SX.sym("Qc", na, na)
        H = ca.SX.sym("H", na, na)
        k = ca.SX.sym("k", na)
        d = ca.SX.sym("d")
        A = ca.SX.sym("A", ni, na)
        b = ca.SX.sym("b", ni)
        s = ca.SX.sym("s", nrows)
        om = ca.SX.sym("omega")
        # the normalised width's CLF margin: + sv (a'Hp a + kp'a + dp) w (PaperQcqp.clf_scale)
        sv, dp = ca.SX.sym("sv"), ca.SX.sym("dp")
        Hp, kp = ca.SX.sym("Hp", na, na), ca.SX.sym("kp", na)
        da = a - alpha
        f = ca.mtimes([da.T, Qc, da])
        s0 = s[0] + sv * (ca.mtimes([a.T, Hp, a]) + ca.dot(kp, a) + dp)
        g = ca.vertcat(ca.mtimes([a.T, H, a]) + ca.dot(k, a) + d + s0 * w, ca.mtimes(A, a) + b + s[1:] * w, om - w)
        p = ca.vertcat(alpha, ca.vec(Qc), ca.vec(H), k, d, ca.vec(A), b, s, om, sv, ca.vec(Hp), kp, dp)
        self.nlp = {"x": z, "f": f, "g": g, "p": p}
        self.ng = g.numel()
        common = {"print_time": False, "record_time": True, "error_on_fail": False}
        sqp = {**common, "print_header": False, "print_iteration": False, "print_status": False, "max_iter": 100,
               "tol_pr": 1e-10, "tol_du": 1e-10}
        self.solvers = {
            "ipopt": ca.nlpsol("qcqp_ipopt", "ipopt", self.nlp, {
                **common, "ipopt.print_level": 0, "ipopt.tol": 1e-14, "ipopt.constr_viol_tol": 1e-12,
                "ipopt.max_iter": 3000, "ipopt.sb": "yes"}),
            # Exact Hessian, no convexification: convexify_strategy "eigen-clip" makes CasADi 3.8.2's
            # sqpmethod end with a null return status on these instances (stats() raises).
            "sqpmethod+qpoases": ca.nlpsol("qcqp_sqp_qpoases", "sqpmethod", self.nlp, {
                **sqp, "qpsol": "qpoases", "qpsol_options": {"printLevel": "none", "error_on_fail": False}}),
            "sqpmethod+osqp": ca.nlpsol("qcqp_sqp_osqp", "sqpmethod", self.nlp, {
                **sqp, "qpsol": "osqp", "qpsol_options": {"error_on_fail": False, "osqp": {
                    "verbose": False, "eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": True, "max_iter": 20000}}}),
        }
        self.labels = {"ipopt": "Ipopt (CasADi nlpsol; the reference's options, tol 1e-14)",
                       "sqpmethod+qpoases": "CasADi sqpmethod + qpOASES (exact Hessian)",
                       "sqpmethod+osqp": "CasADi sqpmethod + OSQP (exact Hessian, eps 1e-10, polished)"}

    @staticmethod
    def params(q) -> np.ndarray:
        na = q.alpha.size
        Hp = q.Hp if q.sv else np.zeros((na, na))
        kp = q.kp if q.sv else np.zeros(na)
        return np.r_[q.alpha, q.Qc.ravel(order="F"), q.H.ravel(order="F"), q.k, q.d, q.A.ravel(order="F"), q.b,
                     q.s, q.omega, q.sv, Hp.ravel(order="F"), kp, q.dp if q.sv else 0.0]

    def solve(self, name: str, q, z0) -> dict:
        S = self.solvers[name]
        try:
            r = S(x0=z0, p=self.params(q), lbg=-np.inf, ubg=0.0)
        except RuntimeError as e:      # the solver raised (see sqpmethod+osqp in the results)
            msg = str(e).strip().splitlines()
            return dict(z=None, f=float("nan"), violation=float("nan"), time=float("nan"), iterations=-1,
                        success=False, status=("raised: " + (msg[-1] if msg else ""))[:200])
        z = np.array(r["x"]).ravel()
        try:
            st = S.stats()
        except RuntimeError as e:      # a solver that ended without a status (see above)
            return dict(z=z, f=float(q.cost(z)), violation=float(max(0.0, np.max(q.constraints(z)))),
                        time=float("nan"), iterations=-1, success=False, status=f"stats() failed: {e}"[:200])
        return dict(z=z, f=float(q.cost(z)), violation=float(max(0.0, np.max(q.constraints(z)))),
                    time=float(st["t_wall_total"]), iterations=int(st.get("iter_count", -1)),
                    success=bool(st["success"]), status=str(st["return_status"]))
