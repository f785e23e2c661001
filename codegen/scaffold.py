"""``python -m codegen new NAME --urdf PATH --stance FRAME --swing FRAME [--lock JOINT=VALUE ...]``.

Writes a robot folder (``robot.toml`` and ``scenario.toml``) for a 3D biped
from its URDF, a first draft that generates and builds as it stands and
that a user then checks field by field (every field they must check says
``CHECK`` in its comment):

* the legs: the joints on the kinematic path from the stance foot to the
  swing foot are kept, every other joint is locked (at 0, or at the value
  ``--lock`` gives; ``--lock`` on a leg joint locks it too: a hip yaw, say);
  the kept joints are listed in the re-rooted model's order (robot/reroot.py:
  the stance leg from ankle to hip, then the swing leg);
* the torque bounds: each joint's URDF effort limit;
* the soles: a frame below each foot frame, at the lowest point of the
  foot's collision boxes and spheres (the foot's link and the links fixed
  to it), and the ``[contact]`` rectangle those points span; a foot with
  mesh collisions only gets its sole at the meshes' lowest point and the
  rectangle of their part within 5 mm of it (_contact_face, marked
  ``CHECK``); a foot with neither, at the foot frame and a placeholder
  rectangle, said in the file;
* the outputs: COM x, y, z, the pelvis' roll and pitch, the swing sole's
  x, y, z, roll and pitch (10 leg joints), plus the pelvis' and the swing
  sole's yaw (12 leg joints);
* the nominal step and the gait: jvrc1's and biped3d's hand-tuned steps
  scaled by the straight-leg pelvis height L and COM height (COM height
  0.9 x the straight-leg one, COM x from -0.06 L to 0.12 L, swing sole x
  from -0.18 L to 0.18 L at the feet's width, 0.06 L apex, T = 0.5 s x
  sqrt(L / 0.95 m));
* ``[initial].q_guess``: knees bent forward by 0.6 rad, ankle and hip
  pitch 0.3 rad back, the signs from each joint's axis.

* ``[walking]``: the leg swap R from the joints' names (each joint's row
  reads its mirror: left/right, l/r) and axes (the sign that turns the
  mirror's axis into the joint's in the sagittal mirror), ``mirror = true``,
  and ``stance_models = "mirror"`` if the robot is mirror-symmetric to
  1e-8, ``"per_leg"`` (a second model, the mirror image: robot/mirror.py)
  if not, as published URDFs are; the walking scenario's gait: biped3d's
  scaled (the COM x and y as a linear inverted pendulum, y from midway
  between the feet with its ZMP inside the sole, the swing sole 0.15 L
  back to 0.15 L forward). Left out, with a comment, when a kept joint has
  no mirror by name.

Nothing is written unless the whole folder can be: the files are built in
memory, loaded back through the spec reader and the model loader, and only
then written; an existing folder is refused unless ``--force``.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from robot.errors import SpecError, UrdfError
from robot.reroot import lock_joints, reroot
from robot.spec import ROBOTS_DIR

# jvrc1's and biped3d's steps in units of L (the straight-leg pelvis height above the stance sole).
COM_HEIGHT_FRACTION = 0.9      # of the straight-leg COM height
COM_X = (-0.06, 0.12)
SWING_X = (-0.18, 0.18)
APEX = 0.06
T_REF, L_REF = 0.5, 0.95       # s, m
KNEE_BEND = 0.6                # rad
PITCH_BACK = 0.3               # rad


@dataclass
class Sole:
    name: str
    parent: str
    z: float                    # the sole's origin below the foot frame (m, negative)
    rect: tuple[float, float, float, float] | None    # x_min, x_max, y_min, y_max in the sole frame
    source: str                 # where the rectangle came from, said in the file


def _fail(field: str, message: str, urdf: Path) -> None:
    raise UrdfError(urdf, field, message)


def _xyz_rpy(el) -> pin.SE3:
    if el is None:
        return pin.SE3.Identity()
    xyz = np.array([float(v) for v in el.get("xyz", "0 0 0").split()])
    rpy = np.array([float(v) for v in el.get("rpy", "0 0 0").split()])
    return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)


def _rigid_links(model: pin.Model, frame_id: int) -> list[str]:
    """The URDF links rigidly attached to the frame: the bodies of its parent joint."""
    joint = model.frames[frame_id].parentJoint
    return [f.name for f in model.frames if f.parentJoint == joint and f.type == pin.FrameType.BODY]


def _sole(model: pin.Model, data: pin.Data, urdf_xml: ET.Element, frame: str, name: str, urdf: Path) -> Sole:
    """The sole under a foot frame, from the collision geometry of the foot's rigid body: its boxes and
    spheres if it has any (the lowest points, within 1 mm), else its meshes (_contact_face: the
    lowest point, and the part of the meshes within 5 mm of it as the contact face)."""
    fid = model.getFrameId(frame)
    oMframe = data.oMf[fid]
    points = []
    meshes, mesh_names, unread = [], [], []
    links = {el.get("name"): el for el in urdf_xml.findall("link")}
    for link in _rigid_links(model, fid):
        el = links.get(link)
        if el is None:
            continue
        oMlink = data.oMf[model.getFrameId(link)]
        for col in el.findall("collision"):
            M = oMframe.inverse() * oMlink * _xyz_rpy(col.find("origin"))
            geo = col.find("geometry")
            box, sph, mesh = geo.find("box"), geo.find("sphere"), geo.find("mesh")
            if box is not None:
                hx, hy, hz = (0.5 * float(v) for v in box.get("size").split())
                for sx in (-1, 1):
                    for sy in (-1, 1):
                        for sz in (-1, 1):
                            points.append(M.act(np.array([sx * hx, sy * hy, sz * hz])))
            elif sph is not None:
                r = float(sph.get("radius"))
                c = M.translation
                points.append(c - np.array([0.0, 0.0, r]))
            elif mesh is not None:
                fname = mesh.get("filename", "")
                path, why = _mesh_path(fname, urdf)
                try:
                    if path is None:
                        raise OSError(why)
                    V, T = _load_mesh(path, np.array([float(v) for v in mesh.get("scale", "1 1 1").split()]))
                except Exception as e:      # the loader's own exception types differ between coal versions
                    unread.append(f"{Path(fname).name} ({e})")
                    continue
                meshes.append(((M.rotation @ V.T).T + M.translation, T))
                mesh_names.append(Path(fname).name)
    if points:
        P = np.array(points)
        z = float(P[:, 2].min())
        low = P[P[:, 2] <= z + 1e-3]
        return Sole(name, frame, z, _rect(low),
                    f"from the lowest points of the foot's collision geometry ({len(low)} of {len(P)})")
    if meshes:
        offsets = np.cumsum([0] + [len(V) for V, _ in meshes[:-1]])
        z, face = _contact_face(np.vstack([V for V, _ in meshes]), np.vstack([T + o for (_, T), o in zip(meshes, offsets)]))
        return Sole(name, frame, z, _rect(face),
                    f"from the collision mesh {', '.join(sorted(set(mesh_names)))}: its lowest point, and the "
                    f"rectangle of its part within {MESH_BAND * 1000:g} mm of it (codegen/scaffold.py). CHECK against the "
                    "real sole")
    return Sole(name, frame, 0.0, None,
                "a placeholder: the foot has no collision box, sphere or mesh"
                + (f" that loads ({'; '.join(unread)})" if unread else "")
                + f", so the sole is at the frame {frame!r}. CHECK both")


def _rect(P: np.ndarray) -> tuple[float, float, float, float]:
    return (float(P[:, 0].min()), float(P[:, 0].max()), float(P[:, 1].min()), float(P[:, 1].max()))


# A foot's contact face from its collision mesh, for the scaffold's sole (below).
#
# Published URDFs often give the foot a mesh as its only collision geometry
# (Talos's ``ankle_X_collision.stl``, JVRC-1's ``*_ANKLE_P_S.dae``). The mesh
# is loaded with the loader Pinocchio's collision models use (coal, formerly
# hpp-fcl: assimp underneath, so STL, DAE and OBJ), its vertices put in the
# foot frame, and the contact face taken as the mesh's part within
# MESH_BAND of its lowest point: the vertices there and the points where the
# triangles' edges cross the plane MESH_BAND above it (so the footprint does not
# depend on where the tessellation put its vertices). A coarse collision
# mesh's flat underside is not flat to better than about a millimetre (Talos's:
# 0.95 mm between its lowest and highest bottom vertex) and its edges are
# rounded, so the band is a few millimetres: 5 mm. On Talos the footprint is
# 0.200 x 0.120 m 1 mm above the lowest point, 0.212 x 0.130 m at 5 mm and
# 0.218 x 0.134 m at 10 mm (the box the example-robot-data ``talos_full_v2_box``
# variant gives the foot is 0.21 x 0.13 m), which is why the scaffold marks the
# result ``CHECK``.
MESH_BAND = 0.005   # m above the mesh's lowest point


def _mesh_path(filename: str, urdf: Path) -> tuple[Path | None, str]:
    """The file a URDF ``<mesh filename=...>`` names, or None and why not."""
    if filename.startswith("package://"):
        from robot.package_path import resolve

        pkg, _, rel = filename[len("package://"):].lstrip("/").partition("/")
        return resolve(pkg, rel)
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    p = Path(filename)
    p = p if p.is_absolute() else urdf.resolve().parent / p
    return (p, "") if p.is_file() else (None, f"no such file {p}")


def _load_mesh(path: Path, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) scaled, triangles (m, 3) vertex indices) of a mesh file."""
    try:
        import coal as fcl
    except ImportError:   # Pinocchio 2 wheels bundle hpp-fcl instead, with the same loader
        import hppfcl as fcl
    m = fcl.MeshLoader().load(str(path), np.asarray(scale, float))
    V = np.array(m.vertices(), dtype=float).reshape(-1, 3)
    T = np.array([[m.tri_indices(i)[k] for k in range(3)] for i in range(m.num_tris)], dtype=int).reshape(-1, 3)
    return V, T


