"""The rate guard ([feasibility].rate_guard_until, rate_guard_omega; c_runtime/src/rate_guard.c): the spec's
fields, the C rate-aware width against the Python prototype's (sim_harness/rate_guard_study.py), and the C
rate-guard reset's answers checked by the width LP (HiGHS) on the rate-tightened rows at alpha*, on
biped2d_flat, whose spec turns the guard on (codegen/robots/biped2d_flat/robot.toml: the measurements)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from robot.spec import SpecError, load_spec
from sim_harness.experiments import Setup, setup
from sim_harness.library import CController
from sim_harness.mujoco_loop import PushSpec, run_mujoco
from sim_harness.rate_guard_study import MujocoReference
from sim_harness.reference import reset_target
from sim_harness.walk_demo import Gait

from feasctrl_tools.capi import public_header

from conftest import robot_variant

ROBOT = "biped2d_flat"
OMEGA_R = 0.3
UNTIL = 0.03
S = public_header().codes   # feasctrl.h's status codes by name
WARNED = (S.WARN_RESET_FAILED, S.WARN_QP_INFEASIBLE)   # status 6, or status 1, which outranks it


def _spec_with(tmp_path, extra: str, name: str = "rg_spec"):
    """biped2d_flat's folder with its rate-guard fields replaced by ``extra``."""
    def edit(toml):
        toml = re.sub(r"(?m)^rate_guard_(until|omega) = .*\n", "", toml)
        toml, n = re.subn(r"\n\[feasibility\]\n", "\n[feasibility]\n" + extra + "\n", toml)
        assert n == 1
        return toml
    return robot_variant(tmp_path, name, edit, source=ROBOT)


def test_the_fields_are_parsed_and_off_by_default(tmp_path):
    for name in ("biped2d", "biped3d"):
        spec = load_spec(name)
        assert spec.rate_guard_until == 0.0 and spec.rate_guard_omega == spec.omega_star
    spec = load_spec(ROBOT)
    assert (spec.rate_guard_until, spec.rate_guard_omega, spec.reset_input) == (UNTIL, OMEGA_R, "free")
    s = load_spec(_spec_with(tmp_path, "rate_guard_until = 0.05\nrate_guard_omega = 0.25"))
    assert (s.rate_guard_until, s.rate_guard_omega) == (0.05, 0.25)
    s = load_spec(_spec_with(tmp_path / "b", ""))
    assert (s.rate_guard_until, s.rate_guard_omega) == (0.0, s.omega_star)


@pytest.mark.parametrize("extra, field, words", [
    ("rate_guard_until = -0.01", "[feasibility].rate_guard_until", ">= 0"),
    ('rate_guard_until = "early"', "[feasibility].rate_guard_until", "number"),
    ("rate_guard_omega = 0.0", "[feasibility].rate_guard_omega", "> 0"),
    ("rate_guard_omega = 1.5", "[feasibility].rate_guard_omega", "<= 1"),
])
def test_a_bad_value_is_refused_naming_the_file_and_field(tmp_path, extra, field, words):
    folder = _spec_with(tmp_path, extra)
    with pytest.raises(SpecError) as e:
        load_spec(folder)
    msg = str(e.value)
    assert "robot.toml" in msg and field in msg and words in msg, msg


@pytest.mark.parametrize("old, new, words", [
    ('width = "normalized"', 'width = "paper"', 'width = "normalized"'),
    ("torque_rate_max = 0.1", "torque_rate_max = 0.0", "torque_rate_max > 0"),
    ("[solver]\n", "[solver]\nreset_budget = 3\n", "reset_budget must be 0"),
])
def test_the_guard_needs_the_normalised_width_the_rate_rows_and_an_immediate_reset(tmp_path, old, new, words):
    folder = _spec_with(tmp_path, "rate_guard_until = 0.03")
    toml = (folder / "robot.toml").read_text()
    assert toml.count(old) == 1
    (folder / "robot.toml").write_text(toml.replace(old, new))
    with pytest.raises(SpecError) as e:
        load_spec(folder)
    msg = str(e.value)
    assert "robot.toml" in msg and "[feasibility].rate_guard_until" in msg and words in msg, msg


