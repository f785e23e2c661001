"""The physical plant: MuJoCo on the published tree (sim_harness/mujoco_model.py), seen as a robot's sensors.

What the controller gets is what encoders give: the joint angles and rates,
read from MuJoCo by joint NAME (``measure``), in the order of the spec's
``[robot].joints``. Nothing holds the stance foot; MuJoCo's soft contact
carries it and handles the impact at touchdown. The torques go to the
``motor`` actuators by name (``apply``).

What the harness (not the controller) reads from MuJoCo, to detect failure
and to record the run: the sole sites' poses, the root body's pose, and the
contact forces of each sole (``sole_contact``: ``mj_contactForce`` summed
over the sole's contact points, the measured ZMP as the centre of pressure
in the sole's frame, the friction ratio |f_t| / f_n of the sole's total
force).

Placement (``place``): the controller's state x (stance leg in the model's
coordinates) put on the ground with the stance sole flat at z = 0: the root
body's pose and twist follow from the controller's sole-rooted model (the
sole is its world frame and is at rest), so the joint state is exactly x. The sole is put SEAT_DEPTH
below z = 0, not at it: at z = 0 the sign of the pose's rounding (1e-16 m) decided whether MuJoCo saw the
sole's contacts on the first step (biped3d: 4 contacts or none, about half of the states x0 + 1e-6 N(0, I)
each way), so two runs 1e-6 apart began as different experiments, one with a free fall and an impact.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from robot.robot_model import RobotModel

from .mujoco_model import GroundStep, PlantParams, is_planar, mjcf, published_model, root_body_name, sole_frames, swing_sole

SEAT_DEPTH = 1e-9   # m: the stance sole's start below the ground, far above rounding, far below any physics


@dataclass
class SoleContact:
    force: np.ndarray        # total contact force on the sole, world axes (N)
    zmp: np.ndarray          # centre of pressure in the sole's frame (x, y), m; NaN without contact
    margin: float            # distance of the ZMP inside the sole's rectangle (m; < 0 outside); NaN without contact
    friction_ratio: float    # |f_tangential| / f_normal of the total force; NaN without contact
    points: int              # contact points

    @property
    def normal(self) -> float:
        return float(self.force[2])


class MujocoPlant:
    """One MuJoCo model and data of a robot, with its sensors and motors by name."""

    def __init__(self, robot: RobotModel, u_max: np.ndarray, params: PlantParams = PlantParams(),
                 ground: GroundStep | None = None):
        self.robot, self.params = robot, params
        self.spec = robot.spec
        self.u_max = np.asarray(u_max, float)
        self.xml = mjcf(robot, self.u_max, params, ground)
        self.m = mujoco.MjModel.from_xml_string(self.xml)
        self.d = mujoco.MjData(self.m)
        self.n = robot.n
        names = self.spec.joints
        self.qadr = np.array([self.m.joint(j).qposadr[0] for j in names])
        self.vadr = np.array([self.m.joint(j).dofadr[0] for j in names])
        self.act = np.array([self.m.actuator(j).id for j in names])
        pub = published_model(robot)
        self.planar = is_planar(pub)
        self.root_name = root_body_name(pub)
        self.root_body = self.m.body(self.root_name).id
        self.sole_geom = {g: self.m.geom(g).id for g in sole_frames(robot)}
        self.sole_site = {g: self.m.site(g).id for g in sole_frames(robot)}
        self._force6 = np.zeros(6)
        self._pn_data = robot.model.createData()

    @property
    def stance_frame(self) -> str:
        return self.spec.model.root_frame

    @property
    def swing_frame(self) -> str:
        return swing_sole(self.robot)

    # -- the controller's side: encoders and motors --------------------------------------------------
    def measure(self) -> np.ndarray:
        """x = (q, qdot) of the controlled joints, by name, in [robot].joints order (physical coordinates)."""
        return np.r_[self.d.qpos[self.qadr], self.d.qvel[self.vadr]]

    def apply(self, u: np.ndarray) -> None:
        """The motor torques, [robot].joints order; MuJoCo clamps them to ctrlrange (the run's bounds)."""
        self.d.ctrl[self.act] = u

    def step(self, n: int = 1) -> None:
        mujoco.mj_step(self.m, self.d, nstep=n)

    @property
    def time(self) -> float:
        return float(self.d.time)

    # -- placement -------------------------------------------------------------------------------------
    def place(self, x: np.ndarray) -> None:
        """The controller's state x (its stance sole = the world frame) on the ground, the stance sole at rest."""
        model, data = self.robot.model, self._pn_data
        n = self.n
        q, qd = np.asarray(x[:n], float), np.asarray(x[n:], float)
        pin.forwardKinematics(model, data, q, qd)
        pin.updateFramePlacements(model, data)
        fid = model.getFrameId(self.root_name)
        M = data.oMf[fid]
        v = pin.getFrameVelocity(model, data, fid, pin.ReferenceFrame.LOCAL)
        mujoco.mj_resetData(self.m, self.d)
        d = self.d
        if self.planar:
            R = M.rotation
            d.qpos[0:3] = [M.translation[0], M.translation[2] - SEAT_DEPTH, np.arctan2(R[0, 2], R[0, 0])]
            vw = R @ v.linear
            d.qvel[0:3] = [vw[0], vw[2], (R @ v.angular)[1]]
        else:
            qt = pin.Quaternion(M.rotation)
            d.qpos[0:7] = np.r_[M.translation - [0.0, 0.0, SEAT_DEPTH], qt.w, qt.x, qt.y, qt.z]
            d.qvel[0:6] = np.r_[M.rotation @ v.linear, v.angular]
        d.qpos[self.qadr] = q
        d.qvel[self.vadr] = qd
        mujoco.mj_forward(self.m, d)

    # -- the harness's side: poses and contact forces -------------------------------------------------
    def site_pose(self, frame: str) -> tuple[np.ndarray, np.ndarray]:
        s = self.sole_site[frame]
        return self.d.site_xpos[s].copy(), self.d.site_xmat[s].reshape(3, 3).copy()

    def root_pose(self) -> tuple[np.ndarray, np.ndarray]:
        b = self.root_body
        return self.d.xpos[b].copy(), self.d.xmat[b].reshape(3, 3).copy()

    def sole_contact(self, frame: str) -> SoleContact:
        """The ground's contact on one sole: total force, centre of pressure, friction ratio (mj_contactForce)."""
        m, d = self.m, self.d
        gid = self.sole_geom[frame]
        p0, R = self.site_pose(frame)
        F = np.zeros(3)
        cop = np.zeros(3)
        k = 0
        for i in range(d.ncon):
            con = d.contact[i]
            if gid not in (con.geom1, con.geom2):
                continue
            mujoco.mj_contactForce(m, d, i, self._force6)
            frame_ = con.frame.reshape(3, 3)          # rows: the contact's normal, then two tangents
            f = frame_.T @ self._force6[:3]             # on geom2, world axes
            if con.geom1 == gid:
                f = -f
            F += f
            cop += f[2] * con.pos
            k += 1
        if k == 0 or F[2] <= 1e-9:
            nan = float("nan")
            return SoleContact(force=F, zmp=np.array([nan, nan]), margin=nan, friction_ratio=nan, points=k)
        p = R.T @ (cop / F[2] - p0)
        c = self.spec.contact
        margin = float(min(p[0] - c.x_min, c.x_max - p[0], p[1] - c.y_min, c.y_max - p[1]))
        return SoleContact(force=F, zmp=p[:2], margin=margin,
                           friction_ratio=float(np.hypot(F[0], F[1]) / F[2]), points=k)

    def total_mass(self) -> float:
        return float(np.sum(self.m.body_mass))
