"""The C tick against the reference at random states, and its QP against the KKT conditions."""

from __future__ import annotations

import numpy as np
import pytest

from feasctrl_tools.capi import public_header
from conftest import random_states
from sim_harness.library import CController
from sim_harness.reference import ReferenceController

S = public_header().codes   # feasctrl.h's status codes by name

N_STATES = 250


@pytest.fixture(scope="module")
def samples(robot2d, x0_2d):
    """250 states near the gait, plus far ones until 30 make the QP (19) infeasible."""
    near = random_states(robot2d, x0_2d, N_STATES, seed=21)
    ref = ReferenceController(robot2d)
    far = []
    for t, x in random_states(robot2d, x0_2d, 4000, seed=22, dq=1.0, dqd=8.0):
        ref.u_last = None   # each state stands alone (no slew-rate rows from the last sample's torque)
        if ref.step(t, x)[1].status == S.WARN_QP_INFEASIBLE:
            far.append((t, x))
            if len(far) == 30:
                break
    assert len(far) == 30
    return near + far


def test_c_tick_matches_reference_at_random_states(lib2d, robot2d, samples):
    ref = ReferenceController(robot2d)
    u_max = robot2d.u_max
    statuses = set()
    for t, x in samples:
        # A fresh context per state: no warm start, so each tick stands alone.
        c = CController(lib2d, enable_reset=0)
        ref.u_last = None   # the reference's too (its torque-rate term starts from the last torque)
        u, info = c.step(t, x)
        u_ref, i_ref = ref.step(t, x)
        assert info.status == i_ref.status, (t, x, info, i_ref.status)
        assert np.all(np.abs(u - u_ref) <= 1e-6 * u_max), (t, np.abs(u - u_ref))
        assert abs(info.width - i_ref.width) <= 1e-6 * max(1.0, abs(i_ref.width))
        assert np.isclose(info.V, i_ref.V, rtol=1e-9, atol=1e-12)
        statuses.add(info.status)
    # The sample covers both the QP (19) and the CLF-relaxed QP.
    assert statuses == {0, 1}, statuses


def test_qp_solution_satisfies_kkt(lib2d, robot2d, samples):
    """min mu'mu s.t. A mu <= b: mu + A' lambda / 2 = 0 up to scaling, lambda >= 0, complementarity.

    OSQP's objective is 1/2 mu'mu, so stationarity reads mu + A' lambda = 0.
    Checked on the feasible ticks (the relaxed QP has its own extra variable).
    """
    checked = 0
    for t, x in samples:
        c = CController(lib2d, enable_reset=0)
        u, info = c.step(t, x)
        if info.status != 0:
            continue
        A, b, lam = c.last_qp()
        mu = info.mu
        scale = 1.0 + np.max(np.abs(b)) + np.max(np.abs(A)) * np.max(np.abs(mu))
        assert np.all(lam >= 0)
        assert np.max(A @ mu - b) <= 1e-9 * scale                         # primal feasibility
        assert np.max(np.abs(mu + A.T @ lam)) <= 1e-8 * (1 + np.max(np.abs(A.T @ lam)))  # stationarity
        assert np.max(np.abs(lam * (A @ mu - b))) <= 1e-8 * scale * (1 + np.max(lam))  # complementarity
        assert info.qp_refined == 1
        checked += 1
    assert checked > 100


def test_torques_are_the_feedback_linearising_law(lib2d, robot2d, samples):
    """u = A_io^-1 (-b_io + mu + yddot^d), (15), with the C tick's own mu, from pin's D, h, J."""
    ref = ReferenceController(robot2d)
    for t, x in samples[:50]:
        c = CController(lib2d, enable_reset=0)
        u, info = c.step(t, x)
        if info.status < 0:
            continue
        A, b, d = ref.constraint_rows(t, x)
        u_law = d["A_io_inv"] @ (-d["b_io"] + info.mu + d["yddd"])
        assert np.allclose(np.clip(u_law, -robot2d.u_max, robot2d.u_max), u, atol=1e-8 * robot2d.u_max.max())
