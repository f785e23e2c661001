"""Figs. 1-3 over perturbed runs for one built library (docs/mujoco.md, "Walking on MuJoCo": does reset_keep = "step_end"
still prevent the failure?).

    python -m sim_harness.keep_figs fig1|figs23 [--build DIR] [--runs N]

fig1: biped2d welded (55 N m), hybrid, x0 and x0 + 1e-6 N(0, I) (seed 1): the step lands by touchdown, a reset
fires, and the width stays positive after the guard; also relaxed (no reset) for the count. figs23: biped3d on
MuJoCo (90 N m, swing ankle 10 N m), x0 and x0 + 1e-6 N(0, I) (seed 3), hybrid: completed or the failure.
One JSON line per run.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .closed_loop import run_step
from .experiments import perturbed
from .keep_study import setup_with
from .library import CController
from .mujoco_loop import run_mujoco


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("fig", choices=("fig1", "figs23"))
    ap.add_argument("--build", type=Path, default=None)
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--controllers", nargs="+", default=["hybrid", "relaxed"])
    a = ap.parse_args(argv)
    if a.fig == "fig1":
        s = setup_with("biped2d", a.build)
        for k, si in enumerate(perturbed(s, a.runs, 1e-6, seed=1)):
            for label in a.controllers:
                er = int(label == "hybrid")
                tr = run_step(CController(si.lib, enable_reset=er, u_max=si.scenario.u_max), si.robot, si.scenario,
                              si.x0)
                w = np.asarray(tr.width)
                omega = si.robot.spec.omega_star
                g = np.flatnonzero(w <= omega)
                after = w[g[0]:] if len(g) else w
                print(json.dumps({"fig": "fig1", "run": k, "controller": label, "landed": bool(tr.step_completed),
                                  "end": tr.end_reason, "resets": int(np.sum(tr.reset)) if hasattr(tr, "reset") else None,
                                  "min_width_after_guard": float(np.min(after)), "max_V": float(np.max(tr.V)),
                                  "torque_violations": int(tr.torque_violations)}), flush=True)
    else:
        s = setup_with("biped3d", a.build)
        sc = s.scenario
        for k, si in enumerate(perturbed(s, a.runs, 1e-6, seed=3)):
            for label in a.controllers:
                er = int(label == "hybrid")
                ctrl = CController(si.lib, enable_reset=er, u_max=sc.u_max, infeasible_policy="relaxed")
                r = run_mujoco(ctrl, si.robot, si.x0, 1, u_max=sc.u_max, control_dt=sc.control_dt,
                               touchdown_after=sc.touchdown_after)
                print(json.dumps({"fig": "figs23", "run": k, "controller": label, "completed": bool(r.completed),
                                  "failure": r.failure, "t_failure": r.t_failure, "resets": int(np.sum(r.ticks["reset"])),
                                  "max_V": float(np.max(r.ticks["V"]))}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