def _contact_face(V: np.ndarray, T: np.ndarray, band: float = MESH_BAND) -> tuple[float, np.ndarray]:
    """(the lowest z, the points of the mesh within ``band`` of it): the vertices there and the edges'
    crossings of the plane ``band`` above it. V in the sole's frame orientation (z up)."""
    z0 = float(V[:, 2].min())
    zc = z0 + band
    E = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    p, q = V[E[:, 0]], V[E[:, 1]]
    cross = (p[:, 2] - zc) * (q[:, 2] - zc) < 0
    p, q = p[cross], q[cross]
    t = (zc - p[:, 2]) / (q[:, 2] - p[:, 2])
    return z0, np.vstack([V[V[:, 2] <= zc], p + t[:, None] * (q - p)])


def _path_joints(model: pin.Model, stance: int, swing: int) -> tuple[list[int], list[int]]:
    """The joints from the stance foot up to the common ancestor, and from it down to the swing foot."""
    def chain(j):
        out = []
        while j > 0:
            out.append(j)
            j = model.parents[j]
        return out
    a, b = chain(model.frames[stance].parentJoint), chain(model.frames[swing].parentJoint)
    common = set(a) & set(b)
    return [j for j in a if j not in common], [j for j in reversed(b) if j not in common]


def _sole_names(stance: str, swing: str, taken: set[str]) -> tuple[str, str]:
    def side(s):
        low = s.lower()
        if "right" in low or re.match(r"^r[_\W]", low):
            return "right"
        if "left" in low or re.match(r"^l[_\W]", low):
            return "left"
        return None
    a, b = side(stance), side(swing)
    names = (f"{a}_sole", f"{b}_sole") if a and b and a != b else ("stance_sole", "swing_sole")
    return tuple(n if n not in taken else n + "_contact" for n in names)


