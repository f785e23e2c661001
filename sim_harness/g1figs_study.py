"""Issue 13's Figs. 1-3 events on the published humanoids g1 and talos: a screen with midstep_study.

    python -m sim_harness.g1figs_study ROBOT series [--u-max a,b,...] [--every 0.025]
    python -m sim_harness.g1figs_study ROBOT many --cands "4=33;5=8;4=33,5=8" [--runs 3] [--out FILE.jsonl] [--omega-star W]
    python -m sim_harness.midstep_study ROBOT profile|screen|runs|parts --u-max a,b,...   (the screens themselves)

series: the demand along the scenario's single step at a finer grain than midstep_study's profile (the same
run: the relaxed C controller with the robot's own bounds on the welded plant, from x0): per joint the
applied |u| and the feed-forward |u0| (the torque at mu = 0) every --every s, the time and value of each
joint's minimum and maximum, and with --u-max, per joint, the intervals where the applied demand is above
the candidate bound. Prints one JSON line.

many: midstep_study's screen (campaign) for several candidates, each given as changes to the robot's own bounds
("joint=bound,..."; "own" for none): one compact line per candidate and plant/controller on stdout (completed,
failures, guard runs and min-max, V max, the width 50/20/10/0 ms before the guard in the first two runs, the
first tick each joint is at its bound after 50 ms in run 0, the guard tick's status / SQP status), and the
full rows as JSON lines to --out. --omega-star: the C guard's threshold at run time (the config's omega_star;
the reset's target stays the built one) and the guard times found at it.

The report's commands (/work/notes/g1figs-report.md; from the worktree, PYTHONPATH=$PWD nice -n 15 python -m ...;
bounds as changes to the robot's own, joint indices in robot.toml's [robot].joints order):

    sim_harness.midstep_study g1 profile                        # and talos: the demand along the step
    sim_harness.g1figs_study g1 series                          # the same every 25 ms, min / max and where
    sim_harness.g1figs_study g1 many --runs 1 --cands "4=32;4=31;4=30;4=28;5=7;5=6;5=5;1=18;1=16;1=14;6=4;6=3"
    sim_harness.g1figs_study g1 many --runs 3 --cands "4=31;4=32;5=8;5=6;1=16;6=4;4=31,5=8,1=17;3=18"
    sim_harness.g1figs_study talos many --runs 3 --cands "1=72;1=75,8=6;8=6;0=2.3"
    sim_harness.midstep_study g1 runs --u-max 35,35,139,88,31,88,88,139,88,139,35,35        # hip roll 31
    sim_harness.midstep_study g1 runs --u-max 35,35,139,18,139,88,88,139,88,139,35,35        # hip yaw 18
    sim_harness.midstep_study g1 runs --u-max 25,25,25,25,25,25,25,25,25,25,25,25            # uniform 25
    sim_harness.midstep_study talos runs --u-max 100,72,300,160,160,100,100,160,160,300,160,100
    sim_harness.midstep_study talos runs --u-max 90,90,90,90,90,90,90,90,90,90,10,10        # biped3d's Figs. 2-3 bounds
    sim_harness.midstep_study g1 parts --u-max ...              # the width's split (input rows' cap, CLF + torque rows)
    sim_harness.g1figs_study g1 many --runs 8 --omega-star 0.35 --cands "3=18" [--seed 7 --labels relaxed,hybrid]
    sim_harness.g1figs_study g1 many --runs 8 --omega-star 0.175 --cands "0=25,1=25,...,11=25" [--seed 7 ...]

midstep_study runs unchanged on g1 and talos but for one line (their scenarios have no torque bounds of
their own, so the default bounds are the robot's).
"""
from __future__ import annotations

import argparse
import json

import numpy as np

from . import midstep_study as _ms
from .experiments import setup


