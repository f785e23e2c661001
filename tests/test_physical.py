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
  yes; biped2d_flat's welded step and biped3d's MuJoCo step, NOT reached, strict xfails.
  Measured on the welded biped2d_flat step: resets at 0.029, 0.127, 0.144 s
  and none; on biped3d's Figs. 2-3 (welded) 0.284, none, 0.425, 0.423 s; on
  biped3d's MuJoCo tight walk one run of three resets. The events are
  one-tick width dips in a chattering closed loop (docs/mujoco.md, "The physical plant").
* What holds over perturbed runs instead (biped3d's Figs. 2-3 on MuJoCo, 8 runs
  1e-6 apart): naive fails in all, relaxed diverges in 7, hybrid completes 7.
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


@pytest.mark.xfail(strict=True, reason="the guard event is a one-tick dip of a chattering loop: 1e-6 perturbations "
                   "move it by 0.1 s or remove it (docs/mujoco.md, 'The physical plant (MuJoCo)')")
def test_welded_biped2d_flat_guard_tick_is_reproducible(flat):
    first = first_reset_times(flat, runs=4, seed=7)
    assert max(first) - min(first) <= 0.005 + 1e-9, first


def _figs23_mujoco(s, x0, policy, er):
    sc = s.scenario
    ctrl = CController(s.lib, enable_reset=er, u_max=sc.u_max, infeasible_policy=policy)
    return run_mujoco(ctrl, s.robot, x0, 1, u_max=sc.u_max, control_dt=sc.control_dt,
                      touchdown_after=sc.touchdown_after)


def test_figs23_step_on_mujoco_the_reset_prevents_the_failure():
    """biped3d's Figs. 2-3 step (90 N m, the swing ankle 10 N m) on MuJoCo, from x0 and 15 states x0 + 1e-6 N(0, I)
    (seed 3): naive (the paper's CLF-QP, u clipped) fails in every run, relaxed loses tracking (the 0.2 bound)
    in most, and every hybrid run in which the reset fires completes; the hybrid runs without a reset are
    relaxed's, tick for tick. The loop is chaotic (runs 1e-6 apart part by 1e-3 within ~25 ms, docs/figures.md),
    so one run's outcome is not a property: what is asserted is each controller's count and the per-run
    relation. Measured 2026-12-21 with the sole seated SEAT_DEPTH below the ground (`python -m
    sim_harness.figs23_study --runs 32`): naive 0 of 32, relaxed 2, hybrid 20, the reset firing in 20 runs
    and all 20 completing (max V 2.8-43.3, 13.1 or less in 19); of these 16, relaxed 2 and hybrid 9 (9 with
    a reset, V max 4.5-10.8). Before the seating (half the starts without the sole's contacts on the first
    step): 32 runs, relaxed 2, hybrid 17, 16 of 16 with a reset completing."""
    from sim_harness.experiments import perturbed

    s = setup("biped3d")
    outcome = {"naive": [], "relaxed": [], "hybrid": []}
    with_reset = []
    for si in perturbed(s, 16, 1e-6, seed=3):
        naive = _figs23_mujoco(si, si.x0, "naive", 0)
        relaxed = _figs23_mujoco(si, si.x0, "relaxed", 0)
        hybrid = _figs23_mujoco(si, si.x0, "relaxed", 1)
        outcome["naive"].append(naive.failure)
        outcome["relaxed"].append(relaxed.failure)
        outcome["hybrid"].append(hybrid.failure)
        assert naive.failure in ("tipped", "slipped", "fell", "diverged"), naive.failure
        assert np.max(hybrid.ticks["torque_rate"]) <= 0.1 + 1e-6
        if not np.any(hybrid.ticks["reset"]):
            n = min(len(hybrid.ticks["u"]), len(relaxed.ticks["u"]))
            assert len(hybrid.ticks["u"]) == len(relaxed.ticks["u"]) and hybrid.failure == relaxed.failure
            np.testing.assert_array_equal(hybrid.ticks["u"][:n], relaxed.ticks["u"][:n])
        else:
            with_reset.append(hybrid.failure)
        if hybrid.completed:
            assert np.max(hybrid.ticks["V"]) < 30.0
    done = {k: sum(f is None for f in v) for k, v in outcome.items()}
    assert sum(f == "diverged" for f in outcome["relaxed"]) >= 12, outcome
    assert len(with_reset) >= 5 and all(f is None for f in with_reset), (with_reset, outcome)
    assert done["hybrid"] >= done["relaxed"] + 5, outcome