def _fmt(v: float) -> str:
    return repr(round(float(v), 4))


def _list(vs) -> str:
    return "[" + ", ".join(_fmt(v) for v in vs) + "]"


def _urdf_reference(urdf: Path, folder: Path) -> str:
    """package://<pkg>/<rel> when an installed package holds the file (portable), else a relative path."""
    from robot.package_path import candidates

    parts = urdf.resolve().parts
    for i in range(len(parts) - 1, 0, -1):
        pkg, rel = parts[i - 1], "/".join(parts[i:])
        for _, p in candidates(pkg, rel):
            if p is not None and p.is_file() and p.resolve() == urdf.resolve():
                return f"package://{pkg}/{rel}"
    return os.path.relpath(urdf.resolve(), folder.resolve())


def _soled_and_locked(model, soles, locked):
    """The URDF's model with the sole frames added (each at its parent frame, z below it) and the locked
    joints welded: the controller's model before re-rooting, as robot/robot_model.py builds it."""
    cm = model.copy()
    for s in soles:
        parent = cm.frames[cm.getFrameId(s.parent)]
        cm.addFrame(pin.Frame(s.name, parent.parentJoint, cm.getFrameId(s.parent),
                              parent.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, s.z])), pin.FrameType.OP_FRAME))
    return lock_joints(cm, locked)


