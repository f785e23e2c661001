"""The robot as Pinocchio loads it, checked against the spec.

This is the one place the URDF is read. It returns the ``pin.Model`` that
both the symbolic layer (:mod:`robot.spatial`) and the numeric harness use,
so the controller, the reference and the plant all see one joint order: the
order ``pin.buildModelFromUrdf`` gives, which the spec must name.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import SpecError, UrdfError
from .relabel import check_mirrored, check_relabel, mirror_name
from .reroot import lock_joints, reroot
from .spatial import BodyInertia, JointInfo, SymbolicRobot
from .spec import RobotSpec

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}


@dataclass
class RobotModel:
    """A spec together with the Pinocchio model it describes (re-rooted and locked as the spec says)."""

    spec: RobotSpec
    model: pin.Model
    joints: list[JointInfo]
    u_max: np.ndarray
    frame_ids: dict[str, int]
    base: BodyInertia          # the bodies fixed to the root (the stance foot): their weight loads the contact
    # [walking].stance_models = "per_leg": the other stance leg's model (robot/mirror.py: the robot's mirror
    # image, in the first model's joint names and order), and the report of the robot's asymmetry ("" if none).
    mirrored: "RobotModel | None" = None
    asymmetry: str = ""

    def stance(self, leg: int) -> "RobotModel":
        """The model of stance leg ``leg`` (0: the spec's, 1: the other; with one model, this one)."""
        return self.mirrored if leg % 2 and self.mirrored is not None else self

    @property
    def n(self) -> int:
        return self.model.nv

    def symbolic(self) -> SymbolicRobot:
        return SymbolicRobot(self.model, self.joints, self.base)


@contextlib.contextmanager
def _captured_stderr():
    """Capture what C++ code (urdfdom's console bridge) writes to fd 2, so the
    parser's own diagnosis (e.g. the XML line number) joins our one-line error."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as buf:
        os.dup2(buf.fileno(), 2)
        out: list[str] = []
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            buf.seek(0)
            out.append(buf.read().decode(errors="replace"))


def load_pin_model(spec: RobotSpec) -> pin.Model:
    """Build the fixed-base model from the spec's URDF, or raise UrdfError naming the file."""
    with _captured_stderr() as diag:
        try:
            model = pin.buildModelFromUrdf(str(spec.urdf_path))
            error = None
        except Exception as e:  # pin raises ValueError/RuntimeError/IOError with its own text
            error = str(e)
    if error is not None:
        detail = " ".join(" ".join(diag).split())
        raise UrdfError(spec.urdf_path, "(parse)",
                        f"Pinocchio refused the URDF: {error}" + (f" [parser: {detail}]" if detail else ""))
    if model.nv == 0:
        raise UrdfError(spec.urdf_path, "(joints)", "has no movable joint")
    return model


def _joint_infos(spec: RobotSpec, model: pin.Model) -> list[JointInfo]:
    infos = []
    data = model.createData()
    for i in range(1, model.njoints):
        jm = model.joints[i]
        name = model.names[i]
        short = jm.shortname()
        if short in _REVOLUTE:
            kind = "revolute"
        elif short in _PRISMATIC:
            kind = "prismatic"
        else:
            raise UrdfError(spec.urdf_path, f"joint '{name}'",
                            f"has type {short}; only revolute (with limits) and prismatic joints are supported "
                            "(a 'continuous' joint has nq = 2 in Pinocchio: give it limits)")
        if jm.nq != 1 or jm.nv != 1:
            raise UrdfError(spec.urdf_path, f"joint '{name}'", "must have one degree of freedom")
        # The motion subspace S is constant for these joints; read the axis from it.
        jd = jm.createData()
        jm.calc(jd, np.zeros(model.nq))
        S = np.asarray(jd.S).reshape(6)
        axis = S[3:6] if kind == "revolute" else S[0:3]
        inertia = model.inertias[i]
        infos.append(JointInfo(
            name=name, parent=int(model.parents[i]), placement=model.jointPlacements[i].copy(),
            kind=kind, axis=axis / np.linalg.norm(axis), iq=int(jm.idx_q),
            body=BodyInertia(float(inertia.mass), np.array(inertia.lever), np.array(inertia.inertia)),
        ))
    del data
    return infos


def locked_positions(spec: RobotSpec, model: pin.Model) -> dict[str, float]:
    """The joints [model] locks and their positions ([model.lock], and 0 for the others with lock_others)."""
    names = [model.names[i] for i in range(1, model.njoints)]
    lock = dict(spec.model.lock)
    for name in lock:
        if name not in names:
            raise SpecError(spec.spec_path, f"[model.lock].{name}", f"no such joint in the URDF (joints: {', '.join(names)})")
    if spec.model.lock_others:
        for name in names:
            if name not in spec.joints and name not in lock:
                lock[name] = 0.0
    return lock


def _unrooted(spec: RobotSpec):
    """For robot/relabel.py's pair-by-pair report: (the locked, pelvis-rooted model, the URDF's full model
    with the spec's frames, its configuration with the locked joints at their positions)."""
    full = load_pin_model(spec)
    locked = controller_model(spec, full, rerooted=False)
    q = pin.neutral(full)
    for name, value in locked_positions(spec, full).items():
        q[full.joints[full.getJointId(name)].idx_q] = value
    return locked, full, q


def controller_model(spec: RobotSpec, model: pin.Model, rerooted: bool = True) -> pin.Model:
    """Lock and re-root the URDF's model as the spec's [model] says (robot/reroot.py); ``rerooted=False``:
    lock only (the URDF's own root, the pelvis of a published humanoid: robot/relabel.py compares its legs)."""
    ms = spec.model
    for k, fs in enumerate(ms.frames):
        if not model.existFrame(fs.parent):
            raise SpecError(spec.spec_path, f"[[model.frames]][{k}].parent", f"unknown frame {fs.parent!r}")
        if model.existFrame(fs.name):
            raise SpecError(spec.spec_path, f"[[model.frames]][{k}].name", f"the URDF already has a frame {fs.name!r}")
        parent = model.frames[model.getFrameId(fs.parent)]
        M = pin.SE3(pin.rpy.rpyToMatrix(np.array(fs.rpy)), np.array(fs.xyz))
        model.addFrame(pin.Frame(fs.name, parent.parentJoint, model.getFrameId(fs.parent), parent.placement * M,
                                 pin.FrameType.OP_FRAME))
    lock = locked_positions(spec, model)
    if lock:
        try:
            model = lock_joints(model, lock)
        except Exception as e:
            raise SpecError(spec.spec_path, "[model.lock]", f"Pinocchio could not lock the joints: {e}") from None
    if ms.root_frame is not None and rerooted:
        if not model.existFrame(ms.root_frame):
            known = sorted({f.name for f in model.frames if f.name != "universe"})
            raise SpecError(spec.spec_path, "[model].root_frame", f"unknown frame {ms.root_frame!r} (frames: {', '.join(known)})")
        try:
            model = reroot(model, ms.root_frame)
        except ValueError as e:
            raise UrdfError(spec.urdf_path, "(re-rooting)", str(e)) from None
    return model


def check_planar(spec: RobotSpec, model: pin.Model, joints: list[JointInfo], samples: int = 5) -> None:
    """[contact].planar promises motion in the sole's x-z plane: every revolute axis along y and every
    prismatic axis in x-z, in the root frame, at random configurations."""
    data = model.createData()
    rng = np.random.default_rng(0)
    for _ in range(samples):
        pin.forwardKinematics(model, data, rng.uniform(-1.0, 1.0, model.nq))
        for i, j in enumerate(joints, start=1):
            a = data.oMi[i].rotation @ j.axis
            off = np.hypot(a[0], a[2]) if j.kind == "revolute" else abs(a[1])
            if off > 1e-9:
                raise SpecError(spec.spec_path, "[contact].planar",
                                f"the model is not planar: joint '{j.name}' has {j.kind} axis {np.round(a, 6).tolist()} "
                                "in the root frame (a planar robot turns about y and slides in x-z)")


def _subtree(model: pin.Model, joint: int) -> list[int]:
    return [k for k in range(joint, model.njoints) if k == joint or joint in _ancestors(model, k)]


def _ancestors(model: pin.Model, k: int) -> set[int]:
    out = set()
    while k > 0:
        k = int(model.parents[k])
        out.add(k)
    return out


def _links(spec: RobotSpec, model: pin.Model, joints: list[int]) -> list[str]:
    """The URDF's links riding on the given joints (frames keep the links' names through re-rooting)."""
    import xml.etree.ElementTree as ET

    urdf_links = {el.get("name") for el in ET.parse(spec.urdf_path).getroot().iter("link")}
    names = [f.name for f in model.frames if f.parentJoint in joints and f.name in urdf_links]
    return names or [model.names[j] for j in joints]


def check_inertia(spec: RobotSpec, model: pin.Model, samples: int = 3) -> None:
    """The mass matrix D(q) of the controlled model must be positive definite (codegen inverts it).

    A link of zero inertia is fine where it rides on the root or on a locked joint (its zero merges
    into its parent's inertia) or where other inertia moves with it; a moving joint whose whole subtree
    has zero inertia about its axis (a zero-inertia leaf link, say) makes D(q) singular: refused,
    naming the link and the joint. The diagonal of D is the subtree's inertia about each joint's axis."""
    data = model.createData()
    rng = np.random.default_rng(3)
    for s in range(samples + 1):
        q = np.zeros(model.nq) if s == 0 else rng.uniform(-1.0, 1.0, model.nq)
        D = np.array(pin.crba(model, data, q))
        D = np.triu(D) + np.triu(D, 1).T
        scale = max(float(np.max(np.abs(np.diag(D)))), 1e-300)
        for i in range(model.nv):
            if D[i, i] <= 1e-12 * scale:
                j = i + 1
                links = _links(spec, model, _subtree(model, j))
                raise UrdfError(spec.urdf_path, f"link '{links[0]}' <inertial>",
                                f"joint '{model.names[j]}' moves {'links ' + ', '.join(links) if len(links) > 1 else 'only this link'}, "
                                f"of zero inertia about its axis (D[{i},{i}] = {D[i, i]:.3g} kg m^2 at q = {np.round(q, 3).tolist()}): "
                                "the mass matrix D(q) is singular and the controller needs it positive definite. "
                                "Give the link its inertia, or lock the joint ([model.lock]) so the link merges into its parent")
        w, V = np.linalg.eigh(D)
        if w[0] <= 1e-12 * scale:
            i = int(np.argmax(np.abs(V[:, 0])))
            raise UrdfError(spec.urdf_path, "(inertial)",
                            f"the mass matrix D(q) is singular at q = {np.round(q, 3).tolist()} (smallest eigenvalue "
                            f"{w[0]:.3g}, largest {w[-1]:.3g} kg m^2), mostly along joint '{model.names[i + 1]}': "
                            f"the links it moves ({', '.join(_links(spec, model, _subtree(model, i + 1)))}) add no inertia that "
                            "the other joints do not already move. Give them their inertia, or lock the joint ([model.lock])")


def load_robot(spec: RobotSpec) -> RobotModel:
    """Load the URDF and check every spec field that refers to it."""
    model = controller_model(spec, load_pin_model(spec))
    joints = _joint_infos(spec, model)
    names = [model.names[i] for i in range(1, model.njoints)]
    if list(spec.joints) != names:
        missing = [j for j in spec.joints if j not in names]
        if missing:
            raise SpecError(spec.spec_path, "[robot].joints", f"unknown joint(s) {missing} (the URDF's movable joints: {names})")
        raise SpecError(spec.spec_path, "[robot].joints",
                        f"must list the joints in the model's order (the order of x = (q, qdot)): {names}; got {list(spec.joints)}")
    if sum(j.body.mass for j in joints) <= 0:
        raise UrdfError(spec.urdf_path, "(inertial)", "the moving links have no mass")

    frame_ids: dict[str, int] = {}
    for k, o in enumerate(spec.outputs):
        if o.frame is None:
            continue
        if not model.existFrame(o.frame):
            known = sorted({f.name for f in model.frames if f.name != "universe"})
            raise SpecError(spec.spec_path, f"[outputs][{k}].frame", f"unknown frame {o.frame!r} (frames: {', '.join(known)})")
        frame_ids[o.frame] = model.getFrameId(o.frame)

    if spec.u_max is None:
        u_max = np.array(model.effortLimit, dtype=float)
        bad = [names[i] for i in range(len(names)) if not (np.isfinite(u_max[i]) and u_max[i] > 0)]
        if bad:
            raise UrdfError(spec.urdf_path, f"joint '{bad[0]}' <limit effort>",
                            "must be > 0 to serve as the torque bound (or set [torque].u_max in the spec)")
    else:
        u_max = np.array(spec.u_max, dtype=float)
    if spec.contact is not None and spec.contact.planar:
        check_planar(spec, model, joints)
    check_inertia(spec, model)
    mirrored, asymmetry = None, ""
    if spec.walking is not None and spec.walking.stance_models == "per_leg":
        _, asymmetry = check_relabel(spec, model, unrooted=lambda: _unrooted(spec), report_only=True)
        mirrored = _mirrored(spec, model, names, u_max, frame_ids)
    elif spec.walking is not None:
        check_relabel(spec, model, unrooted=lambda: _unrooted(spec))
    I0 = model.inertias[0]
    base = BodyInertia(float(I0.mass), np.array(I0.lever), np.array(I0.inertia))
    return RobotModel(spec=spec, model=model, joints=joints, u_max=u_max, frame_ids=frame_ids, base=base,
                      mirrored=mirrored, asymmetry=asymmetry)


def _mirrored(spec: RobotSpec, model: pin.Model, names: list[str], u_max: np.ndarray,
              frame_ids: dict[str, int]) -> RobotModel:
    """The other stance leg's model (robot/mirror.py), checked: same joints, same frames, the leg swap exact."""
    from .mirror import mirrored_stance_model

    w = spec.walking
    where = "[walking].stance_models"
    root = mirror_name(w.swing_frame) or w.swing_frame
    if spec.model.root_frame is None or root != spec.model.root_frame:
        raise SpecError(spec.spec_path, where,
                        f"\"per_leg\" re-roots the robot's mirror image at the mirror of [walking].swing_frame "
                        f"'{w.swing_frame}', the frame '{root}', which must be [model].root_frame "
                        f"({spec.model.root_frame!r}): name the two soles as mirrors (left/right, l/r)")
    unrooted = controller_model(spec, load_pin_model(spec), rerooted=False)
    try:
        m2 = mirrored_stance_model(unrooted, np.array(w.relabel), names, w.mirror, w.swing_frame)
    except ValueError as e:
        raise SpecError(spec.spec_path, "[walking].relabel", f"the robot's mirror image ({where} = \"per_leg\"): {e}") from None
    names2 = [m2.names[i] for i in range(1, m2.njoints)]
    if names2 != names:
        raise SpecError(spec.spec_path, where,
                        f"the robot's mirror image re-rooted at '{root}' has its joints in the order {names2}, not the "
                        f"first model's {names}: the URDF's branches are not in mirror order")
    if spec.u_max is None and not np.array_equal(np.asarray(m2.effortLimit, float), u_max):
        diff = [names[i] for i in range(len(names)) if m2.effortLimit[i] != u_max[i]]
        raise SpecError(spec.spec_path, where,
                        f"the legs' effort limits differ (joints {diff} against their mirrors): the controller has one "
                        "torque bound per joint label for both stance legs; give [torque].u_max")
    for f in frame_ids:
        if not m2.existFrame(f):
            raise SpecError(spec.spec_path, where, f"the robot's mirror image has no frame {f!r} (an output's frame)")
    check_mirrored(spec, model, m2)
    check_inertia(spec, m2)
    joints2 = _joint_infos(spec, m2)
    I0 = m2.inertias[0]
    return RobotModel(spec=spec, model=m2, joints=joints2, u_max=u_max,
                      frame_ids={f: m2.getFrameId(f) for f in frame_ids},
                      base=BodyInertia(float(I0.mass), np.array(I0.lever), np.array(I0.inertia)))
