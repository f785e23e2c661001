"""Issue 13's chatter study (branch smooth): is the relaxed CLF-QP's vertex solution what makes the
tight-bound loop chaotic and the width jump, and does a relaxed formulation with a Lipschitz solution map
give a non-chaotic loop? Python reference only (the C tick QP is not touched); report in
/work/notes/smooth-report.md.

Finding (2026-12-21, the report's tables):
- **Not the relaxed QP:** the chaos starts at stage 0, the QP (19) with the CLF row hard, where its
  minimum-norm point runs off along a near-degenerate active set (`probe`). This is 20-50 ms before any
  relaxed tick, so p, the projection and the V-rate weight leave the divergence times unchanged.
- **What cures it:** `soft,afrac=1e0` (the CLF row soft on every tick, p |a|^2 = 1). The welded loops are
  non-chaotic, the width is continuous and the guard tick is reproducible. On MuJoCo the loop is
  non-chaotic up to the guard.
- **The price:** the CLF's decay promise.

Candidates (``SmoothController``, a ReferenceController whose tick QP is replaced; no resets unless ``reset``):

    ref            today's reference relaxed loop (min mu'mu + p delta^2, p = [solver].relax_weight = 1e4)
    p=P            the same with relax_weight P (candidate a): only the relaxed ticks (width < 0) change
    soft,p=P       the relaxed QP on every tick (the CLF row always soft), weight P
    proj           where (19) within the rate rows is empty (width < 0, or the rate rows empty it):
                   mu_clf = argmin mu'mu s.t. the CLF row alone, u_clf by (15), u = the projection of u_clf
                   onto the input polytope (torque box within the slew-rate box,
                   contact rows) in the metric |diag(u_max)^-1 (u - u_clf)| (candidate b); stage 0 is (19)
    projall        the projection on every tick (the CLF row never hard)
    rate=L,p=P     the relaxed QP with L |diag(u_max)^-1 (u - u_prev)|^2 added on every tick, p = P (candidate c)
    pd=K[,soft...]  the cost |mu - K mu_nom|^2 instead of mu'mu, mu_nom = -(1/eps) G' P_eps eta (the RES-CLF's
                   own linear feedback, which meets (17) with margin): the QP projects a tracking controller
    tm=W[,soft...] the cost |diag(u_max)^-1 (u - u0)|^2 + mu'mu / W instead of mu'mu (a torque-space metric; hard
                   CLF row at stage 0 unless soft)
    vrate=P        delta penalised in V-rate units: p_tick = P / (kappa (V + V_f))^2, kappa = c3 / eps (c)
    ...,reset      any QP candidate with the reference's guard and reset map (hybrid): the reference's own step,
                   its solve_clf_qp wrapped for the tick (first_reset: the guard tick's spread over runs)
    soft,afrac=P   the CLF row always soft with p_tick = P / |a|^2 (a the CLF row's normal): where no input row
                   binds, the QP meets the fraction P / (1 + P) of the CLF row's demand, at any |eta| (c)

Commands (from the worktree, PYTHONPATH=$PWD nice -n 15 /work/main/.venv/bin/python -m sim_harness.smooth_study ...):

    ROBOT div CAND [CAND ...] [--plant welded|mujoco] [--runs 2] [--seed 7]
        divergence (first time max |x - x'| > 1e-5 / 1e-3 / 0.1 between the run from x0 and each run from
        x0 + 1e-6 N(0, I)), plus per run: outcome, width jump / median, slew-limit fraction, max |du|/u_max,
        V max, rms tracking, first time width <= omega*; the width's largest per-tick change also in absolute
        units and over the ticks before the first width <= omega* (relative to their median), and the
        fraction of ticks with width < 0 (the median is a poor yardstick where the width sits below 0).
    ROBOT runs CAND [CAND ...] [--plant ...] [--runs 5] [--seed 3]
        the same figures over x0 and runs - 1 perturbed states (experiments.perturbed), no divergence pairing.

Output: one JSON line per (candidate, plant), the per-run rows and a summary.

    table FILE.jsonl [FILE.jsonl ...]
        the report's markdown table from those lines.
    ROBOT walk CAND [CAND ...] [--steps 5] [--tight]
        the welded walk (walk_demo.Gait's gait, its own bounds or the scenario's with --tight): steps done,
        the end, the width's largest per-tick change over its median, max |du|/u_max, V max per step.
    ROBOT probe [T_MAX]
        today's loop from x0 (welded) to T_MAX (0.03 s): per tick the stage, the active input rows, their
        cosine with the CLF row, |mu|, the largest |du|/u_max, the width (where the chaos starts).
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np
import quadprog

from .reference import (OK, WARN_CONTACT_RELAXED, WARN_QP_INFEASIBLE, ReferenceController, ReferenceInfo,
                        solve_clf_qp, width_tolerance)
from .smoothness import first_crossing, max_jump

SLEW_AT_LIMIT = 0.099   # |du| / u_max at or above this counts as a tick at the slew-rate limit (r = 0.1)


# a candidate's "k=v" parts -> SmoothController's keyword
NUMERIC_PARTS = {"p": "p", "rate": "lam", "vrate": "vrate", "afrac": "afrac", "tm": "tm", "pd": "pd"}


def parse_candidate(name: str) -> dict:
    """'ref' | 'p=1e2' | 'proj' | 'projall' | 'rate=10,p=1e2' | 'vrate=1e4' -> SmoothController kwargs."""
    if name == "ref":
        return {}
    if name in ("proj", "projall"):
        return {"mode": name}
    kw: dict = {}
    for part in name.split(","):
        if part in ("soft", "reset"):
            kw[part] = True
            continue
        k, v = part.split("=")
        if k not in NUMERIC_PARTS:
            raise ValueError(f"unknown candidate part {part!r}")
        kw[NUMERIC_PARTS[k]] = float(v)
    return kw


class SmoothController(ReferenceController):
    """The reference controller with its tick QP replaced by a candidate (see the module docstring); no resets.

    Per tick ``self.log`` gets (t, stage, delta, |y - y^d|, V, width)."""

    def __init__(self, robot, u_max=None, mode: str = "qp", p: float | None = None, lam: float = 0.0,
                 vrate: float | None = None, soft: bool = False, afrac: float | None = None, reset: bool = False,
                 alpha0=None, tm: float = 0.0, pd: float = 0.0):
        super().__init__(robot, u_max=u_max, enable_reset=reset, alpha0=alpha0)
        self.tm = float(tm)
        self.pd = float(pd)
        if reset and mode != "qp":
            raise ValueError("the reset only with the QP candidates")
        if p is not None:
            # relax_weight is a spec field the reference reads: a copy of the spec with another p
            self.spec = replace(self.spec, solver=replace(self.spec.solver, relax_weight=float(p)))
        self.mode, self.lam, self.vrate, self.soft, self.afrac = mode, float(lam), vrate, soft, afrac
        self.kappa = self.c3 / self.spec.epsilon
        self.log: list[tuple] = []

    # the torque-rate term: lam |S (u - u_prev)|^2 on every tick that has a u_prev (no width schedule)
    def torque_rate_cost(self, d, width):
        if self.pd > 0:
            # |mu - K mu_nom|^2: mu_nom = -(1/eps) G' P_eps eta, the CLF's own linear feedback (it meets the CLF
            # row (17) with margin where no input row binds)
            mu_nom = -(1.0 / self.spec.epsilon) * (self.G.T @ self.P_eps @ d["eta"])
            return np.eye(self.m), -self.pd * mu_nom
        if self.tm > 0:
            # the torque-space metric: min |diag(u_max)^-1 (u - u0)|^2 + tm^-1 mu'mu (u0 the feed-forward at mu = 0)
            N = d["A_io_inv"]
            S2 = 1.0 / self.u_max ** 2
            return np.eye(self.m) / self.tm + N.T @ (S2[:, None] * N), np.zeros(self.m)
        if self.lam <= 0 or self.u_last is None or self.first_tick:
            return None, None
        N = d["A_io_inv"]
        u0 = N @ (-d["b_io"] + d["yddd"])
        S2 = self.lam / self.u_max ** 2
        return np.eye(self.m) + N.T @ (S2[:, None] * N), N.T @ (S2 * (u0 - self.u_last))

    def _qp(self, A, b, d, width):
        """The reference's staged QP (its step's loop), with this candidate's p and cost."""
        stage = 0 if width >= -width_tolerance(b) and not self.soft else 1
        H_mu, q_mu = self.torque_rate_cost(d, width)
        b_rate = self.rate_rows_b(b, d)
        p = self.spec.solver.relax_weight
        if self.vrate is not None:
            p = self.vrate / (self.kappa * (d["V"] + self.spec.v_floor)) ** 2
        if self.afrac is not None:
            # p |a|^2 = P: unconstrained, the relaxed QP meets P / (1 + P) of the CLF row's demand, whatever |a|
            p = self.afrac / max(float(A[0] @ A[0]), 1e-12)
        mu, delta, zeta, stage = self.staged_qp(A, b, b_rate, stage, p, H_mu, q_mu)
        u = d["A_io_inv"] @ (-d["b_io"] + mu + d["yddd"])
        return u, mu, delta, zeta, stage

    def _project(self, A, b, d):
        """Candidate (b): u_clf from the CLF row alone, projected onto the input polytope in normalised torque."""
        a, bc = A[0], b[0]
        aa = float(a @ a)
        mu_clf = a * (bc / aa) if (bc < 0 and aa > 0) else np.zeros(self.m)
        N = d["A_io_inv"]
        u0 = N @ (-d["b_io"] + d["yddd"])
        um = self.u_max
        z_clf = (N @ mu_clf + u0) / um
        n = self.n
        # the input rows in u: A_u u <= b_u (box, then contact); b_mu = A_u N b_io + b_u
        b_u = d["b_mu"] - d["A_mu"] @ d["b_io"]
        Ac, bcn = d["A_u"][2 * n:] * um[None, :], b_u[2 * n:]
        if len(bcn):   # unit rows (quadprog calls badly scaled consistent rows inconsistent)
            sc = np.linalg.norm(Ac, axis=1)
            sc[sc == 0] = 1.0
            Ac, bcn = Ac / sc[:, None], bcn / sc
        r = self.spec.solver.torque_rate_max
        boxes = []
        if r > 0 and self.u_last is not None:
            boxes.append((np.maximum(-um, self.u_last - r * um) / um, np.minimum(um, self.u_last + r * um) / um))
        boxes.append((-np.ones(n), np.ones(n)))
        stage = 1
        for k, (lo, hi) in enumerate(boxes):
            C = np.vstack([np.eye(n), -np.eye(n), -Ac]).T
            bb = np.r_[lo, -hi, -bcn]
            try:
                z = quadprog.solve_qp(np.eye(n), z_clf, C, bb, 0)[0]
                stage = 1 if k == 0 else 2
                break
            except ValueError:
                continue
        else:
            # the contact rows relaxed by zeta >= 0 (weight contact_relax_weight), within the box
            lo, hi = boxes[-1]      # the rate rows dropped first, as the reference's stage 3
            nc = len(bcn)
            G = np.diag(np.r_[np.ones(n), 1e4])
            C = np.vstack([np.c_[np.eye(n), np.zeros(n)], np.c_[-np.eye(n), np.zeros(n)],
                           np.c_[-Ac, np.ones(nc)], np.r_[np.zeros(n), 1.0][None, :]]).T
            zz = quadprog.solve_qp(G, np.r_[z_clf, 0.0], C, np.r_[lo, -hi, -bcn, 0.0], 0)[0]
            z, stage = zz[:n], 3
        u = z * um
        mu = d["A_io"] @ u + d["b_io"] - d["yddd"]
        delta = max(0.0, float(a @ mu - bc))
        return u, mu, delta, 0.0, stage

    def constraint_rows(self, t, x):
        A, b, d = super().constraint_rows(t, x)
        self._last_d = d
        return A, b, d

    def _step_with_reset(self, t, x):
        """The reference's own step (its guard and reset map (31), then its staged QP), with this candidate's QP:
        the reference's solve_clf_qp wrapped for the tick (the CLF row soft on every stage, p per tick)."""
        import sim_harness.reference as refmod
        orig = refmod.solve_clf_qp
        me = self

        def wrapped(A, b, stage, relax_weight, *args):
            if me.soft:
                stage = max(stage, 1)
            if me.vrate is not None:
                relax_weight = me.vrate / (me.kappa * (me._last_d["V"] + me.spec.v_floor)) ** 2
            if me.afrac is not None:
                relax_weight = me.afrac / max(float(A[0] @ A[0]), 1e-12)
            out = orig(A, b, stage, relax_weight, *args)
            me._stage = stage
            return out

        refmod.solve_clf_qp = wrapped
        try:
            u, info = super().step(t, x)
        finally:
            refmod.solve_clf_qp = orig
        d = self._last_d
        self.log.append((t, self._stage, info.delta, float(np.linalg.norm(d["eta"][:self.m])), float(d["V"]),
                         info.width, info.reset))
        return u, info

    raise_errors = True     # False: a QP the reference cannot solve ends the run as the C's controller_error

    def step(self, t, x):
        try:
            return self._step(t, x)
        except ValueError:
            if self.raise_errors:
                raise
            nan = np.full(self.n, np.nan)
            return nan, ReferenceInfo(status=-1, width=np.nan, V=np.nan, mu=np.full(self.m, np.nan), delta=np.nan)

    def _step(self, t, x):
        if self.enable_reset:
            return self._step_with_reset(t, x)
        A, b, d = self.constraint_rows(t, x)
        width = self.width(A, b, d)
        feasible = width >= -width_tolerance(b)
        if self.mode == "projall" or (self.mode == "proj" and not feasible):
            u, mu, delta, zeta, stage = self._project(A, b, d)
        elif self.mode == "proj":
            # (19) within the rate rows where it is not empty; else (the rate rows empty it: the width LP has
            # no rate rows) the projection
            b_rate = self.rate_rows_b(b, d)
            H_mu, q_mu = self.torque_rate_cost(d, width)
            try:
                mu, delta, zeta, _ = solve_clf_qp(A, b if b_rate is None else b_rate, 0, 1.0,
                                                  self.spec.solver.contact_relax_weight, self.spec.nzmp, H_mu, q_mu)
                u, stage = d["A_io_inv"] @ (-d["b_io"] + mu + d["yddd"]), 0
            except ValueError:
                u, mu, delta, zeta, stage = self._project(A, b, d)
        else:
            u, mu, delta, zeta, stage = self._qp(A, b, d, width)
        self.u_last = np.clip(u, -self.u_max, self.u_max)
        self.first_tick = False
        status = OK if stage == 0 or (self.mode == "projall" and delta <= 1e-9) else WARN_QP_INFEASIBLE
        if stage == 3 and zeta > 1e-6 * (1 + np.max(np.abs(b))):
            status = WARN_CONTACT_RELAXED
        self.log.append((t, stage, delta, float(np.linalg.norm(d["eta"][:self.m])), float(d["V"]), width, 0))
        return u, ReferenceInfo(status=status, width=width, V=float(d["V"]), mu=mu, delta=delta, zeta=zeta)


