"""sim_harness.rate_guard_study: the adapter that lets run_mujoco drive the Python reference, and the
rate-aware reset's QCQP (its rows are the rate-aware width's)."""

from __future__ import annotations

import numpy as np
import pytest

from robot.robot_model import load_robot
from robot.scenario import load_scenario
from robot.spec import load_spec
from sim_harness.initial_state import nominal_initial_state
from sim_harness.library import CController, load_library
from sim_harness.rate_guard_study import MujocoReference, RateGuardController
from sim_harness.reference import ReferenceController, width_of

ROBOT = "biped2d_flat"


@pytest.fixture(scope="module")
def walk():
    robot = load_robot(load_spec(ROBOT))
    sc = load_scenario(robot)
    alpha = sc.walking.gait_alpha(robot)
    ref = ReferenceController(robot, alpha0=alpha)
    x0 = nominal_initial_state(robot, ref.desired, sc.q_guess) + np.r_[sc.dq, sc.dqd]
    return robot, sc, alpha, x0


def test_relabel_is_the_c_librarys(walk):
    robot, _, _, x0 = walk
    c = CController(load_library(ROBOT), enable_reset=0)
    ctrl = MujocoReference(robot)
    rng = np.random.default_rng(1)
    for _ in range(3):
        x = x0 + 0.1 * rng.standard_normal(x0.size)
        assert np.allclose(ctrl.relabel(x), c.relabel(x), rtol=0, atol=1e-12)
    assert not np.allclose(ctrl.relabel(x0), x0)


def test_relaxed_adapter_ticks_as_the_reference(walk):
    """The memoised rows and the rate-aware diagnostic leave the reference's tick as it is (bitwise)."""
    robot, sc, alpha, x0 = walk
    a = MujocoReference(robot, alpha0=alpha, enable_reset=False)
    b = ReferenceController(robot, alpha0=alpha, enable_reset=False)
    rng = np.random.default_rng(2)
    for k in range(4):
        t, x = 0.01 * k, x0 + 1e-3 * rng.standard_normal(x0.size)
        ua, ia = a.step(t, x)
        ub, ib = b.step(t, x)
        assert np.array_equal(ua, ub) and ia.status == ib.status and ia.width == ib.width
    assert np.isfinite(a.last_rate_width)   # from the second tick on there are rate rows


def test_rate_qcqp_rows_are_the_rate_aware_widths(walk):
    """At alpha* = alpha the reset's QCQP (input free, rate-tightened input rows) has the rate-aware width."""
    robot, sc, alpha, x0 = walk
    ctrl = RateGuardController(robot, omega_r=0.3, alpha0=alpha)
    rng = np.random.default_rng(3)
    t, x = 0.05, x0 + 1e-2 * rng.standard_normal(x0.size)
    A, b, d = ctrl.constraint_rows(t, x)
    ctrl.u_last = d["A_io_inv"] @ (-d["b_io"] + d["yddd"])    # mu = 0's torque, clipped to the box
    ctrl.u_last = np.clip(ctrl.u_last, -ctrl.u_max, ctrl.u_max)
    As, bs, b_rate = ctrl.rate_rows(A, b, d)
    w_r = width_of(As, bs)
    s = ctrl.qcqp_scales(A, d["A_u"]).copy()
    s[1:] *= robot.spec.solver.torque_rate_max
    q = ctrl.qcqp.build(t, ctrl.alpha, d["eta"], d["A_mu"], d["b_mu"] + (b_rate[1:] - b[1:]), s, 0.45, sv=1.0,
                        v_floor=robot.spec.v_floor, free=True)
    w_q, _ = q.width_at(ctrl.alpha)
    assert abs(w_q - w_r) <= 1e-6 * max(1.0, abs(w_r))
    # and the plain width is not the rate-aware one here (the rate rows bind)
    assert abs(ctrl.width(A, b, d) - w_r) > 1e-3
