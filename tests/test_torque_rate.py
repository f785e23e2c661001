"""The slew-rate rows |u_i - u_prev,i| <= r u_max,i of the tick QP ([solver].torque_rate_max; docs/feasibility.md: "No chatter"):
the C tick against the reference on pairs of ticks, where the rows hold and where they must give way."""

from __future__ import annotations

import numpy as np
import pytest

from feasctrl_tools.capi import public_header
from conftest import random_states
from sim_harness.experiments import setup
from sim_harness.library import CController
from sim_harness.reference import ReferenceController

S = public_header().codes   # feasctrl.h's status codes by name


@pytest.fixture(scope="module")
def s3d():
    return setup("biped3d")


def test_rate_rows_hold_or_give_way_as_the_reference_says(s3d):
    """Two ticks per fresh context at random states under the tight bounds (the second tick's u_prev is the
    first's torque): C and reference agree on the torque, the status and info.rate_relaxed; where the rows
    held, the torque moved by at most r u_max; where they gave way (the box and the contact rows cannot be met
    within them: 75 of the first 300 pairs of this sample), the CLF row gave way too (status 1 or 7)."""
    um = s3d.scenario.u_max
    r = s3d.robot.spec.solver.torque_rate_max
    assert r == 0.1
    pairs = random_states(s3d.robot, s3d.x0, 160, seed=5)
    relaxed = held = 0
    for k in range(0, len(pairs), 2):
        (t1, x1), (t2, x2) = pairs[k], pairs[k + 1]
        c = CController(s3d.lib, enable_reset=0, u_max=um)
        ref = ReferenceController(s3d.robot, u_max=um)
        u1, _ = c.step(t1, x1)
        ref.step(t1, x1)
        u, info = c.step(t2, x2)
        u_ref, i_ref = ref.step(t2, x2)
        assert info.rate_relaxed == ref.rate_relaxed and info.status == i_ref.status, k
        assert np.all(np.abs(u - u_ref) <= 1e-6 * um), k
        if info.rate_relaxed:
            relaxed += 1
            assert info.status in (S.WARN_QP_INFEASIBLE, S.WARN_CONTACT_RELAXED)
        elif info.status >= 0:
            held += 1
            assert np.all(np.abs(u - u1) <= r * um * (1 + 1e-9)), k
    assert relaxed >= 5 and held >= 5, (relaxed, held)
