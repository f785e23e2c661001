"""Why V rises after the rate guard's resets: the model's V-rate against MuJoCo's around touchdown.

    python -m sim_harness.touchdown_study [ROBOT] [--runs N] [--eps E] [--seed S] [--steps K] [--flat]

The C controller walks on MuJoCo (biped2d_flat by default: the robot whose rate guard is on), relaxed
and hybrid, from the gait's x0 and runs - 1 states x0 + eps N(0, I), with a 100 N push at phase 0.6 of the
scenario's push step (``--flat``: no push). At every tick whose QP kept the CLF row exact (qp_relaxed 0)
the row promises the model's V-rate ``Vdot_model = eta'(F'P + PF) eta + a_CLF mu <= -(c3/eps) V``; the
plant's is ``(V_{k+1} - V_k) / dt`` at the same alpha. Both are tabulated by the step's clock, and for
every reset in a step's first rate_guard_until s: V before it (the old alpha), at it, its mean over the
next 50 ticks, and how many of those kept the CLF row exact.
"""

from __future__ import annotations

import argparse

import numpy as np

from .experiments import setup
from .library import CController
from .mujoco_loop import PushSpec, run_mujoco
from .rate_guard_study import MujocoReference
from .walk_demo import Gait

WINDOWS = ((0.0, 0.005), (0.005, 0.015), (0.015, 0.03), (0.03, 0.06), (0.06, np.inf))


class Recorder:
    """run_mujoco's controller: the C one, with each tick's (t, x, alpha applied, stance leg, info)."""

    def __init__(self, ctrl: CController):
        self.c, self.leg, self.ticks = ctrl, 0, []

    def step(self, t, x):
        u, info = self.c.step(t, x)
        self.ticks.append(dict(t=t, x=np.array(x, float), alpha=self.c.alpha, leg=self.leg, info=info))
        return u, info

    def begin_step(self, x):
        self.leg ^= 1
        return self.c.begin_step(x)

    def __getattr__(self, k):
        return getattr(self.c, k)


def phase06_push(ws) -> PushSpec:
    """The pushed walk of the rate guard's studies: 100 N along x at phase 0.6 of the scenario's push step."""
    return PushSpec(ws.push_frame, np.array([100.0, 0.0, 0.0]), ws.push_step, 0.6, ws.push_duration)


def walk(s, g: Gait, x0: np.ndarray, enable_reset: int, steps: int, push: bool) -> list[dict]:
    p = phase06_push(g.ws) if push else None
    rec = Recorder(CController(s.lib, alpha0=g.alpha, enable_reset=enable_reset, u_max=g.u_max))
    run_mujoco(rec, s.robot, x0, steps, u_max=g.u_max, control_dt=s.scenario.control_dt,
               touchdown_after=s.scenario.touchdown_after, push=p)
    return rec.ticks


def v_rates(s, g: Gait, ticks: list[dict]) -> np.ndarray:
    """Rows (step clock t, model V-rate, plant V-rate, V, qp_relaxed, the tick's index in ``ticks``) of every tick
    followed by one of the same step and alpha with the clock running (no reset on the next tick, not held at T
    between touchdown and begin_step), error ticks left out."""
    py = MujocoReference(s.robot, alpha0=g.alpha, u_max=g.u_max, enable_reset=False)
    FP = py.F.T @ py.P_eps + py.P_eps @ py.F
    dt = s.scenario.control_dt
    rows = []
    for k, (tk, tn) in enumerate(zip(ticks[:-1], ticks[1:])):
        # a new step (the clock restarts), the clock held at T before begin_step, an error, a reset next
        if tn["t"] <= tk["t"] or tk["info"].status < 0 or tn["info"].reset:
            continue
        py.alpha = tk["alpha"].copy()
        py.set_stance(tk["leg"])
        A, _, d = py.constraint_rows(tk["t"], tk["x"])
        e = d["eta"]
        model = float(e @ FP @ e + A[0] @ np.array(tk["info"].mu))
        rows.append((tk["t"], model, (tn["info"].V - tk["info"].V) / dt, tk["info"].V, tk["info"].qp_relaxed, k))
    return np.array(rows, float)


def resets_early(ticks: list[dict], until: float, window: int = 50) -> list[tuple]:
    """(t, V before, V at, mean V over the next ``window`` ticks, exact-CLF ticks among them) of each reset in a
    step's first ``until`` s with ``window`` ticks after it."""
    out = []
    for k, tk in enumerate(ticks):
        if tk["info"].reset and tk["t"] < until and 0 < k and k + window < len(ticks):
            nxt = ticks[k + 1:k + 1 + window]
            out.append((tk["t"], ticks[k - 1]["info"].V, tk["info"].V, float(np.mean([n["info"].V for n in nxt])),
                        sum(n["info"].qp_relaxed == 0 for n in nxt)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim_harness.touchdown_study", description=__doc__.split("\n")[0])
    ap.add_argument("robot", nargs="?", default="biped2d_flat")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--eps", type=float, default=1e-6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--flat", action="store_true", help="no push")
    a = ap.parse_args(argv)
    base = setup(a.robot)
    until = base.robot.spec.rate_guard_until or 0.03
    g = Gait(base)
    rng = np.random.default_rng(a.seed)      # x0 and x0 + eps N(0, I), as experiments.perturbed draws them
    starts = [g.x0] + [g.x0 + a.eps * rng.standard_normal(len(g.x0)) for _ in range(a.runs - 1)]
    for name, en in (("relaxed", 0), ("hybrid", 1)):
        R, early = [], []
        for x0 in starts:
            ticks = walk(base, g, x0, en, a.steps, not a.flat)
            R.append(v_rates(base, g, ticks))
            early += resets_early(ticks, until)
        R = np.vstack(R)
        print(f"{name}: {len(R)} ticks, {a.runs} run(s); exact-CLF ticks (the model promises Vdot <= -(c3/eps) V):")
        for lo, hi in WINDOWS:
            m = (R[:, 0] >= lo) & (R[:, 0] < hi) & (R[:, 4] == 0)
            if not m.any():
                continue
            gap = (R[m, 2] - R[m, 1]) / np.maximum(R[m, 3], 1e-9)
            print(f"  step clock [{lo * 1e3:3.0f}, {hi * 1e3:4.0f}) ms: {m.sum():5d} ticks, plant's Vdot > 0 on "
                  f"{100 * np.mean(R[m, 2] > 0):3.0f} %, (plant - model) / V median {np.median(gap):8.2f} /s, "
                  f"p90 {np.percentile(gap, 90):8.1f} /s")
        for t, vb, va, vm, ex in early:
            print(f"  reset at step clock {t * 1e3:4.1f} ms: V {vb:.3g} before, {va:.3g} at it, mean {vm:.3g} over 50 "
                  f"ticks, {ex} of 50 with the CLF row exact")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
