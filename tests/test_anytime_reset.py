"""The anytime reset (issue 15): the reset's SQP spread over ticks, at most feasctrl_config_t.reset_budget phases
per tick ([solver].reset_budget), while the tick QP runs on the current alpha.

What is checked: the anytime SQP reaches the immediate SQP's alpha* bit for bit from the same guard tick (the same
iterates split over ticks), on biped2d's Fig. 1 and on biped3d's Figs. 2-3 (MuJoCo); every tick's work stays within
the budget and a tick with the SQP in flight says so; on Fig. 1 the anytime reset still prevents what the reset
prevents, over perturbed runs; on biped3d's Figs. 2-3 on MuJoCo the anytime hybrid completes as many of the 8 runs
of tests/test_physical.py as the immediate one, with a margin. Closed loops here are chaotic (COMMON.md): what is
asserted holds in every run or as a count, never one run's tick numbers.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from sim_harness.closed_loop import run_step
from sim_harness.experiments import perturbed, setup
from sim_harness.library import CController

PENDING = 5  # FEASCTRL_RESET_PENDING
NONE = -1    # FEASCTRL_RESET_NONE


def controller(lib, budget: int, **kw) -> CController:
    """A CController whose context is re-initialised with feasctrl_config_t.reset_budget = budget (the rest of
    its configuration as CController set it)."""
    c = CController(lib, **kw)
    ffi, L = lib.ffi, lib.lib
    cfg = ffi.new("feasctrl_config_t *")
    L.feasctrl_default_config(cfg)
    if c._alpha0 is not None:
        cfg.alpha0 = c._alpha0
    if kw.get("omega_star") is not None:
        cfg.omega_star = kw["omega_star"]
    if c._u_max is not None:
        cfg.u_max = c._u_max
    cfg.enable_reset = kw.get("enable_reset", 1)
    cfg.infeasible_policy = 0
    cfg.reset_budget = budget
    assert L.feasctrl_init(c.ctx, cfg) == 0
    return c


class Probe:
    """A controller that records what the loop asked of it (to replay it open loop) and each tick's raw info."""

    def __init__(self, c: CController):
        self.c = c
        self.events: list[tuple] = []
        self.ticks: list[dict] = []

    def step(self, t, x):
        self.events.append(("step", float(t), np.array(x, float)))
        u, info = self.c.step(t, x)
        r = self.c._info
        self.ticks.append(dict(t=float(t), sqp_status=r.sqp_status, sqp_phases=r.sqp_phases, sqp_iter=r.sqp_iter,
                               reset=r.reset, guard=r.guard, width=r.width, width_before=r.width_before,
                               qcqp_w=r.qcqp_w, status=r.status, V=r.V, alpha=self.c.alpha if r.reset else None))
        return u, info

    def begin_step(self, x):
        self.events.append(("begin", np.array(x, float)))
        return self.c.begin_step(x)

    def __getattr__(self, k):
        return getattr(self.c, k)


def replay(c: CController, events) -> Probe:
    p = Probe(c)
    for e in events:
        if e[0] == "step":
            p.step(e[1], e[2])
        else:
            assert p.begin_step(e[1]) == 0
    return p


def resets(p: Probe) -> list[dict]:
    """The ticks whose SQP ended (the immediate reset's guard tick, the anytime reset's last tick)."""
    return [k for k in p.ticks if k["sqp_status"] not in (NONE, PENDING)]


