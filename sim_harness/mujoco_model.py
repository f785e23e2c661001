"""The MJCF of the physical plant, emitted from the robot's published ``pin.Model``.

The robot MuJoCo simulates is the published tree as the URDF gives it
(pelvis-rooted for biped3d), with the spec's locked joints welded
(``[model.lock]``, the same ``pin.buildReducedModel`` the controller's model
starts from) but NOT re-rooted at the sole: nothing holds the stance foot,
the ground does. Every body, inertia, joint axis and joint limit comes from
that ``pin.Model``; nothing is written by hand per robot:

* the root body (the URDF's root link, with the inertia Pinocchio attached to
  the universe) sits on a free joint for a 3D robot, on a planar x/z/pitch
  root (slide x, slide z, hinge y) for a planar one (every joint axis along
  y in its frame);
* each Pinocchio joint is a MuJoCo body at its placement carrying the joint
  (hinge or slide, its axis, ``range`` = the URDF's limits) and its inertia
  (``fullinertia`` at the COM); thin capsules from each body to its children
  are drawn for the renderer only (no mass, no collision);
* each sole (the spec's ``[model].root_frame`` and ``[walking].swing_frame``)
  carries a collision box of the spec's ``[contact]`` rectangle, 2 cm thick,
  whose bottom face is the sole frame's x-y plane, and a site at the sole
  frame; the soles collide with the ground only (not with each other);
* the ground is a plane (friction = ``[contact].friction``), or, with a
  ground step, a plane plus a box whose top is the upper level;
* one ``motor`` actuator per controlled joint (gear 1, ``ctrlrange`` = the
  run's torque bounds): the controller's torque is the joint torque.

Contact and integration parameters (the defaults of :class:`PlantParams`):
MuJoCo's soft contact with ``solref = (0.005 s, 1)`` (time constant 5 ms,
critically damped; MuJoCo's default is 20 ms, below) and
``solimp`` left at MuJoCo's default, an elliptic friction cone with
``condim = 3`` (no torsional/rolling friction), the semi-implicit Euler
integrator, timestep 0.5 ms (2 plant steps per 1 kHz controller tick). Why,
measured (``python -m sim_harness.mujoco_timestep ROBOT``: the welded
Pinocchio plant's closed-loop torques of a roomy step played open loop into
MuJoCo, max joint error over the first 50 ms):

    robot         timestep  solref   max |dq|   max |dqdot|   sole sink
    biped3d       1 ms      20 ms    7.3e-3     0.28 rad/s    1.0 mm
    biped3d       1 ms      5 ms     1.1e-3     0.09          0.15
    biped3d       0.5 ms    5 ms     1.1e-3     0.09          0.15
    biped3d       0.25 ms   5 ms     1.1e-3     0.09          0.15
    biped2d_flat  1 ms      5 ms     8.6e-4     0.68          0.17
    biped2d_flat  0.5 ms    5 ms     5.1e-4     0.15          0.11
    biped2d_flat  0.25 ms   5 ms     4.7e-4     0.07          0.11

The contact's time constant decides most of the error (MuJoCo's default
20 ms lets the sole sink 1 mm and the joints part by 7e-3 rad); it must be at
least twice the timestep, so 5 ms allows 1 ms. On biped2d_flat 1 ms leaves a
0.68 rad/s velocity error that 0.5 ms cuts 4x; 0.25 ms changes the angles by
another 8 % at twice the cost. So 0.5 ms.

The text is deterministic: fixed element order, every number written with
``%.12g``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from robot.robot_model import RobotModel, controller_model, load_pin_model

SOLE_THICKNESS = 0.02      # m, the collision box's height above the sole plane
GROUND_MARGIN_X = 50.0     # m, half-extent of the ground boxes


@dataclass(frozen=True)
class PlantParams:
    """The MuJoCo plant's physical and numerical parameters (module docstring)."""

    timestep: float = 5e-4            # s; at most 1 ms
    solref: tuple[float, float] = (0.005, 1.0)
    friction: float | None = None     # None: the spec's [contact].friction


@dataclass(frozen=True)
class GroundStep:
    """The ground is at z = 0 for x < edge and at z = height beyond (world x, m)."""

    edge: float
    height: float


def published_model(robot: RobotModel) -> pin.Model:
    """The spec's URDF with its frames added and its locked joints welded, not re-rooted."""
    spec = robot.spec
    spec_pub = dataclasses.replace(spec, model=dataclasses.replace(spec.model, root_frame=None))
    return controller_model(spec_pub, load_pin_model(spec_pub))


def _fmt(v) -> str:
    return " ".join(f"{float(x):.12g}" for x in np.ravel(v))


