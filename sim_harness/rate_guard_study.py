"""A guard and reset that see the slew-rate rows: a Python prototype on MuJoCo walks (docs/mujoco.md, "A guard that sees the slew-rate rows").

    python -m sim_harness.rate_guard_study ROBOT CONTROLLER [--runs N] [--start-run K] [--eps E] [--seed S]
        [--experiments push tight flat] [--omega-r W] [--omega-star W] [--push-force FX FY FZ] [--push-step K]
        [--push-phase P] [--push-duration S] [--tight-scale F | --tight-u-max U1 .. Un] [--steps N] [--details]
        [--guard-after S] [--guard-until S] [--step-end-max D] [--label L] [--dump DIR]

CONTROLLER is relaxed, hybrid or rateguard, all three the Python reference controller
(sim_harness/reference.py), so that they are comparable with each other (not run by run with the C: the
loops are chaotic):

* relaxed: ReferenceController without reset;
* hybrid: ReferenceController with the spec's guard and reset (the C hybrid's);
* rateguard: :class:`RateGuardController`: the guard also fires on the *rate-aware* width, the width LP
  (11) over the rows the tick QP actually has at stage 0 (the torque rows tightened to
  box ∩ u_prev ± r u_max by the slew-rate rows, [solver].torque_rate_max = r; the contact rows; the CLF
  row), and its reset solves the input-free QCQP (reset_input = "free", PaperQcqpFree) with the
  rate-tightened input rows.

Why: walkwin's scan (/work/notes/walkwin-report.md) found that most failed MuJoCo walks never have the
width below omega*; their tick QP is emptied only by the slew-rate rows, which the width leaves out. The
input rows do not depend on alpha, the CLF row does, so a reset can in principle make the CLF row and the
rate-tightened input rows intersect again.

The normalisation of the rate-aware width: the spec's normalised width (c_runtime/src/width_scale.h) with
the input rows' scales multiplied by r: w is the Chebyshev radius in the coordinates u_i / (r u_max,i), a
fraction of the per-tick rate range on the torque rows (1: the whole r u_max,i available both ways; the
torque rows alone cap it in [0.5, 1], since u_prev lies in the box); the contact rows in the same
coordinates; the CLF row, as in the normalised width, a margin in V-rate units. With the plain u_max
scaling the tightened torque rows would cap w at r = 0.1, below every omega* in use, and the CLF row's
V-rate margin would be compared against a range ten times smaller than its own.

The adapter: run_mujoco calls step, desired, begin_step, set_stance and relabel (the spec's
[walking].relabel R on q and qdot, as feasctrl_relabel_state); ReferenceInfo has the fields it reads (status,
width, V, reset). A reference tick that raises (every stage of the QP infeasible, or a solver error) is a
controller error (status ERR_QP_FAILED), as run_mujoco counts a negative status.

One JSON line per run: steps, failure kind, resets applied, guard ticks, the reset attempts by outcome,
rate-emptied ticks (status 1 with width >= 0, keep_study's definition), the minimum rate-aware width, max V,
max torque rate.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from .reference import (OK, WARN_QP_INFEASIBLE, WARN_RESET_FAILED, _STATUS, ReferenceController, ReferenceInfo,
                        omega_target, reset_target, width_of)

ERR_QP_FAILED = _STATUS["ERR_QP_FAILED"]


class MujocoReference(ReferenceController):
    """The reference controller as run_mujoco drives it: relabel, a tick that cannot fail with an exception,
    and the rate-aware width of every tick as a diagnostic (``last_rate_width``; it does not change the
    control: the plain ReferenceController's step runs as it is).

    constraint_rows is memoised on (t, x, alpha, stance leg, u_max): the diagnostic and the tick then share one
    evaluation of the model; the rows are pure functions of those."""

    def __init__(self, robot, **kw):
        super().__init__(robot, **kw)
        w = self.spec.walking
        self.R = np.asarray(w.relabel, float) if w is not None else None
        self._rows_key = None
        self._rows_val = None
        self.last_rate_width = np.nan      # the rate-aware width of the last tick (before any reset)
        self.last_rate_input_width = np.nan
        self.errors = 0

    # --- the adapter -------------------------------------------------------------------------------------
    def relabel(self, x) -> np.ndarray:
        """feasctrl_relabel_state: (R q, R qdot)."""
        x = np.asarray(x, float)
        n = self.n
        return np.r_[self.R @ x[:n], self.R @ x[n:]]

    def constraint_rows(self, t, x):
        x = np.asarray(x, float)
        key = (float(t), x.tobytes(), self.alpha.tobytes(), self.leg, self.u_max.tobytes())
        if key != self._rows_key:
            self._rows_val = super().constraint_rows(t, x)
            self._rows_key = key
        A, b, d = self._rows_val
        return A.copy(), b.copy(), d

    # --- the rate-aware width ----------------------------------------------------------------------------
    def rate_rows(self, A, b, d):
        """(As, bs, b_rate): the width LP's rows over the stage-0 rows of the tick QP (torque rows tightened by
        the slew-rate rows), normalised as the module docstring says; None where there are no rate rows."""
        b_rate = self.rate_rows_b(b, d)
        if b_rate is None:
            return None
        if not self.normalized:
            raise ValueError("the rate-aware width is defined for the normalised width only")
        As, bs = self.width_rows(A, b_rate, d)
        r = self.spec.solver.torque_rate_max
        As[1:] /= r
        bs[1:] /= r
        return As, bs, b_rate

    def rate_width(self, t, x, inputs: bool = False):
        """(rate-aware width, its input rows' cap) at (t, x) and the current alpha (nan without rate rows; the cap
        only with ``inputs``, else nan: one LP less per tick)."""
        A, b, d = self.constraint_rows(t, x)
        rr = self.rate_rows(A, b, d)
        if rr is None:
            return np.nan, np.nan
        As, bs, _ = rr
        return width_of(As, bs), (width_of(As[1:], bs[1:]) if inputs else np.nan)

    def rate_input_width(self, t, x) -> float:
        """The rate-tightened input rows' cap of the rate-aware width at (t, x) (alpha-free)."""
        return self.rate_width(t, x, inputs=True)[1]

    def step(self, t, x):
        try:
            self.last_rate_width, self.last_rate_input_width = self.rate_width(t, x)
            u_prev = self.u_last
            u, info = self._step(t, x)
            if info.status == WARN_QP_INFEASIBLE and not np.isfinite(self.last_rate_input_width) and u_prev is not None:
                # an emptied tick: the rate-tightened input rows' cap there, for the record (the last torque
                # put back for the lookup; the input rows do not depend on alpha)
                u_now, self.u_last = self.u_last, u_prev
                try:
                    self.last_rate_input_width = self.rate_input_width(t, x)
                finally:
                    self.u_last = u_now
            return u, info
        except Exception as exc:   # noqa: BLE001 - a failed tick is the run's controller error
            self.errors += 1
            self.last_error = repr(exc)
            return np.zeros(self.n), ReferenceInfo(status=ERR_QP_FAILED, width=np.nan, V=np.nan,
                                                   mu=np.zeros(self.m), delta=0.0)

    def _step(self, t, x):
        return ReferenceController.step(self, t, x)