class Shadow:
    """run_mujoco's controller: the C one, recording before each tick what the Python prototype needs to
    compute the same tick's rate-aware width (alpha, the last torque in the step's labels, the stance leg)."""

    def __init__(self, ctrl: CController, R: np.ndarray, u_max: np.ndarray, probe: bool):
        self.c, self.R, self.u_max, self.probe = ctrl, R, np.asarray(u_max, float), probe
        self.u_last, self.leg, self.ticks = None, 0, []

    def step(self, t, x):
        alpha = self.c.alpha
        rw = self.c.rate_width(t, x) if self.probe else None
        u, info = self.c.step(t, x)
        self.ticks.append(dict(t=t, x=np.array(x, float), alpha=alpha, alpha_after=self.c.alpha, leg=self.leg,
                               u_last=None if self.u_last is None else self.u_last.copy(), rate=rw, info=info))
        self.u_last = u.copy()
        return u, info

    def begin_step(self, x):
        self.leg ^= 1
        if self.u_last is not None:     # feasctrl_begin_step: the last torque relabelled, within the box
            self.u_last = np.clip(self.R @ self.u_last, -self.u_max, self.u_max)
        return self.c.begin_step(x)

    def __getattr__(self, k):
        return getattr(self.c, k)


def _walk(s: Setup, enable_reset: int, steps: int, probe: bool, push_force=(100.0, 0.0, 0.0)):
    g = Gait(s)
    ws = g.ws
    push = PushSpec(ws.push_frame, np.array(push_force), ws.push_step, 0.6, ws.push_duration)
    sh = Shadow(CController(s.lib, alpha0=g.alpha, enable_reset=enable_reset, u_max=g.u_max),
                np.asarray(s.robot.spec.walking.relabel, float), g.u_max, probe)
    run_mujoco(sh, s.robot, g.x0, steps, u_max=g.u_max, control_dt=s.scenario.control_dt,
               touchdown_after=s.scenario.touchdown_after, push=push)
    return g, sh


def _python_rate_width(py: MujocoReference, tick, alpha_key="alpha"):
    py.alpha = tick[alpha_key].copy()
    py.u_last = tick["u_last"]
    py.set_stance(tick["leg"])
    return py.rate_width(tick["t"], tick["x"], inputs=True)


def test_c_rate_aware_width_is_the_prototypes_along_a_walk():
    """feasctrl_rate_width (biped2d_flat's library, driven as relaxed: no reset, so the guard does not act) against MujocoReference.rate_width at the states of a pushed relaxed walk, every 4th tick of its
    first 3 steps; the touchdown ticks (the last torque relabelled) among them."""
    s = setup(ROBOT)
    g, sh = _walk(s, 0, 3, probe=True)
    py = MujocoReference(s.robot, alpha0=g.alpha, u_max=g.u_max, enable_reset=False)
    ticks = [tk for k, tk in enumerate(sh.ticks) if k % 4 == 0 or (tk["t"] == 0 and tk["u_last"] is not None)]
    assert np.isnan(sh.ticks[0]["rate"][0])        # the walk's first tick: no last torque, no rate rows
    checked = differs = below = 0
    for tk in ticks:
        if tk["u_last"] is None:
            continue
        w_py, cap_py = _python_rate_width(py, tk)
        w_c, cap_c = tk["rate"]
        assert abs(w_c - w_py) <= 1e-8 * max(1.0, abs(w_py)), (tk["t"], w_c, w_py)
        assert abs(cap_c - cap_py) <= 1e-8 * max(1.0, abs(cap_py)), (tk["t"], cap_c, cap_py)
        checked += 1
        differs += abs(w_c - tk["info"].width) > 1e-3     # not the plain width: the rate rows bind
        below += w_c <= OMEGA_R
    assert checked >= 100 and differs >= 10 and below >= 1, (checked, differs, below)


