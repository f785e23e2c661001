"""Issue 13's events with torque bounds reached during the step (docs/feasibility.md, "Does the width measure the physical squeeze?").

    python -m sim_harness.midstep_study ROBOT profile [--u-max a,b,...]
    python -m sim_harness.midstep_study ROBOT screen --u-max a,b,... [--runs 3] [--plants welded,mujoco]
    python -m sim_harness.midstep_study ROBOT runs --u-max a,b,... [--runs 8] [--plants welded,mujoco]

The scenario's step (its initial state, touchdown, omega*) with other per-joint torque bounds u_max:
the bounds go into the controller, the plants and the probes, nothing else changes.

profile: the demand along the step, the relaxed C controller with the robot's own bounds on the welded plant:
per joint the applied |u| and the feed-forward |u0| (the torque at mu = 0, smoothness.clf_torque_width's
u0_hat x u_max) at t = 0, 0.1, 0.2, 0.3, 0.4, T and their max; with --u-max also, per joint, where that
demand is above the candidate bound (the first tick after 0.05 s, and whether it is within it on [0, 0.1] and
[0, 0.2] s).
screen / runs: the step from x0 and runs - 1 states x0 + 1e-6 N(0, I) (experiments.perturbed, seed 3, as
smoothness.scenario_runs) on the welded plant and MuJoCo with naive, relaxed and hybrid (smoothness.run_fig):
per controller the completed count, failure kinds, the first guard (the width at or below omega*, or a reset)
min / max and in how many runs, V max, the width's largest change per tick outside resets over the median
(smoothness.max_jump), the first tick each joint sits at its bound (|u| >= 0.999 u_max; also the first after
0.05 s), the ticks with width < 0 and with status 6 (reset failed), the ticks whose SQP ended without a reset
(sqp_not_applied: refused by the step-end test, failed, or short of omega*), the status and SQP status on the
guard tick, and the width 50, 20, 10, 0 ms before the first guard (how it gets to omega*) in the first two runs;
and the relaxed welded loop's divergence (smoothness.divergence: when two runs 1e-6 apart part by 1e-5 / 1e-3 /
0.1). Counts over perturbed runs: these loops may be chaotic, one run's ticks are not a property.
parts: the relaxed step from x0 on each plant, every 5 ms in [--t0, --t1]: the width beside its two parts
(smoothness.width_parts: the input rows' cap, which no reset can raise, and the CLF + torque rows' width), V and
|u| / u_max per joint. Prints JSON lines.
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from .experiments import Setup, perturbed, setup
from .smoothness import Probe, clf_torque_width, divergence, first_crossing, max_jump, run_fig, width_parts

PROFILE_TIMES = (0.0, 0.1, 0.2, 0.3, 0.4)
LAGS = (0.05, 0.02, 0.01, 0.0)


def with_bounds(s: Setup, u_max) -> Setup:
    """s with the scenario's torque bounds replaced (controller, plants and probes read them from there)."""
    return replace(s, scenario=replace(s.scenario, u_max=np.asarray(u_max, float)))


def demand(s: Setup):
    """The relaxed C step with the robot's own bounds on the welded plant: (its trace, the applied |u| and the
    feed-forward |u0| per tick and joint, the ticks' times)."""
    from .closed_loop import run_step
    from .library import CController
    from .reference import ReferenceController
    um = s.robot.u_max
    ctrl = CController(s.lib, enable_reset=0, u_max=um)
    ref = ReferenceController(s.robot, u_max=um)
    u0 = []

    def tick(t, x, u, info):
        A, b, d = ref.constraint_rows(t, x)
        u0.append(clf_torque_width(ref, A, b, d)[2] * um)
    tr = run_step(ctrl, s.robot, s.scenario, s.x0, on_tick=tick)
    return tr, np.abs(tr.u), np.abs(np.array(u0)), np.asarray(tr.t)


