"""The robot's nominal post-impact state x0 = (q0, q0dot), emitted so that C alone can run a first tick.

x0 puts the robot on the nominal trajectory at t = 0: y^a(q0) = y^d(0, alpha)
and J(q0) q0dot = ydot^d(0, alpha), so eta = 0 and V = 0 there (the outputs
of (34), the trajectory of (35)). q0 is found by Newton's method on the
generated model's own y and J from ``[initial].q_guess`` of the robot's
``scenario.toml``, which picks the branch of the inverse kinematics (knees
forward, say): the same x0 the harness starts from before its perturbation
(sim_harness/initial_state.py: nominal_initial_state).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import casadi as ca
import numpy as np

from robot.errors import SpecError
from robot.spec import RobotSpec

SCENARIO_NAME = "scenario.toml"


def q_guess(spec: RobotSpec) -> tuple[float, ...]:
    """[initial].q_guess of the robot's scenario.toml (zeros when the robot has no scenario)."""
    path = spec.folder / SCENARIO_NAME
    n = len(spec.joints)
    if not path.is_file():
        return (0.0,) * n
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SpecError(path, "(syntax)", f"not valid TOML: {e}") from None
    v = data.get("initial", {}).get("q_guess", [0.0] * n)
    if (not isinstance(v, list) or len(v) != n
            or not all(isinstance(e, (int, float)) and not isinstance(e, bool) and np.isfinite(e) for e in v)):
        raise SpecError(path, "[initial].q_guess", f"must be a list of {n} finite numbers, got {v!r}")
    return tuple(float(e) for e in v)


def nominal_state(model: ca.Function, alpha: np.ndarray, degree: int, guess: tuple[float, ...],
                  source: Path) -> np.ndarray:
    """x0 on the trajectory alpha at t = 0, by Newton's method on the model function's y(q), J(q)."""
    k = degree + 1
    a = np.asarray(alpha, float).reshape(-1, k)
    y0, yd0 = a[:, 0], a[:, 1]          # y^d(0) = alpha_i0, ydot^d(0) = alpha_i1
    q = np.array(guess, float)
    zero = np.zeros_like(q)

    def y_and_J(q):
        r = model.call({"q": q, "qd": zero})
        return np.array(r["y"]).ravel(), np.array(r["J"])

    failed = SpecError(source, "[initial].q_guess",
                       "Newton's method from it did not reach y^a(q) = y^d(0) of the nominal trajectory "
                       "in 100 iterations: give a guess closer to the nominal post-impact pose")
    try:
        for _ in range(100):
            y, J = y_and_J(q)
            e = y0 - y
            if np.max(np.abs(e)) < 1e-13:
                break
            q = q + np.linalg.solve(J, e)
        else:
            raise failed
        _, J = y_and_J(q)
        return np.r_[q, np.linalg.solve(J, yd0)]
    except np.linalg.LinAlgError:
        raise failed from None
