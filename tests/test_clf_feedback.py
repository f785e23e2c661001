"""[solver].clf_feedback_gain: the tick QP's cost |mu - K mu_nom|^2 instead of the paper's mu'mu, mu_nom = -a / (2 eps)
the RES-CLF's own linear feedback (tick_qp.c, the reference's step; docs/figures.md, "A tracking target for the
soft row").

With the soft CLF row alone (clf_soft_gain) the QP meets only part of the row's demand on every tick, and the walks
drift off their trajectories. With the target the QP returns the feedback itself wherever no input row binds (it
meets the row with margin), so the soft row gives way only where the bounds bind. Off by default.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from robot.spec import SpecError, load_spec
from robot.robot_model import load_robot
from robot.scenario import load_scenario
from sim_harness.experiments import Setup, compare_in_loop, setup
from sim_harness.initial_state import nominal_initial_state
from sim_harness.reference import ReferenceController

from conftest import build_variant, robot_variant

LINES = "clf_soft_gain = 1\nclf_feedback_gain = 1"


def _variant(tmp_path, lines: str, name: str, source: str):
    def edit(toml):
        toml, n = re.subn(r"\n\[solver\]\n", "\n[solver]\n" + lines + "\n", toml)
        assert n == 1
        return toml
    return robot_variant(tmp_path, name, edit, source=source)


def _setup(folder, lib):
    robot = load_robot(load_spec(folder))
    sc = load_scenario(robot)
    x0 = nominal_initial_state(robot, ReferenceController(robot).desired, sc.q_guess) + np.r_[sc.dq, sc.dqd]
    return Setup(robot=robot, scenario=sc, lib=lib, x0=x0)


def test_the_field_is_parsed_and_off_by_default(tmp_path):
    for name in ("biped2d", "biped2d_flat", "biped3d"):
        assert load_spec(name).solver.clf_feedback_gain == 0.0
        assert "FEASCTRL_CLF_FEEDBACK" not in (setup(name).lib.build / "include" / "feasctrl_robot.h").read_text()
    assert load_spec(_variant(tmp_path, "clf_feedback_gain = 2", "fb_spec", "biped2d_flat")).solver.clf_feedback_gain == 2.0


def test_a_negative_gain_is_refused_naming_the_file_and_field(tmp_path):
    with pytest.raises(SpecError) as e:
        load_spec(_variant(tmp_path, "clf_feedback_gain = -1", "fb_bad", "biped2d_flat"))
    msg = str(e.value)
    assert "robot.toml" in msg and "[solver].clf_feedback_gain" in msg and ">= 0" in msg, msg


@pytest.mark.parametrize("name", ["biped2d_flat", "biped3d"])
def test_the_target_meets_the_clf_row_with_margin(name):
    """mu_nom = -(1/eps) G' P_eps eta = -a / (2 eps) meets (17), a' mu <= -eta' M eta, for every eta: V's rate under
    it is -(1/eps) xi' (Q + P G G' P) xi with xi = I_eps eta, at most -(c3 / eps) V. Checked on 2000 random eta of
    every scale, and a is the reference's CLF row at a state."""
    ref = ReferenceController(load_robot(load_spec(name)))
    eps = ref.spec.epsilon
    rng = np.random.default_rng(0)
    for _ in range(2000):
        eta = rng.standard_normal(2 * ref.m) * 10.0 ** rng.uniform(-6, 2)
        a = 2 * ref.G.T @ ref.P_eps @ eta
        b = -eta @ ref.M @ eta
        mu_nom = -a / (2 * eps)
        assert a @ mu_nom <= b + 1e-12 * abs(b), (a @ mu_nom, b)
    s = setup(name)
    A, b, d = ref.constraint_rows(0.05, s.x0 + 1e-2 * rng.standard_normal(len(s.x0)))
    assert np.allclose(A[0], 2 * ref.G.T @ ref.P_eps @ d["eta"], rtol=1e-12, atol=1e-12)


@pytest.fixture(scope="module")
def fb2d(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("clf_feedback")
    folder = _variant(tmp, LINES, "biped2d_flat_fb", "biped2d_flat")
    lib = build_variant(folder, tmp)
    assert "#define FEASCTRL_CLF_FEEDBACK ((feasctrl_real)5.0)" in (lib.build / "include" / "feasctrl_robot.h").read_text()
    return _setup(folder, lib)


@pytest.mark.parametrize("enable_reset", [0, 1])
def test_c_is_the_reference_in_the_loop(fb2d, enable_reset):
    """The C tick with the target against the reference's at every tick of biped2d_flat's welded 25 N m step
    (measured 8.6e-13 N m, with and without the reset)."""
    cmp = compare_in_loop(fb2d, enable_reset=enable_reset, u_max=fb2d.scenario.u_max, sync_alpha=True)
    assert np.max(cmp.du) <= 1e-8, np.max(cmp.du)
    assert np.array_equal(cmp.trace.status, cmp.ref_status)
    assert cmp.trace.step_completed
