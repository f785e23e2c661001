"""Numeric model quantities from Pinocchio's own algorithms.

This is the independent yardstick: the reference controller, the plant and
the derivation tests use it, and it never touches the CasADi expressions or
the generated code. Outputs follow the spec's definitions (see
:class:`robot.spec.OutputSpec`):

* COM: ``centerOfMass`` / ``jacobianCenterOfMass``; drift from the COM
  acceleration at qddot = 0.
* frame position: ``oMf`` / the frame Jacobian (LOCAL_WORLD_ALIGNED); drift
  from the frame's classical acceleration at qddot = 0.
* frame roll/pitch/yaw: ``rpy.matrixToRpy``; with omega = J_rpy(rpy) rpydot in
  the world frame, rpydot = J_rpy^-1 omega and
  rpyddot = J_rpy^-1 (omegadot - Jdot_rpy rpydot).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robot.robot_model import RobotModel

_AXIS = {"x": 0, "y": 1, "z": 2}
_RPY = {"roll": 0, "pitch": 1, "yaw": 2}
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass
class PinOutputs:
    y: np.ndarray      # y^a(q)
    J: np.ndarray      # dy/dq
    Jdqd: np.ndarray   # Jdot qdot


class PinNumerics:
    """Pinocchio numerics for one robot (owns its own ``pin.Data``)."""

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return pin.nonLinearEffects(self.model, self.data, q, qd).copy()

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> np.ndarray:
        return pin.aba(self.model, self.data, q, qd, u).copy()

    def outputs(self, q: np.ndarray, qd: np.ndarray) -> PinOutputs:
        model, data = self.model, self.data
        n = model.nv
        zero = np.zeros(n)
        pin.forwardKinematics(model, data, q, qd, zero)
        pin.updateFramePlacements(model, data)
        pin.computeJointJacobians(model, data, q)
        spec = self.robot.spec
        m = len(spec.outputs)
        y, J, Jd = np.zeros(m), np.zeros((m, n)), np.zeros(m)
        com = acom = Jcom = None
        for i, o in enumerate(spec.outputs):
            if o.kind == "com":
                if com is None:
                    com = pin.centerOfMass(model, data, q, qd, zero).copy()
                    acom = data.acom[0].copy()
                    Jcom = pin.jacobianCenterOfMass(model, data, q).copy()
                a = _AXIS[o.axis]
                y[i], J[i], Jd[i] = com[a], Jcom[a], acom[a]
                continue
            fid = self.robot.frame_ids[o.frame]
            Jf = pin.getFrameJacobian(model, data, fid, LWA)
            acc = pin.getFrameClassicalAcceleration(model, data, fid, LWA)
            if o.kind == "frame_position":
                a = _AXIS[o.axis]
                y[i] = data.oMf[fid].translation[a]
                J[i] = Jf[a]
                Jd[i] = acc.linear[a]
            else:
                rpy = pin.rpy.matrixToRpy(data.oMf[fid].rotation)
                Jr_inv = pin.rpy.computeRpyJacobianInverse(rpy, LWA)
                omega = Jf[3:6] @ qd
                rpyd = Jr_inv @ omega
                Jr_dot = pin.rpy.computeRpyJacobianTimeDerivative(rpy, rpyd, LWA)
                a = _RPY[o.axis]
                y[i] = rpy[a]
                J[i] = (Jr_inv @ Jf[3:6])[a]
                Jd[i] = (Jr_inv @ (acc.angular - Jr_dot @ rpyd))[a]
        return PinOutputs(y=y, J=J, Jdqd=Jd)

    def contact_wrench(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """The wrench (f, n) the root (the stance sole, the world frame) exerts on the robot, from RNEA.

        What the joints attached to the root transmit, plus the weight of the
        bodies fixed to it (the stance foot)."""
        model, data = self.model, self.data
        pin.rnea(model, data, q, qd, qdd)
        w = pin.Force.Zero()
        for i in range(1, model.njoints):
            if model.parents[i] == 0:
                w += data.liMi[i].act(data.f[i])
        w += model.inertias[0] * pin.Motion(-model.gravity.linear, np.zeros(3))
        return w.vector.copy()

    def contact_wrench_affine(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W, w0) with wrench = W qdd + w0: RNEA is affine in qdd."""
        n = self.model.nv
        w0 = self.contact_wrench(q, qd, np.zeros(n))
        W = np.column_stack([self.contact_wrench(q, qd, np.eye(n)[k]) - w0 for k in range(n)])
        return W, w0

    def frame_position(self, q: np.ndarray, frame: str) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.model.getFrameId(frame)].translation.copy()
