"""Swing-foot touchdown: the rigid impact map and the leg-swap relabelling.

The controller's model is fixed-base (rooted at the stance foot). At an
impact the stance foot may lift off, so the impact is computed in extended
coordinates (Grizzle, Chevallereau et al., Feedback Control of Dynamic
Bipedal Robot Locomotion, ch. 3): the same model on a floating root -- three
translations for a point foot (the stance ankle already gives the rotation),
a free flyer for a flat foot -- with generalised momentum conserved through
the impact and the landing foot brought to rest:

    [ D_e  -E' ] [ v+ ]   [ D_e v- ]
    [ E     0  ] [ Lam] = [   0    ]

E the landing frame's Jacobian (3 rows for a point, 6 for a flat sole),
Lam the impulse on the landing foot, v- = (0, qdot-) (the stance foot is at
rest before the impact). Then the relabelling R of the spec's [walking]
section makes the landing foot the model's stance foot: x+ = (R q, R qdot+);
for a 3D robot the relabelling is a mirror, and the world is mirrored with it.

All of this is plant side and uses Pinocchio only; the controller sees the
relabelled x+ through feasctrl_begin_step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robot.robot_model import RobotModel

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass
class ImpactResult:
    x_post: np.ndarray          # relabelled post-impact state, the new step's initial state
    qd_post: np.ndarray         # joint velocities right after the impact, before relabelling
    impulse: np.ndarray         # on the landing foot: (3,) point, (6,) (force, moment) for a sole (world axes)
    landing_velocity: np.ndarray  # the landing frame's velocity after the impact (should be 0)
    liftoff_velocity: np.ndarray  # the old stance foot's linear velocity after the impact
    v_ext_pre: np.ndarray
    v_ext_post: np.ndarray


class ImpactMap:
    """Impact at a touchdown of ``frame`` and the relabelling ``R`` (n x n)."""

    def __init__(self, robot: RobotModel, frame: str, relabel: np.ndarray, flat_foot: bool):
        self.robot = robot
        self.n = robot.n
        self.R = np.asarray(relabel, float)
        self.flat = flat_foot
        base = pin.Model()
        root = pin.JointModelFreeFlyer() if flat_foot else pin.JointModelTranslation()
        jid = base.addJoint(0, root, pin.SE3.Identity(), "impact_base")
        fid = base.addFrame(pin.Frame("impact_base_frame", jid, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
        # pin's addJoint leaves the lower velocity/effort limits at +max, which appendModel refuses.
        base.lowerVelocityLimit = -np.abs(base.upperVelocityLimit)
        base.lowerEffortLimit = -np.abs(base.upperEffortLimit)
        self.model = pin.appendModel(base, robot.model, fid, pin.SE3.Identity())
        self.data = self.model.createData()
        self.nb = self.model.nv - self.n
        self.frame = self.model.getFrameId(frame)
        self.q_base = pin.neutral(base)

    def extended(self, q: np.ndarray) -> np.ndarray:
        return np.r_[self.q_base, q]

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        M = pin.crba(self.model, self.data, self.extended(q))
        return np.triu(M) + np.triu(M, 1).T

    def landing_jacobian(self, q: np.ndarray) -> np.ndarray:
        J = pin.computeFrameJacobian(self.model, self.data, self.extended(q), self.frame, LWA)
        return J if self.flat else J[:3]

    def __call__(self, x_pre: np.ndarray) -> ImpactResult:
        n, nb = self.n, self.nb
        q, qd = x_pre[:n], x_pre[n:]
        De = self.mass_matrix(q)
        E = self.landing_jacobian(q)
        v_pre = np.r_[np.zeros(nb), qd]
        k = E.shape[0]
        K = np.block([[De, -E.T], [E, np.zeros((k, k))]])
        sol = np.linalg.solve(K, np.r_[De @ v_pre, np.zeros(k)])
        v_post, impulse = sol[: nb + n], sol[nb + n:]
        qd_post = v_post[nb:]
        return ImpactResult(x_post=np.r_[self.R @ q, self.R @ qd_post], qd_post=qd_post, impulse=impulse,
                            landing_velocity=E @ v_post, liftoff_velocity=v_post[:3].copy(),
                            v_ext_pre=v_pre, v_ext_post=v_post)

    def momentum_about(self, q: np.ndarray, v_ext: np.ndarray, point: np.ndarray) -> np.ndarray:
        """Angular momentum of the whole robot about a world point (for the conservation checks)."""
        qe = self.extended(q)
        pin.computeCentroidalMomentum(self.model, self.data, qe, v_ext)
        h = self.data.hg  # about the COM
        c = self.data.com[0]
        return h.angular + np.cross(c - point, h.linear)