def run_one(s, cand: str, plant: str, x0) -> dict:
    """One relaxed step of candidate cand from x0 on the welded plant or MuJoCo: the per-run figures."""
    from .closed_loop import run_step
    from .mujoco_loop import run_mujoco
    sc = s.scenario
    ctrl = SmoothController(s.robot, u_max=sc.u_max, **parse_candidate(cand))
    t0 = time.time()
    if plant == "welded":
        tr = run_step(ctrl, s.robot, sc, x0)
        t, xs, u, w = tr.t, tr.x, tr.u, tr.width
        failure = None if tr.step_completed else tr.end_reason
        t_end = tr.t_end
    else:
        r = run_mujoco(ctrl, s.robot, x0, 1, u_max=sc.u_max, control_dt=sc.control_dt,
                       touchdown_after=sc.touchdown_after)
        tk = r.ticks
        t, xs, u, w = tk["t"], tk["x"], tk["u"], tk["width"]
        failure = r.failure
        t_end = float(t[-1]) if r.t_failure is None else float(r.t_failure)
    log = np.array(ctrl.log)
    um = sc.u_max
    du = np.abs(np.diff(u, axis=0)) / um
    rate = du.max(axis=1) if len(du) else np.zeros(0)
    jump, kj = max_jump(w, log[:len(w), 6].astype(int))
    stage = log[:, 1].astype(int)
    w = np.asarray(w, float)
    reset = log[:len(w), 6].astype(int)
    dw = np.abs(np.diff(w))
    dw[reset[1:] == 1] = 0.0        # the change into a reset tick is the reset's own (smoothness.max_jump)
    fo = first_crossing(t, w, s.robot.spec.omega_star)
    rs = np.flatnonzero(log[:, 6] == 1)
    # before the guard: the ticks up to the first width <= omega* or the first reset (the guard's approach),
    # relative to their median
    kg = len(w) if fo is None else int(np.flatnonzero(w <= s.robot.spec.omega_star)[0]) + 1
    if len(rs):
        kg = min(kg, int(rs[0]) + 1)
    pre = float(dw[:kg - 1].max() / abs(np.median(w[:kg]))) if kg > 1 else 0.0
    # V over the 50 ms after each reset (issue 13: V decreases on average after every reset): (V there, V 50 ms on)
    Vl = log[:, 4]
    v_after = [[round(float(Vl[k]), 4), round(float(Vl[min(k + 50, len(Vl) - 1)]), 4)] for k in rs]
    return dict(resets=int(len(rs)), first_reset=round(float(log[rs[0], 0]), 3) if len(rs) else None,
                V_after_resets=v_after,
                width_jump_abs=round(float(dw.max()), 4), width_jump_pre_guard=round(pre, 4),
                width_neg_frac=round(float(np.mean(w < 0)), 4),
                failure=failure, t_end=round(float(t_end), 4), ticks=int(len(t)),
                width_jump=round(float(jump), 4), width_jump_t=None if kj is None else round(float(t[kj]), 3),
                width_median=round(float(np.median(w)), 4), width_min=round(float(np.min(w)), 4),
                slew_frac=round(float(np.mean(rate >= SLEW_AT_LIMIT)), 4) if len(rate) else 0.0,
                max_du=round(float(rate.max()), 4) if len(rate) else 0.0,
                Vmax=round(float(log[:, 4].max()), 4), V0=round(float(log[0, 4]), 4),
                rms_track=round(float(np.sqrt(np.mean(log[:, 3] ** 2))), 4),
                max_track=round(float(log[:, 3].max()), 4),
                relaxed_frac=round(float(np.mean(stage >= 1)), 4),
                first_relaxed=None if not np.any(stage >= 1) else round(float(log[np.argmax(stage >= 1), 0]), 3),
                first_omega=first_crossing(t, w, s.robot.spec.omega_star),
                secs=round(time.time() - t0, 1)), (np.asarray(t), np.asarray(xs))


