"""info.vdot_model and info.vdot_gap: the model's V-rate at the tick's mu, and the plant's against the last tick's
prediction (feasctrl.h; README, "Does the plant follow the model?"), on biped2d_flat's pushed walk on MuJoCo with the
rate guard's resets, checked against the reference's CLF."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_harness.experiments import setup
from sim_harness.rate_guard_study import MujocoReference
from sim_harness.touchdown_study import walk
from sim_harness.walk_demo import Gait

ROBOT = "biped2d_flat"


@pytest.fixture(scope="module")
def pushed():
    s = setup(ROBOT)
    g = Gait(s)
    return s, g, walk(s, g, g.x0, 1, 6, True)


def _comparable(prev, tk) -> bool:
    return tk["t"] - prev["t"] >= 1e-6 and not tk["info"].reset


def test_vdot_model_is_the_reference_clf_rate_at_the_ticks_mu(pushed):
    """2 eta' P_eps (F eta + G mu) from the reference's rows at every tick, to 1e-9 relative; at most -(c3/eps) V
    (to rounding) where the QP kept the CLF row exact."""
    s, g, ticks = pushed
    py = MujocoReference(s.robot, alpha0=g.alpha, u_max=g.u_max, enable_reset=False)
    FP = py.F.T @ py.P_eps + py.P_eps @ py.F
    kappa = py.qcqp.c3_over_eps     # c3 / eps
    assert kappa > 0
    worst = 0.0
    exact = 0
    for tk in ticks:
        py.alpha = tk["alpha"].copy()
        py.set_stance(tk["leg"])
        A, b, d = py.constraint_rows(tk["t"], tk["x"])
        e, mu = d["eta"], np.array(tk["info"].mu)
        want = float(e @ FP @ e + A[0] @ mu)
        worst = max(worst, abs(tk["info"].vdot_model - want) / (1 + abs(want)))
        if tk["info"].qp_relaxed == 0:
            exact += 1
            # the CLF row a'mu <= b with b = -eta' M eta, M = F'P + P F + (c3/eps) P: vdot <= -(c3/eps) V
            assert A[0] @ mu <= b[0] + 1e-9 * (1 + abs(b[0])), tk["t"]
            assert tk["info"].vdot_model <= -kappa * tk["info"].V + 1e-9 * (1 + abs(want)), tk["t"]
    assert worst <= 1e-9, worst
    assert exact > 0.9 * len(ticks)


def test_vdot_gap_is_the_measured_rate_minus_the_last_prediction(pushed):
    """On every tick after one of the same step and alpha: (V - V_last)/(t - t_last) - vdot_model_last, to rounding;
    NaN on the walk's first tick, every step's first tick and every reset tick, and only there."""
    _, _, ticks = pushed
    assert math.isnan(ticks[0]["info"].vdot_gap)
    starts = resets = checked = 0
    for prev, tk in zip(ticks[:-1], ticks[1:]):
        i = tk["info"]
        if tk["t"] < prev["t"]:
            starts += 1
        resets += i.reset
        if _comparable(prev, tk):
            want = (i.V - prev["info"].V) / (tk["t"] - prev["t"]) - prev["info"].vdot_model
            assert abs(i.vdot_gap - want) <= 1e-9 * (1 + abs(want)), tk["t"]
            checked += 1
        else:
            assert math.isnan(i.vdot_gap), (tk["t"], i.reset, i.vdot_gap)
    assert starts >= 4 and resets >= 1 and checked > 0.9 * len(ticks), (starts, resets, checked)


def test_the_gap_says_the_plant_leaves_the_model_after_touchdown(pushed):
    """What the field is for: on MuJoCo, in a step's first 15 ms (the trailing sole still loaded, which the model does
    not have) the plant's V-rate exceeds the model's by far more than after 60 ms (docs/mujoco.md, 'Why V rises after
    the rate guard's resets': medians over V 13-33 /s in the pushed walk's 0-5 and 5-15 ms windows against 0.07-0.19 /s after 60 ms, over 4 runs)."""
    _, _, ticks = pushed
    early, late = [], []
    for tk in ticks[1:]:
        i = tk["info"]
        if math.isnan(i.vdot_gap) or i.V <= 0:
            continue
        (early if tk["t"] < 0.015 else late if tk["t"] >= 0.06 else []).append(i.vdot_gap / i.V)
    assert len(early) >= 20 and len(late) >= 500, (len(early), len(late))
    assert np.median(early) > 10 * max(np.median(late), 1e-3), (np.median(early), np.median(late))


def test_vdot_is_nan_on_an_error_tick_and_after_a_new_stance(pushed):
    s, g, _ = pushed
    from sim_harness.library import CController
    c = CController(s.lib, alpha0=g.alpha, enable_reset=1, u_max=g.u_max)
    x = g.x0.copy()
    _, i0 = c.step(0.0, x)
    _, i1 = c.step(0.001, x)
    assert math.isnan(i0.vdot_gap) and math.isfinite(i1.vdot_gap) and math.isfinite(i1.vdot_model)
    bad = x.copy()
    bad[0] = np.nan
    _, ie = c.step(0.002, bad)
    assert ie.status < 0 and math.isnan(ie.vdot_model) and math.isnan(ie.vdot_gap)
    _, i2 = c.step(0.002, x)         # the error tick left the context as it was: compared with the tick at 0.001
    assert math.isfinite(i2.vdot_gap)
    assert c.set_stance(1) == 0
    _, i3 = c.step(0.003, x)
    assert math.isnan(i3.vdot_gap)


def test_touchdown_study_rows_are_the_c_fields(pushed):
    """sim_harness.touchdown_study's table (the docs' figures) computes the model's V-rate from the reference and the
    plant's from V: on the same walk they are the C's vdot_model and, one tick on, vdot_gap + the last vdot_model."""
    from sim_harness.touchdown_study import resets_early, v_rates
    s, g, ticks = pushed
    R = v_rates(s, g, ticks)
    dt = s.scenario.control_dt
    assert len(R) > 0.9 * len(ticks)
    for t, model, plant, V, relaxed, k in R:
        prev, tk = ticks[int(k)], ticks[int(k) + 1]
        assert abs(prev["info"].vdot_model - model) <= 1e-9 * (1 + abs(model)), t
        if tk["t"] - prev["t"] >= 1e-6:         # the C gap is over the ticks' own interval; the study's over dt
            c_plant = tk["info"].vdot_gap + prev["info"].vdot_model
            assert abs(c_plant * (tk["t"] - prev["t"]) / dt - plant) <= 1e-9 * (1 + abs(plant)), t
    early = resets_early(ticks, s.robot.spec.rate_guard_until)
    assert early and all(vb > 0 and va > 0 and 0 <= ex <= 50 for _, vb, va, _, ex in early), early
