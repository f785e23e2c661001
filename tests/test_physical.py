"""The feasibility controller on the physical plant (MuJoCo) and the welded one.

* Where the torque and contact rows alone cap the width below the reset's
  target (their margin is the state's: alpha moves only the CLF row), the
  guard fires but no SQP is run: status 6, sqp_status NONE, alpha kept. The
  cap is checked independently (HiGHS on the reference's rows, CLF row left
  out). Before, every such reset ran the SQP to an infeasible first
  subproblem (sqp_status 3), which is what "every hybrid reset failed" on
  MuJoCo was.
* biped2d_flat on MuJoCo: the 25 N m step completes with every controller and
  a short flat walk with relaxed and hybrid (with the torque-rate term on,
  lambda 1e4, the step diverged at 0.171 s and the walk stopped after 4 steps).
* The guard tick's reproducibility under 1e-6 perturbations of the initial
  state (issue 13: the same tick within 5 ms): Fig. 1 on the welded plant,
  yes; biped3d's Figs. 2-3 on MuJoCo, yes, with its setting (the soft CLF row
  and the feedback target: the first reset at 0.152 s in 32 of 32 runs; here 8,
  and tests/test_clf_feedback.py on both plants); biped2d_flat's welded step
  (the hard row), NOT reached, a strict xfail: resets at 0.029, 0.127, 0.144 s
  and none, one-tick width dips in a chattering closed loop (docs/mujoco.md,
  "The physical plant").
* biped3d's Figs. 2-3 on MuJoCo over 8 runs 1e-6 apart: naive diverges (tracking,
  V) in all but lands physically, relaxed and hybrid complete all, hybrid with
  V 7x and tracking 2x lower.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim_harness.closed_loop import run_step
from sim_harness.experiments import setup
from sim_harness.library import CController
from sim_harness.mujoco_loop import run_mujoco
from sim_harness.reference import ReferenceController, width_of
from sim_harness.walk_demo import Gait

RESET_NONE = -1
WARN_RESET_FAILED = 6
WARN_QP_INFEASIBLE = 1


@pytest.fixture(scope="module")
def flat():
    return setup("biped2d_flat")


def test_reset_skipped_where_the_contact_rows_cap_the_width():
    s = setup("biped3d")
    sc = s.scenario
    omega = 0.3                                   # above the MuJoCo step's contact cap (~0.27-0.32)
    ctrl = CController(s.lib, enable_reset=1, u_max=sc.u_max, omega_star=omega)
    ref = ReferenceController(s.robot, u_max=sc.u_max, omega_star=omega)
    guards = []

    def tick(t, x, u, info):
        if info.guard and len(guards) < 40:
            guards.append((t, np.array(x), ctrl.alpha.copy(), info))

    run_mujoco(ctrl, s.robot, s.x0, 1, u_max=sc.u_max, control_dt=sc.control_dt,
               touchdown_after=sc.touchdown_after, on_tick=tick, t_max=0.45)
    assert len(guards) >= 10
    skipped = 0
    for t, x, alpha, info in guards:
        ref.alpha = alpha
        A, b, d = ref.constraint_rows(t, x)
        As, bs = ref.width_rows(A, b, d)
        w_in = width_of(As[1:], bs[1:])
        assert info.width_before <= omega
        if info.sqp_status == RESET_NONE:
            skipped += 1
            assert w_in <= ref.omega_target + 1e-9, (t, w_in)
            assert info.reset == 0
            # status 6, unless the tick's QP had to relax its CLF row (status 1 outranks it): the set is
            # empty, or (19) is empty within the slew-rate rows, which the width does not count
            assert info.status == WARN_RESET_FAILED or (info.status == WARN_QP_INFEASIBLE and info.qp_relaxed >= 1)
        else:
            assert w_in > ref.omega_target - 1e-9, (t, w_in)
    assert skipped >= 10


def test_biped2d_flat_step_and_walk_on_mujoco(flat):
    s, sc = flat, flat.scenario
    for policy, er in (("naive", 0), ("relaxed", 0), ("relaxed", 1)):
        ctrl = CController(s.lib, enable_reset=er, u_max=sc.u_max, infeasible_policy=policy)
        r = run_mujoco(ctrl, s.robot, s.x0, 1, u_max=sc.u_max, control_dt=sc.control_dt,
                       touchdown_after=sc.touchdown_after)
        assert r.completed, (policy, er, r.failure, r.t_failure, r.detail)
    g = Gait(s)
    for er in (0, 1):
        ctrl = CController(s.lib, alpha0=g.alpha, enable_reset=er, u_max=g.u_max)
        r = run_mujoco(ctrl, s.robot, g.x0, 6, u_max=g.u_max, control_dt=sc.control_dt,
                       touchdown_after=sc.touchdown_after)
        assert r.completed, (er, r.steps_completed, r.failure, r.detail)


def first_reset_times(s, runs: int, seed: int) -> list[float]:
    """The first reset's time of the welded hybrid step from x0, then from x0 + 1e-6 noise (runs - 1 times)."""
    rng = np.random.default_rng(seed)
    first = []
    for k in range(runs):
        x0 = np.array(s.x0) + (0.0 if k == 0 else 1e-6 * rng.standard_normal(len(s.x0)))
        ctrl = CController(s.lib, enable_reset=1, u_max=s.scenario.u_max)
        resets = []
        run_step(ctrl, s.robot, s.scenario, x0,
                 on_tick=lambda t, x, u, info: resets.append(t) if info.reset else None)
        assert resets, k
        first.append(resets[0])
    return first