def scaffold(name: str, urdf: Path, stance: str, swing: str, lock: dict[str, float],
             out_root: Path = ROBOTS_DIR, force: bool = False) -> Path:
    """Write out_root/NAME/{robot.toml, scenario.toml}; returns the folder."""
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise SpecError(out_root / name, "NAME", f"must be an identifier (letters, digits, _), got {name!r}")
    urdf = Path(urdf)
    if not urdf.is_file():
        raise UrdfError(urdf, "--urdf", "no such file")
    folder = Path(out_root) / name
    if folder.exists() and not force:
        raise SpecError(folder, "NAME", "the robot folder exists already (--force overwrites robot.toml and scenario.toml)")
    try:
        model = pin.buildModelFromUrdf(str(urdf))
        xml = ET.parse(urdf).getroot()
    except Exception as e:
        raise UrdfError(urdf, "(parse)", f"could not be read: {e}") from None
    for flag, f in (("--stance", stance), ("--swing", swing)):
        if not model.existFrame(f):
            bodies = sorted(fr.name for fr in model.frames if fr.type == pin.FrameType.BODY)
            raise UrdfError(urdf, flag, f"no frame {f!r} in the URDF (links: {', '.join(bodies)})")
    names = [model.names[i] for i in range(1, model.njoints)]
    for j in lock:
        if j not in names:
            raise UrdfError(urdf, f"--lock {j}", f"no such joint (joints: {', '.join(names)})")
    data = model.createData()
    q0 = pin.neutral(model)
    for j, v in lock.items():
        q0[model.joints[model.getJointId(j)].idx_q] = v
    pin.framesForwardKinematics(model, data, q0)
    up, down = _path_joints(model, model.getFrameId(stance), model.getFrameId(swing))
    if not up or not down:
        raise UrdfError(urdf, "--stance/--swing", "one foot is an ancestor of the other: give two feet on two legs")
    keep = [j for j in up + down if model.names[j] not in lock]
    locked = {model.names[i]: float(lock.get(model.names[i], 0.0)) for i in range(1, model.njoints) if i not in keep}
    for fl, f in (("--stance", stance), ("--swing", swing)):
        R = data.oMf[model.getFrameId(f)].rotation
        if R[2, 2] < 1 - 1e-6:
            raise UrdfError(urdf, fl, f"the frame {f!r} is not level at the locked pose (its z axis is "
                            f"{np.round(R[:, 2], 4).tolist()} in the base frame): give the sole's frame, or a level one")
    taken = {f.name for f in model.frames}
    sole_names = _sole_names(stance, swing, taken)
    soles = [_sole(model, data, xml, f, n, urdf) for f, n in zip((stance, swing), sole_names)]

    # The controller's model, as robot/robot_model.py builds it from the spec written below.
    cm = _soled_and_locked(model, soles, locked)
    cm = reroot(cm, soles[0].name)
    joints = [cm.names[i] for i in range(1, cm.njoints)]
    n = len(joints)
    if n not in (10, 12):
        raise UrdfError(urdf, "--stance/--swing/--lock",
                        f"the legs keep {n} joints ({', '.join(joints)}); the scaffold's outputs are for a 3D biped "
                        "with 10 or 12 leg joints (lock hip yaws with --lock to get 10), write [[outputs]] by hand otherwise")
    efforts = {model.names[i]: float(model.effortLimit[model.joints[i].idx_v]) for i in range(1, model.njoints)}
    u_max = [efforts[j] for j in joints]
    bad = [j for j, u in zip(joints, u_max) if not (math.isfinite(u) and u > 0)]

    cd = cm.createData()
    qc = pin.neutral(cm)
    pin.framesForwardKinematics(cm, cd, qc)
    com0 = pin.centerOfMass(cm, cd, qc)
    root_link = _root_link(xml) or xml.find("link").get("name")
    if not cm.existFrame(root_link):
        raise UrdfError(urdf, "(root link)", f"the URDF's root link {root_link!r} is not a frame of the model")
    L = float(cd.oMf[cm.getFrameId(root_link)].translation[2])
    swing_y = float(cd.oMf[cm.getFrameId(soles[1].name)].translation[1])
    # The URDF's whole mass: inertias[0] is the stance foot, welded to the re-rooted model's universe (it is
    # no other body's: robot/reroot.py attaches each old body once); pin.computeTotalMass leaves it out.
    mass = float(sum(cm.inertias[i].mass for i in range(1, cm.njoints)) + cm.inertias[0].mass)
    T = T_REF * math.sqrt(max(L, 0.1) / L_REF)

    # q_guess: knees forward. Per leg, the pitch joints (axis along the base's y at the locked pose) in
    # chain order from the stance sole: stance ankle, knee, hip; then swing hip, knee, ankle.
    guess = np.zeros(n)
    pitch = []
    for i in range(1, cm.njoints):
        a = cd.oMi[i].rotation @ _axis_of(cm.joints[i])
        if abs(abs(a[1]) - 1.0) < 1e-6:
            pitch.append((i - 1, math.copysign(1.0, a[1])))
    n_stance = len([j for j in up if model.names[j] not in lock])
    legs = ([p for p in pitch if p[0] < n_stance], [p for p in pitch if p[0] >= n_stance])
    guess_note = "knees forward, from the joints' axes"
    if all(len(leg) == 3 for leg in legs):
        for (k, s), ang in zip(legs[0] + legs[1], (PITCH_BACK, -KNEE_BEND, PITCH_BACK, -PITCH_BACK, KNEE_BEND, -PITCH_BACK)):
            guess[k] = s * ang
    else:
        guess_note = f"zeros: the legs do not have 3 pitch joints each ({[len(leg) for leg in legs]}). CHECK"

    ref = _urdf_reference(urdf, folder)
    body = _robot_toml(name, ref, stance, swing, joints, locked, soles, root_link, u_max, bad, com0, L, swing_y,
                       T, mass, urdf)
    R, no_mirror = _leg_swap(model, soles, locked, joints)
    rect = soles[0].rect or (-0.08, 0.12, -0.05, 0.05)
    gait = _walking_scenario(L, swing_y, COM_HEIGHT_FRACTION * com0[2], min(0.02, rect[3] - 0.01)) if R is not None else ""
    scenario_toml = _scenario_toml(name, guess, soles[1].name, guess_note, bool(gait)) + gait
    stance_models = "mirror"

    # Check the draft through the real loaders before writing anything.
    import tempfile

    from robot.robot_model import load_robot
    from robot.spec import load_spec
    with tempfile.TemporaryDirectory(prefix=f"feasctrl-new-{name}-") as tmp:
        draft = Path(tmp) / name
        draft.mkdir()
        ref_draft = ref if ref.startswith("package://") else os.path.relpath((folder / ref).resolve(), draft)
        (draft / "scenario.toml").write_text(scenario_toml)
        for attempt in (0, 1):
            robot_toml = body + _walking_toml(soles[1].name, R, no_mirror, stance_models)
            if R is not None:
                robot_toml += _placement_hint(COM_HEIGHT_FRACTION * com0[2], swing_y, rect)
            robot_toml += _SOLVER_TOML
            (draft / "robot.toml").write_text(robot_toml.replace(f'urdf = "{ref}"', f'urdf = "{ref_draft}"'))
            try:
                robot = load_robot(load_spec(draft))
                break
            except SpecError as e:
                # Mirroring refused for the robot's asymmetry (not for R): one stance model per leg instead.
                if attempt or R is None or "R is a valid leg swap" not in str(e):
                    raise
                stance_models = "per_leg"
        if list(robot.spec.joints) != joints:
            raise UrdfError(urdf, "(joints)", f"the model's joint order {list(robot.spec.joints)} differs from the draft's")
    folder.mkdir(parents=True, exist_ok=True)
    for fname, text in (("robot.toml", robot_toml), ("scenario.toml", scenario_toml)):
        tmpf = folder / f".{fname}.tmp"
        tmpf.write_text(text)
        os.replace(tmpf, folder / fname)
    return folder