def series(s, u_max=None, every: float = 0.025) -> dict:
    """The demand along the step (see the module docstring)."""
    um = s.robot.u_max
    tr, u, u0, t = _ms.demand(s)
    ts = np.arange(0.0, t[-1] + 1e-9, every)
    ks = [int(np.argmin(np.abs(t - v))) for v in ts]
    out = dict(completed=bool(tr.step_completed), t_end=float(tr.t_end), Vmax=float(tr.V.max()),
               at=[round(float(v), 3) for v in ts], own_u_max=um.tolist(), joints=[])
    for i in range(s.robot.n):
        j = dict(joint=i, name=s.robot.spec.joints[i] if hasattr(s.robot.spec, "joints") else None,
                 u=[round(float(u[k, i]), 1) for k in ks], u0=[round(float(u0[k, i]), 1) for k in ks],
                 max=[round(float(t[np.argmax(u[:, i])]), 3), round(float(u[:, i].max()), 1)],
                 min=[round(float(t[np.argmin(u[:, i])]), 3), round(float(u[:, i].min()), 1)])
        if u_max is not None:
            over = u[:, i] > u_max[i]
            iv, k = [], 0
            while k < len(t):
                if over[k]:
                    k1 = k
                    while k1 + 1 < len(t) and over[k1 + 1]:
                        k1 += 1
                    iv.append([round(float(t[k]), 3), round(float(t[k1]), 3)])
                    k = k1 + 1
                else:
                    k += 1
            j["over_bound"] = iv
        out["joints"].append(j)
    return out


def parse_cand(own, text: str) -> np.ndarray:
    """'4=33,5=8' -> the robot's own bounds with joint 4 at 33 and joint 5 at 8 N m ('own': unchanged)."""
    um = np.array(own, float)
    if text.strip() not in ("", "own"):
        for kv in text.split(","):
            k, v = kv.split("=")
            um[int(k)] = float(v)
    return um


def compact(key: str, v: dict) -> str:
    g = v["first_guard_min_max"]
    d0 = v["runs_detail"][0]
    wb = ["/".join(f"{x:.2f}" for x in w.values()) for w in v["width_before_guard"]]
    late = [r["Vmax_after_50ms"] for r in v["runs_detail"] if r.get("Vmax_after_50ms") is not None]
    wmin = [r["width_min"][1] for r in v["runs_detail"] if "width_min" in r]

    def fmt(xs, f):
        return f"{f(xs):.3g}" if xs else "-"
    st = [r.get("guard_tick_status") for r in v["runs_detail"] if "guard_tick_status" in r]
    return (f"  {key:16s} done {v['completed']}/{v['runs']} {','.join(v['failures']) or '-':24s} "
            f"guard {v['guard_runs']}/{v['runs']} {'-' if g is None else f'{g[0]:.3f}-{g[1]:.3f}':12s} "
            f"Vmax {v['Vmax_min_max'][0]:.3g}-{v['Vmax_min_max'][1]:.3g} "
            f"V>50ms {fmt(late, min)}-{fmt(late, max)} wmin {fmt(wmin, min)} "
            f"end {[r['t_end'] for r in v['runs_detail']][:4]} wb {';'.join(wb) or '-'} "
            f"atb0 {d0['first_at_bound_after_50ms']} st {st[:3]} resets {[len(r['resets']) for r in v['runs_detail']]}"
            f" s6 {[r['reset_failed_ticks'] for r in v['runs_detail']]}")


_ORIG_ONE_RUN = _ms.one_run
OMEGA_STAR = None      # many --omega-star: the guard's threshold at run time instead of the spec's


def _with_omega(cls, omega):
    """CController whose omega_star defaults to `omega` (smoothness.run_fig builds it without one)."""
    class C(cls):
        def __init__(self, *a, **k):
            k.setdefault("omega_star", omega)
            super().__init__(*a, **k)
    return C


