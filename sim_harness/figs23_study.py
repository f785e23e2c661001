"""biped3d's Figs. 2-3 step on MuJoCo over perturbed runs: what each controller's outcome is, physically.

    python -m sim_harness.figs23_study [--build DIR] [--runs N] [--seed S] [--physical] [--own-bounds]
        [--controllers naive,relaxed,hybrid]

The scenario's step (90 N m, the swing ankle 10 N m; its x0, touchdown and omega*) from x0 and N - 1 states
x0 + 1e-6 N(0, I) (experiments.perturbed, seed S; tests/test_physical.py's runs are seed 3's first 8), with
the C library of --build (default build/biped3d: a FLOAT=1 build, or a variant generated outside the tree).
Per run one JSON line: the failure (mujoco_loop.FAILURES) and when, the resets, the first reset's time, V's
maximum, the tracking error's maximum and RMS (|y - y^d| against the y^d in force, so after a reset the
re-planned one), the fraction of ticks at the slew-rate limit (|du| >= 0.099 u_max), the touchdown time,
the footfall and the root (pelvis) height at the end. Then one summary line per controller, and relaxed
against hybrid on the runs where hybrid resets ("paired").

--physical: the run goes on when the tracking leaves mujoco_loop.DIVERGED_TRACKING (run_mujoco's
count_diverged=False), so that only falling, tipping, slipping or a controller error ends it: whether a
"diverged" run would have landed. Measured 2026-12-21 with the sole seated (docs/mujoco.md, "Figs. 2-3 on
MuJoCo"): with the bound, naive fails all, relaxed completes 2 of 32 and hybrid 20 of 32 (every run whose
reset fires); with --physical relaxed and hybrid land in 32 of 32 and naive slips or tips in 32 of 32. --own-bounds: the same step with the robot's own
torque bounds instead of the scenario's (the step as planned: touchdown 0.50 s, footfall 0.20 m forward,
root 1.01 m at the end).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .experiments import perturbed
from .keep_study import setup_with
from .library import CController
from .scenario_step import run_scenario_step

CONTROLLERS = {"naive": ("naive", 0), "relaxed": ("relaxed", 0), "hybrid": ("relaxed", 1)}
AT_LIMIT = 0.099   # |du| / u_max at the slew-rate rows' 0.1 (to rounding)


def run_one(s, name: str, physical: bool, own_bounds: bool = False) -> dict:
    u_max = s.robot.u_max if own_bounds else s.scenario.u_max
    policy, er = CONTROLLERS[name]
    ctrl = CController(s.lib, enable_reset=er, u_max=u_max, infeasible_policy=policy)
    r = run_scenario_step(s, "mujoco", ctrl, u_max=u_max, count_diverged=not physical).raw
    tk = r.ticks
    te = tk["tracking_error"][np.isfinite(tk["tracking_error"])]
    resets = np.flatnonzero(tk["reset"])
    return {"controller": name, "failure": r.failure, "t_failure": r.t_failure, "resets": int(len(resets)),
            "first_reset": float(tk["t"][resets[0]]) if len(resets) else None,
            "max_V": float(np.max(tk["V"])),
            "max_tracking": float(np.max(te)) if len(te) else None,
            "rms_tracking": float(np.sqrt(np.mean(te ** 2))) if len(te) else None,
            "at_rate_limit": float(np.mean(tk["torque_rate"] >= AT_LIMIT)),
            "touchdown": r.touchdowns[0] if r.touchdowns else None,
            "footfall": [float(v) for v in r.footfalls[0]] if r.footfalls else None,
            "root_height_end": float(tk["root_height"][-1])}


def summary(rows: list[dict]) -> dict:
    def span(key, sub=None):
        v = [r[key] if sub is None else r[key][sub] for r in rows if r[key] is not None]
        return [round(min(v), 4), round(max(v), 4)] if v else None
    kinds: dict[str, int] = {}
    for r in rows:
        kinds[str(r["failure"])] = kinds.get(str(r["failure"]), 0) + 1
    return {"controller": rows[0]["controller"], "runs": len(rows),
            "completed": sum(r["failure"] is None for r in rows), "outcomes": kinds,
            "with_reset": sum(r["resets"] > 0 for r in rows),
            "completed_with_reset": sum(r["resets"] > 0 and r["failure"] is None for r in rows),
            "first_reset": span("first_reset"), "max_V": span("max_V"), "max_tracking": span("max_tracking"),
            "at_rate_limit_median": round(float(np.median([r["at_rate_limit"] for r in rows])), 3),
            "touchdown": span("touchdown"), "footfall_x": span("footfall", 0), "footfall_y": span("footfall", 1),
            "root_height_end": span("root_height_end")}


def paired(relaxed: list[dict], hybrid: list[dict]) -> dict:
    """Relaxed against hybrid on the runs where hybrid resets (elsewhere the two are the same loop, tick for
    tick): V's maximum, the tracking error's peak and RMS (hybrid's against its re-planned y^d), and the
    fraction of ticks at the slew-rate limit (a property of the torques alone). Medians, and the runs where
    hybrid's is lower."""
    ks = [k for k, h in enumerate(hybrid) if h["resets"] > 0]
    out: dict = {"runs_with_reset": len(ks)}
    for key in ("max_V", "max_tracking", "rms_tracking", "at_rate_limit"):
        r = np.array([relaxed[k][key] for k in ks], float)
        h = np.array([hybrid[k][key] for k in ks], float)
        out[key] = {"relaxed_median": round(float(np.median(r)), 4) if ks else None,
                    "hybrid_median": round(float(np.median(h)), 4) if ks else None,
                    "hybrid_lower": int(np.sum(h < r))}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", type=Path, default=None)
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--physical", action="store_true")
    ap.add_argument("--own-bounds", action="store_true")
    ap.add_argument("--controllers", default="naive,relaxed,hybrid")
    a = ap.parse_args(argv)
    names = a.controllers.split(",")
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown:
        ap.error(f"--controllers: unknown {unknown}; one of {sorted(CONTROLLERS)}")
    s = setup_with("biped3d", a.build)
    rows: dict[str, list[dict]] = {n: [] for n in names}
    for k, si in enumerate(perturbed(s, a.runs, 1e-6, seed=a.seed)):
        for n in names:
            row = run_one(si, n, a.physical, a.own_bounds)
            rows[n].append(row)
            print(json.dumps({"run": k, **row}), flush=True)
    for n in names:
        print(json.dumps({"summary": summary(rows[n]), "build": str(a.build), "physical": a.physical,
                          "own_bounds": a.own_bounds}), flush=True)
    if "relaxed" in rows and "hybrid" in rows:
        print(json.dumps({"paired": paired(rows["relaxed"], rows["hybrid"])}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
