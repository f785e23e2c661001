"""[solver].clf_feedback_gain: the tick QP's cost |mu - K mu_nom|^2 instead of the paper's mu'mu, mu_nom = -a / (2 eps)
the RES-CLF's own linear feedback (tick_qp.c, the reference's step; docs/figures.md, "A tracking target for the
soft row").

With the soft CLF row alone (clf_soft_gain) the QP meets only part of the row's demand on every tick, and the walks
drift off their trajectories. With the target the QP returns the feedback itself wherever no input row binds (it
meets the row with margin), so the soft row gives way only where the bounds bind. Off by default; biped3d sets both
with torque_rate_weight 1e2 (its robot.toml), biped2d and biped2d_flat keep the paper's cost and hard row.
"""

from __future__ import annotations

import numpy as np
import pytest

from robot.spec import SpecError, load_spec
from robot.robot_model import load_robot
from robot.scenario import load_scenario
from sim_harness.experiments import Setup, compare_in_loop, perturbed, setup
from sim_harness.initial_state import nominal_initial_state
from sim_harness.reference import ReferenceController
from sim_harness.smoothness import max_jump

from conftest import add_to_section, build_variant, robot_variant

LINES = "clf_soft_gain = 1\nclf_feedback_gain = 1"


def _variant(tmp_path, lines: str, name: str, source: str):
    return robot_variant(tmp_path, name, lambda toml: add_to_section(toml, "solver", lines), source=source)


def _setup(folder, lib):
    robot = load_robot(load_spec(folder))
    sc = load_scenario(robot)
    x0 = nominal_initial_state(robot, ReferenceController(robot).desired, sc.q_guess) + np.r_[sc.dq, sc.dqd]
    return Setup(robot=robot, scenario=sc, lib=lib, x0=x0)


def test_the_field_is_parsed_off_by_default_and_set_by_biped3d(tmp_path):
    for name in ("biped2d", "biped2d_flat"):
        assert load_spec(name).solver.clf_feedback_gain == 0.0
        assert "FEASCTRL_CLF_FEEDBACK" not in (setup(name).lib.build / "include" / "feasctrl_robot.h").read_text()
    # biped3d's robot.toml sets it (K = 1, eps 0.1: K / (2 eps) = 5)
    assert load_spec("biped3d").solver.clf_feedback_gain == 1.0
    assert "#define FEASCTRL_CLF_FEEDBACK ((feasctrl_real)5.0)" in (
        setup("biped3d").lib.build / "include" / "feasctrl_robot.h").read_text()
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


# ---- biped3d's Figs. 2-3 with the target, the soft row and a light torque-rate term: issue 13's event ---------

@pytest.fixture(scope="module")
def fb3d():
    """biped3d's own library: its robot.toml has clf_soft_gain 1, clf_feedback_gain 1 and torque_rate_weight 1e2."""
    s = setup("biped3d")
    sol = s.robot.spec.solver
    assert (sol.clf_soft_gain, sol.clf_feedback_gain, sol.torque_rate_weight) == (1.0, 1.0, 100.0)
    return s


def _one_step(s, plant: str, policy: str, enable_reset: int, x0):
    """(t, u, width, V, reset, failure) of the scenario's step on the welded plant or MuJoCo."""
    from sim_harness.library import CController
    from sim_harness.scenario_step import run_scenario_step
    ctrl = CController(s.lib, enable_reset=enable_reset, u_max=s.scenario.u_max, infeasible_policy=policy)
    r = run_scenario_step(s, plant, ctrl, x0=x0)
    return r.t, r.u, r.width, r.V, r.reset, r.failure


def test_figs23_with_the_target_the_event_is_physical_and_reproducible_on_both_plants(fb3d):
    """biped3d's Figs. 2-3 step (90 N m, swing ankle 10 N m) with its setting (clf_soft_gain 1, clf_feedback_gain 1,
    torque_rate_weight 1e2), from x0 and 3 states x0 + 1e-6 N(0, I) (seed 3), on the welded plant and on MuJoCo
    (issue 13's list):
    - the width falls toward omega* over the 50 ms before the guard, and the guard is the same tick in every run;
    - hybrid completes, its width changes by at most 10 % of its median a tick outside resets, its torques by less
      than 10 % of u_max a tick, and V falls over the 20 ms after every reset;
    - relaxed completes without chatter, with V several times hybrid's; naive diverges on MuJoCo in every run.
    Measured 2026-12-21 on a variant with these settings, before biped3d took them (`python -m
    sim_harness.smoothness biped3d runs`, 8 runs, and `python -m sim_harness.figs23_study --runs 32`): the first guard at 0.194-0.195 s welded and
    0.152 s on MuJoCo in every run; width from x0 50 / 20 / 10 / 5 / 0 ms before it 0.367, 0.282, 0.216, 0.181,
    0.143 welded and 0.366, 0.326, 0.249, 0.199, 0.142 on MuJoCo; hybrid's largest width change 7.2 % welded, 3.5 %
    on MuJoCo, |du| at most 0.041 / 0.031 u_max, V max 2.33 / 1.35 against relaxed's 9.70 / 9.96, V-rate over the
    20 ms after a reset -2.2 to -23.6 /s; on MuJoCo over 32 runs naive diverges in 32, relaxed and hybrid
    complete 32, the reset fires at 0.152 s in all 32."""
    omega = fb3d.robot.spec.omega_star
    um = fb3d.scenario.u_max
    for plant in ("welded", "mujoco"):
        guards = []
        for si in perturbed(fb3d, 4, 1e-6, seed=3):
            t, u, w, V, rs, fail = _one_step(si, plant, "relaxed", 1, si.x0)
            assert fail is None, (plant, fail)
            g = int(np.flatnonzero((w <= omega) | (rs == 1))[0])
            guards.append(float(t[g]))
            before = [float(w[g - d]) for d in (50, 20, 10, 5)]
            assert all(a > b for a, b in zip(before, before[1:])) and before[-1] > omega, (plant, before)
            assert max_jump(w, rs)[0] <= 0.10, (plant, max_jump(w, rs))
            assert np.max(np.abs(np.diff(u, axis=0)) / um) < 0.099
            resets = np.flatnonzero(rs)
            assert len(resets)
            for i in resets:
                j = min(i + 20, len(V) - 1)
                assert j > i and V[j] < V[i], (plant, float(t[i]), V[i], V[j])
            v_hybrid = float(np.max(V))
            t, u, w, V, rs, fail = _one_step(si, plant, "relaxed", 0, si.x0)
            assert fail is None, (plant, "relaxed", fail)
            assert np.max(np.abs(np.diff(u, axis=0)) / um) < 0.099
            assert 3 * v_hybrid < float(np.max(V)), (plant, v_hybrid, float(np.max(V)))
            if plant == "mujoco":
                assert _one_step(si, plant, "naive", 0, si.x0)[5] == "diverged"
        assert max(guards) - min(guards) <= 0.005 + 1e-9, (plant, guards)