def one_run_plus(si, plant: str, label: str):
    """midstep_study.one_run, plus V's max after the first 50 ms (MuJoCo's first ticks carry the placement
    transient: V 47-305 at t = 0 on g1, whatever the bounds) and the width's minimum and where."""
    if OMEGA_STAR is None:
        row, p = _ORIG_ONE_RUN(si, plant, label)
    else:
        from . import library
        saved = library.CController
        library.CController = _with_omega(saved, OMEGA_STAR)    # run_fig imports it at call time
        try:
            row, p = _ORIG_ONE_RUN(si, plant, label)
        finally:
            library.CController = saved
        # the guard at the run's omega*, as one_run finds it at the spec's
        from .smoothness import first_crossing
        t, w, r = np.array(p.t), np.array(p.width), np.array(p.reset)
        rs = np.flatnonzero(r)
        g = [v for v in (first_crossing(t, w, OMEGA_STAR), float(t[rs[0]]) if len(rs) else None) if v is not None]
        row["first_guard"] = min(g) if g else None
        row.pop("guard_tick_status", None)
        row.pop("width_before_guard", None)
        if g:
            kg = int(np.argmin(np.abs(t - row["first_guard"])))
            row["guard_tick_status"] = [p.status[kg], p.sqp_status[kg]]
            dt = float(t[1] - t[0]) if len(t) > 1 else 1e-3
            row["width_before_guard"] = {f"{int(l * 1000)}ms": round(float(w[max(0, kg - int(round(l / dt)))]), 4)
                                         for l in _ms.LAGS}
    t, V, w = np.array(p.t), np.array(p.V), np.array(p.width)
    late = t > 0.05
    row["Vmax_after_50ms"] = float(V[late].max()) if late.any() else None
    fin = np.isfinite(w)
    if fin.any():
        k = int(np.flatnonzero(fin)[np.argmin(w[fin])])
        row["width_min"] = [round(float(t[k]), 3), round(float(w[k]), 4)]
    return row, p


def many(robot: str, cands: list[str], runs: int, plants, labels, out=None, seed: int = 3) -> None:
    import sys
    import time
    from . import midstep_study as ms
    from .midstep_study import campaign, with_bounds
    from .smoothness import divergence
    ms.one_run = one_run_plus      # campaign calls it by this name
    s = setup(robot)
    for c in cands:
        t0 = time.time()
        um = parse_cand(s.robot.u_max, c)
        sc = with_bounds(s, um)
        res = campaign(sc, runs, plants, labels, seed=seed)
        div = divergence(sc)
        print(f"{robot} [{c}] u_max={','.join(f'{x:g}' for x in um)} div {div} ({time.time() - t0:.0f} s)", flush=True)
        for k, v in res.items():
            print(compact(k, v), flush=True)
        if out:
            with open(out, "a") as f:
                f.write(json.dumps(dict(robot=robot, cand=c, u_max=um.tolist(), runs=runs, seed=seed,
                                        divergence_welded_relaxed=div, results=res)) + "\n")
        sys.stdout.flush()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m sim_harness.g1figs_study", description=__doc__.split("\n")[0])
    ap.add_argument("robot")
    ap.add_argument("what", choices=("series", "many"))
    ap.add_argument("--cands", help="many: candidates, ';'-separated, each 'joint=bound,...' on the own bounds")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--plants", default="welded,mujoco")
    ap.add_argument("--labels", default="naive,relaxed,hybrid")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--omega-star", type=float, help="many: the guard's threshold at run time (default the spec's)")
    ap.add_argument("--out", help="many: append the full rows here (JSON lines)")
    ap.add_argument("--u-max", help="comma-separated per-joint torque bounds (N m) to compare the demand with")
    ap.add_argument("--every", type=float, default=0.025)
    a = ap.parse_args(argv)
    if a.what == "many":
        global OMEGA_STAR
        OMEGA_STAR = a.omega_star
        many(a.robot, a.cands.split(";"), a.runs, tuple(a.plants.split(",")), tuple(a.labels.split(",")), a.out,
             a.seed)
        return
    s = setup(a.robot)
    um = np.array([float(v) for v in a.u_max.split(",")]) if a.u_max else None
    if um is not None and len(um) != s.robot.n:
        ap.error(f"--u-max: {len(um)} bounds for {s.robot.n} joints")
    print(json.dumps(dict(robot=a.robot, u_max=None if um is None else um.tolist(), **series(s, um, a.every))))


if __name__ == "__main__":
    main()
