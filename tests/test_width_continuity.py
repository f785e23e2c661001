"""The width's continuity along closed-loop trajectories (issue 13: outside reset ticks, at most 10 % of its
median per tick), measured by sim_harness.smoothness.max_jump on the C library's width, welded plant.

Measured (python -m sim_harness.smoothness ROBOT probe, and ROBOT fig):
* Fig. 1 (biped2d, 55 N m): with the reset 6.1 % (into tick 193, the guard's neighbourhood); without it
  83 % (tick 271), after the set has emptied (0.205 s on): in the relaxed QP's regime the CLF row's normal
  in normalised torque is only 1-4 (it was 13 at 0.15 s), so its V-rate margin swings with the
  rate-limited torques.
* biped2d_flat's step (25 N m; re-measured 2026-12-21 on main, which has its slew-rate rows since
  2026-12-18; the C width and the reference's rows at each tick): no guard fires on this step
  any more, so with and without the reset the run is the same, its largest change 97 % of its 0.594 median: a one-tick dip 0.584 -> 0.013 -> 0.588 at
  0.207 s, and 14 % at 0.083 s. Both are the swing sole's pitch: it is the output the torques accelerate most
  (diag(u_max) A_io' has singular values 7642, 25.8, 22.1, ...: the light foot), so the CLF row's torque-space
  normal g is ~7642 times a's component along it. At 0.207 s that component crosses zero (|g|_1 2040 -> 43 -> 2030
  while |a| stays 4.06) and for one tick only the other outputs' authority is left; at 0.045 s and 0.083 s the
  swing ankle's torque flips by 0.1 u_max (the slew limit) and back, the light foot's pitch rate with it. A
  torque-rate term does not remove it (variants with torque_rate_weight 10, 100, 1000, 3 runs each: 74-84 %,
  31-92 %, 23-134 % without the reset). The width reports a real loss of authority; the jump is the CLF row's
  geometry and the light foot's chatter, not the LP's.
* biped3d's Figs. 2-3 (90 N m): with the hard row 8.9 % with and without the reset (the loop chaotic); with
  the robot's setting since 2026-12-21 (the soft CLF row and the feedback target) 7.2 % with the reset and
  2.1 % without it (tests/test_clf_feedback.py asserts 10 % on both plants).
The two failing cases are strict xfails below, so a fix that passes them has to turn them into tests.

The candidate w_K (smoothness.lqr_margin: the input rows' margin at the paper's explicit feedback
mu = -K eta, (22), the margin the QCQP (24) constrains) changes by 1.9 % per tick on Fig. 1 without the
reset, and 0.8-1.5 % on biped3d's welded step (but its median there is -10: the LQR torque is 11 u_max).
"""

from __future__ import annotations

import numpy as np
import pytest

from sim_harness.experiments import setup
from sim_harness.reference import ReferenceController
from sim_harness.smoothness import divergence, first_crossing, lqr_gain, max_jump, run_fig, width_parts

LIMIT = 0.10


def test_max_jump_measures_the_largest_change_outside_resets():
    t = np.arange(100)
    ramp = 1.0 - 0.002 * t                          # median 0.901, steps of 0.002
    j, k = max_jump(ramp, np.zeros(100))
    assert abs(j - 0.002 / np.median(ramp)) < 1e-12
    dip = ramp.copy()
    dip[40] = 0.2                                   # a one-tick dip: counted, both ways
    j, k = max_jump(dip, np.zeros(100))
    assert k in (40, 41) and j > 0.7
    reset = np.zeros(100, int)
    jumped = ramp.copy()
    jumped[60:] += 0.5                              # a reset's jump into tick 60: left out
    reset[60] = 1
    assert max_jump(jumped, reset)[0] < 0.003
    assert max_jump(jumped, np.zeros(100))[0] > 0.5
    bad = ramp.copy()
    bad[10] = -np.inf                               # an empty-set report of -inf is an infinite change
    assert max_jump(bad, np.zeros(100))[0] == np.inf
    assert first_crossing(t, ramp, 0.95) == 25


