"""Shared fixtures: the robot model, its scenario and its built library.

The suite runs after ``make build`` (``make test`` does it first); a missing
build is an error here, never a skip.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robot.robot_model import load_robot
from robot.spec import load_spec
from sim_harness.library import load_library
from sim_harness.reference import ReferenceController
from robot.scenario import load_scenario
from sim_harness.initial_state import nominal_initial_state

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def robot2d():
    return load_robot(load_spec("biped2d"))


@pytest.fixture(scope="session")
def lib2d():
    return load_library("biped2d")


@pytest.fixture(scope="session")
def scenario2d(robot2d):
    return load_scenario(robot2d)


@pytest.fixture(scope="session")
def x0_2d(robot2d, scenario2d):
    ref = ReferenceController(robot2d)
    return nominal_initial_state(robot2d, ref.desired, scenario2d.q_guess)


def contact_rows_error(s, count: int, expect_rows: int) -> float:
    """Worst relative mismatch between the tick's contact rows R_c mu <= b_c (feasctrl_last_qp) and
    C w(u) <= d with w from Pinocchio's ABA and RNEA, over `count` random states and 3 random mu each."""
    from robot.contact import contact_rows
    from sim_harness.library import CController
    from sim_harness.pin_numerics import PinNumerics

    robot, lib = s.robot, s.lib
    n = robot.n
    C, d = contact_rows(robot.spec.contact)
    pn = PinNumerics(robot)
    rng = np.random.default_rng(5)
    worst = 0.0
    for t, x in random_states(robot, s.x0, count, seed=41, dq=0.1, dqd=0.5):
        c = CController(lib, enable_reset=0)
        c.step(t, x)
        A, b, _ = c.last_qp()
        N = A[1:1 + n]
        u0 = robot.u_max - b[1:1 + n]          # the torque rows are u_max - u0 >= N mu
        Rc, bc = A[1 + 2 * n:], b[1 + 2 * n:]
        assert Rc.shape == (expect_rows, n)
        for _ in range(3):
            mu = rng.normal(0, 2.0, n)
            u = N @ mu + u0
            w = pn.contact_wrench(x[:n], x[n:], pn.forward_dynamics(x[:n], x[n:], u))
            lhs, rhs = Rc @ mu - bc, C @ w - d
            worst = max(worst, float(np.max(np.abs(lhs - rhs)) / (1 + np.max(np.abs(rhs)))))
    return worst


def random_states(robot, x0, count, seed, dq=0.25, dqd=1.5):
    """States around the nominal post-impact state, with times over the step."""
    rng = np.random.default_rng(seed)
    n = robot.n
    T = robot.spec.duration
    out = []
    for _ in range(count):
        t = float(rng.uniform(0.0, T))
        x = x0 + np.r_[rng.uniform(-dq, dq, n), rng.uniform(-dqd, dqd, n)]
        out.append((t, x))
    return out
