"""sim_harness.midstep_study: the demand profile behind docs/figures.md, "Bounds reached during the step instead of at
t = 0". What docs/figures.md reads off it is asserted here on the nominal step (the relaxed C controller, the
robot's own bounds, welded): the scenarios' tight bounds are exceeded from the first tick, biped2d_flat's
stance knee is the one joint whose demand rises through the step, and biped3d's stance joints ask most at
t = 0, so a bound within the demand at t = 0 that a carrying joint crosses later does not exist there."""

from __future__ import annotations

import numpy as np
import pytest

from sim_harness.experiments import setup
from sim_harness.midstep_study import profile, with_bounds


@pytest.fixture(scope="module")
def profiles():
    return {r: (setup(r), profile(setup(r))) for r in ("biped2d_flat", "biped3d")}


def test_the_scenarios_tight_bounds_are_exceeded_from_the_first_tick(profiles):
    for s, p in profiles.values():
        u0 = np.array([row[0] for row in p["u_applied"]])
        assert p["completed"]
        assert np.any(u0 > s.scenario.u_max), (u0, s.scenario.u_max)


def test_biped2d_flat_stance_knee_demand_rises_through_the_step(profiles):
    s, p = profiles["biped2d_flat"]
    knee = np.array(p["u_applied"][1][:6])           # t = 0, 0.1, 0.2, 0.3, 0.4, T
    assert np.all(np.diff(knee[:5]) > 0), knee
    assert knee[0] < 0.1 * knee[4]                   # nearly nothing at t = 0, the most at the end


def test_biped3d_stance_joints_ask_most_at_the_start(profiles):
    s, p = profiles["biped3d"]
    u = np.array(p["u_applied"])                       # columns t = 0, 0.1, 0.2, 0.3, 0.4, T, max
    knee, hip_pitch = u[2], u[3]
    # the knee's most within the first 0.1 s, t = 0 within 5 % of it (with the hard row it was at t = 0: 166 N m;
    # with the feedback target and the rate term, 2026-12-21: 165 at t = 0, 170 at 0.1 s, max 171), half by T
    assert max(knee[0], knee[1]) >= 0.98 * knee[-1] and knee[0] >= 0.95 * knee[-1] and knee[5] < 0.5 * knee[0], knee
    assert hip_pitch[0] >= 0.98 * hip_pitch[-1], hip_pitch


def test_with_bounds_changes_only_the_scenarios_bounds(profiles):
    s, _ = profiles["biped3d"]
    um = np.arange(1.0, s.robot.n + 1)
    t = with_bounds(s, um)
    assert np.array_equal(t.scenario.u_max, um) and t.scenario.touchdown_after == s.scenario.touchdown_after
    assert t.x0 is s.x0 and t.lib is s.lib