def divergence_times(ta, xa, tb, xb) -> dict:
    n = min(len(xa), len(xb))
    dx = np.max(np.abs(xa[:n] - xb[:n]), axis=1)
    out = {}
    for thr in (1e-5, 1e-3, 1e-1):
        k = np.flatnonzero(dx > thr)
        out[f"{thr:g}"] = round(float(ta[k[0]]), 3) if len(k) else None
    return out


def summarise(rows: list[dict]) -> dict:
    fo = [r["first_omega"] for r in rows if r["first_omega"] is not None]
    return dict(runs=len(rows), completed=sum(r["failure"] is None for r in rows),
                failures=sorted(str(r["failure"]) for r in rows if r["failure"] is not None),
                width_jump_max=max(r["width_jump"] for r in rows),
                width_jump_abs_max=max(r["width_jump_abs"] for r in rows),
                width_jump_pre_guard_max=max(r["width_jump_pre_guard"] for r in rows),
                width_neg_frac=[min(r["width_neg_frac"] for r in rows), max(r["width_neg_frac"] for r in rows)],
                slew_frac=[min(r["slew_frac"] for r in rows), max(r["slew_frac"] for r in rows)],
                max_du=max(r["max_du"] for r in rows),
                Vmax=[min(r["Vmax"] for r in rows), max(r["Vmax"] for r in rows)],
                rms_track=[min(r["rms_track"] for r in rows), max(r["rms_track"] for r in rows)],
                first_omega=[min(fo), max(fo)] if fo else None, omega_runs=len(fo),
                first_reset=[r.get("first_reset") for r in rows], resets=[r.get("resets", 0) for r in rows])


