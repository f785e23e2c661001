"""A small CasADi spatial-algebra layer that walks a ``pin.Model``.

PyPI's ``pin`` has no CasADi bindings, so the symbolic kinematics and dynamics
are rebuilt here from the numeric model Pinocchio loaded: joint placements,
joint axes and body inertias are read from the ``pin.Model``; the algorithms
(forward kinematics, RNEA, CRBA) follow Featherstone, "Rigid Body Dynamics
Algorithms" (2008), chs. 5-6, in Pinocchio's conventions:

* a spatial motion is (v, w), linear part first; a spatial force is (f, n);
* ``oMi`` places joint i's frame in the world; ``liMi`` in its parent's frame;
* gravity enters RNEA as a fictitious base acceleration a_0 = -g.

Everything is an SX expression; nothing is inverted symbolically.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

SX = ca.SX


def skew(v) -> SX:
    """The cross-product matrix [v]x, so that skew(a) @ b = a x b."""
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]),
        ca.horzcat(v[2], 0, -v[0]),
        ca.horzcat(-v[1], v[0], 0),
    )


def cross(a, b) -> SX:
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@dataclass
class SE3:
    """A rigid transform x_parent = R x_child + p (symbolic or numeric entries)."""

    R: SX
    p: SX

    @staticmethod
    def from_pin(M: pin.SE3) -> "SE3":
        return SE3(SX(M.rotation), SX(M.translation))

    def __mul__(self, other: "SE3") -> "SE3":
        return SE3(ca.mtimes(self.R, other.R), ca.mtimes(self.R, other.p) + self.p)

    def act_point(self, x) -> SX:
        return ca.mtimes(self.R, x) + self.p

    def act_motion(self, m) -> SX:
        """Express a child-frame motion (v, w) in the parent frame."""
        w = ca.mtimes(self.R, m[3:6])
        v = ca.mtimes(self.R, m[0:3]) + cross(self.p, w)
        return ca.vertcat(v, w)

    def act_inv_motion(self, m) -> SX:
        """Express a parent-frame motion (v, w) in the child frame."""
        RT = self.R.T
        return ca.vertcat(ca.mtimes(RT, m[0:3] - cross(self.p, m[3:6])), ca.mtimes(RT, m[3:6]))

    def act_force(self, f) -> SX:
        """Express a child-frame force (f, n) in the parent frame."""
        fo = ca.mtimes(self.R, f[0:3])
        return ca.vertcat(fo, ca.mtimes(self.R, f[3:6]) + cross(self.p, fo))


def motion_cross(v, m) -> SX:
    """v x m for spatial motions (Featherstone's crm)."""
    return ca.vertcat(cross(v[3:6], m[0:3]) + cross(v[0:3], m[3:6]), cross(v[3:6], m[3:6]))


def force_cross(v, f) -> SX:
    """v x* f, the action of a motion on a force (Featherstone's crf)."""
    return ca.vertcat(cross(v[3:6], f[0:3]), cross(v[3:6], f[3:6]) + cross(v[0:3], f[0:3]))


@dataclass
class BodyInertia:
    """Spatial inertia of body i in its joint frame: mass, COM c, inertia I_c about the COM."""

    mass: float
    com: np.ndarray
    I_com: np.ndarray

    def apply(self, v) -> SX:
        """The spatial momentum I * (v, w) = (m (v - c x w), I_c w + c x m (v - c x w))."""
        c = SX(self.com)
        lin = self.mass * (v[0:3] - cross(c, v[3:6]))
        return ca.vertcat(lin, ca.mtimes(SX(self.I_com), v[3:6]) + cross(c, lin))

    def matrix(self) -> np.ndarray:
        """The 6x6 spatial inertia matrix (numeric)."""
        m, c = self.mass, self.com
        cx = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
        top = np.hstack([m * np.eye(3), -m * cx])
        bot = np.hstack([m * cx, self.I_com - m * cx @ cx])
        return np.vstack([top, bot])


@dataclass
class JointInfo:
    """A one-DOF joint as the symbolic layer needs it."""

    name: str
    parent: int        # parent joint index (0: the fixed base)
    placement: pin.SE3  # parent joint frame -> this joint frame at q = 0
    kind: str          # "revolute" or "prismatic"
    axis: np.ndarray   # unit axis in the joint frame
    iq: int            # index of q_i in the configuration
    body: BodyInertia

    def motion_subspace(self) -> np.ndarray:
        S = np.zeros(6)
        if self.kind == "revolute":
            S[3:6] = self.axis
        else:
            S[0:3] = self.axis
        return S

    def transform(self, qi) -> SE3:
        """liMi(q_i): the joint frame in its parent's frame."""
        base = SE3.from_pin(self.placement)
        if self.kind == "revolute":
            return base * SE3(axis_rotation(self.axis, qi), SX.zeros(3))
        return base * SE3(SX.eye(3), SX(self.axis) * qi)


def axis_rotation(axis: np.ndarray, angle) -> SX:
    """Rodrigues' formula R = I + sin(a) [k]x + (1 - cos(a)) [k]x^2 for a unit axis k.

    Exact zeros are kept for the aligned axes, so CasADi sees sparse rotations.
    """
    k = np.asarray(axis, dtype=float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    K2 = K @ K
    s, c = ca.sin(angle), ca.cos(angle)
    R = SX.zeros(3, 3)
    for r in range(3):
        for col in range(3):
            e = (1.0 if r == col else 0.0)
            expr = e
            if K[r, col] != 0:
                expr = expr + K[r, col] * s
            if K2[r, col] != 0:
                expr = expr + K2[r, col] * (1 - c)
            R[r, col] = expr
    return R


class SymbolicRobot:
    """Symbolic kinematics and dynamics of a fixed-base ``pin.Model`` of 1-DOF joints.

    The joint list is read once from the model; each method builds SX
    expressions in the given q (and qdot, qddot).
    """

    def __init__(self, model: pin.Model, joints: list[JointInfo], base: BodyInertia | None = None):
        self.model = model
        self.joints = joints
        self.base = base
        self.n = len(joints)
        self.gravity = np.array(model.gravity.linear)

    # --- kinematics -------------------------------------------------------
    def placements(self, q) -> list[SE3]:
        """oMi for i = 0 (base) .. n."""
        oM = [SE3(SX.eye(3), SX.zeros(3))]
        for j in self.joints:
            oM.append(oM[j.parent] * j.transform(q[j.iq]))
        return oM

    def frame_placement(self, q, frame_id: int, oM: list[SE3] | None = None) -> SE3:
        f = self.model.frames[frame_id]
        oM = oM if oM is not None else self.placements(q)
        return oM[f.parentJoint] * SE3.from_pin(f.placement)

    def center_of_mass(self, q, oM: list[SE3] | None = None) -> SX:
        oM = oM if oM is not None else self.placements(q)
        total = sum(j.body.mass for j in self.joints)
        acc = SX.zeros(3)
        for i, j in enumerate(self.joints, start=1):
            if j.body.mass != 0.0:
                acc += j.body.mass * oM[i].act_point(SX(j.body.com))
        return acc / total

    # --- dynamics -----------------------------------------------------------
    def rnea(self, q, qd, qdd, gravity: bool = True) -> SX:
        """Inverse dynamics tau = D(q) qdd + C(q, qd) qd + G(q) (Featherstone's RNEA)."""
        return self.rnea_with_root_wrench(q, qd, qdd, gravity)[0]

    def rnea_with_root_wrench(self, q, qd, qdd, gravity: bool = True) -> tuple[SX, SX]:
        """(tau, w): RNEA's torques and the wrench (f, n) the root must supply, in the root frame.

        w is the force the fixed base (the stance foot on the ground) exerts:
        what the joints attached to it transmit, plus what holds the bodies
        fixed to the root against gravity (their weight loads the contact
        but moves no joint)."""
        n = self.n
        liMi = [None] + [j.transform(q[j.iq]) for j in self.joints]
        v = [SX.zeros(6)] * (n + 1)
        a0 = SX.zeros(6)
        if gravity:
            a0[0:3] = -SX(self.gravity)
        a = [a0] + [None] * n
        f = [None] * (n + 1)
        for i, j in enumerate(self.joints, start=1):
            S = SX(j.motion_subspace())
            vJ = S * qd[j.iq]
            v[i] = liMi[i].act_inv_motion(v[j.parent]) + vJ
            a[i] = liMi[i].act_inv_motion(a[j.parent]) + S * qdd[j.iq] + motion_cross(v[i], vJ)
            f[i] = j.body.apply(a[i]) + force_cross(v[i], j.body.apply(v[i]))
        tau = SX.zeros(n)
        w_root = self.base.apply(a0) if self.base is not None and self.base.mass > 0 else SX.zeros(6)
        for i in range(n, 0, -1):
            j = self.joints[i - 1]
            tau[j.iq] = ca.dot(SX(j.motion_subspace()), f[i])
            if j.parent > 0:
                f[j.parent] = f[j.parent] + liMi[i].act_force(f[i])
            else:
                w_root = w_root + liMi[i].act_force(f[i])
        return tau, w_root

    def crba(self, q) -> SX:
        """The joint-space inertia D(q) by the composite-rigid-body algorithm."""
        n = self.n
        liMi = [None] + [j.transform(q[j.iq]) for j in self.joints]
        Ic = [None] + [SX(j.body.matrix()) for j in self.joints]
        D = SX.zeros(n, n)
        for i in range(n, 0, -1):
            j = self.joints[i - 1]
            if j.parent > 0:
                Ic[j.parent] = Ic[j.parent] + _inertia_to_parent(liMi[i], Ic[i])
        for i in range(n, 0, -1):
            j = self.joints[i - 1]
            F = ca.mtimes(Ic[i], SX(j.motion_subspace()))
            D[j.iq, j.iq] = ca.dot(SX(j.motion_subspace()), F)
            k = i
            while self.joints[k - 1].parent > 0:
                F = liMi[k].act_force(F)
                k = self.joints[k - 1].parent
                jk = self.joints[k - 1]
                D[j.iq, jk.iq] = D[jk.iq, j.iq] = ca.dot(SX(jk.motion_subspace()), F)
        return D


def _inertia_to_parent(M: SE3, I: SX) -> SX:
    """X*_M I X_M^-1: a child-frame spatial inertia expressed in the parent frame."""
    R, p = M.R, M.p
    px = skew(p)
    Z = SX.zeros(3, 3)
    Xf = ca.vertcat(ca.horzcat(R, Z), ca.horzcat(ca.mtimes(px, R), R))        # force transform
    RT = R.T
    Xinv = ca.vertcat(ca.horzcat(RT, -ca.mtimes(RT, px)), ca.horzcat(Z, RT))  # motion transform, inverse
    return ca.mtimes(ca.mtimes(Xf, I), Xinv)


def rpy_from_matrix(R) -> tuple[SX, SX, SX]:
    """(roll, pitch, yaw) with R = Rz(yaw) Ry(pitch) Rx(roll), as pin.rpy.matrixToRpy away from pitch = +-pi/2."""
    roll = ca.atan2(R[2, 1], R[2, 2])
    pitch = ca.atan2(-R[2, 0], ca.sqrt(R[2, 1] ** 2 + R[2, 2] ** 2))
    yaw = ca.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw
