"""The paper's width (11) as the other option ([feasibility].width = "paper"): a biped2d variant
generated and built with it, its width checked against HiGHS on the raw rows and its hybrid
controller run on the Fig. 1 scenario (the QCQP's w then has scale 1 on every row, like the LP's)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from conftest import build_variant, robot_variant
from robot.robot_model import load_robot
from robot.spec import load_spec
from sim_harness.closed_loop import run_step
from sim_harness.library import CController
from sim_harness.reference import ReferenceController, width_of
from robot.scenario import load_scenario
from sim_harness.initial_state import nominal_initial_state

NAME = "biped2dpaper"   # its own name, so its library's soname differs from biped2d's


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("paper")

    def edit(toml):
        toml = re.sub(r'\nwidth = "normalized"', '\nwidth = "paper"', toml)
        toml = re.sub(r"\nomega_star = [0-9.]+", "\nomega_star = 5.0", toml)
        return re.sub(r"\nreset_target = [0-9.]+", "\nreset_target = 6.0", toml)

    folder = robot_variant(tmp, NAME, edit)
    lib = build_variant(folder, tmp)
    spec = load_spec(folder)
    assert spec.width_mode == "paper"
    robot = load_robot(spec)
    scenario = load_scenario(robot)
    ref = ReferenceController(robot)
    x0 = nominal_initial_state(robot, ref.desired, scenario.q_guess) + np.r_[scenario.dq, scenario.dqd]
    return dict(lib=lib, robot=robot, scenario=scenario, x0=x0)


def test_paper_width_is_11_on_the_raw_rows(paper):
    lib, robot, scenario = paper["lib"], paper["robot"], paper["scenario"]
    ctrl = CController(lib, enable_reset=0, u_max=scenario.u_max)
    rows = []
    run_step(ctrl, robot, scenario, paper["x0"], on_tick=lambda t, x, u, info: rows.append((*ctrl.last_qp()[:2], info.width)))
    assert len(rows) > 300
    for A, b, w in rows[::20]:
        wh = width_of(A, b)
        assert abs(w - wh) <= 1e-6 * max(1.0, abs(wh)), (w, wh)


def test_paper_width_hybrid_fig1(paper):
    """The guard fires, the reset reaches its target (the QCQP's w bounds the width from below), the
    step completes; the C library and the reference (paper mode too) agree on the statuses."""
    lib, robot, scenario = paper["lib"], paper["robot"], paper["scenario"]
    ctrl = CController(lib, enable_reset=1, u_max=scenario.u_max)
    ref = ReferenceController(robot, enable_reset=True, u_max=scenario.u_max)
    infos, ref_status = [], []

    def check(t, x, u, info):
        infos.append(info)
        ref.alpha = alpha_before[0]
        ref_status.append(ref.step(t, x)[1].status)
        alpha_before[0] = ctrl.alpha

    alpha_before = [ctrl.alpha]
    tr = run_step(ctrl, robot, scenario, paper["x0"], on_tick=check)
    assert tr.step_completed
    resets = [i for i in infos if i.reset]
    assert resets
    for i in resets:
        assert i.width_before <= 5.0 < i.width and i.qcqp_w <= i.width + 1e-9
    assert list(tr.status) == ref_status
