"""Issue 12's walking goal on the MuJoCo plant: the whole flat walk, the robots' own bounds, within the torque rate.

biped2d (on its footed stand-in biped2d_flat) walks its scenario's 20 steps and biped3d its 10, for the
relaxed and the hybrid controller, with the torque rate max_j |u_k - u_k-1| / u_max,j within 0.1 per tick
(the robots' slew-rate rows, [solver].torque_rate_max = 0.1), across the touchdowns too. The naive policy
(the paper's CLF-QP: it drops the input rows, the rate rows among them, when (19) is empty) is not held to
the rate. About 10 s per walk on this machine.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim_harness.experiments import setup
from sim_harness.library import CController
from sim_harness.mujoco_loop import TOUCHDOWN_DELAY, PushSpec, TouchdownRule, both_soles_at_rest, run_mujoco
from sim_harness.walk_demo import Gait

RATE = 0.1


@pytest.mark.parametrize("robot", ["biped2d_flat", "biped3d"])
@pytest.mark.parametrize("controller", ["relaxed", "hybrid"])
def test_flat_walk_on_mujoco_completes_within_the_torque_rate(robot, controller):
    s = setup(robot)
    g = Gait(s)
    assert s.robot.spec.solver.torque_rate_max == RATE
    # the slew-rate rows hold the rate; biped3d's cost term (torque_rate_weight 1e2) smooths within them
    assert s.robot.spec.solver.torque_rate_weight == {"biped2d_flat": 0.0, "biped3d": 100.0}[robot]
    steps = g.ws.steps
    assert steps == {"biped2d_flat": 20, "biped3d": 10}[robot]
    ctrl = CController(s.lib, alpha0=g.alpha, enable_reset=int(controller == "hybrid"), u_max=g.u_max,
                       infeasible_policy="relaxed")
    T = s.robot.spec.duration
    clock = []
    r = run_mujoco(ctrl, s.robot, g.x0, steps, u_max=g.u_max, control_dt=s.scenario.control_dt,
                   touchdown_after=s.scenario.touchdown_after, on_tick=lambda t, x, u, info: clock.append(t))
    assert r.failure is None and r.completed, (r.failure, r.detail, r.steps_completed)
    assert r.steps_completed == steps and len(r.touchdowns) == steps
    tk = r.ticks
    # every step of the walk was controlled (the leg swap on every other one), none cut short
    assert set(np.unique(tk["step"])) == set(range(steps))
    assert np.all(np.diff(r.touchdowns) > 0.5 * s.robot.spec.duration)
    assert np.all(tk["status"] >= 0)
    # between a touchdown and begin_step the old step's clock holds at T (no extrapolated trajectory);
    # before its touchdown a late step runs on past T as before
    clock = np.array(clock)
    td = np.array(r.touchdowns)[tk["step"]]
    waiting = tk["t"] >= td - 1e-9
    assert np.any(waiting & (tk["t_step"] > T))
    np.testing.assert_allclose(clock[waiting], np.minimum(tk["t_step"][waiting], T), atol=1e-12)
    np.testing.assert_allclose(clock[~waiting], tk["t_step"][~waiting], atol=1e-12)
    # the rate across every tick, the ticks around each touchdown included (measured: 0.100 on both robots)
    assert np.max(tk["torque_rate"]) <= RATE * (1 + 1e-9), np.max(tk["torque_rate"])
    # the rate is measured, not assumed: it is the applied torques' own difference
    du = np.max(np.abs(np.diff(tk["u"], axis=0)) / np.asarray(g.u_max, float), axis=1)
    np.testing.assert_allclose(tk["torque_rate"][1:], du, rtol=0, atol=1e-12)


@pytest.mark.parametrize("robot", ["biped2d_flat", "biped3d"])
def test_touchdown_projection_stops_the_swing_sole_and_nothing_else(robot):
    """begin_step's state on MuJoCo: the encoders' qdot projected so that the swing (trailing) sole rests on the
    stance sole's ground, with the least kinetic energy removed (M-orthogonal); positions untouched."""
    import pinocchio as pin
    s = setup(robot)
    model, n = s.robot.model, s.robot.n
    rng = np.random.default_rng(3)
    x = np.r_[Gait(s).x0[:n], rng.normal(0.0, 1.0, n)]
    xp = both_soles_at_rest(s.robot, x)
    q, qd, qp = x[:n], x[n:], xp[n:]
    np.testing.assert_array_equal(xp[:n], q)
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, model.getFrameId(s.robot.spec.walking.swing_frame),
                             pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    assert np.linalg.norm(J @ qd) > 0.1                        # the swing sole moved before
    np.testing.assert_allclose(J @ qp, 0.0, atol=1e-9)         # and rests after (planar: y, roll, yaw are 0 anyway)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    # the removed part is M-orthogonal to every velocity that keeps the sole at rest: least kinetic energy lost
    _, sv, Vt = np.linalg.svd(J)
    null = Vt[np.sum(sv > 1e-9):].T
    np.testing.assert_allclose(null.T @ M @ (qd - qp), 0.0, atol=1e-9)
    # a state already in double support is left alone
    np.testing.assert_allclose(both_soles_at_rest(s.robot, xp), xp, atol=1e-12)


