"""The normalised width (issue 13): fractions of each joint's torque range, the CLF row in V-rate units,
no rounding flips at eta = 0, the reset's promise, and the torque rate on the welded plant."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize

from feasctrl_tools.capi import public_header
from sim_harness.closed_loop import run_step
from sim_harness.experiments import perturbed, run_c, setup
from sim_harness.library import CController
from sim_harness.reference import ReferenceController
from sim_harness.walk_demo import Gait
from sim_harness.walking import Walker

S = public_header().codes   # feasctrl.h's status codes by name


@pytest.fixture(scope="module")
def s2d(lib2d):
    return setup("biped2d")


@pytest.fixture(scope="module")
def s3d():
    return setup("biped3d")


def jumps_outside_resets(width, reset):
    """|width_k - width_{k-1}| for every tick k that is not a reset tick."""
    d = np.abs(np.diff(width))
    return d[reset[1:] == 0]


def torque_rate(u, u_max, reset=None):
    """max_i |u_k,i - u_k-1,i| / u_max_i per tick (for every tick k that is not a reset tick, with ``reset``:
    a reset changes the trajectory, and the torque follows it: 0.21 u_max on Fig. 1)."""
    r = (np.abs(np.diff(u, axis=0)) / u_max).max(axis=1)
    return r if reset is None else r[reset[1:] == 0]


@pytest.mark.parametrize("robot", ["biped2d", "biped3d"])
def test_the_state_after_begin_step_has_a_positive_width(robot, request):
    """eta = 0 to rounding (a_CLF ~ 1e-14, b_CLF ~ -1e-28): the width is the torque rows', not -inf."""
    s = request.getfixturevalue("s2d" if robot == "biped2d" else "s3d")
    g = Gait(s)
    ctrl, ref = g.controller(1), ReferenceController(s.robot, alpha0=g.alpha, enable_reset=True, u_max=g.u_max)
    assert ctrl.begin_step(g.x0) == 0 and ref.begin_step(g.x0) == 0
    u, info = ctrl.step(0.0, g.x0)
    u_ref, i_ref = ref.step(0.0, g.x0)
    assert info.V < 1e-20                                   # the state is on the new trajectory
    assert info.status == 0 and info.reset == 0 and info.guard == 0
    assert np.isfinite(info.width) and 0 < info.width <= 1
    assert info.width > s.robot.spec.omega_star
    assert i_ref.status == 0 and abs(info.width - i_ref.width) <= 1e-9
    assert np.max(np.abs(u - u_ref)) <= 1e-6 * np.min(g.u_max)


def test_width_is_a_fraction_of_every_joints_range(s2d):
    """The tick's width against the definition solved in normalised torque u~ = u / u_max by HiGHS:
    max w s.t. |u~_i| + w <= 1 for every joint and the CLF row a'mu + (c3/eps)(V + V_f) w <= b +
    (c3/eps) V_f with mu = A_io u + b_io - yddot^d, at closed-loop states; one joint derated to
    11 N m counts like the others (the width is no longer capped by the smallest bound)."""
    spec = s2d.robot.spec
    um = s2d.scenario.u_max.copy()
    um[0] = 11.0
    tr, _ = run_c(s2d, enable_reset=0, u_max=um)
    ref = ReferenceController(s2d.robot, u_max=um)
    kappa, vf = ref.c3 / spec.epsilon, spec.v_floor
    n = s2d.robot.n
    checked = 0
    for k in range(0, len(tr.t), 25):
        t, x = tr.t[k], tr.x[k]
        A, b, d = ref.constraint_rows(t, x)
        ctrl = CController(s2d.lib, enable_reset=0, u_max=um)
        _, info = ctrl.step(t, x)
        # variables (u~, w): the CLF row in u~: a' A_io diag(u_max) u~ <= b - a'(b_io - yddot^d) - ...
        a = A[0]
        row = np.r_[a @ d["A_io"] * um, kappa * (d["V"] + vf)]
        rhs = b[0] + kappa * vf - a @ (d["b_io"] - d["yddd"])
        box = np.vstack([np.c_[np.eye(n), np.ones(n)], np.c_[-np.eye(n), np.ones(n)]])
        res = scipy.optimize.linprog(np.r_[np.zeros(n), -1.0], A_ub=np.vstack([row, box]),
                                     b_ub=np.r_[rhs, np.ones(2 * n)], bounds=[(None, None)] * (n + 1),
                                     method="highs")
        assert res.status == 0
        assert abs(info.width - (-res.fun)) <= 1e-6, (t, info.width, -res.fun)
        checked += 1
    assert checked >= 10
    # The 11 N m joint binds: some tick's width is below its torque headroom at the torque applied.
    assert np.min(tr.width) < 1 - np.max(np.abs(tr.u[:, 0]) / um[0]) + 0.5


def test_hybrid_fig1_is_smooth_and_the_reset_keeps_its_promise(s2d):
    """Fig. 1 (55 N m), hybrid: outside reset ticks the width changes by at most 10 % of its median and
    the torque by at most 10 % of u_max per tick (measured: 6.1 % and 2.0 %); after every reset the width is at least omega* (the
    QCQP's w is a lower bound of it) and V decreases on average over the next 50 ms."""
    um = s2d.scenario.u_max
    ctrl = CController(s2d.lib, enable_reset=1, u_max=um)
    infos = []
    tr = run_step(ctrl, s2d.robot, s2d.scenario, s2d.x0, on_tick=lambda t, x, u, info: infos.append(info))
    assert tr.step_completed and np.all(tr.status == 0)
    resets = np.flatnonzero(tr.reset)
    assert len(resets) >= 1
    assert np.max(jumps_outside_resets(tr.width, tr.reset)) <= 0.1 * np.median(tr.width)
    assert np.max(torque_rate(tr.u, um, tr.reset)) <= 0.1 + 1e-9
    om = s2d.robot.spec.omega_star
    for k in resets:
        assert infos[k].width_before <= om < infos[k].width
        assert infos[k].qcqp_w <= infos[k].width + 1e-9
        assert np.polyfit(tr.t[k:k + 50], tr.V[k:k + 50], 1)[0] < 0


