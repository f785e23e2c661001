"""The walking experiments over perturbed runs, for one controller and one built library: what
[feasibility].reset_keep changes (docs/mujoco.md, "Walking on MuJoCo").

    python -m sim_harness.keep_study ROBOT CONTROLLER [--build DIR] [--runs N] [--eps E] [--experiments ...]
        [--omega-star W] [--push-force FX FY FZ] [--push-step K] [--push-phase P] [--push-duration S]
        [--ground-height H] [--tight-scale F | --tight-u-max U1 .. Un] [--start-run K] [--physical]

ROBOT is the asking robot of mujoco_demo (biped2d walks on biped2d_flat with biped2d's push); CONTROLLER
relaxed or hybrid; --build a libfeasctrl build of the plant robot (default build/<plant>), e.g. one
generated with reset_keep = "step_end". Runs 0 .. N-1: the walk's x0, then x0 + eps N(0, I) (seed 0), the
experiments as mujoco_demo sets them up (push, ground, tight, flat), or with the push, the ground step or
the tight walk's bounds changed by the scan options (issue 13's search, docs/mujoco.md, "Walking on MuJoCo"). Prints
one JSON line per run; "guards" counts the hybrid's guard ticks by outcome (sqp-1: no SQP, the torque and
contact rows alone cap the width below the reset's target; sqpS/reset0|1: the SQP's status, alpha* applied).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robot.scenario import tight_walk_bounds

from .library import CController, load_library
from .mujoco_demo import asking_walking, ground_step, plant_robot
from .mujoco_loop import PushSpec, run_mujoco, run_summary
from .mujoco_model import GroundStep


def setup_with(name: str, build: Path | None):
    from robot.robot_model import load_robot
    from robot.scenario import load_scenario
    from robot.spec import load_spec
    from .experiments import Setup
    from .initial_state import nominal_initial_state
    from .reference import ReferenceController
    spec = load_spec(name)
    robot = load_robot(spec)
    sc = load_scenario(robot)
    lib = load_library(name, build=build)
    x0 = nominal_initial_state(robot, ReferenceController(robot).desired, sc.q_guess) + np.r_[sc.dq, sc.dqd]
    return Setup(robot=robot, scenario=sc, lib=lib, x0=x0)


@dataclass(frozen=True)
class ScanCell:
    """One scan cell's set-up from the scan options: the plant robot, its walk, the tight walk's bounds,
    the push (the scenario's with the options applied), the ground step's source and the initial states
    (x0, then x0 + eps N(0, I) from the seed)."""

    name: str
    setup: Any
    gait: Any
    steps: int
    tight_walk: np.ndarray
    push: PushSpec
    ground_source: Any
    x0s: list


def scan_cell(a, error) -> ScanCell:
    """The set-up keep_study and rate_guard_study share, from their parsed options (error: the parser's)."""
    from .walk_demo import Gait
    name = plant_robot(a.robot)
    s = setup_with(name, a.build)
    g = Gait(s)
    sc = s.scenario
    tight = sc.u_max if sc.u_max is not None else s.robot.u_max
    tight_walk = tight_walk_bounds(s.robot, tight) * (a.tight_scale or 1.0)
    if a.tight_u_max is not None:
        if len(a.tight_u_max) != s.robot.n:
            error(f"--tight-u-max: {s.robot.n} values for {name}")
        tight_walk = np.array(a.tight_u_max, float)
    push_source = ground_source = g.ws
    if name != a.robot:
        own = asking_walking(a.robot)
        if own is not None and not np.any(g.ws.push_force) and np.any(own.push_force):
            push_source = own
        if own is not None and g.ws.ground_height == 0 and own.ground_height != 0:
            ground_source = own
    ws = push_source
    push = PushSpec(ws.push_frame, ws.push_force if a.push_force is None else np.array(a.push_force),
                    ws.push_step if a.push_step is None else a.push_step,
                    ws.push_phase if a.push_phase is None else a.push_phase,
                    ws.push_duration if a.push_duration is None else a.push_duration)
    rng = np.random.default_rng(a.seed)
    x0s = [g.x0] + [g.x0 + a.eps * rng.standard_normal(len(g.x0)) for _ in range(a.runs - 1)]
    return ScanCell(name, s, g, a.steps or g.ws.steps, tight_walk, push, ground_source, x0s)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("robot")
    ap.add_argument("controller", choices=("naive", "relaxed", "hybrid"))
    ap.add_argument("--build", type=Path, default=None)
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--eps", type=float, default=1e-6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--omega-star", type=float, default=None)
    ap.add_argument("--experiments", nargs="+", default=["push", "ground", "tight"])
    # scan knobs (issue 13's search; each default: the scenario's value)
    ap.add_argument("--push-force", type=float, nargs=3, default=None, metavar=("FX", "FY", "FZ"))
    ap.add_argument("--push-step", type=int, default=None)
    ap.add_argument("--push-phase", type=float, default=None)
    ap.add_argument("--push-duration", type=float, default=None)
    ap.add_argument("--ground-height", type=float, default=None)
    ap.add_argument("--tight-scale", type=float, default=None,
                    help="the tight walk's bounds times this factor (default 1: tight_walk_bounds as they are)")
    ap.add_argument("--tight-u-max", type=float, nargs="+", default=None,
                    help="the tight walk's bounds as given (one per joint, the physical motors'), instead")
    ap.add_argument("--start-run", type=int, default=0, help="print runs start-run .. runs-1 only")
    ap.add_argument("--physical", action="store_true",
                    help="a walk ends only on a physical failure (fell, tipped, slipped) or a controller error, "
                         "not when its tracking leaves the bound (run_mujoco's count_diverged=False)")
    ap.add_argument("--touchdown-delay", type=float, default=None,
                    help="s from the swing sole's contact to begin_step (default: mujoco_loop.TOUCHDOWN_DELAY)")
    a = ap.parse_args(argv)
    c = scan_cell(a, ap.error)
    name, s, g, steps, tight_walk, ground_source = c.name, c.setup, c.gait, c.steps, c.tight_walk, c.ground_source
    sc = s.scenario
    er = 1 if a.controller == "hybrid" else 0
    policy = "naive" if a.controller == "naive" else "relaxed"
    x0s = c.x0s
    ground = None
    extra = {} if a.touchdown_delay is None else {"touchdown_delay": a.touchdown_delay}   # run_mujoco options
    if a.physical:
        extra["count_diverged"] = False
    for exp in a.experiments:
        for k, x0 in enumerate(x0s):
            if k < a.start_run:
                continue
            kw = dict(u_max=g.u_max if exp != "tight" else tight_walk)
            if exp == "push":
                kw["push"] = c.push
            if exp == "ground":
                if ground is None:   # the edge from the nominal flat walk (relaxed: the guard does not fire there)
                    flat = run_mujoco(CController(s.lib, alpha0=g.alpha, enable_reset=0, u_max=g.u_max), s.robot,
                                      g.x0, steps, u_max=g.u_max, control_dt=sc.control_dt,
                                      touchdown_after=sc.touchdown_after, **extra)
                    ground = ground_step(ground_source, flat, s.robot.spec.contact.x_min)
                    if a.ground_height is not None:
                        ground = GroundStep(edge=ground.edge, height=a.ground_height)
                kw["ground"] = ground
            t0 = time.time()
            ctrl = CController(s.lib, alpha0=g.alpha, enable_reset=er, u_max=kw["u_max"], infeasible_policy=policy,
                               **({"omega_star": a.omega_star} if a.omega_star is not None else {}))
            guards: dict[str, int] = {}

            def tick(t, x, u, info, guards=guards):
                # the guard ticks by outcome: sqp -1 = no SQP (the torque/contact rows alone cap the width
                # below the target), else the SQP's status and whether alpha* was applied
                if info.guard:
                    key = f"sqp{info.sqp_status}/reset{info.reset}"
                    guards[key] = guards.get(key, 0) + 1

            r = run_mujoco(ctrl, s.robot, x0, steps, control_dt=sc.control_dt, touchdown_after=sc.touchdown_after,
                           on_tick=tick, **kw, **extra)
            summ = run_summary(r, a.controller, exp)
            tk = r.ticks
            rec = {"robot": a.robot, "plant": name, "experiment": exp, "controller": a.controller,
                   "build": str(a.build), "run": k, "completed": summ["completed"], "failure": summ.get("failure"),
                   "t_failure": summ.get("t_failure"), "steps": summ["steps_completed"],
                   "steps_asked": summ["steps_asked"], "resets": summ["resets"], "max_V": summ["max_V"],
                   "min_width": summ["min_width"], "wall_s": round(time.time() - t0, 1)}
            rec["status_counts"] = summ["status_counts"]
            rec["vdot_gap_over_V"] = summ["vdot_gap_over_V"]
            om = a.omega_star if a.omega_star is not None else s.robot.spec.omega_star
            rec["guard_ticks"] = int(np.sum(tk["width"] <= om)) if er else 0
            rec["guards"] = guards
            # where the QP (19) was empty: ticks with width < 0 (the CLF and input rows), and status-1 ticks
            # with width >= 0, emptied by the slew-rate rows, which the width does not contain
            rec["width_negative_ticks"] = int(np.sum(tk["width"] < 0))
            rec["rate_emptied_ticks"] = int(np.sum((tk["status"] == 1) & (tk["width"] >= 0)))
            print(json.dumps(rec), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