def table(paths: list[str]) -> str:
    """The report's markdown rows from the JSON lines of div / runs."""
    out = ["| robot | plant | candidate | runs | diverge 1e-5 / 1e-3 / 0.1 (s, min-max over pairs) "
           "| width jump / median (abs; before "
           "guard) | width < 0 ticks | slew-limit ticks | max du/u_max | completed (failures) | V max | rms track | "
           "first w <= omega* (or first reset) |",
           "|" + " --- |" * 13]
    opt = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731  (a figure the batch did not record yet)
    for path in paths:
        for line in open(path):
            o = json.loads(line)
            s = o["summary"]
            dv = []
            # pairs already 1e-3 apart on the first tick: MuJoCo's placement of the sole (which contacts
            # are active at t = 0) decided by the 1e-6 perturbation, a different initial condition rather
            # than the loop's amplification: counted apart
            divs = o.get("divergence", [])
            split = [d for d in divs if d["0.001"] is not None and d["0.001"] <= 0.0015]
            divs = [d for d in divs if d not in split]
            for k in ("1e-05", "0.001", "0.1"):
                v = [d[k] for d in divs]
                hit = [x for x in v if x is not None]
                if not v:
                    continue
                lo, hi = (min(hit), max(hit)) if hit else (None, None)
                txt = "never" if not hit else (f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}")
                if hit and len(hit) < len(v):
                    txt += f" ({len(v) - len(hit)} never)"
                dv.append(txt)
            dv = " / ".join(dv) + (f" ({len(split)} of {len(split) + len(divs)} pairs split at t = 0.001)"
                                   if split else "")
            fails = f" ({', '.join(s['failures'])})" if s["failures"] else ""
            fo = "never" if s["first_omega"] is None else (
                f"{s['first_omega'][0]:.3f}-{s['first_omega'][1]:.3f} ({s['omega_runs']} runs)")
            fr = [v for v in s.get("first_reset", []) if v is not None]
            if fr:   # with the reset the reported width is the post-reset one: the guard tick is the first reset's
                fo = (f"first reset {min(fr):.3f}-{max(fr):.3f} ({len(fr)} runs; "
                      f"resets {min(s['resets'])}-{max(s['resets'])})")
            out.append(f"| {o['robot']} | {o['plant']} | `{o['cand']}` | {s['runs']} | {dv or '-'} | "
                       f"{s['width_jump_max']:.3f} ({opt(s.get('width_jump_abs_max'))}; "
                       f"{opt(s.get('width_jump_pre_guard_max'))}) | "
                       f"{'-'.join(f'{v:.2f}' for v in s['width_neg_frac']) if 'width_neg_frac' in s else '-'} | "
                       f"{s['slew_frac'][0]:.2f}-{s['slew_frac'][1]:.2f} | "
                       f"{s['max_du']:.3f} | {s['completed']}/{s['runs']}{fails} | "
                       f"{s['Vmax'][0]:.3g}-{s['Vmax'][1]:.3g} | "
                       f"{s['rms_track'][0]:.3f}-{s['rms_track'][1]:.3f} | {fo} |")
    return "\n".join(out)


