"""[solver].clf_soft_gain: the CLF row soft on every tick, min mu'mu + p delta^2 with p = gain / |a|^2 (tick_qp.c,
tick.c, the reference's step; docs/figures.md, "Where the chaos starts, and a formulation without it").

The hard row's QP (19) makes the tight-bound loops chaotic before any relaxation (its minimum-norm point runs off
where the CLF row turns against a saturated joint's bound): biped2d_flat's welded 25 N m step parts by 1e-3 at
0.013 s from states 1e-6 apart, and its width jumps by 125 % of its median in a tick. With gain 1 (a variant
built here, 23 s) the C library is the reference's to 1e-12 N m, the loop keeps 1e-6 apart to the end of the
step, the width changes by less than 0.1 % a tick and no torque moves at the slew limit. Off by default;
biped3d sets it together with the feedback target (tests/test_clf_feedback.py).

biped3d's Figs. 2-3 with the soft row alone (the first guard at 0.282 s in 8 of 8 welded runs, 0.198-0.199 s in 8 of 8
on MuJoCo, the loop chaotic after it there) was tested here until the feedback target superseded it
(tests/test_clf_feedback.py: the same event with the soft row and the target is reproducible and continuous on both
plants, before and after the guard); its figures stay in docs/figures.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from robot.spec import SpecError, load_spec
from robot.robot_model import load_robot
from robot.scenario import load_scenario
from sim_harness.closed_loop import run_step
from sim_harness.experiments import Setup, compare_in_loop, perturbed, setup
from sim_harness.initial_state import nominal_initial_state
from sim_harness.library import CController
from sim_harness.reference import ReferenceController
from sim_harness.smoothness import divergence, max_jump

from conftest import add_to_section, build_variant, robot_variant

ROBOT = "biped2d_flat"
GAIN = 1.0


def _spec_with(tmp_path, line: str, name: str = "soft_spec"):
    return robot_variant(tmp_path, name, lambda toml: add_to_section(toml, "solver", line), source=ROBOT)


def test_the_field_is_parsed_off_by_default_and_set_by_biped3d(tmp_path):
    for name in ("biped2d", "biped2d_flat"):
        assert load_spec(name).solver.clf_soft_gain == 0.0
        assert "FEASCTRL_CLF_SOFT_GAIN" not in (setup(name).lib.build / "include" / "feasctrl_robot.h").read_text()
    # biped3d's robot.toml sets it, with the feedback target (tests/test_clf_feedback.py)
    assert load_spec("biped3d").solver.clf_soft_gain == 1.0
    assert "#define FEASCTRL_CLF_SOFT_GAIN ((feasctrl_real)1.0)" in (
        setup("biped3d").lib.build / "include" / "feasctrl_robot.h").read_text()
    assert load_spec(_spec_with(tmp_path, "clf_soft_gain = 3")).solver.clf_soft_gain == 3.0


def test_a_negative_gain_is_refused_naming_the_file_and_field(tmp_path):
    with pytest.raises(SpecError) as e:
        load_spec(_spec_with(tmp_path, "clf_soft_gain = -1"))
    msg = str(e.value)
    assert "robot.toml" in msg and "[solver].clf_soft_gain" in msg and ">= 0" in msg, msg


@pytest.fixture(scope="module")
def soft(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("clf_soft")
    folder = _spec_with(tmp, f"clf_soft_gain = {GAIN}", name="biped2d_flat_soft")
    lib = build_variant(folder, tmp)
    assert "#define FEASCTRL_CLF_SOFT_GAIN ((feasctrl_real)1.0)" in (lib.build / "include" / "feasctrl_robot.h").read_text()
    robot = load_robot(load_spec(folder))
    sc = load_scenario(robot)
    x0 = nominal_initial_state(robot, ReferenceController(robot).desired, sc.q_guess) + np.r_[sc.dq, sc.dqd]
    return Setup(robot=robot, scenario=sc, lib=lib, x0=x0)


@pytest.mark.parametrize("enable_reset", [0, 1])
def test_c_is_the_reference_in_the_loop(soft, enable_reset):
    """The C soft tick against the reference's at every tick of the welded 25 N m step (measured 4.4e-13 N m)."""
    cmp = compare_in_loop(soft, enable_reset=enable_reset, u_max=soft.scenario.u_max, sync_alpha=True)
    assert np.max(cmp.du) <= 1e-8, np.max(cmp.du)
    assert np.array_equal(cmp.trace.status, cmp.ref_status)
    assert cmp.trace.step_completed


def test_the_soft_loop_does_not_amplify_a_perturbation_and_its_width_is_continuous(soft):
    """Issue 13's continuity (10 % of the median a tick, without the reset) and chatter (|du| within 10 % of u_max),
    where the hard row fails both: 4 runs from x0 and x0 + 1e-6 N(0, I). Measured: the runs never part by 1e-5,
    the width's largest change 0.03 % of its median, |du| at most 0.031 u_max, V max 4.48 (hard: 4.5-6.1)."""
    assert divergence(soft, seed=7)["t_dx_above_0.001"] is None
    sc = soft.scenario
    for si in perturbed(soft, 4, 1e-6, seed=3):
        tr = run_step(CController(si.lib, enable_reset=0, u_max=sc.u_max), si.robot, sc, si.x0)
        assert tr.step_completed
        assert max_jump(tr.width, tr.reset)[0] <= 0.10
        assert np.max(np.abs(np.diff(tr.u, axis=0)) / sc.u_max) < 0.099
        assert np.max(tr.V) < 10.0
    # the hard row on the same step, for contrast: the loop parts within the step's first 50 ms
    hard = setup(ROBOT)
    t = divergence(hard, seed=7)["t_dx_above_0.001"]
    assert t is not None and t < 0.05, t


def test_the_warning_follows_the_width(soft):
    """With the soft row every tick solves the CLF-relaxed stage; WARN_QP_INFEASIBLE (status 1) says that (19) is
    empty (the width below 0, or the rate rows dropped), not that the relaxed stage ran, and info.delta is the
    relaxation the tick used."""
    sc = soft.scenario
    seen = []

    def tick(t, x, u, info):
        seen.append((info.width, info.status, info.qp_relaxed, info.delta, info.rate_relaxed))

    run_step(CController(soft.lib, enable_reset=0, u_max=sc.u_max), soft.robot, sc, soft.x0, on_tick=tick)
    assert seen
    for w, st, rel, delta, rate in seen:
        assert rel == (1 if (w < 0 or rate) else 0), (w, st, rel, rate)
        assert delta >= 0 and np.isfinite(delta)
    assert any(d > 0 for _, _, _, d, _ in seen)    # the soft row gives way somewhere
