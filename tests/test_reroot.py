"""Re-rooting a pelvis-rooted URDF at the stance sole, checked against Pinocchio's floating-base model.

With the sole held fixed, the floating-base model's inverse dynamics, once the
contact wrench that holds the sole is taken out, must give the re-rooted
model's joint torques, and that contact wrench must be the re-rooted model's
root wrench (the generated W qddot + w0)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from codegen.pipeline import derive_all
from robot.reroot import lock_joints
from robot.robot_model import load_robot
from robot.spec import load_spec

N_STATES = 120


def floating_model(spec):
    model = pin.buildModelFromUrdf(str(spec.urdf_path), pin.JointModelFreeFlyer())
    for fs in spec.model.frames:
        parent = model.frames[model.getFrameId(fs.parent)]
        M = pin.SE3(pin.rpy.rpyToMatrix(np.array(fs.rpy)), np.array(fs.xyz))
        model.addFrame(pin.Frame(fs.name, parent.parentJoint, model.getFrameId(fs.parent), parent.placement * M,
                                 pin.FrameType.OP_FRAME))
    names = {model.names[i] for i in range(2, model.njoints)}
    lock = dict(spec.model.lock)
    if spec.model.lock_others:
        lock.update({n: 0.0 for n in names if n not in spec.joints and n not in lock})
    return lock_joints(model, lock)


def sole_fixed_dynamics(mf, df, sole, joint_q, joint_v, q, v, a):
    """Floating-base (q, v, a) with the sole at the origin, at rest, not accelerating; returns the joint
    torques net of the contact wrench, and that wrench (sole frame)."""
    qf = pin.neutral(mf)
    qf[joint_q] = q
    pin.framesForwardKinematics(mf, df, qf)
    qf[:7] = pin.SE3ToXYZQUAT(df.oMf[sole].inverse())
    pin.computeJointJacobians(mf, df, qf)
    pin.framesForwardKinematics(mf, df, qf)
    J = pin.getFrameJacobian(mf, df, sole, pin.LOCAL)
    vf = np.zeros(mf.nv)
    vf[joint_v] = v
    vf[:6] = np.linalg.solve(J[:, :6], -J[:, 6:] @ vf[6:])
    pin.forwardKinematics(mf, df, qf, vf, np.zeros(mf.nv))
    pin.updateFramePlacements(mf, df)
    drift = pin.getFrameAcceleration(mf, df, sole, pin.LOCAL).vector
    af = np.zeros(mf.nv)
    af[joint_v] = a
    af[:6] = np.linalg.solve(J[:, :6], -J[:, 6:] @ af[6:] - drift)
    tau = pin.rnea(mf, df, qf, vf, af)
    lam = np.linalg.solve(J[:, :6].T, tau[:6])
    return (tau - J.T @ lam)[joint_v], lam


@pytest.mark.parametrize("robot_name", ["biped3d", "jvrc1", "biped2d_flat"])
def test_rerooted_model_matches_the_floating_base_model(robot_name):
    spec = load_spec(robot_name)
    robot = load_robot(spec)
    mr, dr = robot.model, robot.model.createData()
    mf = floating_model(spec)
    df = mf.createData()
    names = [mr.names[i] for i in range(1, mr.njoints)]
    assert names == list(spec.joints)
    joint_q = [mf.joints[mf.getJointId(n)].idx_q for n in names]
    joint_v = [mf.joints[mf.getJointId(n)].idx_v for n in names]
    sole = mf.getFrameId(spec.model.root_frame)
    model_fun = derive_all(robot)[0][0]
    rng = np.random.default_rng(12)
    worst_tau = worst_w = 0.0
    n = robot.n
    for _ in range(N_STATES):
        q, v, a = rng.uniform(-0.6, 0.6, n), rng.uniform(-2, 2, n), rng.uniform(-6, 6, n)
        tau_f, lam = sole_fixed_dynamics(mf, df, sole, joint_q, joint_v, q, v, a)
        tau_r = pin.rnea(mr, dr, q, v, a)
        out = [np.array(o) for o in model_fun(q, v)]
        W, w0 = out[5], out[6].ravel()
        wrench = W @ a + w0
        worst_tau = max(worst_tau, np.max(np.abs(tau_f - tau_r)) / max(1.0, np.max(np.abs(tau_r))))
        worst_w = max(worst_w, np.max(np.abs(lam - wrench)) / max(1.0, np.max(np.abs(lam))))
    assert worst_tau < 1e-9 and worst_w < 1e-9, (worst_tau, worst_w)
    assert np.isclose(sum(I.mass for I in mr.inertias), sum(I.mass for I in mf.inertias))