def _quat(R: np.ndarray) -> np.ndarray:
    q = pin.Quaternion(R)
    return np.array([q.w, q.x, q.y, q.z])


def _axis(jm) -> tuple[str, np.ndarray]:
    jd = jm.createData()
    jm.calc(jd, np.zeros(jm.nq))
    S = np.asarray(jd.S).reshape(6)
    if np.linalg.norm(S[3:6]) > 0.5:
        return "hinge", S[3:6] / np.linalg.norm(S[3:6])
    return "slide", S[0:3] / np.linalg.norm(S[0:3])


def is_planar(model: pin.Model) -> bool:
    """Every joint turns (or slides) in the x-z plane: the axis is +-y and the placements keep y."""
    for i in range(1, model.njoints):
        kind, axis = _axis(model.joints[i])
        if kind == "hinge" and abs(abs(axis[1]) - 1) > 1e-9:
            return False
        R = model.jointPlacements[i].rotation
        if abs(abs(R[1, 1]) - 1) > 1e-9:
            return False
    return True


def root_body_name(model: pin.Model) -> str:
    """The URDF's root link: the first BODY frame on the universe."""
    for f in model.frames:
        if f.parentJoint == 0 and f.type == pin.FrameType.BODY:
            return f.name
    return "root"


def _inertial(I: pin.Inertia) -> str:
    J = np.array(I.inertia)
    mass = max(float(I.mass), 1e-6)   # MuJoCo refuses massless moving bodies
    diag = np.maximum(np.diag(J), 1e-8)
    return (f'<inertial pos="{_fmt(I.lever)}" mass="{mass:.12g}" '
            f'fullinertia="{_fmt([diag[0], diag[1], diag[2], J[0, 1], J[0, 2], J[1, 2]])}"/>')


def swing_sole(robot: RobotModel) -> str | None:
    """The swing sole: [walking].swing_frame, or for a robot that does not walk the scenario's [touchdown].frame."""
    spec = robot.spec
    if spec.walking is not None:
        return spec.walking.swing_frame
    from robot.scenario import load_scenario
    return load_scenario(robot).touchdown_frame if (spec.folder / "scenario.toml").is_file() else None


def sole_frames(robot: RobotModel) -> list[str]:
    """The frames that get a collision sole: the stance (root) frame and the swing frame."""
    spec = robot.spec
    out = []
    if spec.model.root_frame is not None:
        out.append(spec.model.root_frame)
    swing = swing_sole(robot)
    if swing is not None and swing not in out:
        out.append(swing)
    return out