def profile(s: Setup, u_max=None) -> dict:
    """The demand profile (see the module docstring); u_max: a candidate to compare it with."""
    um = s.robot.u_max
    tr, u, u0, t = demand(s)
    ks = [int(np.argmin(np.abs(t - v))) for v in PROFILE_TIMES] + [len(t) - 1]
    names = [f"{v:g}" for v in PROFILE_TIMES] + [f"T={t[-1]:.3f}"]
    out = dict(completed=bool(tr.step_completed), t_end=float(tr.t_end), Vmax=float(tr.V.max()),
               width_median=float(np.median(tr.width)), at=names, own_u_max=um.tolist())
    out["u_applied"] = [[round(float(u[k, i]), 1) for k in ks] + [round(float(u[:, i].max()), 1)]
                        for i in range(s.robot.n)]
    out["u_feedforward"] = [[round(float(u0[k, i]), 1) for k in ks] + [round(float(u0[:, i].max()), 1)]
                            for i in range(s.robot.n)]
    if u_max is not None:
        um_c = np.asarray(u_max, float)
        cross = []
        for i in range(s.robot.n):
            over = np.flatnonzero((u[:, i] > um_c[i]) & (t > 0.05))
            cross.append(dict(joint=i, bound=float(um_c[i]),
                              first_over_after_50ms=float(t[over[0]]) if len(over) else None,
                              within_0_0p1=bool(np.all(u[t <= 0.1, i] <= um_c[i])),
                              within_0_0p2=bool(np.all(u[t <= 0.2, i] <= um_c[i])),
                              max_over_bound=round(float(u[:, i].max() / um_c[i]), 3)))
        out["candidate"] = [c for c in cross if c["first_over_after_50ms"] is not None or not c["within_0_0p1"]]
    return out


class UProbe(Probe):
    """smoothness.Probe, plus the applied torque, the status and the reset's SQP status per tick."""

    def __init__(self, robot, ctrl, u_max):
        super().__init__(robot, ctrl, u_max)
        self.u, self.status, self.sqp_status = [], [], []

    def __call__(self, t, x, u, info):
        super().__call__(t, x, u, info)
        self.u.append(np.array(u, float))
        self.status.append(int(info.status))
        self.sqp_status.append(int(info.sqp_status))


def one_run(s: Setup, plant: str, label: str) -> tuple[dict, UProbe]:
    """One of scenario_runs' rows (naive / relaxed / hybrid on 'welded' / 'mujoco'), by smoothness.run_fig."""
    import sim_harness.smoothness as sm
    policy, er = {"naive": ("naive", 0), "relaxed": ("relaxed", 0), "hybrid": ("relaxed", 1)}[label]
    saved = sm.Probe
    sm.Probe = UProbe     # run_fig builds its probe by this name
    try:
        p, o = run_fig(s, plant, er, policy=policy)
    finally:
        sm.Probe = saved
    t, w, r = np.array(p.t), np.array(p.width), np.array(p.reset)
    omega = s.robot.spec.omega_star
    rs = np.flatnonzero(r)
    g = [v for v in (first_crossing(t, w, omega), float(t[rs[0]]) if len(rs) else None) if v is not None]
    guard = min(g) if g else None
    u = np.abs(np.array(p.u))
    um = s.scenario.u_max
    sat, sat_late = {}, {}
    for i in range(len(um)):
        k = np.flatnonzero(u[:, i] >= 0.999 * um[i])
        if len(k):
            sat[i] = round(float(t[k[0]]), 3)
        k = k[t[k] > 0.05]
        if len(k):
            sat_late[i] = round(float(t[k[0]]), 3)
    row = dict(failure=None if o["completed"] else o["end"], t_end=round(float(t[-1]), 3),
               first_guard=guard, resets=[round(float(t[i]), 3) for i in rs], Vmax=float(np.max(p.V)),
               width_jump=max_jump(w, r)[0], width_median=float(np.median(w[np.isfinite(w)])),
               first_at_bound=sat, first_at_bound_after_50ms=sat_late, width_below_0_ticks=int(np.sum(w < 0)),
               reset_failed_ticks=int(np.sum(np.array(p.status) == 6)),
               sqp_not_applied=int(np.sum((np.array(p.sqp_status) >= 0) & (np.array(p.sqp_status) != 5) & (r == 0))))
    if guard is not None:
        kg = int(np.argmin(np.abs(t - guard)))
        row["guard_tick_status"] = [p.status[kg], p.sqp_status[kg]]
        dt = float(t[1] - t[0]) if len(t) > 1 else 1e-3
        row["width_before_guard"] = {f"{int(l * 1000)}ms": round(float(w[max(0, kg - int(round(l / dt)))]), 4)
                                     for l in LAGS}
    return row, p


def parts(s: Setup, plant: str, t0: float = 0.0, t1: float | None = None, every: float = 0.005) -> dict:
    """The relaxed step from x0 on `plant`: every `every` s in [t0, t1] (t, width, input rows' cap, CLF + torque
    rows' width, V, |u| / u_max), by smoothness.run_fig with a probe that also splits the width (width_parts)."""
    import sim_harness.smoothness as sm
    t1 = s.robot.spec.t_max if t1 is None else t1
    k_every = max(1, int(round(every / s.scenario.control_dt)))
    rows = []

    class PartsProbe(sm.Probe):
        def __call__(self, t, x, u, info):
            super().__call__(t, x, u, info)
            if t0 - 1e-9 <= t <= t1 + 1e-9 and int(round(t / s.scenario.control_dt)) % k_every == 0:
                A, b, d = self.ref.constraint_rows(t, x)
                cap, clf = width_parts(self.ref, A, b, d)
                rows.append([round(t, 3), round(float(info.width), 4), round(cap, 4), round(clf, 4),
                             float(f"{info.V:.4g}"), np.round(np.abs(u) / s.scenario.u_max, 2).tolist()])
    saved = sm.Probe
    sm.Probe = PartsProbe
    try:
        _, o = run_fig(s, plant, 0, policy="relaxed")
    finally:
        sm.Probe = saved
    return dict(o, t_width_cap_clftorque_V_uhat=rows)