def test_the_build_has_the_guard():
    include = setup(ROBOT).lib.build / "include" / "feasctrl_robot.h"
    text = include.read_text()
    assert "#define FEASCTRL_RATE_GUARD_UNTIL ((feasctrl_real)0.03)" in text
    assert "#define FEASCTRL_RATE_GUARD_OMEGA ((feasctrl_real)0.3)" in text


_HYBRID_WALK: dict = {}


def _hybrid_walk():
    """The pushed hybrid walk (20 steps, or until it fails), once for the tests that read it."""
    if not _HYBRID_WALK:
        s = setup(ROBOT)
        _HYBRID_WALK["walk"] = (s, *_walk(s, 1, 20, probe=False))
    return _HYBRID_WALK["walk"]


def test_rate_guard_resets_reach_the_target_or_report_status_6():
    """On the pushed walk (20 steps, or until it fails): every tick where the rate guard fired (guard, step clock < 30 ms)
    either applied alpha* at which the width LP (HiGHS, the prototype's rows: the rate-tightened rows at
    alpha*) is above omega_r and, where the SQP converged, at the QCQP's target, with the step end moved by
    at most reset_step_end_max; or kept alpha and warned (status 6, or status 1, which outranks it)."""
    s, g, sh = _hybrid_walk()
    spec = s.robot.spec
    py = MujocoReference(s.robot, alpha0=g.alpha, u_max=g.u_max, enable_reset=False)
    target0 = OMEGA_R * spec.reset_target / spec.omega_star
    applied = refused = promised = 0
    for tk in sh.ticks:
        info = tk["info"]
        if not (info.guard and tk["t"] < UNTIL and tk["u_last"] is not None):
            continue
        w_before, cap = _python_rate_width(py, tk)
        if not w_before <= OMEGA_R + 1e-9:
            continue            # the plain guard's tick (width <= omega*), not the rate guard's
        if info.reset:
            applied += 1
            w_after, _ = _python_rate_width(py, tk, "alpha_after")
            assert py.step_end_change(tk["t"], tk["alpha_after"]) <= spec.reset_step_end_max + 1e-12
            # kept only where it widened the rate-aware set; short of omega_r only with the warning
            assert w_after > w_before, (tk["t"], w_before, w_after)
            if w_after > OMEGA_R:
                promised += 1
                if info.sqp_status == S.RESET_CONVERGED:     # converged: the QCQP's target, whose w bounds the width from below
                    assert w_after >= reset_target(OMEGA_R, target0, cap, True) - 1e-6, (tk["t"], w_after)
            else:
                assert info.status in WARNED, (tk["t"], info.status)
        else:
            refused += 1
            assert info.status in WARNED, (tk["t"], info.status)
            assert np.array_equal(tk["alpha_after"], tk["alpha"])
    assert promised >= 2 and refused >= 2, (applied, promised, refused)