@pytest.mark.parametrize("enable_reset", [1, 0])
def test_fig1_torque_rate_on_every_tick(s2d, enable_reset):
    """Fig. 1 (55 N m), with and without the reset: within 0.1 u_max per tick on every tick, reset ticks
    included (the slew-rate rows; without the reset it flipped by 1.60 u_max before them)."""
    um = s2d.scenario.u_max
    tr, _ = run_c(s2d, enable_reset=enable_reset, u_max=um)
    assert tr.step_completed
    assert np.max(torque_rate(tr.u, um)) <= 0.1 + 1e-9


def test_a_reset_that_cannot_reach_omega_star_says_so(s2d):
    """omega* = 0.95 asks for a target (0.95 * reset_target / omega*) above 1, which no torque box
    allows (the width is at most 1): every guard tick warns (status 6, or 1 when the QP is also
    infeasible) and a new alpha is kept only where it widened the set."""
    ctrl = CController(s2d.lib, enable_reset=1, u_max=s2d.scenario.u_max, omega_star=0.95)
    infos = []
    run_step(ctrl, s2d.robot, s2d.scenario, s2d.x0, on_tick=lambda t, x, u, info: infos.append(info))
    guarded = [i for i in infos if i.guard]
    assert guarded
    assert all(i.status in (S.WARN_QP_INFEASIBLE, S.WARN_RESET_FAILED) for i in guarded)
    assert all(i.width > i.width_before for i in guarded if i.reset)
    assert all(i.width <= 0.95 for i in guarded)


def test_short_walks_are_smooth(s2d):
    """Two steps of the walk, flat ground with the robot's bounds and under the tight ones, hybrid:
    within each step, outside reset ticks, the torque changes by at most 10 % of u_max and the width by
    at most 10 % of its median per tick (measured with the slew-rate rows: flat 0.4 % and 0.08 %, tight
    10 % (the rows bind) and 6.1 %)."""
    g, walker = Gait(s2d), Walker(s2d.robot, s2d.scenario)
    for um in (g.u_max, s2d.scenario.u_max):
        w = walker.walk(g.controller(1, um), g.x0, 2)
        assert w.completed == 2
        med = np.median(np.concatenate([r.trace.width for r in w.steps]))
        for r in w.steps:
            assert np.max(torque_rate(r.trace.u, um, r.trace.reset)) <= 0.1 + 1e-9
            assert np.all(r.trace.status == 0)
            assert np.max(jumps_outside_resets(r.trace.width, r.trace.reset)) <= 0.1 * med


def test_figs23_hybrid_width_stays_above_omega_star_after_the_reset(s3d):
    """Figs. 2-3 (90 N m, the swing ankle 10 N m), in each of three runs (x0, x0 + 1e-9 N(0, I)): with the
    reset the step completes, the width stays positive and, from the first reset on, above omega*; without
    it the set empties; the width's largest change per tick outside reset ticks is within issue 13's 10 % of
    its median both ways. Measured 2026-12-21 with the robot's setting (the soft CLF row and the feedback
    target): resets at ticks 195, 328, 423, 506 in all three runs, the width from the first on at least 0.1558
    (omega* 0.15), relaxed's minimum -1.89; the largest change 2.4 % with the reset, 1.1 % without. (With the
    hard row: 1.3-43 % with the reset against 101-387 % without, the loop chaotic.)"""
    um = s3d.scenario.u_max
    for k, s in enumerate(perturbed(s3d, 3, 1e-9, seed=4)):
        tr, _ = run_c(s, enable_reset=1, u_max=um)
        relaxed, _ = run_c(s, enable_reset=0, u_max=um)
        assert tr.step_completed, k
        resets = np.flatnonzero(tr.reset)
        assert len(resets) >= 1, k
        assert np.min(tr.width) > 0 and np.min(tr.width[resets[0]:]) > s3d.robot.spec.omega_star, k
        assert np.min(relaxed.width) < 0, k
        j, j_relaxed = (np.max(jumps_outside_resets(r.width, r.reset)) for r in (tr, relaxed))
        assert j <= 0.10 and j_relaxed <= 0.10, (k, j, j_relaxed)


@pytest.mark.parametrize("enable_reset", [1, 0])
def test_figs23_torque_rate(s3d, enable_reset):
    """Figs. 2-3 (90 N m), with and without the reset: the slew-rate rows ([solver].torque_rate_max = 0.1) hold
    the torque within 0.1 u_max per tick on every tick, reset ticks included (it flipped by 1.92 u_max
    without them); the step completes and V decreases on average over the 10 ticks after every reset
    (the step ends 11 ticks after the reset, measured 2.07 -> 1.83)."""
    um = s3d.scenario.u_max
    tr, _ = run_c(s3d, enable_reset=enable_reset, u_max=um)
    assert tr.step_completed
    assert np.max(torque_rate(tr.u, um)) <= 0.1 + 1e-9
    for k in np.flatnonzero(tr.reset):
        assert np.polyfit(tr.t[k:k + 10], tr.V[k:k + 10], 1)[0] < 0
