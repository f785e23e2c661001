"""Issue 13 on biped2d_flat's MuJoCo push walk: hybrid completes at least as many steps as relaxed.
The push (100 N on the torso in step 3) dips the width for one tick to 0.197 (omega* 0.3) at 0.23 s of step 4;
relaxed rides through it (one relaxed tick) and walks 20/20. The paper's reset there (the QCQP (24) with
mu = -K e, reset_input "lqr") moved the step end y^d(T) by 7.8 cm (COM height) and 6.7 cm (COM x), raised V
0.65 -> 0.95, and the walk diverged 0.15 s later (3/20); the step-end acceptance test
([feasibility].reset_step_end_max = 0.02 on biped2d_flat) refuses that alpha*. biped2d_flat's reset is the
input-free one now (reset_input "free", for its rate guard: codegen/robots/biped2d_flat/robot.toml), whose
alpha* at that tick moves the step end by 2e-5 and is applied. The walk is chaotic: from x0 + 1e-9 N(0, I)
(3 runs) relaxed walked 20/20, 7/20 and 20/20, and one of them had no guard tick at all (min width 0.416). So
the walk test asserts the relation (hybrid's steps >= relaxed's), not that both complete, and the resets at the
guard tick are checked at its recorded state (below), C against the reference. 12 s alone here.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from sim_harness.experiments import setup
from sim_harness.library import CController
from sim_harness.mujoco_loop import PushSpec, run_mujoco
from sim_harness.reference import WARN_RESET_FAILED, ReferenceController
from sim_harness.walk_demo import Gait

SQP_CONVERGED = 0   # feasctrl_reset_status FEASCTRL_SQP_CONVERGED

# The push walk's guard tick (hybrid, from g.x0): the step clock, the controller's state and alpha, an input
# recorded from the closed loop (not an expected output). No reset precedes it, so it is the same tick with
# or without the acceptance test.
T_GUARD = 0.23000000000000018
X_GUARD = np.array([
    -0.4717709062034658, 0.6036959148217476, -0.1843244911515139, -0.4312980376619334, 0.9462345992676056,
    -0.5441567813948108, -0.45805686921508304, -0.8525575858173061, 1.2598560482326733, -2.644671354020559,
    1.037677732422655, 1.3950526495699838
])
ALPHA_GUARD = np.array([
    -0.04381689832673015, 0.5758343301386804, -0.24040628878771964, 2.173730649258978, -2.996355010753182,
    0.6965387528592345, -0.07208550216125117, 1.2954380339880842, -4.284259058119127, 3.485075870577987,
    -0.2983832555072347, -1.9326554245857608e-14, 11.189372081521421, -18.547906938404626, -0.18946224524569594,
    0.0020005141652542913, -2.565761730681515e-14, 2.9249807188031482, -10.999935729343658, 9.140564746259628,
    0.02812533909329814, -0.006992559995126935, 0.8727439839647699, -2.865443113246353, 2.672695574927973,
    0.01318719635023205, -8.099076964640517e-14, -0.49451986313309315, 1.6483995437774819, -1.545374572291547
])


def test_push_walk_reset_is_refused_by_the_step_end_test():
    """At the guard tick the paper's reset (mu = -K e; the reference with reset_input "lqr") converges and its
    alpha* moves the step end by more than twice the bound: refused, alpha kept, status 6. The input-free reset
    biped2d_flat has now converges (C's SQP and Ipopt to the same alpha*), moves the step end by less than the
    bound and is applied, by both, with the width above omega* after it."""
    s = setup("biped2d_flat")
    spec = s.robot.spec
    bound = spec.reset_step_end_max
    assert bound == 0.02 and spec.reset_input == "free"
    u_max = Gait(s).u_max
    lqr = ReferenceController(replace(s.robot, spec=replace(spec, reset_input="lqr")), alpha0=ALPHA_GUARD,
                              u_max=u_max, enable_reset=True)
    _, rinfo = lqr.step(T_GUARD, X_GUARD)
    res = rinfo.reset_result
    assert res["success"] and res["refused"] and rinfo.reset == 0 and rinfo.status == WARN_RESET_FAILED
    np.testing.assert_array_equal(lqr.alpha, ALPHA_GUARD)
    # measured 0.0776 (the COM height at T)
    assert res["step_end_change"] > 2 * bound, res["step_end_change"]
    ctrl = CController(s.lib, alpha0=ALPHA_GUARD, enable_reset=1, u_max=u_max)
    _, info = ctrl.step(T_GUARD, X_GUARD)
    assert info.guard == 1 and info.width_before <= spec.omega_star, info.width_before
    assert info.sqp_status == SQP_CONVERGED and info.reset == 1 and info.width > spec.omega_star, info
    ref = ReferenceController(s.robot, alpha0=ALPHA_GUARD, u_max=u_max, enable_reset=True)
    _, rinfo = ref.step(T_GUARD, X_GUARD)
    res = rinfo.reset_result
    assert res["success"] and not res.get("refused") and rinfo.reset == 1
    np.testing.assert_allclose(ctrl.alpha, res["alpha"], atol=1e-5)   # measured 4e-7
    assert ref.step_end_change(T_GUARD, ctrl.alpha) <= bound           # measured 4e-7 (Ipopt's: 1.7e-5)


def test_push_walk_hybrid_completes_as_many_steps_as_relaxed():
    s = setup("biped2d_flat")
    sc, spec = s.scenario, s.robot.spec
    g = Gait(s)
    ws = g.ws
    assert np.any(ws.push_force)
    push = PushSpec(ws.push_frame, ws.push_force, ws.push_step, ws.push_phase, ws.push_duration)
    runs, guards = {}, []
    for label, er in (("relaxed", 0), ("hybrid", 1)):
        ctrl = CController(s.lib, alpha0=g.alpha, enable_reset=er, u_max=g.u_max)

        def tick(t, x, u, info, er=er):
            if er and info.guard:
                guards.append((t, info))

        runs[label] = run_mujoco(ctrl, s.robot, g.x0, ws.steps, u_max=g.u_max, control_dt=sc.control_dt,
                                 touchdown_after=sc.touchdown_after, push=push, on_tick=tick)
    rel, hyb = runs["relaxed"], runs["hybrid"]
    assert hyb.steps_completed >= rel.steps_completed, (hyb.steps_completed, rel.steps_completed, hyb.failure)
    # the guard ticks: the rate guard's in a step's first rate_guard_until s, or the width at or below omega*
    assert guards and all(i.width_before <= spec.omega_star or t < spec.rate_guard_until for t, i in guards)