def mjcf(robot: RobotModel, u_max: np.ndarray, params: PlantParams = PlantParams(),
         ground: GroundStep | None = None) -> str:
    """The MJCF text of the robot's physical plant (see the module docstring)."""
    spec = robot.spec
    c = spec.contact
    if c is None:
        raise ValueError(f"{spec.spec_path}: no [contact] section: a point-foot robot cannot stand on the MuJoCo "
                         "plant (its sole needs a size)")
    if not params.timestep <= 1e-3:
        raise ValueError("the MuJoCo timestep must be at most 1 ms")
    model = published_model(robot)
    planar = is_planar(model)
    mu = c.friction if params.friction is None else params.friction
    u_max = np.asarray(u_max, float)
    joint_index = {name: k for k, name in enumerate(spec.joints)}
    soles = sole_frames(robot)
    children: dict[int, list[int]] = {i: [] for i in range(model.njoints)}
    for k in range(1, model.njoints):
        children[model.parents[k]].append(k)
    frames_of: dict[int, list[int]] = {i: [] for i in range(model.njoints)}
    for fid, f in enumerate(model.frames):
        if f.name in soles:
            frames_of[f.parentJoint].append(fid)
    g = np.array(model.gravity.linear)

    L: list[str] = []
    L.append(f'<mujoco model="{spec.name}">')
    L.append(f"  <!-- generated by sim_harness/mujoco_model.py from {spec.spec_path.name} and "
             f"{spec.urdf_path.name}: the published tree, locked joints welded -->")
    L.append('  <compiler angle="radian" autolimits="true"/>')
    L.append(f'  <option timestep="{params.timestep:.12g}" gravity="{_fmt(g)}" integrator="Euler" '
             f'cone="elliptic"/>')
    L.append('  <visual><global offwidth="640" offheight="480"/></visual>')
    L.append("  <default>")
    L.append(f'    <geom contype="0" conaffinity="0" condim="3" solref="{_fmt(params.solref)}"/>')
    L.append("    <joint damping=\"0\" armature=\"0\" frictionloss=\"0\"/>")
    L.append("  </default>")
    L.append("  <asset>")
    L.append('    <texture name="grid" type="2d" builtin="checker" rgb1=".75 .78 .8" rgb2=".6 .63 .66" '
             'width="256" height="256"/>')
    L.append('    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0"/>')
    L.append("  </asset>")
    L.append("  <worldbody>")
    L.append('    <light name="sun" pos="0 -2 4" dir="0 0.4 -1" directional="true"/>')
    ground_attr = f'contype="1" conaffinity="2" friction="{mu:.12g} 0.005 0.0001" material="grid"'
    if ground is None or ground.height == 0:
        L.append(f'    <geom name="ground" type="plane" size="0 0 1" {ground_attr}/>')
    else:
        low, high = min(0.0, ground.height), max(0.0, ground.height)
        L.append(f'    <geom name="ground" type="plane" size="0 0 1" pos="0 0 {low:.12g}" {ground_attr}/>')
        # the upper level: x < edge for a step down, x > edge for a step up
        cx = ground.edge - GROUND_MARGIN_X if ground.height < 0 else ground.edge + GROUND_MARGIN_X
        hz = 0.5 * (high - low)
        L.append(f'    <geom name="ground_step" type="box" size="{GROUND_MARGIN_X:.12g} 5 {hz:.12g}" '
                 f'pos="{cx:.12g} 0 {low + hz:.12g}" {ground_attr}/>')
    root = root_body_name(model)

    def body(i: int, depth: int) -> None:
        ind = "    " + "  " * depth
        if i == 0:
            L.append(f'{ind}<body name="{root}">')
            if planar:
                L.append(f'{ind}  <joint name="root_x" type="slide" axis="1 0 0"/>')
                L.append(f'{ind}  <joint name="root_z" type="slide" axis="0 0 1"/>')
                L.append(f'{ind}  <joint name="root_pitch" type="hinge" axis="0 1 0"/>')
            else:
                L.append(f'{ind}  <freejoint name="root"/>')
        else:
            M = model.jointPlacements[i]
            name = model.names[i]
            kind, axis = _axis(model.joints[i])
            iq = model.joints[i].idx_q
            L.append(f'{ind}<body name="{name}_body" pos="{_fmt(M.translation)}" quat="{_fmt(_quat(M.rotation))}">')
            L.append(f'{ind}  <joint name="{name}" type="{kind}" axis="{_fmt(axis)}" '
                     f'range="{model.lowerPositionLimit[iq]:.12g} {model.upperPositionLimit[iq]:.12g}"/>')
        L.append(f"{ind}  {_inertial(model.inertias[i])}")
        for k in children[i]:
            p = model.jointPlacements[k].translation
            if np.linalg.norm(p) > 1e-6:
                L.append(f'{ind}  <geom type="capsule" fromto="0 0 0 {_fmt(p)}" size="0.02" mass="0" '
                         f'rgba=".45 .5 .6 1" group="1"/>')
        for fid in frames_of[i]:
            f = model.frames[fid]
            P = f.placement
            centre = np.array([0.5 * (c.x_min + c.x_max), 0.5 * (c.y_min + c.y_max), 0.5 * SOLE_THICKNESS])
            half = np.array([0.5 * (c.x_max - c.x_min), 0.5 * (c.y_max - c.y_min), 0.5 * SOLE_THICKNESS])
            L.append(f'{ind}  <geom name="{f.name}" type="box" pos="{_fmt(P.act(centre))}" '
                     f'quat="{_fmt(_quat(P.rotation))}" size="{_fmt(half)}" contype="2" conaffinity="1" '
                     f'friction="{mu:.12g} 0.005 0.0001" mass="0" rgba=".8 .45 .2 1"/>')
            L.append(f'{ind}  <site name="{f.name}" pos="{_fmt(P.translation)}" quat="{_fmt(_quat(P.rotation))}" '
                     f'size="0.01"/>')
        for k in children[i]:
            body(k, depth + 1)
        L.append(f"{ind}</body>")

    body(0, 0)
    L.append("  </worldbody>")
    L.append("  <actuator>")
    for i in range(1, model.njoints):
        name = model.names[i]
        if name not in joint_index:
            raise ValueError(f"{spec.spec_path}: joint {name!r} of the published model is not in [robot].joints "
                             "(lock it in [model.lock])")
        um = u_max[joint_index[name]]
        L.append(f'    <motor name="{name}" joint="{name}" gear="1" ctrlrange="{-um:.12g} {um:.12g}"/>')
    L.append("  </actuator>")
    L.append("</mujoco>")
    return "\n".join(L) + "\n"
