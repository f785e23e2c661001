"""The leg-swap relabelling of the spec's [walking] section, checked against the model.

At touchdown the swing foot becomes the stance foot. The model has one
stance leg, so the new step's state is the old configuration seen from the
landing foot: x+ = (R q, R qdot) with the spec's matrix R. R is right when,
for every configuration q, the robot in configuration R q (rooted at its
stance foot) is the robot in configuration q seen from its swing foot:

* every body with mass sits in the same place with the same rotational
  inertia (bodies are matched by mass and position, so left and right legs
  may trade places);
* the frame seen from is the swing frame's pose for a flat foot (its sole
  becomes the ground) and its position only for a point foot (the ground
  keeps its axes, the ankle joint turns against it);
* ``mirror``: the world is also reflected in its x-z plane (y -> -y), as
  for a 3D robot whose model has the right leg as stance leg.

Joint velocities follow because R is linear: the positions agree as
functions of q, so their derivatives agree too.

When the check fails, :func:`check_relabel` says which is at fault:

* the matrix: R R is not the identity (a leg swap done twice must give the
  configuration back), a one-entry row is not +-1 or reads a joint that is
  not the row's mirror by name (left/right, l/r, L/R, stance/swing), or a
  coordinate is mapped wrongly: moving it alone away from q = 0 makes the
  mismatch grow with the move at the rate of a link's length (a robot
  fault stays about its size);
* the robot: R is a valid leg swap but the robot is not symmetric. For a
  signed-permutation R on a model re-rooted from its pelvis, the legs are
  compared pair by pair in the pelvis frame at q = 0 (joint origins, axes,
  masses, COMs, rotational inertias, the two sole frames); otherwise the
  mismatch at q = 0 is reported. Mirroring then cannot serve the robot at
  the check's tolerance ([walking].relabel_tolerance, 1e-8 by default): the
  URDF must be made symmetric, or the robot gets one stance model per leg
  (``[walking].stance_models = "per_leg"``, robot/mirror.py), and then the
  asymmetry is reported, not refused (:func:`check_mirrored` checks R against
  the second model instead, exactly).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import SpecError

_TOL = 1e-8   # [walking].relabel_tolerance's default


_COLUMN_STEP = 0.2          # rad (or m): the one-coordinate move of the column test
_COLUMN_FAULT = 1e-3        # m: a column whose move raises the mismatch past this, growing with it, is wrong
_SIDES = {"left": "right", "l": "r", "stance": "swing"}


def _bodies(model: pin.Model, data: pin.Data, q: np.ndarray):
    """(joint index, mass, COM, rotational inertia about the COM in world axes) of every body with mass."""
    pin.forwardKinematics(model, data, q)
    out = []
    for i in range(model.njoints):
        I = model.inertias[i]
        if I.mass <= 0:
            continue
        M = data.oMi[i]
        out.append((i, I.mass, M.act(I.lever), M.rotation @ I.inertia @ M.rotation.T))
    return out


def _relabel_mismatch(model: pin.Model, swing_frame: str, R: np.ndarray, mirror: bool, flat_foot: bool,
                      q: np.ndarray, after_model: pin.Model | None = None) -> tuple[float, int | None, int | None]:
    """(max mismatch, joint of the worst body in q, joint of the body matched to it in R q); ``after_model``:
    the model in R q (the other stance leg's, robot/mirror.py), ``model`` itself if None."""
    data = model.createData()
    before = _bodies(model, data, q)
    pin.updateFramePlacements(model, data)
    F = data.oMf[model.getFrameId(swing_frame)]
    Rf = F.rotation if flat_foot else np.eye(3)
    S = np.diag([1.0, -1.0, 1.0]) if mirror else np.eye(3)
    seen = [(i, m, S @ Rf.T @ (c - F.translation), S @ Rf.T @ I @ Rf @ S) for i, m, c, I in before]
    after = (_bodies(model, data, R @ q) if after_model is None
             else _bodies(after_model, after_model.createData(), R @ q))
    if len(after) != len(seen):
        return np.inf, None, None
    err, worst, used = 0.0, (None, None), set()
    for i, m, c, I in seen:
        cand = [k for k, (_, m2, _, _) in enumerate(after) if k not in used and abs(m2 - m) <= 1e-9 * (1 + m)]
        if not cand:
            return np.inf, i, None
        k = min(cand, key=lambda k: np.linalg.norm(after[k][2] - c))
        used.add(k)
        e = max(float(np.max(np.abs(after[k][2] - c))), float(np.max(np.abs(after[k][3] - I))))
        if e > err:
            err, worst = e, (i, after[k][0])
    return err, worst[0], worst[1]


def relabel_error(model: pin.Model, swing_frame: str, R: np.ndarray, mirror: bool, flat_foot: bool,
                  q: np.ndarray, after_model: pin.Model | None = None) -> float:
    """Max mismatch (m, and kg m^2) between the robot in R q (``after_model`` in R q, if given) and the
    robot in q seen from its swing frame."""
    return _relabel_mismatch(model, swing_frame, R, mirror, flat_foot, q, after_model)[0]


# -- the matrix ----------------------------------------------------------------------------------------

def mirror_name(name: str) -> str | None:
    """``name`` with its side swapped (left/right, l/r, L/R, stance/swing as '_'-separated words, any
    case), or None if no word names a side."""
    pairs = {**_SIDES, **{v: k for k, v in _SIDES.items()}}
    words = name.split("_")
    out, hit = [], False
    for w in words:
        m = pairs.get(w.lower())
        if m is None:
            out.append(w)
            continue
        hit = True
        out.append(m.upper() if w.isupper() else m.capitalize() if w[:1].isupper() else m)
    return "_".join(out) if hit else None


def _one_entry(row: np.ndarray) -> int | None:
    nz = np.flatnonzero(np.abs(row) > 1e-12)
    return int(nz[0]) if len(nz) == 1 else None


def matrix_faults(R: np.ndarray, names: list[str]) -> list[str]:
    """What is wrong with R as a leg swap, from R and the joint names alone (empty: nothing found)."""
    n = len(names)
    faults = []
    E = R @ R - np.eye(n)
    bad = [i for i in range(n) if np.max(np.abs(E[i])) > 1e-9]
    if bad:
        faults.append("R R is not the identity (a leg swap done twice must give the configuration back) in rows "
                      + ", ".join(f"{i} ('{names[i]}')" for i in bad))
    for i in range(n):
        j = _one_entry(R[i])
        if j is None:
            continue
        if abs(abs(R[i, j]) - 1.0) > 1e-12:
            faults.append(f"row {i} ('{names[i]}') has the one entry {R[i, j]:g}, not +1 or -1")
        m = mirror_name(names[i])
        if m is not None and m in names and names[j] != m:
            faults.append(f"row {i} ('{names[i]}') reads joint '{names[j]}', not its mirror '{m}'")
        elif m is None and mirror_name(names[j]) is not None:
            faults.append(f"row {i} ('{names[i]}', a joint of no side) reads the sided joint '{names[j]}'")
    return faults


def column_faults(model: pin.Model, swing_frame: str, R: np.ndarray, mirror: bool, flat_foot: bool,
                  names: list[str], after_model: pin.Model | None = None) -> tuple[float, list[str]]:
    """(mismatch at q = 0, the coordinates R maps wrongly). A row that reads q_j wrongly makes the
    mismatch of q = t e_j grow with t at the rate of a link's length: past _COLUMN_FAULT at
    t = _COLUMN_STEP, and more than twice its value at t = _COLUMN_STEP / 4. A robot that is not
    symmetric (R right) gives a mismatch that stays about its asymmetry as t grows."""
    n = len(names)
    e0 = relabel_error(model, swing_frame, R, mirror, flat_foot, np.zeros(n), after_model)
    out = []
    for j in range(n):
        e = {}
        for t in (_COLUMN_STEP / 4, _COLUMN_STEP):
            q = np.zeros(n)
            e[t] = 0.0
            for sign in (1.0, -1.0):
                q[j] = sign * t
                e[t] = max(e[t], relabel_error(model, swing_frame, R, mirror, flat_foot, q, after_model))
        big, small = e[_COLUMN_STEP], e[_COLUMN_STEP / 4]
        if big > _COLUMN_FAULT and big > 2 * small:
            rows = [f"{i} ('{names[i]}')" for i in range(n) if abs(R[i, j]) > 1e-12]
            out.append(f"moving '{names[j]}' alone from q = 0 by {_COLUMN_STEP / 4:g} and {_COLUMN_STEP:g} gives "
                       f"mismatches {small:.3g} and {big:.3g}, growing with the move "
                       f"(rows reading it: {', '.join(rows) or 'none'})")
    return e0, out


# -- the robot -----------------------------------------------------------------------------------------

def _axis_local(jm) -> np.ndarray:
    jd = jm.createData()
    jm.calc(jd, np.zeros(jm.nq))
    S = np.asarray(jd.S).reshape(6)
    a = S[3:6] if np.linalg.norm(S[3:6]) > 0.5 else S[0:3]
    return a / np.linalg.norm(a)


def _link_name(model: pin.Model, joint: int) -> str:
    for f in model.frames:
        if f.parentJoint == joint and f.type == pin.FrameType.BODY:
            return f.name
    return model.names[joint]


def symmetry_report(unrooted: pin.Model, R: np.ndarray, names: list[str], mirror: bool,
                    frames: tuple[str, str] | None) -> list[dict]:
    """The legs compared pair by pair at q = 0 in the pelvis-rooted model (R a signed permutation):
    for each joint pair (i, j) of R and the root body, the mismatch of the joint origin (m), the joint
    axis (rad, R's sign included), the mass (kg), the COM (m) and the rotational inertia (kg m^2)
    between the one and the other's mirror image; plus the two sole frames' origins."""
    S = np.diag([1.0, -1.0, 1.0]) if mirror else np.eye(3)
    d = -1.0 if mirror else 1.0         # a reflection turns a rotation about a into one about -S a
    data = unrooted.createData()
    pin.framesForwardKinematics(unrooted, data, pin.neutral(unrooted))

    def body(k):
        I, M = unrooted.inertias[k], data.oMi[k]
        return I.mass, M.act(I.lever), M.rotation @ I.inertia @ M.rotation.T

    rows, done = [], set()
    for i, name in enumerate(names):
        j = _one_entry(R[i])
        if j is None or i in done:
            continue
        done.update((i, j))
        a, b = unrooted.getJointId(name), unrooted.getJointId(names[j])
        Ma, Mb = data.oMi[a], data.oMi[b]
        axis_a = Ma.rotation @ _axis_local(unrooted.joints[a])
        axis_b = np.sign(R[i, j]) * d * (S @ Mb.rotation @ _axis_local(unrooted.joints[b]))
        ma, ca, Ia = body(a)
        mb, cb, Ib = body(b)
        # Each joint's own origin (from its parent joint's) and each link's own COM (from its joint), in
        # the pelvis frame's axes: the URDF's numbers, not what earlier mismatches accumulate into.
        pa, pb = data.oMi[unrooted.parents[a]].translation, data.oMi[unrooted.parents[b]].translation
        rows.append({
            "pair": f"'{name}'/'{names[j]}'" if i != j else f"'{name}'",
            "links": f"{_link_name(unrooted, a)}/{_link_name(unrooted, b)}",
            "row": i,
            "origin": float(np.linalg.norm((Ma.translation - pa) - S @ (Mb.translation - pb))),
            "axis": float(np.arccos(np.clip(axis_a @ axis_b, -1.0, 1.0))),
            "mass": abs(ma - mb),
            "com": float(np.linalg.norm((ca - Ma.translation) - S @ (cb - Mb.translation))),
            "inertia": float(np.max(np.abs(Ia - S @ Ib @ S))),
        })
    m0, c0, I0 = body(0)
    rows.append({"pair": "the root body", "links": _link_name(unrooted, 0), "row": None, "origin": 0.0, "axis": 0.0,
                 "mass": 0.0, "com": float(np.linalg.norm(c0 - S @ c0)), "inertia": float(np.max(np.abs(I0 - S @ I0 @ S)))})
    if frames is not None and all(unrooted.existFrame(f) for f in frames):
        Fa, Fb = (data.oMf[unrooted.getFrameId(f)] for f in frames)
        rows.append({"pair": f"frames '{frames[0]}'/'{frames[1]}'", "links": "", "row": None,
                     "origin": float(np.linalg.norm(Fa.translation - S @ Fb.translation)),
                     "axis": float(np.arccos(np.clip((np.trace(Fa.rotation.T @ S @ Fb.rotation @ S) - 1) / 2, -1, 1))),
                     "mass": 0.0, "com": 0.0, "inertia": 0.0})
    return rows


def locked_report(full: pin.Model, q: np.ndarray, kept: list[str], mirror: bool) -> list[dict]:
    """The locked links (merged into the root body) pair by pair: each locked joint's body against its
    mirror-named joint's mirror image (a joint of no side against its own), in the pelvis frame at the
    lock positions: mass (kg), COM (m), rotational inertia (kg m^2)."""
    S = np.diag([1.0, -1.0, 1.0]) if mirror else np.eye(3)
    data = full.createData()
    pin.forwardKinematics(full, data, q)
    rows, done = [], set()
    for a in range(1, full.njoints):
        name = full.names[a]
        if name in kept or name in done:
            continue
        other = mirror_name(name) or name
        if not full.existJointName(other) or other in kept:
            continue
        b = full.getJointId(other)
        done.update((name, other))
        Ia, Ib, Ma, Mb = full.inertias[a], full.inertias[b], data.oMi[a], data.oMi[b]
        rows.append({
            "pair": f"locked '{name}'/'{other}'" if a != b else f"locked '{name}'",
            "links": f"{_link_name(full, a)}/{_link_name(full, b)}", "row": None, "origin": 0.0, "axis": 0.0,
            "mass": abs(Ia.mass - Ib.mass),
            "com": float(np.linalg.norm(Ma.act(Ia.lever) - S @ Mb.act(Ib.lever))),
            "inertia": float(np.max(np.abs(Ma.rotation @ Ia.inertia @ Ma.rotation.T
                                           - S @ Mb.rotation @ Ib.inertia @ Mb.rotation.T @ S))),
        })
    return sorted(rows, key=lambda r: -max(r["com"], r["inertia"], r["mass"]))


def _worst(rows: list[dict], key: str, unit: str) -> str:
    r = max(rows, key=lambda r: r[key])
    return f"{r[key]:.3g} {unit} at {r['pair']}" if r[key] > 0 else f"0 {unit}"


def check_relabel(spec, model: pin.Model, samples: int = 20, seed: int = 0, unrooted=None,
                  report_only: bool = False):
    """Raise SpecError naming [walking].relabel unless R maps configurations correctly; returns the max error.

    The message says whether R or the robot is at fault (module docstring); ``unrooted``: the spec's
    model locked but not re-rooted (rooted at the pelvis), or (that model, the URDF's unlocked model,
    its configuration at the lock positions) for the locked links' pairs too, or a function that
    builds either (called only when the check fails), for the pair-by-pair comparison.
    ``report_only`` (``stance_models = "per_leg"``: the other leg has its own model): a robot that is
    not symmetric is reported, not refused; returns (max error, the report or "" if symmetric). R
    must still be a valid leg swap."""
    w = spec.walking
    tol = w.relabel_tolerance
    if not model.existFrame(w.swing_frame):
        raise SpecError(spec.spec_path, "[walking].swing_frame", f"unknown frame {w.swing_frame!r}")
    R = np.array(w.relabel)
    flat = spec.contact is not None
    rng = np.random.default_rng(seed)
    worst, where = 0.0, (None, None)
    for _ in range(samples):
        q = rng.uniform(-0.6, 0.6, model.nq)
        e, a, b = _relabel_mismatch(model, w.swing_frame, R, w.mirror, flat, q)
        if not e <= worst:
            worst, where = e, (a, b)
    if worst <= tol:
        return (worst, "") if report_only else worst
    names = [model.names[i] for i in range(1, model.njoints)]
    seen = f"the robot seen from '{w.swing_frame}'{' mirrored' if w.mirror else ''}"
    body = ""
    if where[0] is not None:
        body = f", worst at the body of joint '{model.names[where[0]]}'" if where[0] > 0 else ", worst at the root body"
    check = (f"the check: R q is not {seen} (max mismatch {worst:.3g} m or kg m^2 over {samples} random "
             f"configurations{body}; tolerance {tol:g})")
    faults = matrix_faults(R, names)
    e0 = None
    if not faults:
        e0, faults = column_faults(model, w.swing_frame, R, w.mirror, flat, names)
    if faults:
        raise SpecError(spec.spec_path, "[walking].relabel",
                        "the matrix is at fault: " + "; ".join(faults) + f". {check}: see robot/relabel.py")
    if unrooted is not None and spec.model.root_frame is not None and all(_one_entry(r) is not None for r in R):
        if callable(unrooted):
            unrooted = unrooted()
        full = None
        if isinstance(unrooted, tuple):
            unrooted, full, q_full = unrooted
        rows = symmetry_report(unrooted, R, names, w.mirror, (spec.model.root_frame, w.swing_frame))
        if full is not None:
            locked = [r for r in locked_report(full, q_full, names, w.mirror)
                      if max(r["mass"], r["com"], r["inertia"]) > tol]
            rows += locked[:8]
        flipped = [r for r in rows if r["row"] is not None and r["axis"] > np.pi / 2]
        if flipped:
            raise SpecError(spec.spec_path, "[walking].relabel",
                            "the matrix is at fault: the sign of row(s) "
                            + ", ".join(f"{r['row']} ({r['pair']})" for r in flipped)
                            + f" turns the joint against its mirror's axis. {check}: see robot/relabel.py")
        table = "\n".join(f"    {r['pair']} [{r['links']}]: origin {r['origin']:.2g} m, axis {r['axis']:.2g} rad, "
                          f"mass {r['mass']:.2g} kg, COM {r['com']:.2g} m, inertia {r['inertia']:.2g} kg m^2"
                          for r in rows)
        measured = (f"largest mismatch of a joint origin {_worst(rows, 'origin', 'm')}, of an axis "
                    f"{_worst(rows, 'axis', 'rad')}, of a mass {_worst(rows, 'mass', 'kg')}, of a COM "
                    f"{_worst(rows, 'com', 'm')}, of a rotational inertia {_worst(rows, 'inertia', 'kg m^2')} "
                    f"({'each pair against its mirror image' if w.mirror else 'each pair compared'} at q = 0, "
                    "in the pelvis frame)")
    else:
        measured = f"mismatch {e0:.3g} m or kg m^2 already at q = 0, where R q = q"
        table = ""
    what = (f"R is a valid leg swap{' (mirror)' if w.mirror else ''}, but the robot is not "
            f"{'mirror-' if w.mirror else ''}symmetric: {measured}. {check}")
    if report_only:
        return worst, (f"{what}. [walking].stance_models = \"per_leg\": the other stance leg has its own model "
                       "(robot/mirror.py)" + (f". Per pair:\n{table}" if table else ""))
    raise SpecError(spec.spec_path, "[walking].relabel",
                    f"{what}. Mirroring serves a robot symmetric to {tol:g} ([walking].relabel_tolerance): make the "
                    "URDF's legs symmetric to it, or give it one stance model per leg "
                    "([walking].stance_models = \"per_leg\")" + (f". Per pair:\n{table}" if table else ""))


def check_mirrored(spec, model: pin.Model, mirrored: pin.Model, samples: int = 20, seed: int = 1) -> float:
    """``stance_models = "per_leg"``: the other leg's model in R q must be the robot in q seen from its
    swing frame (mirrored), to [walking].relabel_tolerance, at random q: exact whatever the robot's
    asymmetry when R is a valid leg swap. Raises SpecError naming [walking].relabel (the matrix at
    fault) otherwise; returns the max mismatch."""
    w = spec.walking
    R = np.array(w.relabel)
    flat = spec.contact is not None
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(samples):
        q = rng.uniform(-0.6, 0.6, model.nq)
        worst = max(worst, relabel_error(model, w.swing_frame, R, w.mirror, flat, q, mirrored))
    if worst <= w.relabel_tolerance:
        return worst
    names = [model.names[i] for i in range(1, model.njoints)]
    _, faults = column_faults(model, w.swing_frame, R, w.mirror, flat, names, mirrored)
    raise SpecError(spec.spec_path, "[walking].relabel",
                    "the matrix is at fault: the other stance leg's model (the robot's mirror image, "
                    f"robot/mirror.py) in R q is not the robot in q seen from '{w.swing_frame}'"
                    f"{' mirrored' if w.mirror else ''} (max mismatch {worst:.3g} m or kg m^2 over {samples} random "
                    f"configurations; tolerance {w.relabel_tolerance:g})"
                    + (": " + "; ".join(faults) if faults else ""))