def _axis_of(jm) -> np.ndarray:
    jd = jm.createData()
    jm.calc(jd, np.zeros(jm.nq))
    S = np.asarray(jd.S).reshape(6)
    return S[3:6] / max(np.linalg.norm(S[3:6]), 1e-12)


def _root_link(xml: ET.Element) -> str | None:
    children = {j.find("child").get("link") for j in xml.findall("joint")}
    roots = [el.get("name") for el in xml.findall("link") if el.get("name") not in children]
    return roots[0] if len(roots) == 1 else None


def _robot_toml(name, ref, stance, swing, joints, locked, soles, root_link, u_max, bad, com0, L, swing_y, T, mass,
                urdf) -> str:
    st, sw = soles
    lines = [
        f"# {name}: written by `python -m codegen new` from {urdf.name}. A draft: every field marked",
        "# CHECK is an estimate the scaffold could not verify. README \"Adding a robot\" says how to choose them.",
        "",
        "[robot]",
        f'name = "{name}"',
        f'urdf = "{ref}"',
        f'description = "{name}: legs of {urdf.name} from {stance} to {swing}, re-rooted at {st.name}"',
        "# The re-rooted model's joint order: the stance leg from the sole up, then the swing leg.",
        "joints = [" + ", ".join(f'"{j}"' for j in joints) + "]",
        "",
        "[model]",
        f'root_frame = "{st.name}"',
        "lock_others = true     # every joint not in [robot].joints is locked, at 0 unless [model.lock] says",
    ]
    nonzero = {k: v for k, v in locked.items() if v != 0.0}
    if nonzero:
        lines += ["", "[model.lock]"] + [f"{k} = {_fmt(v)}" for k, v in nonzero.items()]
    for s in soles:
        lines += ["", "[[model.frames]]", f'name = "{s.name}"', f'parent = "{s.parent}"',
                  f"xyz = [0.0, 0.0, {_fmt(s.z)}]     # {s.source}"]
    outs = [("com_x", "com", "x", None), ("com_y", "com", "y", None), ("com_z", "com", "z", None),
            ("pelvis_roll", "frame_rpy", "roll", root_link), ("pelvis_pitch", "frame_rpy", "pitch", root_link),
            ("swing_foot_x", "frame_position", "x", sw.name), ("swing_foot_y", "frame_position", "y", sw.name),
            ("swing_foot_z", "frame_position", "z", sw.name), ("swing_foot_roll", "frame_rpy", "roll", sw.name),
            ("swing_foot_pitch", "frame_rpy", "pitch", sw.name)]
    if len(joints) == 12:
        outs += [("pelvis_yaw", "frame_rpy", "yaw", root_link), ("swing_foot_yaw", "frame_rpy", "yaw", sw.name)]
    lines += ["", f"# {len(outs)} outputs for {len(joints)} joints (A_io must be square): the COM, the pelvis kept upright,",
              "# the swing sole's pose."]
    for o, kind, axis, frame in outs:
        lines += ["", "[[outputs]]", f'name = "{o}"', f'kind = "{kind}"', f'axis = "{axis}"']
        if frame:
            lines.append(f'frame = "{frame}"')
    com_z = COM_HEIGHT_FRACTION * com0[2]
    nominal = {"com_x": ("linear", COM_X[0] * L, COM_X[1] * L), "com_y": ("constant", 0.0),
               "com_z": ("constant", com_z), "pelvis_roll": ("constant", 0.0), "pelvis_pitch": ("constant", 0.0),
               "swing_foot_x": ("linear", SWING_X[0] * L, SWING_X[1] * L), "swing_foot_y": ("constant", swing_y),
               "swing_foot_z": ("parabola", 0.0, 0.0, APEX * L), "swing_foot_roll": ("constant", 0.0),
               "swing_foot_pitch": ("constant", 0.0), "pelvis_yaw": ("constant", 0.0),
               "swing_foot_yaw": ("constant", 0.0)}
    lines += ["", "[clf]", "epsilon = 0.1", "q_weights = 1.0", "lqr_r = 0.01",
              "", "# The nominal step, jvrc1's and biped3d's scaled by the straight-leg pelvis height",
              f"# L = {L:.3f} m (codegen/scaffold.py). CHECK: the COM over the stance sole, the step length, the apex.",
              "[trajectory]", f"duration = {_fmt(T)}", "degree = 4"]
    for o, *_ in outs:
        v = nominal[o]
        lines += ["", f"[trajectory.nominal.{o}]", f'shape = "{v[0]}"']
        if v[0] == "constant":
            lines.append(f"value = {_fmt(v[1])}")
        else:
            lines += [f"start = {_fmt(v[1])}", f"end = {_fmt(v[2])}"]
            if v[0] == "parabola":
                lines.append(f"apex = {_fmt(v[3])}")
    lines += ["", "[torque]", "# The URDF's effort limits." + (
        f" CHECK: {', '.join(bad)} had none (> 0) and got 1 N m." if bad else " CHECK that they are the motors' real ones."),
              "u_max = " + _list([u if u > 0 and math.isfinite(u) else 1.0 for u in u_max])]
    rect = st.rect or (-0.08, 0.12, -0.05, 0.05)
    lines += ["", "[contact]", f"# The stance sole's rectangle, {st.source}.",
              f"x_min = {_fmt(rect[0])}", f"x_max = {_fmt(rect[1])}", f"y_min = {_fmt(rect[2])}", f"y_max = {_fmt(rect[3])}",
              "margin = 0.01", "friction = 0.7     # CHECK: the floor's", f"fz_min = {_fmt(0.1 * mass * 9.81)}     # 10 % of the weight",
              "", "[feasibility]",
              "# omega* as a fraction of the torque range: biped3d's value. CHECK on the robot's own scenarios",
              "# (docs/feasibility.md).",
              'width = "normalized"', "omega_star = 0.15", "reset_target = 0.1875", ""]
    return "\n".join(lines)


