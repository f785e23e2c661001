"""biped2d_flat, the footed planar biped: its planar contact rows, its model, a step and a walk on the welded plant."""

from __future__ import annotations

import shutil

import numpy as np
import pinocchio as pin
import pytest

from robot.contact import contact_rows, zmp
from robot.errors import SpecError
from codegen.pipeline import derive_all
from robot.relabel import relabel_error
from robot.robot_model import load_robot
from robot.spec import ROBOTS_DIR, load_spec
from conftest import contact_rows_error
from sim_harness.experiments import compare_in_loop, perturbed, run_c, setup
from sim_harness.pin_numerics import PinNumerics
from sim_harness.walk_demo import Gait
from sim_harness.walking import Walker


@pytest.fixture(scope="module")
def sf():
    return setup("biped2d_flat")


def contact_of(s, tr):
    """Per tick (ZMP x, ZMP y, f_z, f_x) of the plant's stance sole under the applied torques."""
    pn = PinNumerics(s.robot)
    n = s.robot.n
    out = []
    for x, u in zip(tr.x, tr.u):
        w = pn.contact_wrench(x[:n], x[n:], pn.forward_dynamics(x[:n], x[n:], u))
        out.append((*zmp(w), w[0]))
    return np.array(out)


# -- the planar contact rows ---------------------------------------------------------------------------

def test_planar_rows_are_the_sagittal_conditions(sf):
    """C w <= d holds exactly when the ZMP x is inside the sole minus the margin, |f_x| <= mu f_z and
    f_z >= fz_min, whatever f_y, n_x, n_z are (no y rows)."""
    c = sf.robot.spec.contact
    assert c.planar and sf.robot.spec.nzmp == 5 == sf.lib.nrows - 1 - 2 * sf.robot.n
    C, d = contact_rows(c)
    rng = np.random.default_rng(3)
    agree = 0
    for _ in range(4000):
        w = rng.normal(0, 1, 6) * [150, 300, 1, 50, 30, 50]
        w[2] = rng.uniform(-50, 400)
        inside = (w[2] >= c.fz_min and c.x_min + c.margin <= -w[4] / w[2] <= c.x_max - c.margin
                  and abs(w[0]) <= c.friction * w[2])
        agree += bool(np.all(C @ w <= d)) == inside
    assert agree == 4000


def test_planar_is_refused_on_a_robot_that_is_not(tmp_path):
    folder = tmp_path / "biped3d"
    shutil.copytree(ROBOTS_DIR / "biped3d", folder)
    spec_file = folder / "robot.toml"
    spec_file.write_text(spec_file.read_text().replace("[contact]\n", "[contact]\nplanar = true\n"))
    spec = load_spec(folder)
    assert spec.contact.planar
    with pytest.raises(SpecError, match=r"\[contact\]\.planar.*not planar"):
        load_robot(spec)


# -- the model -----------------------------------------------------------------------------------------

def test_generated_model_matches_pinocchio(sf):
    """D, h, outputs, Jacobian and drift of the emitted CasADi model against Pinocchio on the re-rooted model
    (the re-rooting itself against the floating-base model: tests/test_reroot.py)."""
    robot = sf.robot
    model_fun = derive_all(robot)[0][0]
    pn = PinNumerics(robot)
    m, d = robot.model, robot.model.createData()
    rng = np.random.default_rng(8)
    worst = 0.0
    for _ in range(40):
        q, v = rng.uniform(-1.2, 1.2, robot.n), rng.uniform(-4, 4, robot.n)
        D, h, y, J, Jd = (np.array(a) for a in model_fun(q, v)[:5])
        M = pin.crba(m, d, q)
        ref = pn.outputs(q, v)
        for got, want in ((D, np.triu(M) + np.triu(M, 1).T), (h.ravel(), pin.nonLinearEffects(m, d, q, v)),
                          (y.ravel(), ref.y), (J, ref.J), (Jd.ravel(), ref.Jdqd)):
            worst = max(worst, float(np.max(np.abs(got - want)) / max(1.0, float(np.max(np.abs(want))))))
    assert worst < 1e-9, worst


def test_contact_rows_match_pinocchio(sf):
    """The tick's contact rows R_c mu <= b_c equal C w(u) <= d with w from Pinocchio's ABA and RNEA."""
    worst = contact_rows_error(sf, 30, expect_rows=5)
    assert worst < 1e-9, worst