def walk(robot: str, cands: list[str], steps: int, tight: bool) -> list[dict]:
    """The welded walk (sim_harness.walking.Walker, the gait of walk_demo.Gait, its bounds or with ``tight`` the
    scenario's) for each candidate: steps completed, how it ended, and per step the width's largest change
    per tick over its median, the largest |du|/u_max and V's maximum."""
    from .experiments import setup
    from .walk_demo import Gait
    from .walking import Walker
    s = setup(robot)
    g = Gait(s)
    um = s.scenario.u_max if tight else g.u_max
    out = []
    for cand in cands:
        t0 = time.time()
        ctrl = SmoothController(s.robot, u_max=um, alpha0=g.alpha, **parse_candidate(cand))
        ctrl.raise_errors = False
        w = Walker(s.robot, s.scenario).walk(ctrl, g.x0, steps)
        per = []
        for r in w.steps:
            tr = r.trace
            ok = np.all(np.isfinite(tr.u), axis=1)
            tr_u, tr_w, tr_r, tr_V = tr.u[ok], tr.width[ok], tr.reset[ok], tr.V[ok]
            du = np.abs(np.diff(tr_u, axis=0)) / um
            per.append(dict(jump=round(max_jump(tr_w, tr_r)[0], 3), end=tr.end_reason,
                            max_du=round(float(du.max()), 3) if len(du) else 0.0,
                            slew_frac=round(float(np.mean(du.max(axis=1) >= SLEW_AT_LIMIT)), 3) if len(du) else 0.0,
                            Vmax=round(float(np.max(tr_V)), 3) if len(tr_V) else None, resets=int(r.resets)))
        done = sum(r.impact is not None for r in w.steps)
        out.append(dict(robot=robot, cand=cand, tight=tight, steps_asked=steps, steps_done=done, end=w.end_reason,
                        jump_max=max(p["jump"] for p in per), max_du=max(p["max_du"] for p in per),
                        Vmax=max(p["Vmax"] for p in per if p["Vmax"] is not None), per_step=per,
                        secs=round(time.time() - t0, 1)))
        print(json.dumps(out[-1]), flush=True)
    return out


