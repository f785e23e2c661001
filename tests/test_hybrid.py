"""The hybrid feasibility controller on the Fig. 1 scenario: the C library against the reference through a reset,
and the two runs (with and without the reset) the paper compares."""

from __future__ import annotations

import numpy as np
import pytest

from feasctrl_tools.capi import public_header
from sim_harness.closed_loop import run_step
from sim_harness.experiments import compare_in_loop, run_c, run_reference, setup
from sim_harness.library import CController
from sim_harness.reference import ReferenceController

S = public_header().codes   # feasctrl.h's status codes by name


@pytest.fixture(scope="module")
def fig1(lib2d):
    s = setup("biped2d")
    assert s.scenario.u_max is not None
    return s


@pytest.fixture(scope="module")
def hybrid(fig1):
    return compare_in_loop(fig1, enable_reset=1, u_max=fig1.scenario.u_max)


@pytest.fixture(scope="module")
def plain(fig1):
    return run_c(fig1, enable_reset=0, u_max=fig1.scenario.u_max)[0]


def t_fail(trace) -> float | None:
    idx = np.flatnonzero(trace.width < 0)
    return float(trace.t[idx[0]]) if len(idx) else None


def test_without_the_reset_the_qp_becomes_infeasible(fig1, plain):
    tf = t_fail(plain)
    assert tf is not None and tf < fig1.robot.spec.duration
    # The width crosses zero and the controller reports the relaxed QP (status 1).
    assert np.any(plain.status[plain.t >= tf] == 1)
    # ... and goes on: no error status (OSQP's own pointer swaps in the cold
    # path of the relaxed QP once tripped the workspace check), touchdown reached.
    assert np.all(plain.status >= 0) and plain.step_completed
    assert np.all(np.abs(plain.u) <= fig1.scenario.u_max * (1 + 1e-12))


def test_with_the_reset_the_guard_fires_first_and_the_step_completes(fig1, plain, hybrid):
    tr = hybrid.trace
    spec = fig1.robot.spec
    guard = np.flatnonzero(tr.reset == 1)
    assert len(guard) >= 1
    assert tr.t[guard[0]] < t_fail(plain)
    # After the first reset the QP stays feasible: width > 0 (>= omega_target / 2 by construction) every tick.
    after = tr.t >= tr.t[guard[0]]
    assert np.min(tr.width[after]) > 0
    assert np.all(tr.status == 0)
    assert tr.step_completed and tr.end_reason == "touchdown"
    assert tr.t_end <= spec.duration * 1.05
    assert tr.torque_violations == 0 and np.all(np.abs(tr.u) <= fig1.scenario.u_max * (1 + 1e-12))


def test_c_and_reference_agree_through_the_reset(fig1, hybrid):
    tr = hybrid.trace
    assert np.array_equal(tr.status, hybrid.ref_status)
    assert np.max(hybrid.du) <= 1e-6 * np.min(fig1.scenario.u_max)
    # The two closed loops, each with its own reset (C: SQP; reference: Ipopt); alpha* at the first reset.
    first = {}

    def at_reset(name, controller):
        def hook(t, x, u, info):
            if info.reset and name not in first:
                first[name] = (t, controller.alpha.copy())
        return hook

    ref = ReferenceController(fig1.robot, enable_reset=True, u_max=fig1.scenario.u_max)
    ref_tr = run_step(ref, fig1.robot, fig1.scenario, fig1.x0, on_tick=at_reset("ref", ref))
    # The same guard ticks.
    assert np.array_equal(np.flatnonzero(ref_tr.reset), np.flatnonzero(tr.reset))
    ctrl = CController(fig1.lib, enable_reset=1, u_max=fig1.scenario.u_max)
    run_step(ctrl, fig1.robot, fig1.scenario, fig1.x0, on_tick=at_reset("c", ctrl))
    (t_reset, a_c), (_, a_r) = first["c"], first["ref"]
    assert not np.allclose(a_c, fig1.lib.nominal_alpha())
    # alpha* coefficient by coefficient (the cost barely prices some combinations, which bounds
    # their precision in double), and the trajectory they encode over the rest of the step. Later
    # resets are solved at states the two loops reach 1e-9 apart, which the loops amplify.
    assert np.max(np.abs(a_c - a_r) / np.maximum(1.0, np.abs(a_r))) < 1e-5
    for t in np.linspace(t_reset, tr.t_end, 40):
        for yc, yr in zip(ref.desired(t, a_c), ref.desired(t, a_r)):   # y^d, ydot^d, yddot^d
            assert np.all(np.abs(yc - yr) <= 1e-6 * (1 + np.abs(yr)))
    n = fig1.robot.n
    assert np.max(np.abs(tr.x_end[:n] - ref_tr.x_end[:n])) < 1e-4


def test_reset_info_reports_the_solve(fig1, lib2d):
    ctrl = CController(lib2d, enable_reset=1, u_max=fig1.scenario.u_max)
    infos = []
    run_step(ctrl, fig1.robot, fig1.scenario, fig1.x0, on_tick=lambda t, x, u, info: infos.append(info))
    resets = [i for i in infos if i.reset]
    assert resets and all(i.guard == 1 and i.sqp_status == S.RESET_CONVERGED and i.sqp_iter >= 1 for i in resets)
    assert all(i.width_before <= fig1.robot.spec.omega_star for i in resets)
    target = fig1.robot.spec.reset_target
    assert all(abs(i.qcqp_w - target) < 1e-6 or i.qcqp_w > target for i in resets)
    assert all(i.sqp_status == S.RESET_NONE and i.guard == 0 for i in infos if not i.reset)