def test_figs23_step_on_mujoco_only_naive_fails_physically():
    """The same 8 runs with the tracking bound not counted (run_mujoco's count_diverged=False: only falling,
    tipping, slipping or a controller error ends a run). What "diverged" means on this step: naive slips or
    tips in every run; relaxed and hybrid land in every run, relaxed's |y - y^d| peaking above the 0.2 bound
    in most. So the reset's gain here is tracking, not the robot staying up. Measured 2026-12-21 on 32 runs,
    the sole seated (`python -m sim_harness.figs23_study --runs 32 --physical`): naive slipped 29, tipped 3;
    relaxed and hybrid landed 32 of 32, relaxed's peak tracking 0.193-0.276, root height at the end
    0.75-0.86 m (1.01 m with the robot's own bounds: both crouch)."""
    from sim_harness.experiments import perturbed
    from sim_harness.figs23_study import run_one

    s = setup("biped3d")
    rows = {"naive": [], "relaxed": [], "hybrid": []}
    for si in perturbed(s, 8, 1e-6, seed=3):
        for name in rows:
            rows[name].append(run_one(si, name, physical=True))
    physical = ("fell", "tipped", "slipped")
    assert sum(r["failure"] in physical for r in rows["naive"]) >= 7, rows["naive"]
    for name in ("relaxed", "hybrid"):
        assert sum(r["failure"] is None and r["touchdown"] is not None for r in rows[name]) >= 7, rows[name]
    assert sum(r["max_tracking"] > 0.2 for r in rows["relaxed"]) >= 5, [r["max_tracking"] for r in rows["relaxed"]]
    # where hybrid resets (elsewhere it is relaxed's loop): its tracking peak lower in every run (against the
    # y^d it re-planned), and fewer ticks at the slew-rate limit in most (the torques alone). Measured on 32
    # runs (figs23_study's "paired", the sole seated): peak 0.123 against 0.210 (median, lower in 21 of 21),
    # ticks at the limit 76 % against 92 % (lower in 21 of 21), V max 8.5 against 16.2 (lower in 19 of 21).
    ks = [k for k, h in enumerate(rows["hybrid"]) if h["resets"] > 0]
    assert len(ks) >= 3, ks
    for k in ks:
        assert rows["hybrid"][k]["max_tracking"] < rows["relaxed"][k]["max_tracking"], k
    assert sum(rows["hybrid"][k]["at_rate_limit"] < rows["relaxed"][k]["at_rate_limit"] for k in ks) > len(ks) / 2


@pytest.mark.xfail(strict=True, reason="MuJoCo's Figs. 2-3 step (swing ankle 10 N m) is chaotic before any guard: "
                   "over x0 and 7 states 1e-6 apart (2026-12-20) hybrid's first reset falls anywhere in 0.29-0.42 s, "
                   "and one run fires none and diverges with relaxed")
def test_figs23_step_on_mujoco_hybrid_lands_reproducibly():
    """With the reset the step lands with V bounded from x0 and from x0 + 1e-6 N(0, I), the guard's tick
    within 5 ms (issue 13)."""
    s = setup("biped3d")
    rng = np.random.default_rng(11)
    first = []
    for k in range(2):
        x0 = np.array(s.x0) + (0.0 if k == 0 else 1e-6 * rng.standard_normal(len(s.x0)))
        h = _figs23_mujoco(s, x0, "relaxed", 1)
        assert h.completed and int(np.sum(h.ticks["reset"])) >= 1, (k, h.failure, h.t_failure)
        assert np.max(h.ticks["V"]) < 10.0
        assert np.max(h.ticks["torque_rate"]) <= 0.1 + 1e-6
        first.append(float(h.ticks["t"][np.flatnonzero(h.ticks["reset"])[0]]))
    assert max(first) - min(first) <= 0.005 + 1e-9, first


def test_welded_fig1_guard_tick_is_reproducible():
    """Fig. 1 (biped2d, welded): the width falls smoothly to omega*, so the guard tick survives 1e-6
    perturbations of the initial state (measured: 0.194 s in 4 of 4 runs; the test runs 3)."""
    first = first_reset_times(setup("biped2d"), runs=3, seed=3)
    assert max(first) - min(first) <= 0.005 + 1e-9, first