def _leg_swap(model: pin.Model, soles, locked: dict[str, float], joints: list[str]):
    """(R, joints without a mirror by name): R[i, j] = +-1 for j the mirror of joint i, the sign that turns
    joint j's axis, mirrored in the x-z plane as a pseudo-vector, into joint i's (pelvis frame, locked pose)."""
    from robot.relabel import mirror_name

    cm = _soled_and_locked(model, soles, locked)
    d = cm.createData()
    pin.forwardKinematics(cm, d, pin.neutral(cm))
    axis = {cm.names[i]: d.oMi[i].rotation @ _axis_of(cm.joints[i]) for i in range(1, cm.njoints)}
    n = len(joints)
    R = np.zeros((n, n))
    missing = []
    M = np.diag([1.0, -1.0, 1.0])
    for i, name in enumerate(joints):
        other = mirror_name(name)
        if other not in joints:
            missing.append(name)
            continue
        j = joints.index(other)
        R[i, j] = 1.0 if float(axis[name] @ (-(M @ axis[other]))) > 0 else -1.0
    return (None, missing) if missing else (R, [])


def _walking_toml(swing_sole: str, R, missing: list[str], stance_models: str) -> str:
    if R is None:
        return ("\n# No [walking]: the joints " + ", ".join(missing) + " have no mirror by name (left/right, l/r), so\n"
                "# the scaffold cannot write the leg swap [walking].relabel. Write it by hand (docs/walking.md).\n")
    why = ("The robot is mirror-symmetric to 1e-8: one stance model serves both legs" if stance_models == "mirror" else
           "The robot is not mirror-symmetric\n# (the load reports by how much): one stance model per leg, the second "
           "the robot's mirror image (robot/mirror.py)")
    rows = ",\n           ".join("[" + ", ".join(str(int(v)) for v in r) + "]" for r in R)
    return "\n".join([
        "", "# The leg swap at touchdown of the swing sole (docs/walking.md): each joint's row reads its mirror,",
        "# the sign from the two axes in the sagittal mirror. " + why + ".",
        "[walking]", f'swing_frame = "{swing_sole}"', "mirror = true", f'stance_models = "{stance_models}"',
        f"relabel = [{rows}]", ""])


