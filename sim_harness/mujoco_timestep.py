"""The MuJoCo plant against the welded Pinocchio plant, and the evidence for the timestep.

    python -m sim_harness.mujoco_timestep [ROBOT]

``open_loop_vs_welded``: the welded plant's closed loop (the C controller,
the robot's own torque bounds: a roomy step) records its torque at every
tick; the same torque sequence is played open loop into MuJoCo from the same
state placed on the ground; the joint trajectories are compared over the
first ``duration`` (50 ms). They differ because MuJoCo's contact is soft
(the stance sole sinks and rocks by a fraction of a millimetre) and because
its integrator is semi-implicit Euler, not RK4 at 10 kHz.

The study prints that difference for several timesteps and contact time
constants (``solref``), with the stance sole's sink, which is what chose
the plant's defaults (sim_harness/mujoco_model.py).
"""

from __future__ import annotations

import sys

import numpy as np

from .closed_loop import run_step
from .experiments import setup
from .library import CController
from .mujoco_model import PlantParams
from .mujoco_plant import MujocoPlant


def open_loop_vs_welded(robot: str, params: PlantParams = PlantParams(), duration: float = 0.05) -> dict:
    """Max |q_MuJoCo - q_welded| (rad) over the first ``duration`` under the welded loop's torques."""
    s = setup(robot)
    n = s.robot.n
    u_max = s.robot.u_max
    ctrl = CController(s.lib, enable_reset=0, u_max=u_max)
    tr = run_step(ctrl, s.robot, s.scenario, s.x0, t_max=duration)
    plant = MujocoPlant(s.robot, u_max, params)
    plant.place(s.x0)
    z0 = plant.site_pose(plant.stance_frame)[0][2]
    substeps = max(1, int(round(s.scenario.control_dt / params.timestep)))
    dq, dqd, sink = [], [], 0.0
    for k in range(len(tr.t)):
        x = plant.measure()
        dq.append(np.max(np.abs(x[:n] - tr.x[k][:n])))
        dqd.append(np.max(np.abs(x[n:] - tr.x[k][n:])))
        sink = max(sink, z0 - plant.site_pose(plant.stance_frame)[0][2])
        plant.apply(tr.u[k])
        plant.step(substeps)
    return {"ticks": len(tr.t), "max_dq": float(max(dq)), "max_dqd": float(max(dqd)), "max_sink": float(sink),
            "max_u_ratio": float(np.max(np.abs(tr.u) / u_max))}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    robot = argv[0] if argv else "biped3d"
    print(f"{robot}: MuJoCo (open loop, the welded loop's torques) vs the welded Pinocchio plant, first 50 ms")
    print(f"{'timestep':>9s} {'solref':>7s} {'max |dq| rad':>13s} {'max |dqdot| rad/s':>18s} {'sole sink mm':>13s}")
    for dt in (1e-3, 5e-4, 2.5e-4):
        for tc in (0.02, 0.005):
            if tc < 2 * dt:
                continue
            r = open_loop_vs_welded(robot, PlantParams(timestep=dt, solref=(tc, 1.0)))
            print(f"{dt:9.2e} {tc:7.3f} {r['max_dq']:13.2e} {r['max_dqd']:18.2e} {1e3 * r['max_sink']:13.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
