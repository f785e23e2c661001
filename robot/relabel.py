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
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import SpecError

_TOL = 1e-8


def _bodies(model: pin.Model, data: pin.Data, q: np.ndarray):
    """(mass, COM, rotational inertia about the COM in world axes) of every body with mass."""
    pin.forwardKinematics(model, data, q)
    out = []
    for i in range(model.njoints):
        I = model.inertias[i]
        if I.mass <= 0:
            continue
        M = data.oMi[i]
        out.append((I.mass, M.act(I.lever), M.rotation @ I.inertia @ M.rotation.T))
    return out


def relabel_error(model: pin.Model, swing_frame: str, R: np.ndarray, mirror: bool, flat_foot: bool,
                  q: np.ndarray) -> float:
    """Max mismatch (m, and kg m^2) between the robot in R q and the robot in q seen from its swing frame."""
    data = model.createData()
    before = _bodies(model, data, q)
    pin.updateFramePlacements(model, data)
    F = data.oMf[model.getFrameId(swing_frame)]
    Rf = F.rotation if flat_foot else np.eye(3)
    S = np.diag([1.0, -1.0, 1.0]) if mirror else np.eye(3)
    seen = [(m, S @ Rf.T @ (c - F.translation), S @ Rf.T @ I @ Rf @ S) for m, c, I in before]
    after = _bodies(model, data, R @ q)
    if len(after) != len(seen):
        return np.inf
    err, used = 0.0, set()
    for m, c, I in seen:
        cand = [k for k, (m2, _, _) in enumerate(after) if k not in used and abs(m2 - m) <= 1e-9 * (1 + m)]
        if not cand:
            return np.inf
        k = min(cand, key=lambda k: np.linalg.norm(after[k][1] - c))
        used.add(k)
        err = max(err, float(np.max(np.abs(after[k][1] - c))), float(np.max(np.abs(after[k][2] - I))))
    return err


def check_relabel(spec, model: pin.Model, samples: int = 20, seed: int = 0) -> float:
    """Raise SpecError naming [walking] unless R maps configurations correctly; returns the max error."""
    w = spec.walking
    if not model.existFrame(w.swing_frame):
        raise SpecError(spec.spec_path, "[walking].swing_frame", f"unknown frame {w.swing_frame!r}")
    R = np.array(w.relabel)
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(samples):
        q = rng.uniform(-0.6, 0.6, model.nq)
        worst = max(worst, relabel_error(model, w.swing_frame, R, w.mirror, spec.contact is not None, q))
    if not worst <= _TOL:
        raise SpecError(spec.spec_path, "[walking].relabel",
                        f"does not map a configuration to the same robot seen from '{w.swing_frame}'"
                        f"{' mirrored' if w.mirror else ''} (mismatch {worst:.3g} m or kg m^2 over {samples} "
                        "random configurations): see robot/relabel.py")
    return worst