@pytest.fixture(scope="module")
def biped2d():
    return setup("biped2d")


@pytest.fixture(scope="module")
def flat():
    return setup("biped2d_flat")


def test_fig1_width_continuous_with_the_reset(biped2d):
    p, out = run_fig(biped2d, "welded", 1)
    assert out["completed"]
    assert len(p.summary()["resets"]) == 1
    assert max_jump(p.width, p.reset)[0] <= LIMIT


@pytest.mark.xfail(strict=True, reason="after the set empties (0.205 s) the relaxed loop's width swings by "
                   "up to 83 % of its median per tick (module docstring)")
def test_fig1_width_continuous_without_the_reset(biped2d):
    p, _ = run_fig(biped2d, "welded", 0)
    assert max_jump(p.width, p.reset)[0] <= LIMIT


@pytest.mark.xfail(strict=True, reason="the CLF row's torque-space normal loses its swing-sole-pitch part for one "
                   "tick at 0.207 s (a's component along it crosses zero): the width dips 0.584 -> 0.013 -> 0.588")
def test_biped2d_flat_step_width_continuous_without_the_reset(flat):
    p, _ = run_fig(flat, "welded", 0)
    assert max_jump(p.width, p.reset)[0] <= LIMIT


def test_lqr_gain_with_the_spec_weight_is_the_qcqps_gain(biped2d):
    """w_K's gain at [clf].lqr_r is the QCQP's K (22), so w_K is the margin the reset's QCQP constrains;
    a gentler r gives a smaller gain."""
    ref = ReferenceController(biped2d.robot)
    K = lqr_gain(ref, biped2d.robot.spec.lqr_r)
    assert np.allclose(K, ref.qcqp.K, rtol=1e-9, atol=1e-9)
    assert np.linalg.norm(lqr_gain(ref, 100.0)) < 0.5 * np.linalg.norm(K)


def test_lqr_margin_is_continuous_where_the_width_is_not(biped2d):
    """The candidate w_K on Fig. 1 without the reset: within 10 % per tick where the C width is not, and
    falling from the start as the saturated hip's demand stays above its bound (measured 1.9 %, from
    0.11 at t = 0 through 0 at 0.035 s)."""
    p, _ = run_fig(biped2d, "welded", 0, t_max=0.3)
    assert max_jump(p.wk, p.reset)[0] <= LIMIT
    assert max_jump(p.width, p.reset)[0] > LIMIT
    wk = np.array(p.wk)
    assert wk[0] > 0 and np.all(np.diff(wk[:100]) < 0)


def test_fig1_loop_does_not_amplify_a_perturbation_before_its_guard(biped2d):
    """Why Fig. 1's guard tick is reproducible: the relaxed welded loop from x0 and from x0 + 1e-6 N(0, I)
    stays within 1e-5 until its guard (0.194 s; measured: 1e-5 first at 0.195 s, when the set empties)."""
    d = divergence(biped2d, t_max=0.2)
    assert d["t_dx_above_1e-05"] is None or d["t_dx_above_1e-05"] > 0.19


def test_figs23_loop_does_not_amplify_a_perturbation():
    """biped3d's relaxed welded Figs. 2-3 step with the robot's setting (the soft CLF row and the feedback target)
    keeps x0 and x0 + 1e-6 N(0, I) within 1e-5 over the whole step (measured: never above 1e-5). With the hard
    row (before 2026-12-21) the loop, saturated from t = 0, parted by 0.1 at 0.038 s: a strict xfail here."""
    d = divergence(setup("biped3d"))
    assert d["t_dx_above_1e-05"] is None, d


