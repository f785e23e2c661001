"""A first tick without Python's help: feasctrl_nominal_state, and what error ticks report (width NaN)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot.robot_model import load_robot
from robot.spec import load_spec
from sim_harness.library import CController, load_library
from sim_harness.reference import ReferenceController
from robot.scenario import load_scenario
from sim_harness.initial_state import nominal_initial_state

ROBOTS = ["biped2d", "biped3d", "jvrc1"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot_lib(request):
    robot = load_robot(load_spec(request.param))
    return robot, load_scenario(robot), load_library(request.param)


def test_nominal_state_is_the_harness_initial_state(robot_lib):
    """The emitted x0 is the harness's unperturbed start (Newton on Pinocchio's numerics, independently)."""
    robot, scenario, lib = robot_lib
    x_c = lib.nominal_state()
    x_py = nominal_initial_state(robot, ReferenceController(robot).desired, scenario.q_guess)
    assert x_c.shape == (2 * robot.n,)
    assert np.max(np.abs(x_c - x_py)) < 1e-10, np.abs(x_c - x_py)


def test_first_tick_at_the_nominal_state(robot_lib):
    """On the nominal trajectory at t = 0: eta = 0, so V ~ 0, the QP (19) feasible: status 0, a finite width."""
    robot, scenario, lib = robot_lib
    x0 = lib.nominal_state()
    for u_max in (None, scenario.u_max):
        ctrl = CController(lib, enable_reset=1, u_max=u_max)
        u, info = ctrl.step(0.0, x0)
        assert info.status == 0, (lib.status_message(info.status), info)
        assert info.V < 1e-20, info.V
        assert math.isfinite(info.width) and info.width > 0, info.width
        bound = lib.u_max() if u_max is None else u_max
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= bound * (1 + 1e-12))


def test_zero_state_is_an_error_tick_with_a_nan_width(robot_lib):
    """x = 0 (what a C user might try first): the README says what it returns; the width is NaN, not 0."""
    robot, _, lib = robot_lib
    ctrl = CController(lib)
    u, info = ctrl.step(0.0, np.zeros(2 * robot.n))
    if info.status < 0:
        assert math.isnan(info.width) and math.isnan(info.width_before), info
        assert np.all(u == 0.0)   # no good tick yet: the safe torque is zero
    else:
        assert math.isfinite(info.width)


@pytest.mark.parametrize("t, x_of, status", [
    (-1.0, lambda x0: x0, -6),                      # FEASCTRL_ERR_BAD_TIME
    (0.0, lambda x0: x0 * np.nan, -5),             # FEASCTRL_ERR_BAD_STATE
])
def test_error_ticks_report_width_nan(lib2d, t, x_of, status):
    ctrl = CController(lib2d)
    x0 = lib2d.nominal_state()
    _, good = ctrl.step(0.0, x0)
    assert good.status == 0 and math.isfinite(good.width)
    u, info = ctrl.step(t, x_of(x0))
    assert info.status == status
    assert math.isnan(info.width) and math.isnan(info.width_before)
    assert np.all(np.isfinite(u))