def test_leg_swap_sees_the_same_robot_from_the_other_sole(sf):
    spec = sf.robot.spec
    R = np.array(spec.walking.relabel)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = rng.uniform(-0.5, 0.5, sf.robot.n)
        assert relabel_error(sf.robot.model, spec.walking.swing_frame, R, False, True, q) < 1e-10
    R_bad = R.copy()
    R_bad[0] *= -1
    assert relabel_error(sf.robot.model, spec.walking.swing_frame, R_bad, False, True, q) > 1e-3


# -- closed loop on the welded plant -------------------------------------------------------------------

@pytest.fixture(scope="module")
def nominal(sf):
    """The nominal step, robot bounds, C controller in the loop and the reference at every tick."""
    return compare_in_loop(sf, enable_reset=0)


def test_nominal_step_lands_on_time_with_the_zmp_inside_the_sole(sf, nominal):
    tr = nominal.trace
    c, T = sf.robot.spec.contact, sf.robot.spec.duration
    assert tr.end_reason == "touchdown" and 0.9 * T < tr.t_end < 1.1 * T
    assert np.all(tr.status == 0) and np.min(tr.width) > 0
    assert tr.torque_violations == 0 and np.all(np.abs(tr.u) <= sf.robot.u_max * (1 + 1e-12))
    z = contact_of(sf, tr)
    tol = 1e-9
    assert np.all(z[:, 0] >= c.x_min + c.margin - tol) and np.all(z[:, 0] <= c.x_max - c.margin + tol)
    assert np.all(z[:, 2] >= c.fz_min) and np.all(np.abs(z[:, 3]) <= c.friction * z[:, 2])
    assert np.max(np.abs(z[:, 1])) < 1e-9          # planar: no roll moment on the sole at all


def test_c_and_reference_agree_on_the_nominal_step(sf, nominal):
    assert np.array_equal(nominal.trace.status, nominal.ref_status)
    assert np.max(nominal.du) <= 1e-6 * np.min(sf.robot.u_max)


def test_tight_scenario_keeps_every_torque_within_its_bound(sf):
    """The 25 N m step, with and without the reset, in each of three runs (x0, x0 + 1e-9 N(0, I)): it lands,
    every torque within its bound and the slew-rate rows ([solver].torque_rate_max = 0.1) holding on the
    welded plant; V stays bounded, and hybrid's is no higher than plain's.

    What the loop did, not only its statuses (V starts at 0.116). Measured on e3192da (2026-12-18), 5 runs
    1e-9 apart: plain's max V 5.01-5.33; hybrid resets in 2 of 5 (V 3.30, 3.45), otherwise it is plain's run.
    (Branch flatwalk measured 4.94 / 4.44 from x0, and the test asserted V < 5 on that one run: the loop is
    chaotic, 1e-6 in x0 parts it by 0.1 in 25 ms, so the bound now has a margin.) Before the slew-rate
    rows (torque_rate_max = 0) the plain loop's V reached 55.3 (the torques chattered at 2.0 u_max/tick):
    the rows, not the reset, keep the plain loop bounded on this step."""
    um = sf.scenario.u_max
    for k, s in enumerate(perturbed(sf, 3, 1e-9, seed=6)):
        max_V = {}
        for reset in (0, 1):
            tr = run_c(s, enable_reset=reset, u_max=um)[0]
            assert tr.end_reason == "touchdown" and np.all(tr.status >= 0), (k, reset)
            assert tr.torque_violations == 0 and np.all(np.abs(tr.u) <= um * (1 + 1e-12)), (k, reset)
            max_V[reset] = float(np.max(tr.V))
            assert np.max(np.abs(np.diff(tr.u, axis=0)) / um) <= 0.1 * (1 + 1e-9), (k, reset)
        assert max_V[0] < 6.0 and max_V[1] < 6.0, (k, max_V)
        assert max_V[1] <= max_V[0], (k, max_V)


def test_walks_three_steps_with_the_zmp_inside_the_sole(sf):
    g = Gait(sf)
    c = sf.robot.spec.contact
    walk = Walker(sf.robot, sf.scenario).walk(g.controller(1), g.x0, 3)
    assert walk.completed == 3 and walk.end_reason == "steps"
    for r in walk.steps:
        tr = r.trace
        assert np.all(tr.status == 0) and tr.torque_violations == 0
        assert r.zmp_margin >= c.margin - 1e-9 and r.min_normal_force >= c.fz_min
        assert 0.25 < r.step_length < 0.35
        assert np.max(np.abs(r.impact.landing_velocity)) < 1e-10
        assert r.impact.liftoff_velocity[2] > 0          # the trailing sole leaves the ground