def test_the_rate_guard_keeps_the_pushed_walk_standing():
    """Issue 13's walking claim, judged physically: the 20-step walk with 100 N along x at phase 0.6 of the push
    step, from keep_study's first 6 states (x0, then x0 + 1e-6 N(0, I), seed 0), run until it falls, tips or
    slips (run_mujoco's count_diverged=False: the tracking bound does not end it). Relaxed falls, tips or
    slips in most runs, hybrid (the rate guard) in at most one, and walks more steps. Measured 2026-12-21,
    the sole seated (`python -m sim_harness.keep_study biped2d relaxed|hybrid --runs 16 --experiments push
    --push-force 100 0 0 --push-phase 0.6 --physical`): relaxed fell 3, tipped 2 and stopped at t_max (no
    touchdown) 3 of 16 (207 steps), hybrid completed 16 of 16 (320); of these 6 runs relaxed tipped 1, fell 2
    and stopped at t_max 1 (64 steps), hybrid none (120). Before the seating: relaxed 190 steps, hybrid 305."""
    from sim_harness.touchdown_study import phase06_push
    s = setup(ROBOT)
    g = Gait(s)
    rng = np.random.default_rng(0)
    x0s = [g.x0] + [g.x0 + 1e-6 * rng.standard_normal(len(g.x0)) for _ in range(5)]
    physical = ("fell", "tipped", "slipped")
    out = {}
    for label, er in (("relaxed", 0), ("hybrid", 1)):
        runs = [run_mujoco(CController(s.lib, alpha0=g.alpha, enable_reset=er, u_max=g.u_max), s.robot, x0,
                           g.ws.steps, u_max=g.u_max, control_dt=s.scenario.control_dt,
                           touchdown_after=s.scenario.touchdown_after, push=phase06_push(g.ws), count_diverged=False)
                for x0 in x0s]
        out[label] = ([r.failure for r in runs], sum(r.steps_completed for r in runs))
    assert sum(f is not None for f in out["relaxed"][0]) >= 3, out
    assert sum(f in physical for f in out["relaxed"][0]) >= 2, out
    assert sum(f is not None for f in out["hybrid"][0]) <= 1, out
    assert out["hybrid"][1] >= out["relaxed"][1] + 30, out


def test_clf_row_stays_exact_after_every_rate_guard_reset():
    """What the reset does promise: after each applied reset in a step's first 30 ms on the pushed walk, the tick QP
    keeps the CLF row exact (qp_relaxed 0) on every one of the next 50 ticks, so the model's V decreases at the RES-CLF
    rate on each of them. V still rises (the strict xfail below): MuJoCo's V-rate is not the model's in a step's first
    15 ms (the trailing sole still loaded), for relaxed as much (docs/mujoco.md, 'Why V rises after the rate guard's
    resets')."""
    _, _, sh = _hybrid_walk()
    ks = [k for k, tk in enumerate(sh.ticks) if tk["info"].reset and tk["t"] < UNTIL and k + 50 < len(sh.ticks)]
    if len(ks) < 2:
        raise RuntimeError(f"{len(ks)} rate-guard resets on the pushed walk: the test needs two or more")
    relaxed = [(sh.ticks[k]["t"], sum(tk["info"].qp_relaxed for tk in sh.ticks[k + 1:k + 51])) for k in ks]
    assert all(n == 0 for _, n in relaxed), relaxed


@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="V rises after the rate guard's resets (27 of 27 measured on biped2d_flat's flat and pushed "
                          "walks, median x2.6-6.1 over 50 ms), with the CLF row exact: the plant's V-rate departs from "
                          "the model's in a step's first 15 ms, for relaxed too: docs/mujoco.md, 'Why V rises after "
                          "the rate guard's resets'")
def test_v_decreases_on_average_after_every_rate_guard_reset():
    """Issue 13's 'V decreases on average after every reset', for the rate guard's resets on the pushed walk:
    V's mean over the 50 ticks (ms) after each applied reset in a step's first 30 ms below its value at the
    reset's tick. Not met (a strict xfail, so that a rate guard that meets it is noticed); fewer than two such
    resets is a broken set-up, not the expected failure."""
    _, _, sh = _hybrid_walk()
    ks = [k for k, tk in enumerate(sh.ticks) if tk["info"].reset and tk["t"] < UNTIL and k + 50 < len(sh.ticks)]
    if len(ks) < 2:
        raise RuntimeError(f"{len(ks)} rate-guard resets on the pushed walk: the test needs two or more")
    V = np.array([tk["info"].V for tk in sh.ticks])
    rising = [(sh.ticks[k]["t"], V[k], V[k + 1:k + 51].mean()) for k in ks if not V[k + 1:k + 51].mean() < V[k]]
    assert not rising, f"{len(rising)} of {len(ks)} resets: (t, V at the reset, mean V over 50 ms) {rising[:5]}"
