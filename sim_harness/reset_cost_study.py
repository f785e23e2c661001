"""Does a cost that prices the COM reduce the reset's COM change? (docs/feasibility.md, "The reset's trajectory change")

    python -m sim_harness.reset_cost_study ROBOT shift|course W [W ...]

The Python reference's hybrid step on the welded plant from x0 (on biped3d it reproduces the C's resets), with the
QCQP's least-change cost (alpha* - alpha)' (tau'tau + rho Gamma) (alpha* - alpha) given one more term:
shift: W - 1 more weight on the COM outputs' rows of tau'tau (their eta's shift now, positions and velocities);
course: W times the integral over the rest of the step of the COM outputs' |y^d(s, alpha*) - y^d(s, alpha)|^2.
Per weight: the resets, V max, the COM change of the last alpha against the nominal over the step after the first
reset (cm), and the width's minimum after it.
"""
import json
import sys

import numpy as np

from .experiments import setup
from .reference_qcqp import gram_remaining
from .smoothness import com_drift


def com_rows(s) -> list[int]:
    names = [o.name for o in s.robot.spec.outputs]
    return [names.index(k) for k in ("com_x", "com_y", "com_z") if k in names]


def extra_cost(s, kind: str, weight: float):
    """f(t, tau) -> the term added to the cost's Q (see the module docstring)."""
    m, ci = len(s.robot.spec.outputs), com_rows(s)
    spec = s.robot.spec
    if kind == "shift":
        wv = np.zeros(2 * m)
        wv[ci + [m + i for i in ci]] = weight - 1.0
        return lambda t, tau: tau.T @ (wv[:, None] * tau)
    if kind == "course":
        sel = np.zeros(m)
        sel[ci] = 1.0
        return lambda t, tau: weight * np.kron(np.diag(sel), gram_remaining(t, spec.duration, spec.degree, 0))
    raise ValueError(f"kind must be 'shift' or 'course', got {kind!r}")


def run(s, kind: str, weight: float) -> dict:
    from .closed_loop import run_step
    from .reference import ReferenceController
    ref = ReferenceController(s.robot, enable_reset=True, u_max=s.scenario.u_max)
    ref.qcqp.cost_extra = extra_cost(s, kind, weight)
    tr = run_step(ref, s.robot, s.scenario, s.x0)
    rs = np.flatnonzero(tr.reset)
    out = dict(kind=kind, weight=weight, completed=bool(tr.step_completed), resets=[round(float(tr.t[i]), 3) for i in rs],
               V_max=round(float(tr.V.max()), 3))
    if len(rs):
        out["com_change_cm"] = {k: round(100 * v, 2) for k, v in com_drift(s, ref.alpha, float(tr.t[rs[0]])).items()}
        out["min_width_after_first_reset"] = round(float(tr.width[rs[0]:].min()), 4)
    return out


if __name__ == "__main__":
    robot, kind, weights = sys.argv[1], sys.argv[2], [float(w) for w in sys.argv[3:]]
    s = setup(robot)
    for w in weights:
        print(json.dumps(run(s, kind, w)), flush=True)