def test_biped3d_width_falls_by_the_clf_row_below_the_input_rows_cap():
    """On biped3d's welded Figs. 2-3 step (relaxed, no reset) the width is at most the smaller of its two parts:
    the input rows' cap (the ZMP rows, which alpha cannot move) and the CLF and torque rows' width. For the first
    0.14 s the width is the cap, falling slowly (0.387 -> 0.367); then the CLF and torque rows close in (1.0 at
    t = 0, 0.37 at 0.16 s, 0.10 at 0.2 s) and the width follows them below omega* while the cap stays above 0.35:
    the guard fires on the CLF row, the part a reset can move. Every 20th tick of the first 0.2 s. (With the hard
    row the CLF and torque rows allowed about 1.0 throughout and the width was the cap: no reset could help.)"""
    from sim_harness.closed_loop import run_step
    from sim_harness.library import CController
    s = setup("biped3d")
    ctrl = CController(s.lib, enable_reset=0, u_max=s.scenario.u_max)
    ref = ReferenceController(s.robot, u_max=s.scenario.u_max)
    rows = []

    def tick(t, x, u, info):
        if int(round(t / s.scenario.control_dt)) % 20 == 0:
            A, b, d = ref.constraint_rows(t, x)
            rows.append((t, info.width, *width_parts(ref, A, b, d)))
    run_step(ctrl, s.robot, s.scenario, s.x0, on_tick=tick, t_max=0.2 + 1e-9)
    t, w, cap, clf = np.array(rows).T
    assert len(w) == 11
    assert np.all(w <= np.minimum(cap, clf) + 1e-6)      # the LP's invariant
    early = t <= 0.14 + 1e-9
    assert np.all(np.abs(w[early] - cap[early]) < 0.01) and np.all(np.diff(cap) < 0)
    assert np.all(np.diff(clf) < 0) and clf[0] > 0.99 and clf[-1] < s.robot.spec.omega_star
    assert np.all(np.abs(w[-2:] - clf[-2:]) < 0.01) and cap[-1] > 0.35


def test_clf_and_torque_rows_width_has_the_closed_form_that_explains_the_jumps(biped2d):
    """docs/figures.md, 'Why a few degrees move the width so much': on the CLF and torque rows alone the normalised
    width is min(1, (G + g'u0_hat + b_s) / (G + k)) (smoothness.clf_torque_width), checked against HiGHS on
    every 10th tick of Fig. 1 without the reset (measured agreement 1.6e-15 at its jumps); and at the
    largest per-tick change of that width the torque-space normal g has turned by far more than the CLF
    row's normal a (measured 30-88 degrees against 2-7 at the 40 largest jumps of 8 runs)."""
    from sim_harness.closed_loop import run_step
    from sim_harness.library import CController
    from sim_harness.reference import width_of
    from sim_harness.smoothness import clf_torque_width
    s = biped2d
    um = s.scenario.u_max
    ctrl = CController(s.lib, enable_reset=0, u_max=um)
    ref = ReferenceController(s.robot, u_max=um)
    n = s.robot.n
    rows = []

    def tick(t, x, u, info):
        ref.alpha = ctrl.alpha.copy()
        A, b, d = ref.constraint_rows(t, x)
        As, bs = ref.width_rows(A, b, d)
        closed, g, _ = clf_torque_width(ref, A, b, d)
        rows.append((closed, As[:1 + 2 * n], bs[:1 + 2 * n], g, A[0]))
    run_step(ctrl, s.robot, s.scenario, s.x0, on_tick=tick)
    checked = [abs(c - width_of(As, bs)) for c, As, bs, _, _ in rows[::10]]
    assert len(checked) > 20 and max(checked) < 1e-9
    closed = np.array([r[0] for r in rows])
    k = int(np.argmax(np.abs(np.diff(closed))))
    turn = lambda p, q: np.degrees(np.arccos(np.clip(p @ q / np.linalg.norm(p) / np.linalg.norm(q), -1, 1)))  # noqa: E731
    assert abs(closed[k + 1] - closed[k]) > 0.1
    assert turn(rows[k][3], rows[k + 1][3]) > 5 * turn(rows[k][4], rows[k + 1][4])