# The torque-rate weight both published robots walk on MuJoCo with (docs/robots.md, g1 and talos): the
# default 1e4 is fully on wherever the width stays under torque_rate_full, and on G1 it lagged the torque
# into a bounce of the stance leg on the soft contact.
_SOLVER_TOML = "\n".join([
    "", "# The tick QP's torque-rate weight (the slew-rate rows stay). CHECK: 10 is what G1 and Talos walk on",
    "# MuJoCo with (docs/robots.md); the default 1e4 made G1's stance leg bounce on the soft contact.",
    "[solver]", "torque_rate_weight = 10.0", ""])


def _placement_hint(com_z: float, swing_y: float, rect) -> str:
    """[walking.placement], commented out: it helped one published robot and not another under the torque-rate
    weight 1e4, and neither needs it under the weight 10 the scaffold writes (README "Adding a robot")."""
    y_room = max(0.0, min(0.05, swing_y - (rect[3] - rect[2]) - 0.01))  # the soles stay 1 cm apart
    return "\n".join([
        "# Capture-point foot placement (docs/walking.md, New step), off. CHECK: with the torque-rate weight",
        "# 1e4 it helped Talos on MuJoCo (flat walk 10/10 in 7 of 8 runs instead of 0 of 8) and not G1; with the",
        "# weight 10 below, the scaffold's own G1 and Talos drafts walk 10/10 in 16 of 16 runs without it. Turn",
        "# it on only once measured for this robot. max_shift's y keeps the soles 1 cm apart.",
        "# [walking.placement]",
        '# pairs = [["com_x", "swing_foot_x"], ["com_y", "swing_foot_y"]]',
        f"# height = {_fmt(com_z)}",
        "# gain = 0.35",
        "# velocity_weight = 0.5",
        f"# max_shift = [0.05, {_fmt(y_room)}]", ""])