def probe(robot: str, t_max: float) -> list[dict]:
    """Today's reference loop (ref) from x0 on the welded plant up to t_max: per tick the stage, the input rows
    active at mu (indices into the rows after the CLF row: torque upper bounds 0..n-1, lower n..2n-1, then
    contact), the cosine of each with the CLF row's normal in mu-space, |mu|, the largest |du|/u_max and
    the width: the QP (19)'s minimum-norm point running off along a near-degenerate active set."""
    from .closed_loop import run_step
    from .experiments import setup
    s = setup(robot)
    c = SmoothController(s.robot, u_max=s.scenario.u_max)
    rows, prev = [], [None]

    def tick(t, x, u, info):
        A, b, d = c.constraint_rows(t, x)
        mu = info.mu
        act = np.flatnonzero(A[1:] @ mu >= b[1:] - 1e-6 * np.maximum(1, np.abs(b[1:])))
        cos = [float(A[0] @ A[1 + k] / (np.linalg.norm(A[0]) * np.linalg.norm(A[1 + k]))) for k in act]
        du = None if prev[0] is None else float(np.max(np.abs(u - prev[0]) / s.scenario.u_max))
        prev[0] = np.array(u, float)
        rows.append(dict(t=round(t, 3), stage=int(c.log[-1][1]), active=[int(k) for k in act],
                         cos=[round(v, 4) for v in cos], mu=round(float(np.linalg.norm(mu)), 2),
                         du=None if du is None else round(du, 4), width=round(float(info.width), 4)))
    run_step(c, s.robot, s.scenario, s.x0, t_max=t_max, on_tick=tick)
    return rows