def campaign(s: Setup, runs: int, plants: tuple[str, ...], labels=("naive", "relaxed", "hybrid"),
             eps: float = 1e-6, seed: int = 3, log=None) -> dict:
    out = {}
    if s.robot.spec.contact is None:
        plants = tuple(p for p in plants if p == "welded")
    for plant in plants:
        for label in labels:
            rows = []
            for j, si in enumerate(perturbed(s, runs, eps, seed)):
                t0 = time.time()
                row, _ = one_run(si, plant, label)
                if j >= 2:
                    row.pop("width_before_guard", None)   # the approach in the first two runs only
                rows.append(row)
                if log:
                    log(f"{plant} {label} run {j}: {row['failure']} guard {row['first_guard']} "
                        f"({time.time() - t0:.0f} s)")
            g = [r["first_guard"] for r in rows if r["first_guard"] is not None]
            out[f"{plant}_{label}"] = dict(
                completed=sum(r["failure"] is None for r in rows), runs=len(rows),
                failures=sorted(str(r["failure"]) for r in rows if r["failure"] is not None),
                first_guard_min_max=[min(g), max(g)] if g else None, guard_runs=len(g),
                Vmax_min_max=[min(r["Vmax"] for r in rows), max(r["Vmax"] for r in rows)],
                width_jump_max=max(r["width_jump"] for r in rows),
                width_before_guard=[r["width_before_guard"] for r in rows if "width_before_guard" in r],
                runs_detail=rows)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m sim_harness.midstep_study", description=__doc__.split("\n")[0])
    ap.add_argument("robot")
    ap.add_argument("what", choices=("profile", "screen", "runs", "parts"))
    ap.add_argument("--t0", type=float, default=0.0, help="parts: from (s)")
    ap.add_argument("--t1", type=float, help="parts: to (s; default the step's t_max)")
    ap.add_argument("--u-max", help="comma-separated per-joint torque bounds (N m); default the scenario's")
    ap.add_argument("--runs", type=int, help="runs per controller (screen: 3, runs: 8)")
    ap.add_argument("--plants", default="welded,mujoco")
    ap.add_argument("--seed", type=int, default=3, help="the perturbations' seed (3: scenario_runs')")
    ap.add_argument("--eps", type=float, default=1e-6, help="the perturbations' size")
    ap.add_argument("--labels", default="naive,relaxed,hybrid")
    ap.add_argument("--verbose", action="store_true", help="one line per run on stderr")
    a = ap.parse_args(argv)
    s = setup(a.robot)
    # a scenario without its own bounds (g1, talos) runs on the robot's
    own = s.scenario.u_max if s.scenario.u_max is not None else s.robot.u_max
    um = np.array([float(v) for v in a.u_max.split(",")]) if a.u_max else np.asarray(own, float)
    if len(um) != s.robot.n:
        ap.error(f"--u-max: {len(um)} bounds for {s.robot.n} joints")
    head = dict(robot=a.robot, u_max=um.tolist(), omega_star=s.robot.spec.omega_star)
    if a.what == "profile":
        print(json.dumps(dict(head, **profile(s, um if a.u_max else None))))
        return
    import sys
    if a.what == "parts":
        for plant in a.plants.split(","):
            print(json.dumps(dict(head, plant=plant, **parts(with_bounds(s, um), plant, a.t0, a.t1))))
        return
    runs = a.runs or (3 if a.what == "screen" else 8)
    sc = with_bounds(s, um)
    log = (lambda m: print(m, file=sys.stderr, flush=True)) if a.verbose else None
    res = campaign(sc, runs, tuple(a.plants.split(",")), tuple(a.labels.split(",")), eps=a.eps, seed=a.seed, log=log)
    print(json.dumps(dict(head, what=a.what, runs=runs, seed=a.seed, eps=a.eps,
                          divergence_welded_relaxed=divergence(sc))))
    for k, v in res.items():
        print(json.dumps(dict(key=k, **v)))


if __name__ == "__main__":
    main()