# Until its slew-rate rows (2026-12-18) the guard event was a one-tick dip of a chattering loop, moved by 0.1 s or
# removed by 1e-6 perturbations (docs/mujoco.md, "The physical plant (MuJoCo)"). Re-measured 2026-12-21 on main
# from x0: the guard fires once, at 0.207 s, on the one-tick dip to 0.013 of tests/test_width_continuity.py
# (the CLF row's swing-sole-pitch part crossing zero), and its SQP stops at its iteration cap (sqp_status 1,
# 15 iterations): no reset, so no first reset to compare.
@pytest.mark.xfail(strict=True, reason="no reset on the welded 25 N m step: its one guard (0.207 s, a one-tick "
                   "dip of the width) ends with the SQP at its iteration cap")
def test_welded_biped2d_flat_guard_tick_is_reproducible(flat):
    first = first_reset_times(flat, runs=4, seed=7)
    assert max(first) - min(first) <= 0.005 + 1e-9, first


def test_figs23_step_on_mujoco_naive_diverges_and_the_reset_beats_relaxed():
    """biped3d's Figs. 2-3 step (90 N m, the swing ankle 10 N m) on MuJoCo with the robot's setting (the soft CLF
    row and the feedback target, torque_rate_weight 1e2), from x0 and 7 states x0 + 1e-6 N(0, I) (seed 3):
    - with the tracking bound (|y - y^d| > 0.2 is `diverged`): naive diverges in every run; relaxed and hybrid
      complete every run; the reset fires in every hybrid run, the first on the same tick (within 5 ms);
    - where the reset fires hybrid is better in every run: V max under a third of relaxed's, tracking peak and
      rms lower; neither has a tick at the slew-rate limit;
    - judged physically (count_diverged=False: only a fall, a tipped or slipped sole ends a run) naive lands too:
      its failure is tracking (the peak just above the bound, before the touchdown) and V, not a fall.
    So relaxed does not fail here; hybrid is measurably better (issue 13's fallback). Measured 2026-12-21 on 32
    runs (`python -m sim_harness.figs23_study --runs 32 [--physical]`): naive diverged 32 (at 0.524-0.529 s, peak
    0.201-0.204), physically lands 32 (peak 0.208-0.209, V max 794-850, 12 % of ticks at the slew limit);
    relaxed completes 32 (V max 9.95, peak 0.189, rms 0.086); hybrid 32, the first reset at 0.152 s in all 32
    (V max 1.35, peak 0.100, rms 0.038). With the hard row (before 2026-12-21's setting) the loop was chaotic:
    the first reset anywhere in 0.24-0.49 s, 12 of 32 runs with none, naive slipping or tipping."""
    from sim_harness.experiments import perturbed
    from sim_harness.figs23_study import run_one

    s = setup("biped3d")
    first = []
    for k, si in enumerate(perturbed(s, 8, 1e-6, seed=3)):
        naive, relaxed, hybrid = (run_one(si, name, physical=False) for name in ("naive", "relaxed", "hybrid"))
        assert naive["failure"] == "diverged", (k, naive)
        assert relaxed["failure"] is None and hybrid["failure"] is None, (k, relaxed, hybrid)
        assert hybrid["resets"] >= 1, (k, hybrid)
        first.append(hybrid["first_reset"])
        assert 3 * hybrid["max_V"] < relaxed["max_V"], (k, hybrid["max_V"], relaxed["max_V"])
        assert hybrid["max_tracking"] < relaxed["max_tracking"] and hybrid["rms_tracking"] < relaxed["rms_tracking"]
        assert relaxed["at_rate_limit"] == 0 and hybrid["at_rate_limit"] == 0, (relaxed, hybrid)
        landed = run_one(si, "naive", physical=True)
        assert landed["failure"] is None and landed["touchdown"] is not None, (k, landed)
        assert landed["max_tracking"] > 0.2 and landed["max_V"] > 50 * hybrid["max_V"], (k, landed)
    assert max(first) - min(first) <= 0.005 + 1e-9, first


def test_welded_fig1_guard_tick_is_reproducible():
    """Fig. 1 (biped2d, welded): the width falls smoothly to omega*, so the guard tick survives 1e-6
    perturbations of the initial state (measured: 0.194 s in 4 of 4 runs; the test runs 3)."""
    first = first_reset_times(setup("biped2d"), runs=3, seed=3)
    assert max(first) - min(first) <= 0.005 + 1e-9, first