class RateGuardController(MujocoReference):
    """The guard: rate-aware width <= omega_r; where only the plain guard (width <= omega*) is met, the plain
    hybrid's guard and reset as they are (so rateguard is the hybrid plus the rate guard). The reset: the input-free
    QCQP (24) (PaperQcqpFree) over the CLF row and the rate-tightened input rows, normalised as the
    rate-aware width, with the target of reference.reset_target(omega_r, omega_r_target, w_in_r, free=True):
    omega_r_target = omega_r reset_target / omega* (the spec's ratio) where that is below the rate-tightened
    input rows' cap w_in_r, halfway between omega_r and w_in_r otherwise, no reset where w_in_r <= omega_r.
    Acceptance as the reference's: Ipopt's success and violation <= 1e-8, the step-end change within
    [feasibility].reset_step_end_max (if > 0), and afterwards the rate-aware width above omega_r, else a
    warning, alpha* kept only if it widened the rate-aware set. Without rate rows (the walk's first tick)
    the plain hybrid's guard and reset."""

    def __init__(self, robot, omega_r: float, guard_after: float = 0.0, step_end_max: float | None = None,
                 guard_until: float | None = None, **kw):
        kw.setdefault("enable_reset", True)
        super().__init__(robot, **kw)
        self.omega_r = float(omega_r)
        self.guard_after = float(guard_after)   # s of step clock before which the rate guard is off (0: none)
        # s of step clock from which the rate guard is off (None: none): a touchdown-only guard
        self.guard_until = None if guard_until is None else float(guard_until)
        # the rate reset's step-end acceptance bound (None: the spec's [feasibility].reset_step_end_max)
        self.step_end_max = self.spec.reset_step_end_max if step_end_max is None else float(step_end_max)
        self.omega_r_target = omega_target(self.spec, self.omega_r) if self.spec.omega_star > 0 else 1.5 * omega_r
        self.attempts: list[dict] = []   # the rate guard's ticks: what its reset did
        self.plain_guard_ticks = 0        # ticks the plain guard alone fired (the hybrid's reset ran)

    def _step(self, t, x):
        A, b, d = self.constraint_rows(t, x)
        rr = self.rate_rows(A, b, d) if self.enable_reset else None
        if rr is None:
            return ReferenceController.step(self, t, x)
        As, bs, b_rate = rr
        w_r = self.last_rate_width
        w_plain = self.width(A, b, d)
        in_window = t >= self.guard_after and (self.guard_until is None or t < self.guard_until)
        if not (w_r <= self.omega_r and in_window):
            # the plain guard alone (or no guard): the hybrid's own guard and reset, as they are
            if w_plain <= self.omega_star:
                self.plain_guard_ticks += 1
            return ReferenceController.step(self, t, x)
        w_in = self.last_rate_input_width = self.rate_input_width(t, x)
        target = reset_target(self.omega_r, self.omega_r_target, w_in, True)
        rec = {"t": float(t), "leg": self.leg, "w_r": float(w_r), "w_plain": float(w_plain), "w_in_r": float(w_in),
               "target": target, "applied": 0}
        self.attempts.append(rec)
        if target is None:
            rec["outcome"] = "cap"         # the rate-tightened input rows alone are at or below omega_r
            return self._tick_without_reset(t, x, 0, {"success": False, "input_margin": w_in}, WARN_RESET_FAILED)
        s = self.qcqp_scales(A, d["A_u"]).copy()
        r = self.spec.solver.torque_rate_max
        s[1:] *= r
        b_mu_rate = d["b_mu"] + (b_rate[1:] - b[1:])
        q = self.qcqp.build(t, self.alpha, d["eta"], d["A_mu"], b_mu_rate, s, target, sv=1.0,
                            v_floor=self.spec.v_floor, free=True, keep=self.spec.reset_keep)
        t0 = time.time()
        result = self.qcqp.solve_ipopt(q)
        rec.update(ipopt=result["status"], iterations=result["iterations"], violation=result["violation"],
                   ipopt_s=round(time.time() - t0, 3), w_qcqp=result["w"])
        result["target"] = target
        if not (result["success"] and result["violation"] <= 1e-8):
            rec["outcome"] = "ipopt"
            return self._tick_without_reset(t, x, 0, result, WARN_RESET_FAILED)
        result["step_end_change"] = sec = self.step_end_change(t, result["alpha"])
        rec["step_end_change"] = sec
        bound = self.step_end_max
        if bound > 0 and not sec <= bound:
            result["refused"] = True
            rec["outcome"] = "step_end"
            return self._tick_without_reset(t, x, 0, result, WARN_RESET_FAILED)
        alpha_old = self.alpha
        self.alpha = result["alpha"].copy()
        w_after, w_in_after = self.rate_width(t, x)
        rec["w_r_after"] = float(w_after)
        status, reset = OK, 1
        if not w_after > self.omega_r:
            status = WARN_RESET_FAILED
            if not w_after > w_r:
                self.alpha, reset = alpha_old, 0
        rec["applied"] = reset
        rec["outcome"] = "applied" if reset and status == OK else ("short_kept" if reset else "short_dropped")
        return self._tick_without_reset(t, x, reset, result, status)

    def _tick_without_reset(self, t, x, reset, result, status):
        """The reference's tick (the QP's stages, the torque) at the current alpha, without its own guard."""
        er, self.enable_reset = self.enable_reset, False
        try:
            u, info = ReferenceController.step(self, t, x)
        finally:
            self.enable_reset = er
        info.reset, info.reset_result = reset, result
        if status != OK and info.status == OK:
            info.status = status
        return u, info


