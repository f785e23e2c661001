"""The actual outputs y^a(q) of (34), their Jacobian J_y and the drift Jdot_y qdot.

The relative-degree-two outputs give, along (32),
    yddot = J_y qddot + Jdot_y qdot,   qddot = D^-1 (u - h),
so A_io = J_y D^-1 and b_io = Jdot_y qdot - J_y D^-1 h (the Lie derivatives
L_g L_f y and L_f^2 y of (15)). Only J_y and Jdot_y qdot are formed here; the
C runtime combines them with D and h numerically.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from robot.robot_model import RobotModel
from robot.spatial import SymbolicRobot, rpy_from_matrix

_AXIS = {"x": 0, "y": 1, "z": 2}
_RPY = {"roll": 0, "pitch": 1, "yaw": 2}


@dataclass
class OutputExpressions:
    y: ca.SX      # y^a(q), m
    J: ca.SX      # dy/dq, m x n
    Jdqd: ca.SX   # Jdot_y qdot = d(J qdot)/dq qdot, m


def actual_outputs(robot: RobotModel, sym: SymbolicRobot, q: ca.SX) -> ca.SX:
    """y^a(q) for the spec's outputs, in the spec's order."""
    oM = sym.placements(q)
    com = None
    ys = []
    for o in robot.spec.outputs:
        if o.kind == "com":
            if com is None:
                com = sym.center_of_mass(q, oM)
            ys.append(com[_AXIS[o.axis]])
        elif o.kind == "frame_position":
            M = sym.frame_placement(q, robot.frame_ids[o.frame], oM)
            ys.append(M.p[_AXIS[o.axis]])
        else:
            M = sym.frame_placement(q, robot.frame_ids[o.frame], oM)
            ys.append(rpy_from_matrix(M.R)[_RPY[o.axis]])
    return ca.vertcat(*ys)


def output_expressions(robot: RobotModel, sym: SymbolicRobot, q: ca.SX, qd: ca.SX) -> OutputExpressions:
    y = actual_outputs(robot, sym, q)
    J = ca.jacobian(y, q)
    Jdqd = ca.jtimes(ca.mtimes(J, qd), q, qd)
    return OutputExpressions(y=y, J=J, Jdqd=Jdqd)
