"""The closed loop's initial state: the nominal post-impact state x0 by inverse kinematics (Pinocchio).

codegen/nominal_state.py emits the same x0 for C; this is the harness's own, numeric version.
"""

from __future__ import annotations

import numpy as np

from robot.robot_model import RobotModel

from .pin_numerics import PinNumerics


def nominal_initial_state(robot: RobotModel, desired, q_guess: np.ndarray) -> np.ndarray:
    """x0 = (q0, q0dot) with y^a(q0) = y^d(0) and J(q0) q0dot = ydot^d(0), by Newton's method."""
    pn = PinNumerics(robot)
    n = robot.n
    y0, yd0, _ = desired(0.0)
    q = np.array(q_guess, float)
    for _ in range(100):
        o = pn.outputs(q, np.zeros(n))
        e = y0 - o.y
        if np.max(np.abs(e)) < 1e-13:
            break
        q = q + np.linalg.solve(o.J, e)
    else:
        raise RuntimeError("inverse kinematics of the initial state did not converge")
    o = pn.outputs(q, np.zeros(n))
    return np.r_[q, np.linalg.solve(o.J, yd0)]
