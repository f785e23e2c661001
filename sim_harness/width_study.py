"""The evidence behind two design choices of the hybrid controller, reproducible:

    python -m sim_harness.width_study [--out results/biped2d/width_study.json]

1. Which width the guard watches. On biped2d's nominal step (roomy bounds)
   and on the Fig. 1 scenario, the paper's width (11) of the QP's rows
   against the normalised one (the CLF row scaled to torque space), and the
   hybrid controller run with either.
2. Which regulariser makes the QCQP's cost unique: the change of y^d, of
   ydot^d or of yddot^d over the rest of the step, judged by how often the
   hybrid controller has to reset.

Runs the Python reference controller (pin numerics, Ipopt for the QCQP), so
it takes a minute; the figures are quoted in docs/feasibility.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from robot.robot_model import load_robot
from robot.spec import load_spec

from .closed_loop import run_step
from .reference import WARN_QP_INFEASIBLE, WARN_RESET_FAILED, ReferenceController, width_of
from robot.scenario import load_scenario
from .initial_state import nominal_initial_state

ROOT = Path(__file__).resolve().parent.parent


def run(robot, scenario, x0, u_max, enable_reset, omega=None, reg_derivative=2):
    ref = ReferenceController(robot, enable_reset=enable_reset, u_max=u_max, omega_star=omega)
    ref.qcqp.reg_derivative = reg_derivative
    a0 = ref.alpha.copy()
    paper, dev = [], np.zeros(robot.spec.n_outputs)

    def record(t, x, u, info):
        nonlocal dev
        A, b, _ = ref.constraint_rows(t, x)
        paper.append(width_of(A, b))
        # The desired outputs in use at this tick against the original ones.
        dev = np.maximum(dev, np.abs(ref.desired(t)[0] - ref.desired(t, a0)[0]))

    tr = run_step(ref, robot, scenario, x0, on_tick=record)
    neg = np.flatnonzero(tr.width < 0)
    return {
        "completed": bool(tr.step_completed), "t_end": tr.t_end,
        "resets": int(tr.reset.sum()), "reset_times": [float(v) for v in tr.t[tr.reset == 1]][:10],
        "failed_resets": int(np.sum(tr.status == WARN_RESET_FAILED)),
        "infeasible_ticks": int(np.sum(tr.status == WARN_QP_INFEASIBLE)),
        "t_first_negative_width": float(tr.t[neg[0]]) if len(neg) else None,
        "width_first_last_min": [float(tr.width[0]), float(tr.width[-1]), float(np.min(tr.width))],
        "paper_width_first_last_min": [float(paper[0]), float(paper[-1]), float(np.min(paper))],
        "V_first_last": [float(tr.V[0]), float(tr.V[-1])],
        "max_u_ratio": float(np.max(np.abs(tr.u) / u_max)),
        "max_deviation": dict(zip([o.name for o in robot.spec.outputs], (float(v) for v in dev))),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim_harness.width_study", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "biped2d" / "width_study.json")
    args = ap.parse_args(argv)
    spec = load_spec("biped2d")
    out = {}
    for mode in ("normalized", "paper"):
        sp = dataclasses.replace(spec, width_mode=mode)
        robot = load_robot(sp)
        sc = load_scenario(robot)
        x0 = nominal_initial_state(robot, ReferenceController(robot).desired, sc.q_guess) + np.r_[sc.dq, sc.dqd]
        key = f"width={mode}"
        out[key] = {"nominal_roomy_bounds": run(robot, sc, x0, robot.u_max, False),
                    "fig1_without_reset": run(robot, sc, x0, sc.u_max, False)}
        omegas = (spec.omega_star,) if mode == "normalized" else (1.0, 5.0, spec.omega_star)
        for om in omegas:
            out[key][f"fig1_with_reset_omega={om:g}"] = run(robot, sc, x0, sc.u_max, True, omega=om)
    robot = load_robot(spec)
    sc = load_scenario(robot)
    x0 = nominal_initial_state(robot, ReferenceController(robot).desired, sc.q_guess) + np.r_[sc.dq, sc.dqd]
    out["regulariser"] = {name: run(robot, sc, x0, sc.u_max, True, reg_derivative=k)
                          for k, name in ((0, "change of y^d"), (1, "change of ydot^d"), (2, "change of yddot^d"))}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