def test_the_target_keeps_the_pushed_walk_the_soft_row_alone_loses(fb2d):
    """The soft row alone drifts off the walk (biped2d_flat relaxed, the configured push: 48 steps of 160 against the
    hard row's 160, docs/figures.md); with the target the 20-step walk with 100 N along x at phase 0.6 of the push
    step, where the hard row's relaxed loop falls or tips (tests/test_rate_guard.py), completes within the tracking
    bound with relaxed and hybrid alike, from x0 (with the target runs 1e-6 apart walk alike: relaxed's 16 give the
    same steps and V max to 2e-4, 76.8; hybrid's 15 of 16 V max 35.4, one 84.6). Measured 2026-12-21
    (`python -m sim_harness.keep_study biped2d relaxed|hybrid --build DIR --runs 16 --experiments push
    --push-phase 0.6`): 320 of 320 steps for both (the hard row: relaxed 203, hybrid 320)."""
    from sim_harness.library import CController
    from sim_harness.mujoco_loop import run_mujoco
    from sim_harness.touchdown_study import phase06_push
    from sim_harness.walk_demo import Gait
    g = Gait(fb2d)
    for er in (0, 1):
        r = run_mujoco(CController(fb2d.lib, alpha0=g.alpha, enable_reset=er, u_max=g.u_max), fb2d.robot, g.x0,
                       g.ws.steps, u_max=g.u_max, control_dt=fb2d.scenario.control_dt,
                       touchdown_after=fb2d.scenario.touchdown_after, push=phase06_push(g.ws))
        assert r.completed and r.steps_completed == g.ws.steps == 20, (er, r.failure, r.steps_completed)


def test_biped3d_says_when_the_soft_row_gives_way(fb3d):
    """FEASCTRL_WARN_CLF_SOFTENED (8): on biped3d's welded Figs. 2-3 step without the reset, the C's status is the
    reference's on every tick; status 8 comes only on ticks whose set is not empty (width >= 0, the QP not
    relaxed) where the soft row gave way (delta > 0), and no OK tick hides a delta above rounding. Measured
    2026-12-21: 211 ticks of 532 with status 8, from t = 0.002 s (the scenario's bounds are exceeded from the
    first tick), 319 with status 1."""
    from sim_harness.closed_loop import run_step
    from sim_harness.library import CController
    sc = fb3d.scenario
    cmp = compare_in_loop(fb3d, enable_reset=0, u_max=sc.u_max, sync_alpha=True)
    assert np.array_equal(cmp.trace.status, cmp.ref_status)
    assert np.max(cmp.du) <= 1e-8 * np.max(sc.u_max), np.max(cmp.du)
    rows = []
    ctrl = CController(fb3d.lib, enable_reset=0, u_max=sc.u_max)

    def tick(t, x, u, info):
        b = ctrl.last_qp()[1]          # the tick's rows: its tolerance is 1e-4 (1 + max(1, |b|_inf))
        rows.append((info.status, info.delta, info.width, info.qp_relaxed, 1e-4 * (1 + max(1.0, np.max(np.abs(b))))))
    run_step(ctrl, fb3d.robot, sc, fb3d.x0, on_tick=tick)
    st, delta, width, relaxed, tol = (np.array(v) for v in zip(*rows))
    soft = st == 8
    assert np.sum(soft) >= 100 and soft[2], np.sum(soft)           # from the third tick on
    assert np.all(width[soft] >= 0) and np.all(relaxed[soft] == 0)
    # on every tick not relaxed (status 0 or 8): 8 exactly where the soft row gave way beyond the tolerance
    clear = np.isin(st, (0, 8))
    assert np.all(relaxed[clear] == 0) and np.sum(clear) + np.sum(st == 1) == len(st), np.unique(st)
    np.testing.assert_array_equal(soft[clear], delta[clear] > tol[clear])