def test_the_touchdown_rule_restarts_its_delay_on_a_bounce():
    """TouchdownRule on a made-up sole: nothing before ``earliest``; a toe strike at 0.400 s, no force from 0.403
    to 0.407 s (the bounce), the heel from 0.408 s. With the re-arm the delay restarts at every tick the sole
    carries no force, so the step begins 15 ms after the last of them (0.407 s: 0.422 s); without it 15 ms after
    the first contact (0.415 s); a handover begins it at once."""
    ts = np.round(np.arange(0.0, 0.5, 0.001), 6)

    def normal(t):
        if 0.2 <= t < 0.21:
            return 500.0                      # before ``earliest``: no touchdown
        return 500.0 if (0.400 <= t < 0.403 or t >= 0.408) else 0.0

    def run(rearm, handover_at=None):
        rule = TouchdownRule(earliest=0.3, delay=TOUCHDOWN_DELAY, threshold=50.0, rearm=rearm)
        landed, begun = [], []
        for t in ts:
            if rule.landed(t, normal(t)):
                landed.append(float(t))
            rule.lifted(t, normal(t))
            if rule.due(t, handed_over=handover_at is not None and t >= handover_at and rule.pending):
                begun.append(float(t))
                break
        return landed, begun

    assert run(True) == ([0.4], [0.422])      # the delay counted from the bounce's last tick (0.407 s)
    assert run(False) == ([0.4], [0.415])     # counted from the toe
    assert run(True, handover_at=0.402) == ([0.4], [0.402])


def test_a_push_walk_with_bouncing_landings_completes():
    """biped2d_flat's push walk (its scenario's 100 N on the torso in step 3), 5 steps, from x0 and 4 states
    x0 + 1e-6 N(0, I): each completes within the rate bound, and no step began before the delay. A landing after
    the push may strike toe first, leave the ground and strike again with the heel; the re-arm then waits for
    the second contact. Measured 2026-12-20 (seed 5): 2 of the 5 runs bounced (waits of 20 and 33 ms); without
    the re-arm, the 33 ms one diverged in step 5 and the other four completed (on 2026-12-18's packages the
    x0 run bounced and diverged without it). Whether a run bounces moves with rounding, so the bounce itself is
    asserted on a made-up sole above."""
    s = setup("biped2d_flat")
    g = Gait(s)
    ws = g.ws
    push = PushSpec(ws.push_frame, ws.push_force, ws.push_step, ws.push_phase, ws.push_duration)
    rng = np.random.default_rng(5)
    for k in range(5):
        x0 = g.x0 + (0.0 if k == 0 else 1e-6 * rng.standard_normal(len(g.x0)))
        ctrl = CController(s.lib, alpha0=g.alpha, enable_reset=0, u_max=g.u_max)
        r = run_mujoco(ctrl, s.robot, x0, 5, u_max=g.u_max, control_dt=s.scenario.control_dt,
                       touchdown_after=s.scenario.touchdown_after, push=push)
        assert r.completed, (k, r.failure, r.detail)
        assert np.max(r.ticks["torque_rate"]) <= RATE * (1 + 1e-9)
        begin = np.array([r.ticks["t"][np.argmax(r.ticks["step"] == j + 1)] for j in range(4)])
        waited = begin - np.array(r.touchdowns[:4])
        assert np.all(waited >= TOUCHDOWN_DELAY - 1e-9), (k, waited)
