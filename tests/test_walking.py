"""Walking: the impact map, the leg swap, feasctrl_begin_step, and many steps in closed loop."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from robot.relabel import relabel_error
from robot.trajectory import refit_alpha
from sim_harness.experiments import setup
from sim_harness.library import CController, load_library
from sim_harness.pin_numerics import PinNumerics
from sim_harness.reference import ReferenceController
from sim_harness.walk_demo import Gait
from sim_harness.walking import Walker, periodic_orbit


@pytest.fixture(scope="module")
def s2d(lib2d):
    return setup("biped2d")


@pytest.fixture(scope="module")
def s3d():
    return setup("biped3d")


@pytest.fixture(scope="module")
def walk2d(s2d):
    g = Gait(s2d)
    return g, Walker(s2d.robot, s2d.scenario).walk(g.controller(1), g.x0, 20)


@pytest.fixture(scope="module")
def walk3d(s3d):
    g = Gait(s3d)
    return g, Walker(s3d.robot, s3d.scenario).walk(g.controller(1), g.x0, 10)


def pre_impact_states(walk, k=3):
    return [r.trace.x_end for r in walk.steps[:k]]


# -- the impact map ------------------------------------------------------------------------------------

@pytest.mark.parametrize("robot", ["biped2d", "biped3d"])
def test_impact_leaves_the_landing_foot_at_rest_and_matches_pin(robot, walk2d, walk3d):
    g, walk = walk2d if robot == "biped2d" else walk3d
    w = Walker(g.s.robot, g.s.scenario)
    for x in pre_impact_states(walk):
        r = w.impact(x)
        assert np.max(np.abs(r.landing_velocity)) < 1e-10
        # Pinocchio's own impulse dynamics on the same extended model (an independent solver).
        im = w.impact
        qe = im.extended(x[: w.n])
        J = im.landing_jacobian(x[: w.n])
        pin.impulseDynamics(im.model, im.data, qe, r.v_ext_pre, J, 0.0, 1e-14)
        assert np.max(np.abs(im.data.dq_after - r.v_ext_post)) < 1e-8 * (1 + np.max(np.abs(r.v_ext_post)))
        assert r.impulse[2] > 0          # the ground pushes the landing foot up
        assert r.liftoff_velocity[2] > -1e-9 or robot == "biped3d"  # 2D: the old stance foot leaves the ground


def test_impact_conserves_angular_momentum_about_the_landing_point_2d(walk2d):
    g, walk = walk2d
    w = Walker(g.s.robot, g.s.scenario)
    pn = PinNumerics(g.s.robot)
    for x in pre_impact_states(walk):
        q = x[: w.n]
        r = w.impact(x)
        p = pn.frame_position(q, w.frame)
        h_pre = w.impact.momentum_about(q, r.v_ext_pre, p)
        h_post = w.impact.momentum_about(q, r.v_ext_post, p)
        # The impulse acts at p: the momentum about p (the plane's normal, y) is conserved.
        assert abs(h_post[1] - h_pre[1]) < 1e-10 * (1 + abs(h_pre[1]))
        assert abs(h_pre[1]) > 1.0   # not trivially zero


# -- the leg swap --------------------------------------------------------------------------------------

@pytest.mark.parametrize("robot", ["biped2d", "biped3d"])
def test_relabelling_sees_the_same_robot_from_the_other_foot(robot, s2d, s3d):
    s = s2d if robot == "biped2d" else s3d
    spec = s.robot.spec
    R = np.array(spec.walking.relabel)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(-0.5, 0.5, s.robot.n)
        assert relabel_error(s.robot.model, spec.walking.swing_frame, R, spec.walking.mirror,
                             spec.contact is not None, q) < 1e-10
    # A wrong sign is caught.
    R_bad = R.copy()
    R_bad[1] *= -1
    q = rng.uniform(-0.5, 0.5, s.robot.n)
    assert relabel_error(s.robot.model, spec.walking.swing_frame, R_bad, spec.walking.mirror,
                         spec.contact is not None, q) > 1e-3


def test_c_relabel_state_is_the_spec_matrix(s2d, s3d):
    for s in (s2d, s3d):
        L = s.lib
        R = np.array(s.robot.spec.walking.relabel)
        x = np.random.default_rng(1).normal(size=L.nx)
        xo = L.array(L.nx)
        assert L.lib.feasctrl_relabel_state(L.array(x), xo) == 0
        n = L.nq
        assert np.allclose(L.to_numpy(xo, L.nx), np.r_[R @ x[:n], R @ x[n:]], atol=1e-14)
        bad = x.copy()
        bad[0] = np.nan
        assert L.lib.feasctrl_relabel_state(L.array(bad), xo) == -5
        assert L.lib.feasctrl_relabel_state(L.ffi.NULL, xo) == -1
    j = load_library("jvrc1")
    assert j.lib.feasctrl_relabel_state(j.array(np.zeros(j.nx)), j.array(j.nx)) == -4   # no [walking]


# -- feasctrl_begin_step -------------------------------------------------------------------------------

@pytest.mark.parametrize("robot", ["biped2d", "biped3d"])
def test_begin_step_refits_alpha_to_the_post_impact_outputs(robot, walk2d, walk3d):
    g, walk = walk2d if robot == "biped2d" else walk3d
    s, spec = g.s, g.s.robot.spec
    pn = PinNumerics(s.robot)
    n = s.robot.n
    ref = ReferenceController(s.robot, alpha0=g.alpha)
    for rec in walk.steps[:3]:
        x = rec.impact.x_post
        c = g.controller(1)
        assert c.begin_step(x) == 0
        a = c.alpha
        o = pn.outputs(x[:n], x[n:])
        yd, ydd, _ = ref.desired(0.0, a)
        assert np.allclose(yd, o.y, atol=1e-12) and np.allclose(ydd, o.J @ x[n:], atol=1e-10)
        T = spec.duration
        for got, want in zip(ref.desired(T, a), ref.desired(T, g.alpha)):
            assert np.allclose(got, want, atol=1e-9)
        assert np.allclose(a, refit_alpha(g.alpha, o.y, o.J @ x[n:], T, spec.degree), rtol=1e-10, atol=1e-10)


def test_begin_step_refuses_bad_states_and_keeps_alpha(s2d):
    c = CController(s2d.lib, enable_reset=1)
    a0 = c.alpha
    bad = s2d.x0.copy()
    bad[3] = np.inf
    assert c.begin_step(bad) == -5
    assert np.array_equal(c.alpha, a0)
    L = s2d.lib
    assert L.lib.feasctrl_begin_step(c.ctx, L.ffi.NULL) == -1
    assert L.lib.feasctrl_begin_step(L.ffi.new("feasctrl_t *"), L.array(s2d.x0)) == -2


# -- many steps ----------------------------------------------------------------------------------------

def test_biped2d_walks_twenty_steps_within_torque_bounds(walk2d):
    g, walk = walk2d
    assert walk.completed == 20 and walk.end_reason == "steps"
    for r in walk.steps:
        tr = r.trace
        assert tr.step_completed and np.all(tr.status >= 0)
        assert np.all(np.abs(tr.u) <= g.u_max * (1 + 1e-12)) and tr.torque_violations == 0
    lengths = np.array([r.step_length for r in walk.steps])
    assert np.all(lengths > 0.25)
    assert np.ptp(lengths[-5:]) < 1e-6          # settled on the periodic gait


def test_biped3d_walks_ten_steps_with_the_zmp_inside_the_sole(walk3d):
    g, walk = walk3d
    c = g.s.robot.spec.contact
    assert walk.completed == 10 and walk.end_reason == "steps"
    for r in walk.steps:
        tr = r.trace
        assert tr.step_completed and np.all(tr.status >= 0)
        assert np.all(np.abs(tr.u) <= g.u_max * (1 + 1e-12)) and tr.torque_violations == 0
        assert r.zmp_margin >= c.margin - 1e-6 and r.min_normal_force >= c.fz_min - 1e-6
    # Mirrored leg swaps: the stance foot alternates sides of the line of walking.
    ys = np.array([r.pose.p[1] for r in walk.steps])
    assert np.all(np.abs(np.diff(ys)) > 0.15)


def test_the_gait_is_a_stable_periodic_orbit(s2d, walk2d):
    g, walk = walk2d
    w = Walker(s2d.robot, s2d.scenario)
    orbit = periodic_orbit(w, lambda: g.controller(1), walk.x_final)
    assert orbit.residual < 1e-9
    assert orbit.spectral_radius < 1.0
    # The Jacobian is not trivially zero: a perturbation does propagate to the next step.
    assert np.max(np.abs(orbit.jacobian)) > 1e-3


def test_c_and_reference_agree_while_walking(s2d):
    """Two steps with the C library in the loop, the reference at every tick's (t, x), both told of the leg swap."""
    g = Gait(s2d)
    c = g.controller(0)
    ref = ReferenceController(s2d.robot, alpha0=g.alpha, enable_reset=False, u_max=g.u_max)
    du = []

    def check(t, x, u, info):
        u_ref, _ = ref.step(t, x)
        du.append(np.max(np.abs(u - u_ref)))

    w = Walker(s2d.robot, s2d.scenario)
    # The walker forgets the C library's last torque after each begin_step (the ideal impact): the reference too.
    walk = w.walk(c, g.x0, 3, on_tick=check, on_begin_step=lambda x: (ref.begin_step(x), ref.forget_torque()))
    assert walk.completed == 3
    assert len(du) > 1000 and max(du) < 1e-6 * np.min(g.u_max)


def test_the_tight_walk_takes_each_motor_pair_s_larger_bound():
    """A single step may derate one role (biped3d's swing ankle); in a walk each motor plays both."""
    from sim_harness.experiments import setup
    from robot.scenario import tight_walk_bounds
    s = setup("biped3d")
    R = np.abs(np.array(s.robot.spec.walking.relabel, float))
    u = np.array([90.0] * 8 + [10.0, 10.0])
    w = tight_walk_bounds(s.robot, u)
    assert np.array_equal(w, np.full(10, 90.0))
    assert np.array_equal(R @ w, w)                     # mirror-symmetric
    u2 = np.arange(1.0, 11.0)
    assert np.all(tight_walk_bounds(s.robot, u2) >= u2) and np.array_equal(R @ tight_walk_bounds(s.robot, u2),
                                                                            tight_walk_bounds(s.robot, u2))
    sym = setup("biped2d_flat").scenario.u_max
    assert np.array_equal(tight_walk_bounds(setup("biped2d_flat").robot, sym), sym)
