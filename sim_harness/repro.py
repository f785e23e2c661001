"""Is the guard event a property of the scenario? The hybrid step's first reset from x0 and from states 1e-6 away.

Issue 13 asks for the same guard tick within 5 ms under 1e-6 perturbations of the initial state, on both
plants: a one-tick dip of a chaotic loop moves or vanishes under them, a width falling onto omega* does
not. ``make demo`` reports this next to the single run it plots (sim_harness.demo on the welded plant,
sim_harness.mujoco_demo's step on MuJoCo).
"""

from __future__ import annotations

import numpy as np

RUNS = 4            # x0 and 3 perturbed states
EPS = 1e-6
SEED = 3
WITHIN_S = 0.005    # issue 13's tolerance on the guard's time


def first_resets(s, plant: str, u_max, runs: int = RUNS, eps: float = EPS, seed: int = SEED) -> dict:
    """The hybrid controller's step from x0 and ``runs - 1`` states x0 + eps N(0, I) on ``plant`` ("welded" or
    "mujoco"): each run's first reset time (None: no reset) and whether it completed the step."""
    from .experiments import perturbed
    from .library import CController
    from .scenario_step import PLANTS, run_scenario_step
    if plant not in PLANTS:
        raise ValueError(f"plant must be one of {PLANTS}, got {plant!r}")
    first, completed = [], []
    for si in perturbed(s, runs, eps, seed=seed):
        run = run_scenario_step(si, plant, CController(si.lib, enable_reset=1, u_max=u_max), u_max=u_max)
        first.append(run.first_reset())
        completed.append(run.completed)
    got = [v for v in first if v is not None]
    spread = max(got) - min(got) if len(got) == runs else None
    return {"plant": plant, "runs": runs, "eps": eps, "seed": seed, "first_reset_s": first, "completed": completed,
            "spread_s": spread, "reproducible": spread is not None and spread <= WITHIN_S + 1e-9}


def line(r: dict) -> str:
    """One line for a demo's closing print."""
    got = [v for v in r["first_reset_s"] if v is not None]
    where = f"first reset at {min(got):.3f}-{max(got):.3f} s in {len(got)} of {r['runs']} runs" if got else \
        f"no reset in {r['runs']} runs"
    verdict = "reproducible (within 5 ms)" if r["reproducible"] else "NOT reproducible"
    return (f"  {r['plant']}, hybrid from x0 and {r['runs'] - 1} states {r['eps']:g} away: {where}, "
            f"{sum(r['completed'])} completed: {verdict}")