def _walking_scenario(L: float, swing_y: float, com_z: float, zmp_y: float) -> str:
    """biped3d's walking gait scaled by L: the COM as a linear inverted pendulum, the swing sole forward."""
    return "\n".join([
        "", "# The walk (make demo): biped3d's gait scaled by L. CHECK: the step length, the COM's sway.",
        "[walking]", "steps = 10", "",
        "[walking.gait.com_x]", 'shape = "pendulum"', f"start = {_fmt(-0.075 * L)}", f"end = {_fmt(0.075 * L)}",
        "zmp = 0.0", f"height = {_fmt(com_z)}", "",
        "[walking.gait.com_y]", 'shape = "pendulum"', f"start = {_fmt(swing_y / 2)}", f"end = {_fmt(swing_y / 2)}",
        f"zmp = {_fmt(zmp_y)}", f"height = {_fmt(com_z)}", "",
        "[walking.gait.swing_foot_x]", 'shape = "smooth"', f"start = {_fmt(-0.15 * L)}", f"end = {_fmt(0.15 * L)}", ""])


def _scenario_toml(name, guess, swing_sole, guess_note, walking: bool = False) -> str:
    return "\n".join([
        f"# The closed-loop scenario for {name} (written by `python -m codegen new`): one step from the",
        "# nominal post-impact state" + (", and the walk." if walking else
                                        ". No [walking]: the leg swap could not be written (robot.toml)."),
        "", "[plant]", "dt = 1e-4", "", "[controller]", "rate = 1000.0", "",
        "[initial]", f"# Newton's method on y^a(q0) = y^d(0) starts here: {guess_note}.",
        "q_guess = " + _list(guess), "",
        "[touchdown]", f'frame = "{swing_sole}"', "after = 0.5", ""])


def parse_locks(items: list[str]) -> dict[str, float]:
    out = {}
    for it in items:
        joint, sep, value = it.partition("=")
        try:
            out[joint] = float(value) if sep else 0.0
        except ValueError:
            raise SpecError(Path("--lock"), it, "must be JOINT=VALUE with VALUE a number (rad or m)") from None
    return out


__all__ = ["parse_locks", "scaffold"]
