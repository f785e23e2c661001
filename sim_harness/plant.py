"""The plant: Pinocchio's forward dynamics (ABA) on the robot's URDF, integrated by RK4.

Independent of the CasADi path: the plant only sees the ``pin.Model`` and
the torques it is given, as a real robot only sees its motor currents. It
applies exactly the torques it receives (saturation is an optional HIL knob)
and counts those beyond the bounds.
"""

from __future__ import annotations

import numpy as np

from robot.robot_model import RobotModel

from .pin_numerics import PinNumerics


class Plant:
    """x = (q, qdot), xdot = (qdot, aba(q, qdot, u))."""

    def __init__(self, robot: RobotModel, dt: float = 1e-4):
        self.robot = robot
        self.pin = PinNumerics(robot)
        self.n = robot.n
        self.dt = dt

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        n = self.n
        return np.r_[x[n:], self.pin.forward_dynamics(x[:n], x[n:], u)]

    def rk4(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        k1 = self.derivative(x, u)
        k2 = self.derivative(x + 0.5 * dt * k1, u)
        k3 = self.derivative(x + 0.5 * dt * k2, u)
        k4 = self.derivative(x + dt * k3, u)
        return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

    def frame_height(self, x: np.ndarray, frame: str) -> float:
        return float(self.pin.frame_position(x[: self.n], frame)[2])
