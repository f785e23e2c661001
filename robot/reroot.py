"""A published (pelvis-rooted) robot as the controller sees it: rooted at the stance foot, joints locked.

Humanoid URDFs are rooted at the pelvis; the controller's model is a fixed
base at the stance sole with x = (q, qdot) of the remaining joints (the
paper's (32)). Two steps on the ``pin.Model`` Pinocchio loads:

* :func:`lock_joints`: ``pin.buildReducedModel`` with the spec's locked
  joints at their given positions (their bodies merge into their parents);
* :func:`reroot`: a new ``pin.Model`` whose universe is the stance sole.
  The tree is walked from the sole; each joint on the path to the old root is
  reversed (its parent and child swap, its axis is negated, so its
  coordinate and torque keep their physical meaning: the same q, the same
  motor torque), every other joint keeps its direction. Each old body keeps
  its inertia, expressed in the new joint frame it now moves with; each
  frame follows its body.

The joints come out in depth-first order from the sole: the stance leg from
ankle to hip, then the other branches. tests/test_reroot.py checks the
result against Pinocchio's own floating-base model with the sole held fixed.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}


def lock_joints(model: pin.Model, positions: dict[str, float]) -> pin.Model:
    """The model with the named joints locked at the given positions (others at 0)."""
    if not positions:
        return model
    ids = [model.getJointId(name) for name in positions]
    q_ref = pin.neutral(model)
    for name, value in positions.items():
        j = model.joints[model.getJointId(name)]
        q_ref[j.idx_q] = value
    return pin.buildReducedModel(model, ids, q_ref)


def _axis(jm) -> tuple[str, np.ndarray]:
    short = jm.shortname()
    jd = jm.createData()
    jm.calc(jd, np.zeros(jm.nq))
    S = np.asarray(jd.S).reshape(6)
    if short in _REVOLUTE:
        return "revolute", S[3:6] / np.linalg.norm(S[3:6])
    if short in _PRISMATIC:
        return "prismatic", S[0:3] / np.linalg.norm(S[0:3])
    raise ValueError(f"joint type {short} cannot be re-rooted")


def _joint_model(kind: str, axis: np.ndarray):
    if kind == "revolute":
        return pin.JointModelRevoluteUnaligned(np.asarray(axis, float))
    return pin.JointModelPrismaticUnaligned(np.asarray(axis, float))


def reroot(model: pin.Model, frame_name: str) -> pin.Model:
    """A fixed-base model whose universe is the frame ``frame_name`` (see the module docstring)."""
    if not model.existFrame(frame_name):
        raise ValueError(f"no frame {frame_name!r}")
    f = model.frames[model.getFrameId(frame_name)]
    children: dict[int, list[int]] = {i: [] for i in range(model.njoints)}
    for k in range(1, model.njoints):
        children[model.parents[k]].append(k)
    frames_of: dict[int, list[int]] = {i: [] for i in range(model.njoints)}
    for fid, fr in enumerate(model.frames):
        if fr.name != "universe":
            frames_of[fr.parentJoint].append(fid)

    new = pin.Model()
    new.name = model.name
    new.gravity = model.gravity
    limits = {"effort": [], "velocity": [], "lower": [], "upper": []}

    def add_joint(parent: int, old: int, kind: str, axis: np.ndarray, placement: pin.SE3) -> int:
        iq = model.joints[old].idx_q
        jid = new.addJoint(parent, _joint_model(kind, axis), placement, model.names[old])
        limits["effort"].append(model.effortLimit[iq])
        limits["velocity"].append(model.velocityLimit[iq])
        limits["lower"].append(model.lowerPositionLimit[iq])
        limits["upper"].append(model.upperPositionLimit[iq])
        return jid

    def attach(body: int, new_joint: int, T: pin.SE3, came_from: int | None) -> None:
        """Old body ``body`` rides on new joint ``new_joint``; T places its old frame in that joint's frame."""
        new.appendBodyToJoint(new_joint, model.inertias[body], T)
        for fid in frames_of[body]:
            fr = model.frames[fid]
            new.addFrame(pin.Frame(fr.name, new_joint, 0, T * fr.placement, pin.FrameType.OP_FRAME))
        # Up the old tree first (the reversed joint through this body), then its other children.
        if body != 0 and came_from != body:
            kind, axis = _axis(model.joints[body])
            jid = add_joint(new_joint, body, kind, -axis, T)
            attach(model.parents[body], jid, model.jointPlacements[body].inverse(), came_from=body)
        for k in children[body]:
            if k == came_from:
                continue
            kind, axis = _axis(model.joints[k])
            jid = add_joint(new_joint, k, kind, axis, T * model.jointPlacements[k])
            attach(k, jid, pin.SE3.Identity(), came_from=k)

    attach(f.parentJoint, 0, f.placement.inverse(), came_from=None)
    set_limits(new, limits)
    return new


def set_limits(new: pin.Model, limits: dict[str, list[float]]) -> None:
    """The joint limits of a model built joint by joint (addJoint), from the per-coordinate lists effort,
    velocity, lower, upper; effort and velocity symmetric (addJoint leaves the lower ones at +max, which
    pin.appendModel refuses)."""
    new.effortLimit = np.array(limits["effort"])
    new.velocityLimit = np.array(limits["velocity"])
    new.lowerEffortLimit = -new.effortLimit
    new.lowerVelocityLimit = -new.velocityLimit
    new.lowerPositionLimit = np.array(limits["lower"])
    new.upperPositionLimit = np.array(limits["upper"])
