"""The robot's mirror image: the second stance model of ``[walking].stance_models = "per_leg"``.

With one stance model, the leg swap x+ = (R q, R qdot) serves both legs only
for a mirror-symmetric robot (robot/relabel.py). A robot that is not gets a
second model for the other stance leg: the robot reflected in its sagittal
x-z plane, M = diag(1, -1, 1) (``mirror = true``; M = I otherwise), with
every joint renamed to its mirror partner (left/right, l/r, stance/swing:
``relabel.mirror_name``), then re-rooted and reduced exactly as the first.
It is "the other stance leg's robot seen in the mirrored world": a robot
standing on the mirror image of the other foot, with that leg's parameters,
whose joints have the first model's names, order and axes (for a symmetric
robot it is the first model). So everything downstream of the model (the
outputs, the CLF, the rows, R, the trajectory, the QCQP) serves both.

The reflection, applied to the pelvis-rooted model with the spec's joints
locked (so locked links are mirrored where they are, not where their mirror
partners are):

* every joint placement and frame placement (R, p) -> (M R M, M p);
* every body inertia: mass kept, COM c -> M c, rotational inertia I -> M I M;
* a revolute joint of axis a turns in the mirror about det(M) M a by the same
  angle (an axis is a pseudo-vector); the joint named i, the mirror of the
  joint j it comes from, gets the axis s det(M) M a with s = R[i, j] (+-1),
  so its coordinate is q_i = s q_j, the sign of the leg swap (a prismatic
  joint: s M a); its position limits follow the sign, its effort and velocity
  limits are joint j's;
* frames are renamed as joints are.

The model is then re-rooted at the mirror of the swing frame, which must be
named as the spec's root frame (``mirror_name(swing_frame) == root_frame``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .relabel import mirror_name
from .reroot import _axis, reroot, set_limits


def reflection(mirror: bool) -> np.ndarray:
    return np.diag([1.0, -1.0, 1.0]) if mirror else np.eye(3)


def _se3(M: np.ndarray, T: pin.SE3) -> pin.SE3:
    return pin.SE3(M @ T.rotation @ M, M @ T.translation)


def _inertia(M: np.ndarray, I: pin.Inertia) -> pin.Inertia:
    return pin.Inertia(I.mass, M @ np.asarray(I.lever), M @ np.asarray(I.inertia) @ M)


def mirror_model(model: pin.Model, R: np.ndarray, names: list[str], mirror: bool) -> pin.Model:
    """The mirror image of ``model`` (a fixed-base tree of 1-dof joints), joints and frames renamed;
    ``R`` the leg swap over the joints ``names`` (a signed permutation: each joint's row reads its mirror).
    ValueError when a joint has no mirror partner in R."""
    M = reflection(mirror)
    det = float(np.linalg.det(M))
    index = {n: k for k, n in enumerate(names)}
    new = pin.Model()
    new.name = model.name
    new.gravity = model.gravity
    new.appendBodyToJoint(0, _inertia(M, model.inertias[0]), pin.SE3.Identity())
    limits = {"effort": [], "velocity": [], "lower": [], "upper": []}
    for k in range(1, model.njoints):
        old = model.names[k]
        name = mirror_name(old) or old
        if old not in index or name not in index:
            raise ValueError(f"joint '{old}' (mirror '{name}') is not a joint of the leg swap R")
        s = float(R[index[name], index[old]])
        if abs(abs(s) - 1.0) > 1e-12:
            raise ValueError(f"R's row of '{name}' does not read its mirror '{old}' with +-1 (entry {s:g})")
        kind, a = _axis(model.joints[k])
        if kind == "revolute":
            b = s * det * (M @ a)
            jm = pin.JointModelRevoluteUnaligned(np.asarray(b, float))
        else:
            b = s * (M @ a)
            jm = pin.JointModelPrismaticUnaligned(np.asarray(b, float))
        jid = new.addJoint(int(model.parents[k]), jm, _se3(M, model.jointPlacements[k]), name)
        new.appendBodyToJoint(jid, _inertia(M, model.inertias[k]), pin.SE3.Identity())
        iq = model.joints[k].idx_q
        lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
        limits["effort"].append(model.effortLimit[iq])
        limits["velocity"].append(model.velocityLimit[iq])
        limits["lower"].append(lo if s > 0 else -hi)
        limits["upper"].append(hi if s > 0 else -lo)
    for fid in range(1, model.nframes):
        fr = model.frames[fid]
        name = mirror_name(fr.name) or fr.name
        new.addFrame(pin.Frame(name, fr.parentJoint, fr.parentFrame, _se3(M, fr.placement), fr.type), False)
    set_limits(new, limits)
    return new


def mirrored_stance_model(unrooted: pin.Model, R: np.ndarray, names: list[str], mirror: bool,
                          swing_frame: str) -> pin.Model:
    """The second stance model: ``unrooted`` (the spec's model locked, not re-rooted) mirrored, then
    re-rooted at the mirror of ``swing_frame`` (the frame named ``mirror_name(swing_frame)`` there)."""
    image = mirror_model(unrooted, R, names, mirror)
    root = mirror_name(swing_frame) or swing_frame
    return reroot(image, root)