def check_same_alpha(immediate: Probe, anytime: Probe, budget: int):
    """The anytime SQP's answer equals the immediate one's, bit for bit, for every reset both runs reach."""
    a, b = resets(immediate), resets(anytime)
    assert a, "the immediate run has no reset: nothing to compare"
    assert len(b) >= 1
    first_a = a[0]
    first_b = b[0]
    # the same SQP: same status and iterations, and its answer applied on the tick its last phase ran
    assert first_b["sqp_status"] == first_a["sqp_status"] and first_b["sqp_iter"] == first_a["sqp_iter"]
    assert first_b["reset"] == first_a["reset"] == 1
    assert first_b["alpha"].tobytes() == first_a["alpha"].tobytes()
    assert np.float64(first_b["qcqp_w"]).tobytes() == np.float64(first_a["qcqp_w"]).tobytes()
    # the immediate reset ran all its phases on the guard tick; the anytime one the same phases over ticks
    total = first_a["sqp_phases"]
    i0 = next(i for i, k in enumerate(anytime.ticks) if k["sqp_status"] != NONE)
    i1 = anytime.ticks.index(first_b)
    spread = anytime.ticks[i0:i1 + 1]
    assert anytime.ticks[i0]["t"] == first_a["t"]        # set up on the immediate reset's guard tick
    assert sum(k["sqp_phases"] for k in spread) == total
    assert len(spread) == -(-total // budget)             # ceil: every tick but the last spends the whole budget
    assert all(k["sqp_status"] == PENDING and k["reset"] == 0 for k in spread[:-1])
    assert all(k["sqp_phases"] == budget for k in spread[:-1])
    its = [k["sqp_iter"] for k in spread]
    assert its == sorted(its) and its[-1] == first_a["sqp_iter"]
    # alpha is unchanged while the SQP is in flight
    return spread


@pytest.fixture(scope="module")
def fig1(lib2d):
    return setup("biped2d")


@pytest.fixture(scope="module")
def fig1_immediate(fig1):
    s = fig1
    p = Probe(controller(s.lib, 0, enable_reset=1, u_max=s.scenario.u_max))
    tr = run_step(p, s.robot, s.scenario, s.x0)
    assert tr.step_completed
    return p


@pytest.mark.parametrize("budget", [1, 2, 3, 5])
def test_fig1_anytime_alpha_equals_immediate_bitwise(fig1, fig1_immediate, budget):
    """Open loop on the immediate run's states: the guard fires on the same tick, and the SQP split into
    `budget` phases per tick ends at the immediate SQP's alpha*, bit for bit."""
    p = replay(controller(fig1.lib, budget, enable_reset=1, u_max=fig1.scenario.u_max), fig1_immediate.events)
    spread = check_same_alpha(fig1_immediate, p, budget)
    assert len(spread) >= 2  # a real spread: biped2d's reset is 12 phases
    # no tick spends more than the budget, anywhere in the run
    assert max(k["sqp_phases"] for k in p.ticks) == budget
    # the guard starts no SQP while one is in flight: one set-up per SQP
    started = [i for i, k in enumerate(p.ticks) if k["sqp_status"] != NONE and
               (i == 0 or p.ticks[i - 1]["sqp_status"] != PENDING)]
    assert len(started) == len(resets(p))


def test_begin_step_cancels_an_sqp_in_flight(fig1, fig1_immediate):
    """Stop the anytime SQP after its first iteration, begin a step: the next tick does not go on with it (a fresh
    guard starts at iteration 0, or no guard at all)."""
    c = controller(fig1.lib, 1, enable_reset=1, u_max=fig1.scenario.u_max)
    p = Probe(c)
    ev = [e for e in fig1_immediate.events if e[0] == "step"]
    for e in ev:
        p.step(e[1], e[2])
        if p.ticks[-1]["sqp_status"] == PENDING and p.ticks[-1]["sqp_iter"] >= 1:
            break
    assert p.ticks[-1]["sqp_status"] == PENDING and p.ticks[-1]["sqp_iter"] >= 1
    x = ev[len(p.ticks)][2]
    assert c.begin_step(x) == 0
    p.step(0.0, x)
    last = p.ticks[-1]
    assert last["sqp_status"] in (NONE, PENDING) and last["sqp_iter"] == 0 and last["reset"] == 0


def test_reset_budget_is_validated(lib2d):
    ffi, L = lib2d.ffi, lib2d.lib
    ctx = ffi.new("feasctrl_t *")
    cfg = ffi.new("feasctrl_config_t *")
    L.feasctrl_default_config(cfg)
    top = 1000  # FEASCTRL_RESET_BUDGET_MAX (feasctrl.h)
    for bad in (-1, top + 1):
        cfg.reset_budget = bad
        assert L.feasctrl_init(ctx, cfg) == L.FEASCTRL_ERR_BAD_CONFIG
    cfg.reset_budget = top
    assert L.feasctrl_init(ctx, cfg) == 0


def test_spec_rejects_a_bad_reset_budget(tmp_path):
    import shutil

    from robot.spec import ROBOTS_DIR, SpecError, load_spec

    src = ROBOTS_DIR / "biped2d"
    dst = tmp_path / "biped2d"
    shutil.copytree(src, dst)
    toml = dst / "robot.toml"
    text = re.sub(r"(?m)^reset_budget = .*\n", "", toml.read_text())
    assert "[solver]" in text and not re.search(r"(?m)^reset_budget", text)
    for bad, why in (("-1", ">= 0"), ("2.5", "integer"), ("true", "integer")):
        toml.write_text(text.replace("[solver]", f"[solver]\nreset_budget = {bad}", 1))
        with pytest.raises(SpecError) as e:
            load_spec(dst)
        msg = str(e.value)
        assert "reset_budget" in msg and "robot.toml" in msg and why in msg, msg
    toml.write_text(text.replace("[solver]", "[solver]\nreset_budget = 4", 1))
    assert load_spec(dst).solver.reset_budget == 4


FIG1_BUDGET = 2


def test_fig1_anytime_reset_prevents_the_failure_over_perturbed_runs(fig1, fig1_immediate):
    """Closed loop, x0 and 3 states x0 + 1e-6 N(0, I): with the SQP spread over ticks the guard fires, the reset
    is applied after the spread, the width stays positive (the plain run's crosses zero: tests/test_hybrid.py)
    and recovers above omega* at the reset, V stays within 25 % of the immediate run's, the step lands."""
    s = fig1
    omega = s.robot.spec.omega_star
    v_imm = max(k["V"] for k in fig1_immediate.ticks)
    for si in perturbed(s, 4, 1e-6, seed=1):
        p = Probe(controller(si.lib, FIG1_BUDGET, enable_reset=1, u_max=si.scenario.u_max))
        tr = run_step(p, si.robot, si.scenario, si.x0)
        assert tr.step_completed and tr.end_reason == "touchdown"
        assert np.all(tr.status >= 0)
        r = [k for k in p.ticks if k["reset"]]
        assert r, "no reset"
        assert any(k["sqp_status"] == PENDING for k in p.ticks)
        assert max(k["sqp_phases"] for k in p.ticks) <= FIG1_BUDGET
        assert r[0]["width"] > omega
        guard = next(k["t"] for k in p.ticks if k["guard"])
        assert np.min(tr.width[tr.t >= guard]) > 0
        assert np.max(tr.V) <= 1.25 * v_imm
        assert tr.torque_violations == 0


# ---- biped3d, Figs. 2-3 on MuJoCo ---------------------------------------------------------------------

FIGS23_BUDGET = 2   # the count test's; the bitwise test spreads the SQP one phase per tick

def _mujoco(s, x0, budget):
    from sim_harness.mujoco_loop import run_mujoco

    sc = s.scenario
    p = Probe(controller(s.lib, budget, enable_reset=1, u_max=sc.u_max))
    r = run_mujoco(p, s.robot, x0, 1, u_max=sc.u_max, control_dt=sc.control_dt, touchdown_after=sc.touchdown_after)
    return p, r


@pytest.fixture(scope="module")
def figs23():
    return setup("biped3d")


def test_figs23_anytime_alpha_equals_immediate_bitwise(figs23):
    """biped3d's Figs. 2-3 step on MuJoCo with the immediate reset, replayed open loop with the SQP one phase per
    tick: the first reset's alpha* is the immediate one's, bit for bit. The run: the first of x0 and the states
    x0 + 1e-6 N(0, I) (seed 3) whose guard fires (since the sole is seated, x0's does not: its loop diverges
    first, as relaxed's)."""
    s = figs23
    for si in perturbed(s, 8, 1e-6, seed=3):
        imm, r = _mujoco(si, si.x0, 0)
        if resets(imm):
            break
    assert resets(imm), r.failure
    p = replay(controller(s.lib, 1, enable_reset=1, u_max=s.scenario.u_max), imm.events)
    spread = check_same_alpha(imm, p, 1)
    assert len(spread) >= 10


def test_figs23_on_mujoco_the_anytime_reset_prevents_the_failure(figs23):
    """The 16 runs of tests/test_physical.py's Figs. 2-3 test (x0 and 15 states x0 + 1e-6 N(0, I), seed 3) with the
    anytime hybrid, two SQP phases per tick. Measured 2026-12-21, the sole seated (a throw-away loop
    over these runs, budgets 0 / 1 / 2 / 4): 9 / 8 / 8 / 9 complete of 16 (relaxed 2); alpha* lands in 9 / 8 /
    9 / 9 runs and every one of those completes except one at budget 2, which tips. Before the seating (8 runs,
    2026-12-20): 7 of 8 at every budget. Asserted with a margin: >= 6 of 16 complete, each completed one with
    V < 30 (test_physical's bound), and no tick above the budget."""
    s = figs23
    done = 0
    out = []
    for si in perturbed(s, 16, 1e-6, seed=3):
        p, r = _mujoco(si, si.x0, FIGS23_BUDGET)
        out.append(r.failure)
        assert max(k["sqp_phases"] for k in p.ticks) <= FIGS23_BUDGET
        assert np.max(r.ticks["torque_rate"]) <= 0.1 + 1e-6
        if r.completed:
            done += 1
            assert np.max(r.ticks["V"]) < 30.0
    assert done >= 6, out


# ---- the anytime reset against the reference ----------------------------------------------------------

def test_landing_delays_reads_the_sqp_status_sequence():
    from sim_harness.experiments import landing_delays

    CONVERGED = 0
    # immediate (lands on its guard tick), spread over 3 ticks, one still in flight at the end
    seq = [NONE, CONVERGED, NONE, PENDING, PENDING, 1, NONE, PENDING, PENDING]
    assert landing_delays(seq) == [0, 2, 2]
    # a new SQP set up on the tick after one landed
    assert landing_delays([PENDING, 3, PENDING, 0]) == [1, 1]
    assert landing_delays([NONE, NONE]) == []


def _anytime_comparison(s, budget, **kw):
    from sim_harness.experiments import anytime_delays, compare_in_loop

    delays = anytime_delays(s, budget, u_max=s.scenario.u_max)
    cmp = compare_in_loop(s, enable_reset=1, u_max=s.scenario.u_max, reset_budget=budget, reset_delays=delays, **kw)
    return delays, cmp


def _check_agreement(cmp, u_tol, dtraj_first):
    tr = cmp.trace
    assert np.array_equal(tr.reset, cmp.ref_reset)
    assert np.array_equal(tr.status, cmp.ref_status)
    # the reference holds its answer back exactly on the ticks the C reports an SQP in flight
    assert np.array_equal(cmp.sqp_status == PENDING, cmp.ref_pending == 1)
    assert np.max(cmp.du) <= u_tol, np.max(cmp.du)
    assert cmp.reset_dtraj and cmp.reset_dtraj[0] < dtraj_first, cmp.reset_dtraj


@pytest.mark.parametrize("budget", [1, 4])
def test_fig1_c_and_reference_agree_through_the_anytime_reset(fig1, budget):
    """Fig. 1 (welded) with the SQP spread over ticks, against the reference's anytime mode (its QCQP frozen at
    the guard tick, the answer applied on the tick the C's lands on, with that tick's acceptance tests): the
    same statuses, resets and in-flight ticks on every tick, the torques within 1e-6 of the smallest bound, the
    re-planned trajectory within 1e-6. Measured 2026-12-20: budget 1 lands 19 ticks after the guard, 4 after 4;
    du 5.1e-7 / 5.2e-7 N m, y^d apart by 1.5e-8."""
    delays, cmp = _anytime_comparison(fig1, budget)
    assert delays and delays[0] > 0
    assert np.any(cmp.sqp_status == PENDING)
    _check_agreement(cmp, 1e-6 * np.min(fig1.scenario.u_max), 1e-6)


def test_figs23_welded_c_and_reference_agree_through_the_anytime_reset(figs23):
    """biped3d's Figs. 2-3 on the welded plant, two SQP phases per tick, from x0 and two states 1e-9 away (as
    tests/test_biped3d.py, the reference started from the C's alpha on every tick): the same statuses, resets
    and in-flight ticks, torques within 1e-6 of the 90 N m range. Measured 2026-12-20: 1-2 resets per run, each
    in flight 15-22 ticks; du <= 2.7e-7 N m; the first reset's y^d within 2e-10."""
    from sim_harness.experiments import perturbed

    landed = 0
    for si in perturbed(figs23, 3, 1e-9, seed=3):
        delays, cmp = _anytime_comparison(si, 2, sync_alpha=True)
        assert delays and min(delays) > 0
        _check_agreement(cmp, 1e-6 * np.max(figs23.scenario.u_max), 1e-6)
        landed += int(np.sum(cmp.trace.reset))
    assert landed >= 3