def main(argv=None):
    import sys
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "table":
        print(table(argv[1:]))
        return
    if len(argv) >= 2 and argv[1] == "walk":
        ap = argparse.ArgumentParser()
        ap.add_argument("robot")
        ap.add_argument("what")
        ap.add_argument("cands", nargs="+")
        ap.add_argument("--steps", type=int, default=5)
        ap.add_argument("--tight", action="store_true")
        a = ap.parse_args(argv)
        walk(a.robot, a.cands, a.steps, a.tight)
        return
    if len(argv) >= 2 and argv[1] == "probe":
        for r in probe(argv[0], float(argv[2]) if len(argv) > 2 else 0.03):
            print(json.dumps(r))
        return
    from .experiments import perturbed, setup
    ap = argparse.ArgumentParser()
    ap.add_argument("robot")
    ap.add_argument("what", choices=("div", "runs"))
    ap.add_argument("cands", nargs="+")
    ap.add_argument("--plant", default="welded", choices=("welded", "mujoco"))
    ap.add_argument("--runs", type=int, default=None)
    ap.add_argument("--seed", type=int, default=None)
    a = ap.parse_args(argv)
    s = setup(a.robot)
    runs = a.runs or (2 if a.what == "div" else 5)
    seed = a.seed if a.seed is not None else (7 if a.what == "div" else 3)
    for cand in a.cands:
        rows, trajs = [], []
        for si in perturbed(s, runs, 1e-6, seed):
            row, tx = run_one(si, cand, a.plant, si.x0)
            rows.append(row)
            trajs.append(tx)
        out = dict(robot=a.robot, plant=a.plant, cand=cand, seed=seed, summary=summarise(rows))
        if a.what == "div":
            out["divergence"] = [divergence_times(*trajs[0], *tx) for tx in trajs[1:]]
        out["rows"] = rows
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