def make_controller(robot, kind: str, alpha0, u_max, omega_star=None, omega_r=None, guard_after=0.0,
                    step_end_max=None, guard_until=None):
    kw = dict(alpha0=alpha0, u_max=u_max, omega_star=omega_star)
    if kind == "relaxed":
        return MujocoReference(robot, enable_reset=False, **kw)
    if kind == "hybrid":
        return MujocoReference(robot, enable_reset=True, **kw)
    if kind == "rateguard":
        return RateGuardController(robot, omega_r=omega_r, guard_after=guard_after, step_end_max=step_end_max,
                                   guard_until=guard_until, **kw)
    raise ValueError(kind)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("robot")
    ap.add_argument("controller", choices=("relaxed", "hybrid", "rateguard"))
    ap.add_argument("--build", default=None, help="the library build (only its nominal data is used)")
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--start-run", type=int, default=0)
    ap.add_argument("--eps", type=float, default=1e-6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--omega-star", type=float, default=None)
    ap.add_argument("--omega-r", type=float, default=0.3, help="the rate-aware guard's threshold")
    ap.add_argument("--guard-after", type=float, default=0.0,
                    help="s of step clock before which the rate guard stays off (the touchdown's first ticks)")
    ap.add_argument("--guard-until", type=float, default=None,
                    help="s of step clock from which the rate guard is off (default: never off)")
    ap.add_argument("--step-end-max", type=float, default=None,
                    help="the rate reset's step-end bound (m/rad; default the spec's reset_step_end_max, 0: no test)")
    ap.add_argument("--experiments", nargs="+", default=["push", "tight"])
    ap.add_argument("--push-force", type=float, nargs=3, default=None, metavar=("FX", "FY", "FZ"))
    ap.add_argument("--push-step", type=int, default=None)
    ap.add_argument("--push-phase", type=float, default=None)
    ap.add_argument("--push-duration", type=float, default=None)
    ap.add_argument("--tight-scale", type=float, default=None)
    ap.add_argument("--tight-u-max", type=float, nargs="+", default=None)
    ap.add_argument("--details", action="store_true", help="the reset attempts' records in the JSON line")
    ap.add_argument("--dump", default=None, help="a folder: per run an .npz of the ticks' widths and statuses")
    ap.add_argument("--label", default=None, help="a cell label copied into every JSON line")
    a = ap.parse_args(argv)
    from .keep_study import scan_cell
    from .mujoco_loop import run_mujoco, run_summary
    c = scan_cell(a, ap.error)
    name, s, g, steps, tight_walk, x0s = c.name, c.setup, c.gait, c.steps, c.tight_walk, c.x0s
    sc = s.scenario
    for exp in a.experiments:
        if exp not in ("push", "tight", "flat"):
            ap.error(f"experiment {exp}: push, tight or flat")
        for k, x0 in enumerate(x0s):
            if k < a.start_run:
                continue
            u_max = tight_walk if exp == "tight" else g.u_max
            kw = {}
            if exp == "push":
                kw["push"] = c.push
            ctrl = make_controller(s.robot, a.controller, g.alpha, u_max, a.omega_star, a.omega_r, a.guard_after,
                                   a.step_end_max, a.guard_until)
            rw, rwin, rr = [], [], []

            def tick(t, x, u, info, rw=rw, rwin=rwin, rr=rr, ctrl=ctrl):
                rw.append(ctrl.last_rate_width)
                rwin.append(ctrl.last_rate_input_width)
                rr.append(ctrl.rate_relaxed)

            t0 = time.time()
            r = run_mujoco(ctrl, s.robot, x0, steps, u_max=u_max, control_dt=sc.control_dt,
                           touchdown_after=sc.touchdown_after, on_tick=tick, **kw)
            summ = run_summary(r, a.controller, exp)
            tk = r.ticks
            rw, rwin = np.array(rw), np.array(rwin)
            om = ctrl.omega_star
            emptied = (tk["status"] == WARN_QP_INFEASIBLE) & (tk["width"] >= 0)
            rec = {"label": a.label, "robot": a.robot, "plant": name, "experiment": exp, "controller": a.controller,
                   "run": k, "steps": summ["steps_completed"], "steps_asked": summ["steps_asked"],
                   "failure": summ["failure"], "t_failure": summ["t_failure"], "resets": summ["resets"],
                   "plain_guard_ticks": int(np.sum(tk["width"] <= om)),
                   "rate_guard_ticks": int(np.sum(rw <= a.omega_r)),
                   "rate_emptied_ticks": int(np.sum(emptied)),
                   "rate_relaxed_ticks": int(np.sum(rr)),
                   "width_negative_ticks": int(np.sum(tk["width"] < 0)),
                   "min_width": summ["min_width"],
                   "min_rate_width": float(np.nanmin(rw)) if np.any(np.isfinite(rw)) else None,
                   "rate_width_at_emptied": _quantiles(rw[emptied]),
                   "rate_input_width_at_emptied": _quantiles(rwin[emptied]),
                   "max_V": summ["max_V"], "max_torque_rate": summ["max_torque_rate"],
                   "status_counts": summ["status_counts"], "controller_errors": ctrl.errors, "error": getattr(ctrl, "last_error", None),
                   "wall_s": round(time.time() - t0, 1)}
            if isinstance(ctrl, RateGuardController):
                rec["omega_r"] = a.omega_r
                rec["guard_after"] = a.guard_after
                rec["guard_until"] = a.guard_until
                rec["step_end_max"] = ctrl.step_end_max
                out: dict[str, int] = {}
                for at in ctrl.attempts:
                    out[at["outcome"]] = out.get(at["outcome"], 0) + 1
                rec["attempts"] = out
                rec["rate_resets"] = sum(at["applied"] for at in ctrl.attempts)
                rec["plain_only_guard_ticks"] = ctrl.plain_guard_ticks
                ap_ = [at for at in ctrl.attempts if at["applied"]]
                rec["applied_w_r_after"] = _quantiles(np.array([at["w_r_after"] for at in ap_]))
                if a.details:
                    rec["attempt_records"] = ctrl.attempts
            if a.dump:
                from pathlib import Path
                Path(a.dump).mkdir(parents=True, exist_ok=True)
                np.savez(Path(a.dump) / f"{a.label or exp}-{a.controller}-{k}.npz", t=tk["t"], step=tk["step"],
                         t_step=tk["t_step"], width=tk["width"], rate_width=rw, rate_input_width=rwin,
                         status=tk["status"], reset=tk["reset"], V=tk["V"], torque_rate=tk["torque_rate"])
            print(json.dumps(rec, default=float), flush=True)
    return 0


def _quantiles(v: np.ndarray):
    """[min, median, max] of the finite values (None if none)."""
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    if not len(v):
        return None
    return [round(float(np.min(v)), 4), round(float(np.median(v)), 4), round(float(np.max(v)), 4)]


if __name__ == "__main__":
    sys.exit(main())
